"""The "Beyond the paper" tables of the docs, from the committed run directories (issue 17).

    python experiments/beyond.py                  # simulates the terrain transfer: ~1 min
    python experiments/beyond.py --no-simulate    # reads terrain/transfer.csv instead

Reads every finished run under ``--results`` (``experiments/results``) at quick scale,
the scale of the docs' tables, and sorts it by its ``config.json``, whatever folder
it lies in:

- **Table 1**: the paper's task on the flat arena, unstaged, at its algorithm's default
  settings but for the target, the paper's (0, 40) (``NEAR_TARGET``);
- **primitives**: runs with frozen legs (``gaitjax primitives``), by task;
- **full co-evolution on a task**: ordinary runs of another task than ``reach``;
- **evolved on a terrain**: ordinary runs of the paper's task on another terrain;
- **staged**: runs with ``fitness.staged_seconds`` above 0;

and every ``navigate.json`` (``gaitjax navigate``).  The terrain transfer (Table 1's
best gaits on every terrain) is simulated by ``terrain_transfer.py`` and written to
``terrain/transfer.csv`` and ``.md``.  Writes the tables to ``--out``
(``experiments/results/beyond.md``) and puts each into ``--page``
(``docs/guides/beyond.md``) between its markers (``<!-- beyond:NAME -->`` and
``<!-- /beyond:NAME -->``), so that the docs' tables are what the committed runs give.
It also puts Table 1 of the near-target report (``TABLE1``) into ``--readme`` between
``<!-- table1 -->`` and ``<!-- /table1 -->``.  Tests are two-tailed Mann-Whitney U, Holm-adjusted
within each table.
"""

from __future__ import annotations

import csv
import json
import math
import re
import statistics
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from gaitjax import config as cfg  # noqa: E402
from gaitjax.cli.args import OneLineParser, given_path  # noqa: E402
from gaitjax.evolution.registry import PAPER_NAMES  # noqa: E402
from gaitjax.report.groups import is_default  # noqa: E402
from gaitjax.report.runs import Run, find_runs, load_run  # noqa: E402
from gaitjax.report.stats import rank_test, with_holm  # noqa: E402
from gaitjax.report.tables import number  # noqa: E402
from gaitjax.runs.reader import RunDir  # noqa: E402
from gaitjax.runs.rundir import write_atomic  # noqa: E402

RESULTS = ROOT / "experiments" / "results"
#: Every experiment here was made at the paper's target (0, 40), before the default
#: moved out of reach (issue 27): its Table 1 is the reading ``fitness.target=0,40``.
NEAR_TARGET = {"fitness.target": (0.0, 40.0)}
#: The scale of the docs' tables (and of Table 1's runs the transfer simulates).
SCALE = "quick"
#: The sections, in the page's order.
SECTIONS = ("primitives", "navigation", "transfer", "terrain_evolution", "staging")
#: The docs page that holds the tables between their markers.
PAGE = ROOT / "docs" / "guides" / "beyond.md"
#: The page's marker pair of a section.
MARKERS = "<!-- beyond:{name} -->", "<!-- /beyond:{name} -->"
#: The report whose Table 1 the README shows (its headline: up to the end of its first
#: table), between the README's own marker pair: the far-target experiment's, Table 1
#: since the target moved out of reach (issue 27).
TABLE1 = RESULTS / SCALE / "table1.md"
README_MARKERS = "<!-- {name} -->", "<!-- /{name} -->"


def fail(message: str) -> None:
    """Bad input: one line and status 2."""
    print(f"beyond.py: error: {message}", file=sys.stderr)
    sys.exit(2)


@dataclass
class Sorted:
    """The finished runs of one scale, by kind (the module's docstring)."""

    table1: dict[str, list[Run]]
    primitives: dict[tuple[str, int], list[Run]]  # (task, legs frozen) -> runs
    tasks: dict[str, list[Run]]  # task -> full co-evolution runs
    terrain: dict[tuple[str, str], list[Run]]  # (terrain, algo) -> runs
    staged: dict[str, list[Run]]  # algo -> runs


def kind_of(run: Run) -> str:
    """Which kind of run (the module's docstring) ``run`` is, or "" for none of them."""
    s = run.settings
    task, terrain = s["fitness"]["task"], s["simulation"]["terrain"]
    staged, primitive = s["fitness"]["staged_seconds"] > 0, bool(s["primitive"]["legs"])
    if primitive:
        return "primitive"
    if staged:
        return "staged" if task == "reach" and terrain == "flat" else ""
    if task != "reach":
        return "task" if terrain == "flat" else ""
    if terrain != "flat":
        return "terrain"
    return "table1" if is_default(run, NEAR_TARGET) else ""


def sort_runs(results: Path, scale: str) -> Sorted:
    """Every finished run under ``results`` at ``scale``, by kind."""
    paths, _ = find_runs(results)
    out = Sorted({}, {}, {}, {}, {})
    for path in paths:
        try:
            run = load_run(path)
        except ValueError as error:
            fail(str(error))
        if run.settings["scale"] != scale:
            continue
        s, kind = run.settings, kind_of(run)
        where = {
            "table1": (out.table1, run.algo),
            "primitive": (out.primitives, (s["fitness"]["task"], cfg.frozen_legs(s))),
            "task": (out.tasks, s["fitness"]["task"]),
            "terrain": (out.terrain, (s["simulation"]["terrain"], run.algo)),
            "staged": (out.staged, run.algo),
        }.get(kind)
        if where is not None:
            where[0].setdefault(where[1], []).append(run)
    for group in (out.table1, out.primitives, out.tasks, out.terrain, out.staged):
        for key, runs in group.items():
            runs.sort(key=lambda r: r.seed)
            seeds = [r.seed for r in runs]
            if len(set(seeds)) != len(seeds):
                twice = sorted({s for s in seeds if seeds.count(s) > 1})
                fail(f"{key}: seed {twice[0]} twice ({', '.join(str(r.path) for r in runs)})")
    return out


def fitnesses(runs: list[Run]) -> list[float]:
    return [float(r.result["fitness"]) for r in runs]


def cell(values: list[float]) -> str:
    """Median, and mean ± sample deviation, of a sample."""
    if not values:
        return "n/a"
    spread = f" ± {statistics.stdev(values):.2f}" if len(values) > 1 else ""
    return f"{statistics.median(values):.2f} ({statistics.mean(values):.2f}{spread})"


def compare(values: list[float], reference: list[float]) -> dict:
    test = rank_test(values, reference)
    return {"p": test["p"], "rank_biserial": test["rank_biserial"]}


def primitives_table(runs: Sorted) -> str:
    keys = sorted(set(runs.primitives) | {(task, 1) for task in runs.tasks})
    rows = []
    for task, legs in keys:
        mine, full = runs.primitives.get((task, legs), []), runs.tasks.get(task, [])
        budgets = sorted({r.result["simulations"] for r in mine + full})
        rows.append(
            {
                "task": task if legs == 1 else f"{task} ({legs} legs frozen)",
                "frozen": fitnesses(mine),
                "full": fitnesses(full),
                "budget": "/".join(f"{b:,}" for b in budgets),
                **compare(fitnesses(mine), fitnesses(full)),
            }
        )
    lines = [
        "| task | frozen legs: runs | median (mean ± sd) | full co-evolution: runs "
        "| median (mean ± sd) | simulations a run | p | p (Holm) | rank-biserial |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in with_holm(rows):
        lines.append(
            f"| {r['task']} | {len(r['frozen'])} | {cell(r['frozen'])} | {len(r['full'])} "
            f"| {cell(r['full'])} | {r['budget']} | {number(r['p'], '.3f')} "
            f"| {number(r['p_holm'], '.3f')} | {number(r['rank_biserial'], '+.2f')} |"
        )
    return "\n".join(lines)


def navigations(results: Path, scale: str) -> list[tuple[Path, dict]]:
    """Every ``navigate.json`` under ``results`` whose run is at ``scale``."""
    found = []
    for path in sorted(results.rglob("navigate.json")):
        try:
            record = json.loads(path.read_text())
            source = path.parent / record["run"]  # relative to the record's folder
            config = RunDir(source).record["config"]
        except (OSError, ValueError, KeyError, TypeError) as error:
            fail(f"{path}: not a navigation of a readable run ({error})")
        if config["scale"] == scale:
            found.append((path, record | {"seed": config["seed"], "algo": config["algo"]}))
    return found


def navigation_table(results: Path, scale: str) -> str:
    found = navigations(results, scale)
    lines = [
        "| run | waypoints | primitives played | simulated s | waypoint errors | mean | worst |",
        "|---|---|---|---|---|---|---|",
    ]
    means, worsts = [], []
    for where, r in found:
        numbers = [r["mean_error"], r["worst_error"], r["seconds"], *r["waypoint_errors"]]
        if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in numbers):
            raise ValueError(f"{where}: errors and seconds must be finite numbers of at least 0")
        waypoints = ";".join(f"{x:g},{y:g}" for x, y in r["waypoints"])
        errors = ", ".join(f"{e:.2f}" for e in r["waypoint_errors"])
        means.append(r["mean_error"])
        worsts.append(r["worst_error"])
        lines.append(
            f"| {PAPER_NAMES[r['algo']]} seed {r['seed']} | {waypoints} | {len(r['choices'])} "
            f"| {r['seconds']:.0f} | {errors} | {r['mean_error']:.2f} | {r['worst_error']:.2f} |"
        )
    if found:
        lines.append(
            f"| **over {len(found)} seeds** | | | | | **{statistics.mean(means):.2f}** "
            f"| **{max(worsts):.2f}** |"
        )
    return "\n".join(lines)


def transfer_rows(results: Path, simulate: bool) -> list[dict]:
    """The terrain transfer of Table 1's best gaits: simulated and written, or read back."""
    import terrain_transfer

    folder = results / "terrain"
    if simulate:
        runs, _ = terrain_transfer.finished(results / "near_target" / "quick")
        if not runs:
            fail(f"no Table 1 runs under {results / 'near_target' / 'quick'} to transfer")
        rows = terrain_transfer.transfer(runs)
        terrain_transfer.write(rows, folder)
    with open(folder / "transfer.csv", newline="") as f:
        return list(csv.DictReader(f))


def transfer_table(rows: list[dict]) -> str:
    import terrain_transfer

    text = terrain_transfer.markdown(terrain_transfer.typed(rows))
    return text[text.index("| algorithm") :].rstrip("\n")


def terrain_table(runs: Sorted, transfer: list[dict]) -> str:
    """Evolved on a terrain against Table 1's gaits evolved flat and moved there."""
    rows = []
    for (terrain, algo), evolved in sorted(runs.terrain.items()):
        moved = [
            float(t["fitness"]) for t in transfer if (t["terrain"], t["algo"]) == (terrain, algo)
        ]
        walks = sum(r.result["penalty"] == 0 for r in evolved)
        rows.append(
            {
                "terrain": terrain,
                "algo": algo,
                "evolved": fitnesses(evolved),
                "walks": walks,
                "moved": moved,
                **compare(fitnesses(evolved), moved),
            }
        )
    lines = [
        "| terrain | algorithm | evolved there: runs | median (mean ± sd) | walk "
        "| evolved flat, moved there: runs | median (mean ± sd) | p | p (Holm) "
        "| rank-biserial |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in with_holm(rows):
        lines.append(
            f"| {r['terrain']} | {PAPER_NAMES[r['algo']]} | {len(r['evolved'])} "
            f"| {cell(r['evolved'])} | {r['walks']}/{len(r['evolved'])} | {len(r['moved'])} "
            f"| {cell(r['moved'])} | {number(r['p'], '.3f')} | {number(r['p_holm'], '.3f')} "
            f"| {number(r['rank_biserial'], '+.2f')} |"
        )
    return "\n".join(lines)


def staging_table(runs: Sorted) -> str:
    """Staged runs against Table 1's runs of the same seeds."""
    rows = []
    for algo in [a for a in PAPER_NAMES if a in runs.staged]:
        staged = runs.staged[algo]
        seeds = {r.seed for r in staged}
        plain = [r for r in runs.table1.get(algo, []) if r.seed in seeds]
        stats = [r.result["staging"] for r in staged]
        for run, s in zip(staged, stats, strict=True):
            counts = [s[k] for k in ("candidates", "simulated_whole", "control_steps",
                                     "unstaged_control_steps")]  # fmt: skip
            whole_ok = all(isinstance(c, int) and c >= 0 for c in counts)
            if not whole_ok or not 0 < s["simulated_whole"] <= s["candidates"]:
                raise ValueError(f"{run.path}: result.json's staging counts do not add up")
        whole = sum(s["simulated_whole"] for s in stats) / sum(s["candidates"] for s in stats)
        steps = sum(s["control_steps"] for s in stats)
        saved = 1 - steps / sum(s["unstaged_control_steps"] for s in stats)
        rows.append(
            {
                "algo": algo,
                "staged": fitnesses(staged),
                "plain": fitnesses(plain),
                "whole": whole,
                "saved": saved,
                **compare(fitnesses(staged), fitnesses(plain)),
            }
        )
    lines = [
        "| algorithm | staged: runs | median (mean ± sd) | unstaged, same seeds: runs "
        "| median (mean ± sd) | simulated whole | physics saved | p | p (Holm) | rank-biserial |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in with_holm(rows):
        lines.append(
            f"| {PAPER_NAMES[r['algo']]} | {len(r['staged'])} | {cell(r['staged'])} "
            f"| {len(r['plain'])} | {cell(r['plain'])} | {r['whole']:.0%} | {r['saved']:+.0%} "
            f"| {number(r['p'], '.3f')} | {number(r['p_holm'], '.3f')} "
            f"| {number(r['rank_biserial'], '+.2f')} |"
        )
    return "\n".join(lines)


#: What damaged input raises on the way to a table.
DAMAGE = (OSError, ValueError, KeyError, TypeError, IndexError, ZeroDivisionError)


def tables(results: Path, scale: str, simulate: bool) -> dict[str, str]:
    """Each section's markdown table, by name (``SECTIONS``); a damaged file or run
    is one line (``fail``)."""
    runs = sort_runs(results, scale)
    try:
        transfer = transfer_rows(results, simulate)
    except DAMAGE as error:
        where = results / "terrain" / "transfer.csv"
        fail(f"{where}: unreadable ({error}); run without --no-simulate to remake it")
    makers = {
        "primitives": lambda: primitives_table(runs),
        "navigation": lambda: navigation_table(results, scale),
        "transfer": lambda: transfer_table(transfer),
        "terrain_evolution": lambda: terrain_table(runs, transfer),
        "staging": lambda: staging_table(runs),
    }
    made = {}
    for name, make in makers.items():
        try:
            made[name] = make()
        except DAMAGE as error:  # statistics.StatisticsError is a ValueError
            fail(
                f"{name}: a damaged run or record under {results} ({type(error).__name__}: {error})"
            )
    return made


def document(scale: str, made: dict[str, str]) -> str:
    """``beyond.md``: every section's table under its name."""
    body = "\n\n".join(f"## {name}\n\n{table}" for name, table in made.items())
    return f"# Beyond the paper, at {scale} scale\n\n{body}\n"


def headline(table1: str) -> str:
    """A report's ``table1.md`` up to the end of its first table: what it is and Table 1."""
    lines = table1.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return "\n".join(lines[:end])


def into_page(text: str, made: dict[str, str], markers: tuple[str, str] = MARKERS) -> str:
    """``text`` with each section's table put between its markers.

    Raises:
        ValueError: a marker pair is missing, or out of order.
    """
    for name, table in made.items():
        start, end = (m.format(name=name) for m in markers)
        pattern = re.compile(re.escape(start) + r"\n.*?" + re.escape(end), re.S)
        if len(pattern.findall(text)) != 1:
            raise ValueError(f"the page needs one {start} ... {end} pair")
        text = pattern.sub(lambda _, t=table, s=start, e=end: f"{s}\n{t}\n{e}", text)
    return text


def main() -> None:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=given_path, default=RESULTS, help="folder of runs")
    parser.add_argument(
        "--out", type=given_path, default=RESULTS / "beyond.md", help="all the tables (beyond.md)"
    )
    parser.add_argument("--page", type=given_path, default=PAGE, help="docs page to put them in")
    parser.add_argument(
        "--readme",
        type=given_path,
        default=ROOT / "README.md",
        help=f"README to put Table 1 of {TABLE1.relative_to(ROOT)} in",
    )
    parser.add_argument(
        "--no-simulate",
        dest="simulate",
        action="store_false",
        help="read the terrain transfer from terrain/transfer.csv instead of simulating it",
    )
    args = parser.parse_args()
    if not args.results.is_dir():
        fail(f"{args.results}: {'not a folder' if args.results.exists() else 'no such folder'}")
    # The page and the README are read before the tables (minutes of simulation) are made.
    for path in (args.page, args.readme):
        try:
            path.read_text()
        except (OSError, UnicodeDecodeError) as error:
            fail(f"{path}: cannot be read ({getattr(error, 'strerror', None) or error})")
    try:
        made = tables(args.results, SCALE, args.simulate)
    except ValueError as error:  # a damaged run: the report's one line
        fail(str(error))
    try:
        page = into_page(args.page.read_text(), made)
    except (OSError, ValueError) as error:
        fail(f"{args.page}: {error}")
    try:
        table1 = {"table1": headline(TABLE1.read_text())}
        readme = into_page(args.readme.read_text(), table1, README_MARKERS)
    except (OSError, ValueError, StopIteration) as error:
        fail(f"{args.readme}: {error or 'no table in ' + str(TABLE1)}")
    written = ((args.out, document(SCALE, made)), (args.page, page), (args.readme, readme))
    for path, text in written:
        try:
            write_atomic(path, text.encode())  # a full disk leaves each file whole
        except OSError as error:
            fail(f"{path}: cannot be written ({error.strerror or error})")
    print(document(SCALE, made))


if __name__ == "__main__":
    main()
