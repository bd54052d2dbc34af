"""Rerun committed runs from their own settings and check that they come out bit for bit.

    python experiments/reproduce.py experiments/results/quick/gp/seed3
    python experiments/reproduce.py experiments/results --jobs 2 --log reproduced.csv

Each finished run directory (one with a ``result.json``) is rerun by the command its
``config.json`` implies: ``--algo``, ``--scale`` and ``--seed`` with a ``--set`` for
every setting that differs from that preset (``run.*`` settings, which say only when
to checkpoint, are left at today's defaults).  The rerun goes to a scratch folder and
is compared with the committed run: ``result.json`` without its wall time (and
without what later code added, where the committed run predates it; its readable
gait to 6 decimals, as older runs wrote it),
``history.csv`` without its clock column (and without the columns later code added,
where the committed run predates them), and the arrays of ``best_controls.npy``,
``best_trajectory.npy`` and ``best_genome.npz`` bit for bit.  One line per run goes to
the log (appended, so an interrupted check can be started again and skips what it has
checked); the exit status is 1 if any run differs.

With ``--replace`` a run that comes out identical is replaced by its rerun, whole:
then every file of it is what this checkout writes (columns and entries that later
code added, its commit in ``config.json``), and the log says so; what else its folder
holds moves along.  A swap cut short by a kill is put right at the next start.  A
rerun killed by a signal is not logged, so the next call reruns it; a run the log
records as different keeps the exit status 1.  SIGTERM or Ctrl-C stops the reruns under
way (their scratch folders are removed) and exits 130 or 143, with what was checked in
the log.

It runs the code of this checkout, whatever commit made the runs: that is the point,
a change that alters results shows here.
"""

from __future__ import annotations

import concurrent.futures
import csv
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gaitjax import config as cfg  # noqa: E402
from gaitjax.cli.args import OneLineParser, os_error_line, positive_int  # noqa: E402
from gaitjax.runs.children import STOP_SIGNALS, Children, Interrupted  # noqa: E402
from gaitjax.runs.provenance import code_version  # noqa: E402
from gaitjax.runs.reader import RunDir  # noqa: E402

#: Settings that say how to run, not what: checkpoints and threads change no result
#: (tests/runs/test_reliability.py and tests/sim/test_simulation.py check this).
HOW_TO_RUN = ("run.", "simulation.nthread")
#: Columns of the log.
LOG_FIELDS = (
    "run",
    "recorded_commit",
    "checked_commit",
    "identical",
    "differences",
    "seconds",
    "replaced",
)
#: Files whose every byte of data is compared as arrays.
ARRAYS = ("best_controls.npy", "best_trajectory.npy", "best_genome.npz")
#: What depends on the clock, not on the computation.
CLOCK_RESULT_KEYS = ("wall_seconds",)
#: Entries of ``result.json`` that later code added: the evaluation rules
#: (``gaitjax.robot.rules``) and the extra fitness terms' part, which is 0 without them:
#: compared only where the committed run has them.
ADDED_RESULT_KEYS = ("evaluation", "extra")
CLOCK_HISTORY_COLUMNS = ("elapsed_s",)


#: The reruns under way: a signal to this script stops them too (gaitjax.runs.children).
RERUNS = Children()


def finished_runs(paths: list[Path]) -> list[Path]:
    """The run directories (holding ``result.json``) at or under ``paths``, sorted.

    Hidden folders (a swap's ``.seed0.old``) and folders inside a run directory (its
    ``orphaned-*`` and ``damaged_checkpoints``) hold no run of their own."""
    runs: set[Path] = set()
    for path in paths:
        if (path / "result.json").is_file():
            runs.add(path)
            continue
        for found in path.rglob("result.json"):
            inner = found.parent.relative_to(path).parts
            above = [path.joinpath(*inner[:k]) for k in range(len(inner))]
            if not any(part.startswith(".") for part in inner) and not any(
                (folder / "config.json").is_file() for folder in above
            ):
                runs.add(found.parent)
    return sorted(runs)


def recover_swaps(paths: list[Path]) -> list[str]:
    """Finishes or undoes ``--replace`` swaps that a kill cut short; what it did.

    A swap renames the run to ``.NAME.old`` and its staged rerun ``.NAME.rerun`` to the
    run's name: where the run is missing, its ``.old`` goes back; what is left of a
    staged rerun or of a finished swap's ``.old`` is removed."""
    done = []
    for path in paths:
        for old in sorted(path.rglob(".*.old")):
            run = old.with_name(old.name[1 : -len(".old")])
            if not run.exists():
                os.replace(old, run)
                done.append(f"put back {run} (a swap was cut short)")
            else:
                shutil.rmtree(old)
        for staged in sorted(path.rglob(".*.rerun")):
            shutil.rmtree(staged)
            done.append(f"removed {staged} (a rerun staged by a cut-short swap)")
    return done


def rerun_command(run: Path, out: Path) -> list[str]:
    """The experiment command that remakes ``run`` into ``out``."""
    # Refuses what the experiment would refuse (ConfigError); keys added since get
    # their defaults, which the run had without naming them.
    recorded = cfg.normalised(RunDir(run).record["config"])
    settings = cfg.command_settings(recorded, skip=HOW_TO_RUN)
    return [
        sys.executable,
        "-m",
        "gaitjax.experiment",
        "--quiet",
        "--algo",
        recorded["algo"],
        "--scale",
        recorded["scale"],
        "--seed",
        str(recorded["seed"]),
        "--out",
        str(out),
        *(arg for setting in settings for arg in ("--set", setting)),
    ]


def differences(committed: Path, rerun: Path) -> list[str]:
    """What differs between two run directories, apart from the clock; empty if nothing."""
    found = []
    a, b = (RunDir(d, needs=("result.json",)).result for d in (committed, rerun))
    for key in CLOCK_RESULT_KEYS:
        a.pop(key, None)
        b.pop(key, None)
    for key in ADDED_RESULT_KEYS:
        if key not in a:
            b.pop(key, None)
    # The readable gait's numbers to 6 decimals, as older runs wrote them (today's write
    # each float32 exactly); best_genome.npz, which they are read from, is compared bit
    # for bit below.
    for record in (a, b):
        record["gait"] = _rounded(record.get("gait"))
    if a != b:
        keys = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
        found.append("result.json: " + ", ".join(keys))
    old, new = _history(committed), _history(rerun)
    # Columns that later code added are compared only where the committed run has them.
    columns = set(old[0]) if old else set()
    if old != [{k: v for k, v in row.items() if k in columns} for row in new]:
        found.append("history.csv")
    for name in ARRAYS:
        if not _same_arrays(committed / name, rerun / name):
            found.append(name)
    return found


def _rounded(value):
    if isinstance(value, float):
        # The float32 the number stands for, as older runs rounded it: a shortest
        # decimal that ends in 5 at the 7th place would otherwise round the other way
        # (0.5804285 is float32 0.58042848..., which older runs wrote as 0.580428).
        return round(float(np.float32(value)), 6)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return value


def _history(run: Path) -> list[dict]:
    with open(run / "history.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in row.items() if k not in CLOCK_HISTORY_COLUMNS} for row in rows]


def _same_arrays(a: Path, b: Path) -> bool:
    if not a.exists() or not b.exists():
        return a.exists() == b.exists()
    x, y = np.load(a), np.load(b)
    if a.suffix == ".npz":
        return x.files == y.files and all(_bitwise(x[k], y[k]) for k in x.files)
    return _bitwise(x, y)


def _bitwise(x: np.ndarray, y: np.ndarray) -> bool:
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


def check(run: Path, scratch: Path, threads: int, replace: bool = False) -> dict:
    """Rerun one run in a fresh folder under ``scratch`` and compare; the log row.

    With ``replace``, an identical rerun takes the committed run's place."""
    start = time.perf_counter()
    recorded = RunDir(run).record.get("code", {}).get("commit", "")
    with tempfile.TemporaryDirectory(dir=scratch) as work:
        out = Path(work) / "run"
        cmd = [*rerun_command(run, out), "--set", f"simulation.nthread={threads}"]
        done = RERUNS.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if done is None or RERUNS.signum is not None:  # its exit says only that it stopped
            raise Interrupted(RERUNS.signum)
        returncode, stdout, stderr = done.returncode, done.stdout, done.stderr
        if returncode < 0:  # killed by a signal: no finding, so not logged
            return {"run": _name(run), "killed": f"killed by signal {-returncode}"}
        if returncode != 0:
            tail = (stderr or stdout).strip().splitlines()[-1:] or ["?"]
            found = [f"exit {returncode}: {tail[0]}"]
        else:
            found = differences(run, out)
        replaced = replace and not found
        if replaced:
            _swap(run, out)
    return {
        "run": _name(run),
        "recorded_commit": recorded[:12],
        "checked_commit": (code_version().get("commit") or "")[:12],
        "identical": "yes" if not found else "no",
        "differences": "; ".join(found),
        "seconds": f"{time.perf_counter() - start:.0f}",
        "replaced": "yes" if replaced else "no",
    }


def _swap(run: Path, rerun: Path) -> None:
    """Puts ``rerun`` in the place of ``run`` by renames, so that no half of either stays
    (``recover_swaps`` tidies after a kill).  What the run folder holds beyond a run's
    own files (notes, ``orphaned-*``, ``damaged_checkpoints``) moves along."""
    staged = run.with_name(f".{run.name}.rerun")
    old = run.with_name(f".{run.name}.old")
    shutil.copytree(rerun, staged, symlinks=True)
    for entry in run.iterdir():
        if not (staged / entry.name).exists():
            os.replace(entry, staged / entry.name)
    os.replace(run, old)
    os.replace(staged, run)
    shutil.rmtree(old)


def _name(run: Path) -> str:
    """A run as the log names it: relative to the checkout where it lies inside it."""
    try:
        return str(run.relative_to(ROOT))
    except ValueError:
        return str(run)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="+", type=Path, help="run directories or folders of them")
    parser.add_argument("--jobs", type=positive_int, default=1, help="runs at once (default 1)")
    parser.add_argument("--log", type=Path, default=None, help="CSV log to append to")
    parser.add_argument("--scratch", type=Path, default=None, help="where reruns go")
    parser.add_argument(
        "--replace",
        action="store_true",
        help="replace each run that comes out identical by its rerun",
    )
    args = parser.parse_args(argv)
    missing = [p for p in args.paths if not p.is_dir()]
    if missing:
        parser.error(f"not a directory: {missing[0]}")
    if args.replace:
        for line in recover_swaps([p.resolve() for p in args.paths]):
            print(line, flush=True)
    runs = finished_runs([p.resolve() for p in args.paths])
    if not runs:
        parser.error("no finished runs (no result.json) under the paths given")
    for run in runs:  # every command first, so that a bad run stops nothing half done
        try:
            rerun_command(run, run)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
            parser.error(f"{run}/config.json: cannot make its command ({error})")
    done: set[str] = set()
    differed: set[str] = set()
    if args.log is not None:
        try:
            with open(args.log, "a+", newline="") as f:
                f.seek(0)
                reader = csv.DictReader(f)
                rows = list(reader)
                if reader.fieldnames not in (None, list(LOG_FIELDS)) or any(
                    row.get("identical") not in ("yes", "no") for row in rows
                ):
                    parser.error(f"--log {args.log}: not a log of this command")
                done = {row["run"] for row in rows}
                differed = {row["run"] for row in rows if row["identical"] != "yes"}
        except OSError as error:
            parser.error(f"--log {args.log}: {error.strerror}")
    todo = [r for r in runs if _name(r) not in done]
    # A run the log records as different stays a failure until it is rerun.
    failed = len({_name(r) for r in runs} & differed)
    print(f"{len(runs)} runs, {len(runs) - len(todo)} checked, {len(todo)} to rerun", flush=True)
    scratch = args.scratch or Path(tempfile.gettempdir())
    scratch.mkdir(parents=True, exist_ok=True)
    threads = max(1, (os.cpu_count() or 1) // args.jobs)
    for signum in STOP_SIGNALS:
        signal.signal(signum, RERUNS.stop)
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        for row in pool.map(lambda r: check(r, scratch, threads, args.replace), todo):
            if "killed" in row:  # rerun next time
                failed += 1
                print(f"{row['killed']}: {row['run']} (not logged)", flush=True)
                continue
            failed += row["identical"] != "yes"
            line = f"{row['identical']:3} {row['seconds']:>5} s {row['run']}  {row['differences']}"
            print(line, flush=True)
            if args.log is not None:
                new = args.log.stat().st_size == 0
                with open(args.log, "a", newline="") as f:
                    writer = csv.DictWriter(f, LOG_FIELDS)
                    if new:
                        writer.writeheader()
                    writer.writerow(row)
    return 1 if failed else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except OSError as error:  # a log on a full disk, a vanished scratch folder
        sys.exit(print(f"reproduce.py: error: {os_error_line(error)}", file=sys.stderr) or 2)
    except Interrupted as stop:  # what was checked is in the log; a cut swap is put right
        sys.exit(print("reproduce.py: interrupted", file=sys.stderr) or 128 + stop.signum)
    except KeyboardInterrupt:  # a Ctrl-C before the reruns began
        sys.exit(print("reproduce.py: interrupted", file=sys.stderr) or 130)
