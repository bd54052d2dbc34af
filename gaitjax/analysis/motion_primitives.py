"""``gaitjax primitives RUN --tasks backward,turn_left,turn_right``: motion primitives
from a finished co-evolution run, by re-evolving coordination only (section 6).

For each task, the run's best single-leg pattern (or, with ``--legs K``, its K best
legs of the final population, from its last checkpoint) is frozen and only
coordinations evolve, by the GA module (``gaitjax.algorithms.primitive``).  Each
primitive is an ordinary run of the experiment command, with the run's own settings
plus ``fitness.task``, ``primitive.legs`` (the frozen legs, exactly) and
``primitive.generations``, in ``OUT/<task>`` (``OUT`` is ``RUN-primitives`` beside
the run unless given): the same files, checkpoints, resume and replay as any run.  Calling the
command again skips the finished primitives and resumes an interrupted one.

The budget is the run's own: ``primitive.generations`` is the most GA phases that,
with the initial population's evaluation, simulate no more gaits than a full
co-evolution run of the run's settings, so that a primitive compares with a
co-evolution on its task at the same budget.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from gaitjax import config as cfg
from gaitjax.cli.args import OneLineParser, ascii_int, given_path
from gaitjax.errors import GaitjaxError, RunError, UsageError, cli_line
from gaitjax.robot.tasks import TASKS
from gaitjax.runs.reader import RunDir

PROG = "python -m gaitjax.analysis.motion_primitives"
#: Settings of the source run that say how it ran, not what: left to today's defaults.
HOW_TO_RUN = ("run.", "simulation.nthread")


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    parser = OneLineParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=given_path, help="a finished co-evolution run directory")
    parser.add_argument(
        "--tasks",
        required=True,
        help=f"comma-separated tasks, of: {', '.join(TASKS)} (reach: the run's own task)",
    )
    parser.add_argument(
        "--legs", type=ascii_int, default=1, metavar="K", help="freeze the K best legs (default 1)"
    )
    parser.add_argument("--out", type=given_path, help="folder of the primitives (RUN-primitives)")
    parser.add_argument("--seed", type=ascii_int, help="seed of the GA (default: the run's)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    return parser


def parse_tasks(text: str) -> list[str]:
    """``"backward, turn_left"`` as a list of task names, each once."""
    tasks = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in tasks if t not in TASKS]
    if not tasks or unknown:
        raise UsageError(
            f"--tasks: {'no task' if not tasks else 'unknown task ' + ', '.join(unknown)} "
            f"(choose from {', '.join(TASKS)})"
        )
    if len(set(tasks)) != len(tasks):
        raise UsageError("--tasks: a task is named twice")
    return tasks


def source_config(run: Path) -> tuple[dict, cfg.Config]:
    """The finished run's recorded config (normalised) and its ``Config``.

    Raises:
        UsageError: ``run`` is no finished co-evolution run, or not one of a paper task.
    """
    opened = RunDir(run, needs=("result.json",))
    opened.model_file  # noqa: B018 (refused where its model or robot spec changed)
    config = opened.config
    recorded = cfg.normalised(opened.record["config"])
    if config.decomposition != "coevolution":
        raise UsageError(
            f"{run}: a {config.algo} run; primitives freeze the legs of a co-evolution run "
            "(gp_coevolution or sine_coevolution), whose GA module evolves coordinations"
        )
    if config.primitive.legs:
        raise UsageError(f"{run}: a primitive itself; give the co-evolution run it came from")
    return recorded, config


def best_legs(run: Path, config: cfg.Config, k: int) -> list:
    """The run's ``k`` best legs in readable form, best first.

    The best one is ``result.json``'s gait; more come from the final population of the
    run's last checkpoint, ranked by their fitness with their linked coordination, the
    best one's equals left out.
    """
    try:
        best = RunDir(run, needs=("result.json",)).result["gait"]["leg"]
    except (KeyError, TypeError) as error:
        raise RunError(f"{run / 'result.json'}: no readable best leg ({error})") from None
    if not isinstance(best, list):
        raise UsageError(f"{run / 'result.json'}: no readable best leg (gait.leg)")
    if k == 1:
        return [best]
    import jax
    import numpy as np

    from gaitjax.algorithms import make_builder
    from gaitjax.evolution.engine import Engine
    from gaitjax.runs.checkpoint import Checkpointer, CheckpointError
    from gaitjax.sim.standin import StandInSimulator

    folder = run / "checkpoints"
    if not folder.is_dir():
        what = "reads the run's last checkpoint, and it has none"
        raise UsageError(f"{run}: legs={k} {what}", cli=f"{run}: --legs {k} {what}")
    # For the state's shapes only: without staging or extra terms, which change none.
    shapes = cfg.override(config, {"fitness.staged_seconds": 0.0, "fitness.extra_terms": ""})
    engine = Engine.from_config(shapes, StandInSimulator())
    try:
        checkpointer = Checkpointer(folder, keep=config.run.keep_checkpoints)
        try:
            _, state = checkpointer.restore(jax.eval_shape(lambda: engine.init(config.seed)))
        finally:
            checkpointer.close()
    except CheckpointError as error:
        what = f"reads the run's last checkpoint: {error}"
        raise UsageError(f"{run}: legs={k} {what}", cli=f"{run}: --legs {k} {what}") from None
    legs, fitness = state.algo.legs, np.asarray(state.algo.leg_fitness)
    if k > fitness.shape[0]:
        what = f"the run's population has {fitness.shape[0]} legs"
        raise UsageError(f"legs={k}: {what}", cli=f"--legs {k}: {what}")
    family = make_builder(config).family
    chosen = [best]
    for i in np.argsort(fitness, kind="stable"):
        leg = family.describe(jax.tree.map(lambda x, i=i: x[i], legs))
        if leg not in chosen:
            chosen.append(leg)
        if len(chosen) == k:
            return chosen
    what = f"the run's final population has {len(chosen)} distinct legs"
    raise UsageError(f"legs={k}: {what}", cli=f"--legs {k}: {what}")


def budget(config: cfg.Config) -> int:
    """Simulations of a whole run of ``config``."""
    from gaitjax.algorithms import make_algorithm

    algorithm = make_algorithm(config)
    return sum(algorithm.phases[name].batch for name in algorithm.schedule())


def primitive_settings(config: cfg.Config, legs: list, task: str, run: Path) -> list[str]:
    """The ``--set`` settings that make a primitive of ``task`` at ``config``'s budget."""
    e = config.evolution
    k = len(legs)
    initial = e.coordination_population * k
    if initial > budget(config):
        raise UsageError(
            f"{k} legs x {e.coordination_population} coordinations ({initial} simulations) "
            f"exceed the run's budget of {budget(config)}; freeze fewer legs"
        )
    generations = (budget(config) - initial) // (e.coordination_children * k)
    return [
        f"fitness.task={task}",
        f"primitive.legs={json.dumps(legs, separators=(',', ':'))}",
        f"primitive.generations={generations}",
        # The run's last folders, not the machine's: a run directory names no host paths.
        f"primitive.source={'/'.join(run.resolve().parts[-3:])}",
    ]


def _check_same(folder: Path, config: cfg.Config) -> None:
    """Refuses a folder that holds another run than the primitive ``config`` makes."""
    opened = RunDir(folder)
    try:
        recorded = cfg.normalised(opened.record["config"])
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise RunError(
            f"{folder / 'config.json'}: unreadable ({error}); give another --out"
        ) from None
    wanted = json.loads(json.dumps(cfg.as_dict(config)))
    differing = [k for k in cfg.differing_keys(wanted, recorded) if not k.startswith(HOW_TO_RUN)]
    if differing:
        raise UsageError(
            f"{folder} holds another run than this primitive ({', '.join(differing[:3])} "
            "differ); give another --out"
        )
    if opened.finished:
        try:
            opened.number("fitness")
        except RunError as error:
            raise RunError(f"{error}; move it away") from None


#: How an interrupted primitive continues: this command again, which resumes it.
AGAIN = "call the same command again to continue"


def default_out(run: Path) -> Path:
    """``RUN-primitives`` beside the run (a run directory holds no other runs)."""
    run = run.resolve()
    return run.with_name(f"{run.name}-primitives")


def primitive_config(
    run: str | Path, task: str, legs: int = 1, seed: int | None = None
) -> cfg.Config:
    """The config of a primitive of ``task`` from the finished co-evolution run ``run``:
    its ``legs`` best legs frozen, at its budget (for ``gaitjax.run_experiment``).

    Raises:
        UsageError: ``run`` is no finished co-evolution run, ``task`` no task, or the
            legs cannot be read.
    """
    run = Path(run)
    parse_tasks(task)
    if legs < 1:
        raise UsageError(f"legs must be at least 1, got {legs}")
    recorded, config = source_config(run)
    settings = dict(
        s.split("=", 1)
        for s in [
            *cfg.command_settings(recorded, skip=HOW_TO_RUN),
            *primitive_settings(config, best_legs(run, config, legs), task, run),
        ]
    )
    seed = recorded["seed"] if seed is None else seed
    try:
        return cfg.override(cfg.default_config(recorded["algo"], recorded["scale"], seed), settings)
    except (ValueError, cfg.ConfigError) as error:  # a seed out of range
        raise UsageError(str(error)) from None


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Runs the command; returns its exit status (2 for bad input)."""
    from gaitjax.cli import run as experiment

    parser = build_parser(prog)
    args = parser.parse_args(argv)
    try:
        tasks = parse_tasks(args.tasks)
        configs = {t: primitive_config(args.run, t, args.legs, args.seed) for t in tasks}
    except GaitjaxError as error:
        print(f"{prog}: error: {cli_line(error)}", file=sys.stderr)
        return 2
    out = args.out if args.out is not None else default_out(args.run)
    quiet = ["--quiet"] if args.quiet else []
    for task, config in configs.items():
        folder = out / task
        try:
            if (folder / "config.json").is_file():
                _check_same(folder, config)
        except GaitjaxError as error:
            print(f"{prog}: error: {cli_line(error)}", file=sys.stderr)
            return 2
        if (folder / "result.json").is_file():
            print(f"{task}: already finished in {folder}")
            continue
        if (folder / "config.json").is_file():
            status = experiment.main(["--resume", str(folder), *quiet], prog=prog, again=AGAIN)
        else:
            record = json.loads(json.dumps(cfg.as_dict(config)))
            settings = cfg.command_settings(record, skip=HOW_TO_RUN)
            status = experiment.main(
                [
                    "--algo", config.algo, "--scale", config.scale, "--seed", str(config.seed),
                    "--out", str(folder), *quiet,
                    *(arg for setting in settings for arg in ("--set", setting)),
                ],
                prog=prog,
                again=AGAIN,
            )  # fmt: skip
        if status != 0:
            return status
    return 0


if __name__ == "__main__":
    sys.exit(main())
