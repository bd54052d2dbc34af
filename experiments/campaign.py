"""A campaign: a grid of runs from one commit that outlives the machine it runs on.

    python experiments/campaign.py paper                 # start or continue it
    python experiments/campaign.py quick cadence paper   # several, one after another
    python experiments/campaign.py paper --snapshot      # save unfinished runs now, exit
    python experiments/campaign.py paper --add-algos gp sine   # widen it, then continue

A campaign is named by a file ``experiments/campaigns/<name>.json``: the commit its
runs are made with, their scale, algorithms, seeds and ``--set`` settings, and the
results folder (inside this checkout).  Continuing it

1. makes (or reuses) a worktree of that commit beside this checkout, so that every
   run records that commit, whatever this checkout is at;
2. unpacks each unfinished run's committed checkpoint (``resume.tar.gz`` in its run
   directory) into its ``checkpoints/`` where this machine has none as recent;
3. runs the grid (``experiments/run.py`` of the worktree: finished runs are skipped,
   interrupted ones resumed, algorithms interleaved seed by seed) in the background;
4. commits, in this checkout, every run that finishes (its ``resume.tar.gz`` removed,
   its checkpoints never committed: ``.gitignore`` keeps them out) and, when the
   campaign names a report, that folder's report regenerated; and every
   ``--snapshot-minutes`` each unfinished run's config, history and latest
   checkpoint as ``resume.tar.gz``, so that a machine that goes away loses at most
   that much physics.  A resume from such a checkpoint continues bit for bit
   (``tests/test_campaign.py``).

Ctrl-C (or SIGTERM) stops the runs at their next step, checkpointed, commits a last
snapshot and exits with status 130; the same command continues later, here or in a
fresh clone on another machine.  Commits touch only the campaign's run directories
and report files, so work in progress elsewhere in the checkout is left alone.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import signal
import subprocess
import sys
import tarfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gaitjax.evolution.registry import ALGORITHMS  # noqa: E402
from gaitjax.runs.checkpoint import COMMIT_MARKER, finished_steps  # noqa: E402

CAMPAIGNS = ROOT / "experiments" / "campaigns"
#: An unfinished run's committed checkpoint, in its run directory.
SNAPSHOT = "resume.tar.gz"


def fail(message: str) -> None:
    """Bad input: one line and status 2."""
    print(f"campaign.py: error: {message}", file=sys.stderr)
    sys.exit(2)


@dataclass
class Campaign:
    """A campaign's file, ``experiments/campaigns/<name>.json``.

    Attributes:
        commit: the full hash of the commit every run is made with.
        scale: the runs' scale.
        algos: the algorithms, in the order the grid interleaves them.
        seeds: seeds 0 .. seeds - 1.
        results: the results folder, relative to the checkout; runs go to
            ``<results>/<scale>/<algo>/seed<k>/``.
        set: ``--set KEY=VALUE`` settings of every run.
        report: ``gaitjax report`` arguments after the folder (``--variant ...``), or
            None for no report.
    """

    commit: str
    scale: str
    algos: list[str]
    seeds: int
    results: str
    set: list[str] = field(default_factory=list)
    report: list[str] | None = None

    @property
    def folder(self) -> Path:
        return ROOT / self.results / self.scale


def load(name: str) -> Campaign:
    path = CAMPAIGNS / f"{name}.json"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in CAMPAIGNS.glob("*.json"))) or "none"
        fail(f"no campaign {name!r} (no {path.relative_to(ROOT)}; campaigns: {known})")
    try:
        campaign = Campaign(**json.loads(path.read_text()))
    except (ValueError, TypeError) as error:
        fail(f"{path.relative_to(ROOT)}: not a campaign ({error})")
    unknown = [a for a in campaign.algos if a not in ALGORITHMS]
    if unknown or not campaign.algos:
        fail(f"{path.relative_to(ROOT)}: algos must name algorithms of {list(ALGORITHMS)}")
    if not isinstance(campaign.seeds, int) or campaign.seeds < 1:
        fail(f"{path.relative_to(ROOT)}: seeds must be a whole number of at least 1")
    if Path(campaign.results).is_absolute() or ".." in Path(campaign.results).parts:
        fail(f"{path.relative_to(ROOT)}: results must be a folder inside the checkout")
    return campaign


def save(name: str, campaign: Campaign) -> Path:
    path = CAMPAIGNS / f"{name}.json"
    path.write_text(json.dumps(asdict(campaign), indent=2) + "\n")
    return path


def git(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=check
    )


def commit(paths: list[Path], message: str) -> bool:
    """Commits the current content of ``paths`` (added, changed or deleted) and nothing
    else; returns whether there was anything to commit.  Retries while another git
    command holds the index."""
    relative = [str(p.relative_to(ROOT)) for p in paths]
    for attempt in range(30):
        add = git("add", "-A", "--", *relative, check=False)
        if add.returncode == 0:
            staged = git("diff", "--cached", "--quiet", "--", *relative, check=False)
            if staged.returncode == 0:
                return False
            done = git("commit", "-q", "-m", message, "--", *relative, check=False)
            if done.returncode == 0:
                return True
            error = done.stderr
        else:
            error = add.stderr
        if "index.lock" not in error:
            raise RuntimeError(f"git: {error.strip().splitlines()[-1] if error else 'failed'}")
        time.sleep(2 + attempt)
    raise RuntimeError("git: the index stayed locked for a minute")


def worktree(campaign: Campaign) -> Path:
    """The worktree of the campaign's commit, made if missing."""
    if git("cat-file", "-e", f"{campaign.commit}^{{commit}}", check=False).returncode:
        fail(f"commit {campaign.commit} is not in this repository")
    path = ROOT.parent / f"{ROOT.name}-campaign-{campaign.commit[:7]}"
    if not path.exists():
        git("worktree", "prune")
        git("worktree", "add", "--detach", str(path), campaign.commit)
    head = subprocess.run(
        ["git", "-C", str(path), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    if head != campaign.commit:
        fail(f"{path} is a checkout of {head or 'nothing'}, not of {campaign.commit}")
    return path


def run_dirs(campaign: Campaign) -> list[Path]:
    return [
        campaign.folder / algo / f"seed{seed}"
        for seed in range(campaign.seeds)
        for algo in campaign.algos
    ]


def finished(run: Path) -> bool:
    return (run / "result.json").is_file()


def snapshot_step(run: Path) -> int | None:
    """The step of a run's committed checkpoint, or None."""
    try:
        with tarfile.open(run / SNAPSHOT) as tar:
            steps = {m.name.split("/")[0] for m in tar.getmembers()}
    except (OSError, tarfile.TarError):
        return None
    return int(steps.pop()) if len(steps) == 1 and next(iter(steps)).isdigit() else None


def restore(run: Path) -> bool:
    """Unpacks a run's committed checkpoint where this machine has no later one."""
    step = snapshot_step(run)
    if step is None or finished(run):
        return False
    checkpoints = run / "checkpoints"
    if any(s >= step for s in finished_steps(checkpoints)):
        return False
    checkpoints.mkdir(exist_ok=True)
    with tarfile.open(run / SNAPSHOT) as tar:
        tar.extractall(checkpoints, filter="data")
    return True


def snapshot(run: Path) -> bool:
    """Writes a run's latest complete checkpoint as ``resume.tar.gz``; False where the
    committed one is as recent or there is none."""
    steps = finished_steps(run / "checkpoints")
    if finished(run) or not steps or snapshot_step(run) == steps[-1]:
        return False
    part = run / f"{SNAPSHOT}.part"
    with tarfile.open(part, "w:gz") as tar:
        _add_path_free(tar, run / "checkpoints" / str(steps[-1]), str(steps[-1]))
    os.replace(part, run / SNAPSHOT)
    return True


def _add_path_free(tar: tarfile.TarFile, folder: Path, arcname: str) -> None:
    """Adds ``folder`` as ``arcname``; orbax's commit markers, which note the absolute
    path they were written to and mean only by being there, are stored naming the step
    alone, so that a committed snapshot names no machine's folders."""
    for path in [folder, *sorted(folder.rglob("*"))]:
        name = arcname if path == folder else f"{arcname}/{path.relative_to(folder)}"
        if path.name == COMMIT_MARKER and path.is_file() and not path.is_symlink():
            data = f"Checkpoint commit was successful to step {arcname}".encode()
            info = tar.gettarinfo(path, name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
        else:
            tar.add(path, name, recursive=False)


def committed(path: Path) -> bool:
    rel = str(path.relative_to(ROOT))
    return git("ls-files", "--error-unmatch", rel, check=False).returncode == 0


def commit_finished(name: str, campaign: Campaign) -> list[Path]:
    """Commits every run that finished since the last commit; returns them."""
    done = [r for r in run_dirs(campaign) if finished(r) and not committed(r / "result.json")]
    for run in done:
        (run / SNAPSHOT).unlink(missing_ok=True)
    if done:
        total = sum(finished(r) for r in run_dirs(campaign))
        names = ", ".join(f"{r.parent.name} {r.name}" for r in done)
        commit(done, f"Campaign {name}: {names} finished ({total} of {len(run_dirs(campaign))})")
    return done


def commit_report(name: str, campaign: Campaign) -> None:
    """Regenerates the campaign folder's report from its finished runs and commits it;
    a report that fails says why in one line and leaves the campaign going."""
    if campaign.report is None or not any(finished(r) for r in run_dirs(campaign)):
        return
    # Relative to the checkout, where the report runs: its warnings name no machine's folders.
    folder = str(campaign.folder.relative_to(ROOT))
    cmd = [sys.executable, "-m", "gaitjax.report", folder, *campaign.report]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        print(f"campaign.py: {name}: the report failed: {last}", file=sys.stderr)
        return
    files = [p for p in campaign.folder.iterdir() if p.is_file()]
    total = sum(finished(r) for r in run_dirs(campaign))
    commit(files, f"Campaign {name}: the report of its {total} finished runs")


def commit_snapshots(name: str, campaign: Campaign) -> int:
    """Commits a fresh checkpoint of every unfinished run that has moved on."""
    moved = [r for r in run_dirs(campaign) if r.is_dir() and snapshot(r)]
    if moved:
        paths = [p for r in moved for p in (r / "config.json", r / "history.csv", r / SNAPSHOT)]
        names = ", ".join(f"{r.parent.name} {r.name}" for r in moved)
        commit([p for p in paths if p.exists()], f"Campaign {name}: checkpoints of {names}")
    return len(moved)


def status(name: str, campaign: Campaign) -> str:
    """One line: how many of the campaign's runs are finished, can resume from a
    committed checkpoint, or have not started, and where they go."""
    runs = run_dirs(campaign)
    done = sum(finished(r) for r in runs)
    resumable = sum(not finished(r) and snapshot_step(r) is not None for r in runs)
    return (
        f"{name}: {done} of {len(runs)} finished, {resumable} resume from a committed "
        f"checkpoint, {len(runs) - done - resumable} not started ({campaign.scale}, "
        f"{', '.join(campaign.algos)}, seeds 0-{campaign.seeds - 1}, commit "
        f"{campaign.commit[:7]}, in {campaign.folder.relative_to(ROOT)})"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="experiments/campaign.py",
        description="Start or continue a campaign (experiments/campaigns/NAME.json): its grid "
        "runs from a worktree of its commit, and finished runs and checkpoints of "
        "unfinished ones are committed as it goes.",
    )
    parser.add_argument(
        "names",
        nargs="*",
        metavar="NAME",
        help="campaigns (experiments/campaigns/NAME.json), continued one after another",
    )
    parser.add_argument(
        "--status",
        action="store_true",
        help="say how far each campaign (all where none is named) has got, and exit; "
        "nothing is started or written",
    )
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at once")
    parser.add_argument(
        "--snapshot-minutes",
        type=float,
        default=30.0,
        help="commit unfinished runs' checkpoints this often (default: 30)",
    )
    parser.add_argument(
        "--report-minutes",
        type=float,
        default=60.0,
        help="regenerate and commit the report at most this often while runs finish, "
        "and at the end (default: 60; it replays every finished run's best gait)",
    )
    parser.add_argument(
        "--snapshot", action="store_true", help="commit unfinished runs' checkpoints and exit"
    )
    parser.add_argument(
        "--add-algos",
        nargs="+",
        default=[],
        choices=list(ALGORITHMS),
        metavar="ALGO",
        help="add algorithms to the campaign (its file is committed), then continue",
    )
    args = parser.parse_args(argv)
    if args.jobs < 1 or not (args.snapshot_minutes > 0 and args.report_minutes > 0):
        parser.error("--jobs must be at least 1, --snapshot-minutes and --report-minutes above 0")
    if args.status:
        for name in args.names or sorted(p.stem for p in CAMPAIGNS.glob("*.json")):
            print(status(name, load(name)))
        return 0
    if not args.names:
        fail("name at least one campaign (experiments/campaigns/NAME.json), or --status")
    if args.add_algos and len(args.names) > 1:
        parser.error("--add-algos widens one campaign; name only that one")
    campaigns = {name: load(name) for name in args.names}
    if args.add_algos:
        (name, campaign), added = next(iter(campaigns.items())), " ".join(args.add_algos)
        campaign.algos += [a for a in args.add_algos if a not in campaign.algos]
        commit([save(name, campaign)], f"Campaign {name}: adds {added}")
    for name, campaign in campaigns.items():
        if args.snapshot:
            moved = commit_snapshots(name, campaign)
            print(f"{name}: {moved} unfinished runs' checkpoints committed")
            continue
        code = run_campaign(name, campaign, args.jobs, args.snapshot_minutes, args.report_minutes)
        if code:
            return code
    return 0


def run_campaign(
    name: str, campaign: Campaign, jobs: int, snapshot_minutes: float, report_minutes: float
) -> int:
    """Continues one campaign to its end, or until interrupted; returns the exit status."""
    tree = worktree(campaign)
    restored = [r for r in run_dirs(campaign) if r.is_dir() and restore(r)]
    for run in restored:
        print(f"restored {run.relative_to(ROOT)} from its committed checkpoint", flush=True)
    grid = [
        sys.executable, str(tree / "experiments" / "run.py"),
        "--scale", campaign.scale, "--seeds", str(campaign.seeds), "--jobs", str(jobs),
        "--results", str(ROOT / campaign.results), "--algos", *campaign.algos,
        *(f"--set={item}" for item in campaign.set),
    ]  # fmt: skip
    stop: list[int] = []
    grid_process: list[subprocess.Popen] = []

    def interrupt(signum, frame):
        stop.append(signum)
        if grid_process:
            os.killpg(grid_process[0].pid, signal.SIGINT)  # the runs checkpoint and stop

    # Handlers first: a campaign started in the background (nohup ... &) has SIGINT
    # ignored, and a grid started with it ignored would go on to its next runs.
    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)
    process = subprocess.Popen(
        grid,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    grid_process.append(process)
    snapped = reported = time.monotonic()
    unreported = False
    while process.poll() is None:
        time.sleep(10)
        unreported |= bool(commit_finished(name, campaign))
        if time.monotonic() - snapped >= 60 * snapshot_minutes:
            commit_snapshots(name, campaign)
            snapped = time.monotonic()
        if unreported and time.monotonic() - reported >= 60 * report_minutes:
            commit_report(name, campaign)
            reported, unreported = time.monotonic(), False
    unreported |= bool(commit_finished(name, campaign))
    commit_snapshots(name, campaign)
    if unreported:
        commit_report(name, campaign)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if stop:
        print("campaign.py: stopped; the same command continues it", file=sys.stderr)
        return 130
    return process.returncode


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BrokenPipeError:  # its reader went away: ``campaign.py --status | head -1``
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(0)
