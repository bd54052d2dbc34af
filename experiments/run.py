"""Run the paper's experiment: all six algorithms x N seeds at one scale.

    python experiments/run.py --scale quick            # 6 x 10 runs, some 3 to 4 h on 2 cores
    python experiments/run.py --scale medium --seeds 10
    python -m gaitjax.report experiments/results/quick # Table 1, tests, figures

Runs go to ``experiments/results/<scale>/<algo>/seed<k>/`` (the run directory of
``gaitjax.experiment``), their logs to ``.../<scale>/logs/``.  A run that finished is
skipped and an interrupted one resumed, so the command can simply be started again.
``--jobs`` runs go on at once, each with ``cores / jobs`` simulation threads: on a CPU
one single-threaded run per core keeps every core busy, including while a run does
its (single-threaded) JAX work.

All runs of one results folder must come from one commit of the code (each run records
its commit in ``config.json``): the runner refuses to add runs made by another commit,
and warns when the checkout has uncommitted changes.  To finish an experiment after
the code moved on, run the runner of a checkout of the experiment's commit, e.g.
``git worktree add ../exp COMMIT && python ../exp/experiments/run.py --results
experiments/results``: it runs the code beside it, whatever is installed.

Scales (``gaitjax.config.SCALES``): ``smoke`` for tests; ``quick`` 4 to 8 minutes a run
on one core of this 2-core machine (the MX-64 robot); ``medium`` about 2.5 times that;
``paper`` as section 5.2, some 30 times a quick run.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import subprocess
import sys
import time
from pathlib import Path

#: The checkout this script belongs to: its gaitjax runs the experiment, whichever
#: gaitjax is installed.
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gaitjax import config as cfg  # noqa: E402
from gaitjax.algorithms import ALGORITHMS  # noqa: E402
from gaitjax.cli import OneLineParser, os_error_line  # noqa: E402
from gaitjax.provenance import code_version  # noqa: E402

RESULTS = ROOT / "experiments" / "results"


def run_dir(results: Path, scale: str, algo: str, seed: int) -> Path:
    return results / scale / algo / f"seed{seed}"


def command(run: Path, algo: str, scale: str, seed: int, threads: int, extra: list[str]) -> list:
    """The experiment command for one run: resume it if it started, else start it."""
    base = [sys.executable, "-m", "gaitjax.experiment", "--quiet"]
    if (run / "config.json").exists():
        return [*base, "--resume", str(run)]
    return [
        *base,
        *("--algo", algo, "--scale", scale, "--seed", str(seed), "--out", str(run)),
        *("--set", f"simulation.nthread={threads}"),
        *extra,
    ]


def run_one(run: Path, cmd: list, log: Path) -> tuple[Path, int, float]:
    start = time.perf_counter()
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as out:
        out.write(f"$ {' '.join(cmd)}\n")
        out.flush()
        code = subprocess.run(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT).returncode
    return run, code, time.perf_counter() - start


def recorded_commits(folder: Path) -> set[str]:
    """The code commits recorded by the runs under ``folder``."""
    commits = set()
    for record in folder.glob("*/seed*/config.json"):
        try:
            commits.add(json.loads(record.read_text())["code"]["commit"])
        except (OSError, ValueError, KeyError, TypeError):
            commits.add("unknown")
    return commits


#: More seeds than this make no experiment for one runner (and a list too long to plan).
MAX_SEEDS = 10_000


def planned_settings(args) -> dict[str, dict]:
    """The settings each algorithm's runs would get (seed 0), as ``config.json`` holds them.

    Raises:
        ConfigError: a ``--set`` that the config refuses.
    """
    overrides = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise cfg.ConfigError(f"--set takes KEY=VALUE, got {item!r}")
        overrides[key.strip()] = value.strip()
    return {
        algo: json.loads(
            json.dumps(cfg.as_dict(cfg.override(cfg.default_config(algo, args.scale), overrides)))
        )
        for algo in args.algos
    }


def mixed_settings(folder: Path, settings: dict[str, dict]) -> str | None:
    """Why the planned runs cannot join the runs in ``folder``; None if they can."""
    for record in sorted(folder.glob("*/seed*/config.json")):
        try:
            theirs = json.loads(record.read_text())["config"]
        except (OSError, ValueError, KeyError, TypeError):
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


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", choices=list(cfg.SCALES), default="quick")
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 (default 10)")
    parser.add_argument("--algos", nargs="+", choices=list(ALGORITHMS), default=list(ALGORITHMS))
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at once")
    parser.add_argument("--results", type=Path, default=RESULTS, help="results folder")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="passed on to each run"
    )
    args = parser.parse_args(argv)
    if not 1 <= args.seeds <= MAX_SEEDS or args.jobs < 1:
        parser.error(f"--seeds must be from 1 to {MAX_SEEDS:,} and --jobs at least 1")
    try:
        settings = planned_settings(args)
    except cfg.ConfigError as error:
        parser.error(str(error))
    threads = max(1, (os.cpu_count() or 1) // args.jobs)
    extra = [f"--set={item}" for item in args.set]
    args.results = args.results.resolve()
    code = code_version()
    others = recorded_commits(args.results / args.scale) - {code["commit"]}
    if others:
        parser.error(
            f"{args.results / args.scale} holds runs of commit {', '.join(sorted(others))}; "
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
            todo.append((run, command(run, algo, args.scale, seed, threads, extra), log))
    total = args.seeds * len(args.algos)
    print(f"{total - len(todo)} of {total} runs already done; {len(todo)} to run", flush=True)
    failed = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_one, *job) for job in todo]
        for future in concurrent.futures.as_completed(futures):
            run, code, seconds = future.result()
            status = "done" if code == 0 else f"FAILED (exit {code}; see its log)"
            print(f"{run.relative_to(args.results)}: {status} in {seconds:.0f} s", flush=True)
            failed += code != 0
    return 1 if failed else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except OSError as error:  # an unwritable results folder, a full disk: one line
        sys.exit(print(f"run.py: error: {os_error_line(error)}", file=sys.stderr) or 2)
