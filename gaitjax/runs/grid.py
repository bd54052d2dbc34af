"""The grid runner: algorithms x seeds at one scale, ``gaitjax grid`` (or ``experiments/run.py``).

    gaitjax grid --scale quick --results results       # 6 x 10 runs, some 3 to 4 h on 2 cores
    gaitjax grid --scale medium --seeds 10 --algos gp_coevolution sine
    gaitjax report results/quick                      # Table 1, tests, figures

Runs go to ``<results>/<scale>/<algo>/seed<k>/`` (the run directory of ``gaitjax run``),
their logs to ``<results>/<scale>/logs/``.  A run that finished is skipped and an
interrupted one resumed, so the command can simply be started again.  ``--jobs`` runs
go on at once, each with ``cores / jobs`` simulation threads: on a CPU one
single-threaded run per core keeps every core busy, including while a run does its
(single-threaded) JAX work.  A progress bar counts the runs, with an ETA.

All runs of one results folder must come from one commit of the code (each run records
its commit in ``config.json``): the runner refuses to add runs made by another commit,
and warns when the checkout has uncommitted changes.  To finish an experiment after
the code moved on, run the runner of a checkout of the experiment's commit, e.g.
``git worktree add ../exp COMMIT && python ../exp/experiments/run.py --results
experiments/results``: each run is a ``python -m gaitjax.experiment`` process started in
the checkout of the gaitjax that runs the runner, so it runs that code, whatever is
installed.

Scales (``gaitjax.config.SCALES``): ``smoke`` for tests; ``quick`` 3.5 to 11 minutes a run
on one core of this 2-core machine (the MX-64 robot); ``medium`` about 2.5 times that;
``paper`` as section 5.2, some 30 times a quick run.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import NamedTuple

import gaitjax
from gaitjax import config as cfg
from gaitjax.cli.args import OneLineParser, given_path, os_error_line, positive_int
from gaitjax.errors import RunError, UsageError
from gaitjax.evolution.registry import ALGORITHMS
from gaitjax.runs import rundir
from gaitjax.runs.children import STOP_SIGNALS, Children, Interrupted, child_environment
from gaitjax.runs.memory import check_fits
from gaitjax.runs.provenance import code_version
from gaitjax.runs.reader import RunDir

#: The program name when run as a module.
PROG = "python -m gaitjax.runs.grid"

#: Where each run's process starts: the folder holding the gaitjax that runs the runner
#: (a checkout, or the site-packages of an install), so that ``python -m
#: gaitjax.experiment`` imports this same code and never a ``gaitjax/`` that happens to
#: lie in the working directory.
CHECKOUT = Path(gaitjax.__file__).resolve().parent.parent


def run_dir(results: Path, scale: str, algo: str, seed: int) -> Path:
    return results / scale / algo / f"seed{seed}"


def command(run: Path, algo: str, scale: str, seed: int, threads: int, extra: list[str]) -> list:
    """The experiment command for one run: resume it if it started, else start it."""
    base = [sys.executable, "-m", "gaitjax.experiment", "--quiet"]
    out = str(where_runs_start(run))
    if (run / "config.json").exists():
        return [*base, "--resume", out]
    # The grid shares the cores among its runs unless the user set the threads.
    chosen = any(item.startswith("--set=simulation.nthread=") for item in extra)
    threading = [] if chosen else ["--set", f"simulation.nthread={threads}"]
    return [
        *base,
        *("--algo", algo, "--scale", scale, "--seed", str(seed), "--out", out),
        *threading,
        *extra,
    ]


def where_runs_start(path: Path) -> Path:
    """``path`` as the runs see it: relative to the folder they start in where it lies
    inside, so that their logs and messages name no machine's folders."""
    base = CHECKOUT
    path = Path(path).resolve()
    return path.relative_to(base) if path.is_relative_to(base) else path


def shown(cmd: list) -> str:
    """The command as its log shows it, with ``python`` for this interpreter's path."""
    return " ".join("python" if arg == sys.executable else str(arg) for arg in cmd)


class Job(NamedTuple):
    """One run of the grid: where it goes, what it is, and its log."""

    run: Path
    algo: str
    scale: str
    seed: int
    threads: int
    extra: list[str]
    log: Path


def run_one(job: Job, die_with_parent: bool = False) -> tuple[Path, int | None, float]:
    """Runs a job to its end; returns its run directory, exit status (None where the
    grid was stopped before it started) and seconds.

    The command is made here, when the job starts, so that a job started again (a Ray
    task retried after its node died) resumes the run it began.  With
    ``die_with_parent`` the run's process is killed when this one dies (Linux), as a
    Ray worker's children must be: a retry would otherwise race a run left going.
    """
    start = time.perf_counter()
    cmd = command(job.run, job.algo, job.scale, job.seed, job.threads, job.extra)
    job.log.parent.mkdir(parents=True, exist_ok=True)
    with open(job.log, "a") as out:
        out.write(f"$ {shown(cmd)}\n")
        out.flush()
        done = CHILDREN.run(
            cmd,
            cwd=CHECKOUT,
            stdout=out,
            stderr=subprocess.STDOUT,
            preexec_fn=_die_with_parent if die_with_parent else None,
            # A grid killed outright (SIGKILL) stops its runs; each checkpoints.
            env=None if die_with_parent else child_environment(),
        )
    return job.run, None if done is None else done.returncode, time.perf_counter() - start


CHILDREN = Children()


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1  # <sys/prctl.h>
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def recorded_commits(folder: Path) -> set[str]:
    """The code commits recorded by the runs under ``folder`` (``damaged_run`` first)."""
    commits = set()
    for record in folder.glob("*/seed*/config.json"):
        try:
            commits.add(RunDir(record.parent).record["code"]["commit"])
        except (RunError, KeyError, TypeError):
            commits.add("unknown")
    return commits


#: The files of a finished run (``gaitjax.runs.rundir``).
FINISHED_FILES = (
    rundir.CONFIG,
    "history.csv",
    "result.json",
    "best_controls.npy",
    "best_trajectory.npy",
    rundir.GENOME_FILE,
)


def damaged_run(folder: Path) -> str | None:
    """Why a run under ``folder`` (``<algo>/seed<k>``) cannot be skipped as done nor
    resumed, naming its file; None where every one can.  A finished run must read
    whole, or the grid would count it done and the report refuse it later."""
    for run in sorted(p for p in folder.glob("*/seed*") if p.is_dir()):
        if not (os.path.lexists(run / "result.json") or os.path.lexists(run / "config.json")):
            continue  # not started: the grid starts it
        try:
            opened = RunDir(run)
            commit = opened.record.get("code", {}).get("commit")
            if not isinstance(commit, str):
                raise RunError(f"{run / rundir.CONFIG}: records no commit")
            if opened.finished:  # whole, as the report and replay read it
                from gaitjax.report.runs import load_run

                RunDir(run, needs=FINISHED_FILES).read_all()
                load_run(run)
        except (RunError, ValueError) as error:  # the report's refusals are ValueErrors
            return f"{error}; restore the run from a copy, or move it out of {folder}"
    return None


#: More seeds than this make no experiment for one runner (and a list too long to plan).
MAX_SEEDS = 10_000

#: Settings that name files: the grid passes them on as the config records them.
PATH_SETTINGS = ("simulation.robot", "simulation.model_file")


def planned_settings(args) -> dict[str, dict]:
    """The settings each algorithm's runs would get (seed 0), as ``config.json`` holds them.

    Raises:
        ConfigError: a ``--set`` that the config refuses.
    """
    overrides = cfg.read_settings(args.set)
    for key in ("seed", *cfg.PRESET_KEYS):
        if key in overrides:
            raise cfg.ConfigError(
                f"--set {key}= is the grid's to choose: give --seeds, --algos or --scale"
            )
    from gaitjax.sim import check_simulation

    configs = {a: cfg.override(cfg.default_config(a, args.scale), overrides) for a in args.algos}
    for config in configs.values():  # before any run: an impossible backend, say
        check_simulation(config.simulation)
    try:  # and the robot: a spec whose model is missing or lacks a part
        robot = cfg.robot_of(next(iter(configs.values())))
    except (ValueError, FileNotFoundError) as error:
        raise cfg.ConfigError(str(error).splitlines()[0]) from None
    for config in configs.values():  # and memory, as each run checks it at its start
        check_fits(config, robot)
    return {algo: json.loads(json.dumps(cfg.as_dict(c))) for algo, c in configs.items()}


def mixed_settings(folder: Path, settings: dict[str, dict]) -> str | None:
    """Why the planned runs cannot join the runs in ``folder``; None if they can."""
    for record in sorted(folder.glob("*/seed*/config.json")):
        try:
            theirs = cfg.normalised(RunDir(record.parent).record["config"])
        except (ValueError, TypeError, AttributeError):  # RunError is a ValueError
            return f"{record} is unreadable; move that run out of {folder} first"
        if not isinstance(theirs, dict):
            return f"{record} is unreadable; move that run out of {folder} first"
        for mine in settings.values():
            differ = cfg.experiment_differences(mine, theirs)
            if differ:
                return (
                    f"{record.parent} was made with other settings for {', '.join(differ)}; "
                    f"runs with other settings go to another --results folder"
                )
    return None


def main(
    argv: list[str] | None = None, prog: str = PROG, default_results: Path = Path("results")
) -> int:
    """Runs the grid; returns the exit status: 0, 1 if a run failed, 2 for bad input."""
    try:
        return _main(argv, prog, default_results)
    except (KeyboardInterrupt, Interrupted) as stopped:
        print(
            f"{prog}: interrupted; runs that had started are checkpointed: start the same "
            "command again to resume them",
            file=sys.stderr,
        )
        return 128 + getattr(stopped, "signum", signal.SIGINT)
    except OSError as error:  # an unwritable results folder, a full disk: one line
        print(f"{prog}: error: {os_error_line(error)}", file=sys.stderr)
        return 2


def _main(argv: list[str] | None, prog: str, default_results: Path) -> int:
    parser = OneLineParser(
        prog=prog,
        description="Run algorithms x seeds at one scale: finished runs are skipped and "
        "interrupted ones resumed, so the command can simply be started again.",
    )
    parser.add_argument(
        "--scale", choices=list(cfg.SCALES), default="quick", help="run size (default: quick)"
    )
    parser.add_argument("--seeds", type=positive_int, default=10, help="seeds 0..N-1 (default: 10)")
    parser.add_argument(
        "--algos",
        nargs="+",
        choices=list(ALGORITHMS),
        default=list(ALGORITHMS),
        help="algorithms (default: all six)",
    )
    parser.add_argument(
        "--jobs",
        type=positive_int,
        default=os.cpu_count() or 1,
        help="runs at once, at most one per core (default: one per core; not with --ray)",
    )
    parser.add_argument(
        "--results",
        type=given_path,
        default=default_results,
        help=f"results folder (default: {default_results})",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="passed on to each run"
    )
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="run each run as a task on a Ray cluster: 'auto' (the cluster of `ray start` on "
        "this machine), 'local' (start one here), or the head's host:port; --results must "
        "be a folder every node sees, at the same path (needs gaitjax[cluster])",
    )
    args = parser.parse_args(argv)
    args.algos = list(dict.fromkeys(args.algos))  # --algos sine sine: one of each run
    if args.seeds > MAX_SEEDS:
        parser.error(f"--seeds must be from 1 to {MAX_SEEDS:,}")
    cores = os.cpu_count() or 1
    if args.jobs > cores and args.ray is None:  # each run a process of its own memory
        parser.error(
            f"argument --jobs: must be from 1 to {cores}, this machine's cores: more runs at once "
            "would only share them, each with the memory of a whole run"
        )
    try:
        settings = planned_settings(args)
        if args.ray is not None:  # before any work: no Ray, or no cluster there
            from gaitjax.runs.ray_grid import connect

            connect(args.ray)
    except cfg.ConfigError as error:
        parser.error(str(error))
    try:
        rundir.check_path(args.results)  # before any run writes its first files
        rundir.refuse_run_directory(args.results, "--results")
        if args.results.exists() and not args.results.is_dir():
            raise UsageError(f"--results {args.results} is no folder")
    except UsageError as error:
        parser.error(str(error))
    threads = max(1, (os.cpu_count() or 1) // args.jobs)
    # Paths as the runs record them, absolute: the runs start in the checkout, not here.
    planned = next(iter(settings.values()))["simulation"]
    extra = [
        f"--set={key}={planned[key.split('.')[1]] if key in PATH_SETTINGS else value}"
        for key, value in cfg.read_settings(args.set).items()
    ]
    args.results = args.results.resolve()
    code = code_version()
    if (damage := damaged_run(args.results / args.scale)) is not None:
        parser.error(damage)
    others = recorded_commits(args.results / args.scale) - {code["commit"]}
    if others:
        parser.error(
            f"{args.results / args.scale} holds runs of commit "
            f"{', '.join(sorted(map(str, others)))}; "
            f"this checkout is at {code['commit']}: finish them from a checkout of that commit"
        )
    if code["dirty"]:
        print(
            "warning: the checkout has uncommitted changes; its runs record dirty=true and "
            "are no committed experiment",
            file=sys.stderr,
        )

    clash = mixed_settings(args.results / args.scale, settings)
    if clash:
        parser.error(clash)

    todo = []
    for seed in range(args.seeds):
        for algo in args.algos:
            run = run_dir(args.results, args.scale, algo, seed)
            if (run / "result.json").exists():
                continue
            log = args.results / args.scale / "logs" / f"{algo}-seed{seed}.log"
            # Appended to by the run: a fifo would block it for ever, a link write elsewhere.
            why = "a link" if os.path.islink(log) else rundir.not_a_file(log)
            if os.path.lexists(log) and why is not None:
                parser.error(f"{log} is {why}, where the grid writes its run's log; remove it")
            todo.append(Job(run, algo, args.scale, seed, threads, extra, log))
    total = args.seeds * len(args.algos)
    print(f"{total - len(todo)} of {total} runs already done; {len(todo)} to run", flush=True)
    if args.ray is not None:
        from gaitjax.runs.ray_grid import run_on_ray

        finished = run_on_ray(todo, args.ray)
    else:
        finished = _run_locally(todo, args.jobs)
    status = _report_runs(finished, len(todo), args.results)
    if CHILDREN.signum is not None:
        raise Interrupted(CHILDREN.signum)
    return status


def _run_locally(todo: list[Job], jobs: int):
    """Runs ``todo``, ``jobs`` at once; yields ``(run, exit status, seconds)`` as each ends."""
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=jobs)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, CHILDREN.stop) for s in STOP_SIGNALS} if main_thread else {}
    try:
        futures = [pool.submit(run_one, job) for job in todo]
        for future in concurrent.futures.as_completed(futures):
            yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _report_runs(finished, count: int, results: Path) -> int:
    """A bar over the runs as ``finished`` yields them; 1 if any failed.

    A run that another process holds (a second grid on the same folder: the run's
    process refuses a locked directory) or that one finished meanwhile did not fail
    here: it is reported as elsewhere and not counted as failed.
    """
    from tqdm import tqdm

    failed = elsewhere = 0
    with tqdm(total=count, unit="run", dynamic_ncols=True, disable=not count) as bar:
        for run, code, seconds in finished:
            if code is None:  # asked to stop before it started
                continue
            if code == 0:
                status = "done"
            elif CHILDREN.signum is not None and not (run / "result.json").exists():
                status = "interrupted, checkpointed (the next start resumes it)"
            elif rundir.in_use(run):
                status, elsewhere = "running elsewhere (another process holds it)", elsewhere + 1
            elif (run / "result.json").exists():
                status, elsewhere = "finished elsewhere (another process ran it)", elsewhere + 1
            else:
                status, failed = f"FAILED (exit {code}; see its log)", failed + 1
            bar.write(f"{run.relative_to(results)}: {status} in {seconds:.0f} s")
            bar.update(1)
    if elsewhere:
        print(
            f"{elsewhere} of the runs {'was' if elsewhere == 1 else 'were'} another "
            "process's; start the command again once it ends to see them done",
            flush=True,
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
