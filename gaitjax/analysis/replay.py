"""Re-simulates a finished run's best gait from its genome: ``gaitjax replay RUN``.

The gait is rebuilt from ``best_genome.npz`` and ``config.json`` alone
(``gaitjax.runs.genome``), assembled into joint targets, simulated on the run's own
backend (or another, ``--backend``; on MJX in batches of the size that found it, as
MJX's arithmetic depends on it) and scored by ``gaitjax.robot.fitness`` exactly as the
run scored it. The command says in one line whether that reproduces ``result.json``'s
fitness, bit for bit or within a tolerance, and whether the rebuilt targets equal
``best_controls.npy`` and its simulated path ``best_trajectory.npy``; it exits 0 if all
hold, 1 if not, 2 on bad input.
``--video PATH`` renders the replay offscreen (``gaitjax.sim.render``), ``--viewer``
plays it in MuJoCo's viewer.

The library function is ``replay_run(run) -> ReplayResult``.  MuJoCo is imported in
the functions, not at the top: ``main`` must choose the GL backend first (MuJoCo reads
``MUJOCO_GL`` once, at its first import).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gaitjax.cli.args import (
    OneLineParser,
    add_video_arguments,
    check_fps,
    check_viewer,
    given_path,
    non_negative_float,
    os_error_line,
    present,
    run_command,
)
from gaitjax.cli.display import choose_gl_quietly
from gaitjax.errors import GaitjaxError, RunError, UsageError, cli_line
from gaitjax.runs import rundir
from gaitjax.runs.reader import RunDir

if TYPE_CHECKING:
    from gaitjax.config import Config
    from gaitjax.robot.model import Robot

#: ``--backend`` choices: ``recorded`` is the backend the run recorded in ``config.json``.
REPLAY_BACKENDS = ("native", "mjx", "recorded")

#: Largest difference from ``result.json``'s fitness that still reproduces, in fitness
#: units (block edges): what ``tests/runs/test_results.py`` allows a replay in plain MuJoCo.
TOLERANCE = 1e-4


@dataclasses.dataclass(frozen=True)
class ReplayResult:
    """A replayed run's best gait, and how it compares with what the run recorded.

    Attributes:
        run: the run directory.
        backend: the backend it was simulated on.
        fitness: the replay's fitness.
        recorded: ``result.json``'s fitness.
        distance: the replay's distance term, block edges.
        penalty: the replay's posture penalty.
        diverged: whether the replay diverged.
        controls_identical: whether the rebuilt joint targets equal ``best_controls.npy``
            bit for bit.
        controls_difference: the largest difference between the two, radians.
        trajectory_difference: the largest difference between the replay's tracked
            positions and ``best_trajectory.npy``'s, block edges (0.0 where they are
            identical, NaN where diverged in both; inf where one diverged alone).
        controls: the rebuilt joint targets, (steps, joints).
        trajectory: the replay's tracked positions in metres, (steps, 3).
        config: the run's config.
        robot: the robot the run was made on.
    """

    run: Path
    backend: str
    fitness: float
    recorded: float
    distance: float
    penalty: float
    diverged: bool
    controls_identical: bool
    controls_difference: float
    trajectory_difference: float
    controls: np.ndarray
    trajectory: np.ndarray
    config: Config
    robot: Robot

    @property
    def bit_for_bit(self) -> bool:
        """The fitness, the joint targets and the path are exactly the run's."""
        return (
            self.fitness == self.recorded
            and self.controls_identical
            and self.trajectory_difference == 0.0
        )

    def reproduces(self, tolerance: float = TOLERANCE) -> bool:
        """The joint targets are the run's, and the fitness and every position of the
        path are within ``tolerance`` block edges of the run's."""
        return (
            self.controls_identical
            and abs(self.fitness - self.recorded) <= tolerance
            and self.trajectory_difference <= tolerance
        )

    def line(self, tolerance: float = TOLERANCE) -> str:
        """The verdict in one line."""
        difference = self.fitness - self.recorded
        fitness = f"fitness {self.fitness!r}"
        if self.fitness != self.recorded:
            fitness += f", result.json {self.recorded!r} (difference {difference:+.3g})"
        elif not self.bit_for_bit:
            fitness += " as in result.json"
        if self.bit_for_bit:
            verdict = f"reproduces bit for bit: {fitness}"
        elif self.reproduces(tolerance):
            verdict = f"reproduces within {tolerance:g}: {fitness}"
        else:
            verdict = f"does NOT reproduce: {fitness}"
        controls = "joint targets identical to best_controls.npy"
        if not self.controls_identical:
            controls = (
                f"joint targets differ from best_controls.npy by up to "
                f"{self.controls_difference:.3g}"
            )
        path = "path identical to best_trajectory.npy"
        if self.trajectory_difference != 0.0:
            path = (
                f"path differs from best_trajectory.npy by up to "
                f"{self.trajectory_difference:.3g} block edges"
            )
        return f"{self.run}: {verdict}, {controls}, {path} ({self.backend})"


def _check_controls(run: RunDir, shape: tuple[int, ...]) -> np.ndarray:
    """``best_controls.npy``, which must hold ``shape`` numbers."""
    controls = run.controls
    if controls.shape != shape:
        raise RunError(
            f"{run.file('best_controls.npy')}: holds {controls.dtype}{list(controls.shape)}, "
            f"the run's gait has float{list(shape)}"
        )
    return controls


def _trajectory_difference(run: RunDir, trajectory: np.ndarray, edge: float) -> float:
    """The largest difference between ``trajectory`` and ``best_trajectory.npy``, block
    edges: 0.0 where they are equal (diverged rows NaN in both count as equal), inf where
    one path diverged and the other did not."""
    stored = run.trajectory
    if stored is None:
        raise RunError(f"{run.file('best_trajectory.npy')}: missing")
    if stored.shape != trajectory.shape:
        raise RunError(
            f"{run.file('best_trajectory.npy')}: holds {stored.dtype}{list(stored.shape)}, "
            f"the replay's path has float{list(trajectory.shape)}"
        )
    if np.array_equal(stored, trajectory, equal_nan=True):
        return 0.0
    if not np.array_equal(np.isfinite(stored), np.isfinite(trajectory)):
        return float("inf")
    difference = np.abs(stored.astype(np.float64) - trajectory.astype(np.float64)) / edge
    return float(np.nanmax(difference))


def _check_final_position(run: RunDir, edge: float) -> None:
    """``result.json``'s ``final_xy`` (block edges; null where diverged) must be where
    ``best_trajectory.npy`` ends, exactly as the run computed it (float32 metres over
    the block edge): files that contradict each other are damaged (exit 2), where a
    replay that differs from them does not reproduce (exit 1)."""
    final = run.result.get("final_xy")
    end = run.trajectory[-1, :2] / edge  # float32, as the run divided it
    if final != [float(v) if np.isfinite(v) else None for v in end]:
        raise RunError(
            f"{run.file('result.json')}: final_xy {final!r} is not where best_trajectory.npy "
            "ends; one of them was edited: restore them from a copy of the run"
        )


def _is_frozen_leg(leg, frozen) -> bool:
    """Whether the leg pattern ``leg`` is one of ``frozen`` (leading axis k), exactly."""
    import jax

    pairs = list(zip(jax.tree.leaves(leg), jax.tree.leaves(frozen), strict=True))
    return any(
        all(np.array_equal(np.asarray(a), np.asarray(b)[i]) for a, b in pairs)
        for i in range(np.asarray(pairs[0][1]).shape[0])
    )


def replay_run(
    run: Path, backend: str = "recorded", notice: Callable[[str], None] | None = None
) -> ReplayResult:
    """Re-simulates a finished run's best gait from its genome and scores it.

    Args:
        run: the run directory: ``config.json``, ``best_genome.npz``, ``result.json``
            and ``best_controls.npy`` are read.
        backend: ``recorded`` (the backend the run recorded; a ray run's is native),
            ``native`` or ``mjx``.
        notice: called with a line before a long silence (MJX compiling), or None.

    Returns:
        The ``ReplayResult``.

    Raises:
        RunError: the directory holds no finished run, a file is missing or damaged,
            or the model changed since the run.
        UsageError: an unknown backend.
        ConfigError: a Warp run replayed where warp-lang is missing.
    """
    from gaitjax.algorithms import make_builder
    from gaitjax.api import evaluate_gait
    from gaitjax.robot.fitness import check_extra_terms
    from gaitjax.sim import make_simulator

    opened = RunDir(
        run,
        needs=("result.json", rundir.GENOME_FILE, "best_controls.npy", "best_trajectory.npy"),
    )
    config, record = opened.config, opened.record
    try:
        check_extra_terms(config.fitness)
    except ValueError as error:
        raise RunError(f"{opened.file(rundir.CONFIG)}: {error}") from None
    if backend == "recorded":
        backend = record.get("backend")
        # A ray run's physics is the native backend's, on actors: it replays natively.
        backend = "native" if backend == "ray" else backend
        if backend not in ("native", "mjx"):
            raise RunError(
                f"{opened.file(rundir.CONFIG)}: records no backend (native or mjx) to replay on"
            )
    elif backend not in REPLAY_BACKENDS:
        raise UsageError(f"unknown backend {backend!r}; choose one of {', '.join(REPLAY_BACKENDS)}")
    recorded = opened.number("fitness")
    robot, algorithm, gait = opened.robot, opened.algorithm, opened.gait
    _check_final_position(opened, config.fitness.block_edge)
    # result.json's readable gait is what users read and pass to evaluate_gait: it
    # must be the genome's, as the run wrote it.
    described = json.loads(json.dumps(make_builder(config).describe(gait)))
    if opened.result.get("gait") != described:
        raise RunError(
            f"{opened.file('result.json')}: its gait is not best_genome.npz's gait (as the "
            "run describes it); it was edited: restore it from a copy of the run"
        )
    if config.primitive.legs and not _is_frozen_leg(gait.leg, algorithm.legs):
        raise RunError(
            f"{run}: the genome's leg is none of the frozen legs config.json records "
            "(primitive.legs was edited, or the genome replaced)"
        )
    # One gait: one thread; the other simulation settings (max_speed) as in the run,
    # and MJX's implementation where it replays on MJX.
    impl = config.simulation.mjx_impl if backend == "mjx" else "jax"
    # (A Warp run replayed where warp-lang is missing: a ConfigError.)
    simulator = make_simulator(
        robot, dataclasses.replace(config.simulation, backend=backend, nthread=1, mjx_impl=impl)
    )
    batch = _batch_of_best(opened)
    if backend == "mjx" and notice is not None:
        notice(f"compiling MJX for a batch of {batch} (on a CPU, a minute or more)...")
    try:
        score = evaluate_gait(gait, config, simulator, batch=batch)
    finally:
        if hasattr(simulator, "close"):
            simulator.close()
    controls, trajectory = score.controls, score.trajectory
    stored = _check_controls(opened, controls.shape)
    difference = np.abs(controls.astype(np.float64) - stored.astype(np.float64))
    return ReplayResult(
        run=run,
        backend=backend if impl == "jax" else f"{backend} ({impl})",
        fitness=score.fitness,
        recorded=recorded,
        distance=score.distance,
        penalty=score.penalty,
        diverged=score.diverged,
        controls_identical=bool(np.array_equal(controls, stored)),
        controls_difference=float(np.nan_to_num(difference, nan=np.inf).max()),
        trajectory_difference=_trajectory_difference(opened, trajectory, config.fitness.block_edge),
        controls=controls,
        trajectory=trajectory,
        config=config,
        robot=robot,
    )


def _batch_of_best(run: RunDir) -> int | None:
    """The size of the batch that found the run's best gait: that of the phase of the
    first history row at the final best.  None where the history cannot say."""
    try:
        rows = run.history
        row = next(r for r in rows if r["best"] == rows[-1]["best"])
        return run.algorithm.phases[row["phase"]].batch
    except (RunError, IndexError, KeyError, StopIteration, TypeError):
        return None


def build_parser(prog: str) -> OneLineParser:
    parser = OneLineParser(
        prog=prog,
        description="Re-simulate a finished run's best gait from its genome and check that "
        "it reproduces the run's fitness and joint targets.",
        epilog="Exit status: 0 every run reproduces, 1 one does not, 2 bad input (a run "
        "that cannot be read: one line each, the others are still checked).",
    )
    parser.add_argument(
        "runs",
        type=given_path,
        nargs="+",
        metavar="RUN",
        help="a finished run's directory (several: each is checked, one line each; "
        "--video and --viewer take one)",
    )
    parser.add_argument(
        "--backend",
        choices=REPLAY_BACKENDS,
        default="recorded",
        help="simulate on the backend the run recorded (default; a ray run's is native), "
        "on native MuJoCo, or on MJX",
    )
    parser.add_argument(
        "--tolerance",
        type=non_negative_float,
        default=TOLERANCE,
        help=f"largest fitness difference that still reproduces (default {TOLERANCE:g})",
    )
    add_video_arguments(parser)
    return parser


def main(argv: list[str] | None = None, prog: str = "python -m gaitjax.analysis.replay") -> int:
    """Runs the command.

    Args:
        argv: the arguments, ``sys.argv[1:]`` when None.
        prog: the command's name in messages.

    Returns:
        The exit status: 0 reproduces, 1 does not, 2 bad input (one line on stderr).
    """
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    if len(args.runs) > 1 and (args.video is not None or args.viewer):
        parser.error("--video and --viewer show one run; give one RUN")
    check_viewer(parser, args)
    note = choose_gl_quietly(prog, render=args.video is not None)
    if note is None:
        return 2
    if args.video is not None:  # a frame rate above the run's control rate: before physics
        with contextlib.suppress(GaitjaxError):  # an unreadable run: said below
            check_fps(parser, args, RunDir(args.runs[0]).config.fitness.control_hz)
    if note:
        print(note, flush=True)
    failed = errors = 0
    for run in args.runs:  # a bad run is one line, and the others are still checked
        try:
            result = replay_run(
                run, args.backend, notice=lambda line: print(line, file=sys.stderr, flush=True)
            )
            print(result.line(args.tolerance), flush=True)
            present(args, result.robot, result.controls, result.config.fitness, result.trajectory)
        except GaitjaxError as error:
            print(f"{prog}: error: {cli_line(error)}", file=sys.stderr)
            errors += 1
            continue
        except OSError as error:
            print(f"{prog}: error: {os_error_line(error)}", file=sys.stderr)
            errors += 1
            continue
        failed += not result.reproduces(args.tolerance)
    return 2 if errors else 1 if failed else 0


if __name__ == "__main__":
    sys.exit(run_command("python -m gaitjax.analysis.replay", main))
