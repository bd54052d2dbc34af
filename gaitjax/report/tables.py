"""The report's tables as text: CSV, and the markdown of ``table1.md``.

A statistic without a value (NaN in ``gaitjax.report.stats``: the deviation of a single
run, a test with too few runs) is written ``n/a``, in the CSV files as in the markdown.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence

from gaitjax.analysis.reality_gap import DRAWN, SLIP_SPEED
from gaitjax.report.stats import REACHED

#: How a statistic without a value is written.
NA = "n/a"


def csv_text(rows: list[dict], columns: Sequence[str] | None = None) -> str:
    """Rows as CSV, with NaN and None as ``n/a``.

    Args:
        rows: one dict per row.
        columns: the header; the first row's keys when None.

    Returns:
        The CSV text: the header and the rows; empty for no rows and no ``columns``.
    """
    buffer = io.StringIO()
    columns = list(rows[0]) if columns is None and rows else columns
    if columns:
        writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: _csv_value(v) for k, v in row.items()} for row in rows)
    return buffer.getvalue()


def _csv_value(value: object) -> object:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return NA
    return value


def number(value: float, spec: str) -> str:
    """``value`` in the format ``spec`` (``".2f"``), or ``n/a`` for NaN."""
    return NA if math.isnan(value) else format(value, spec)


def percent(share: float) -> str:
    """A share from 0 to 1 as ``86 %``, or ``n/a``."""
    return NA if math.isnan(share) else f"{100 * share:.0f} %"


def mean_sd(row: dict) -> str:
    """``mean (stdev)``; ``mean (1 run)`` for a single run, ``n/a`` for none."""
    if row["runs"] == 0:
        return NA
    if row["runs"] == 1:
        return f"{row['mean']:.2f} (1 run)"
    return f"{row['mean']:.2f} ({number(row['stdev'], '.2f')})"


def runs_per_algorithm(counts: list[int]) -> str:
    """``10 seeds per algorithm``, ``1 run per algorithm`` or ``1–3 runs per algorithm``."""
    low, high = min(counts), max(counts)
    if low == high:
        return "1 run per algorithm" if low == 1 else f"{low} seeds per algorithm"
    return f"{low}–{high} {'runs' if low == 1 else 'seeds'} per algorithm"


def _test_cells(row: dict) -> tuple[str, str, str, str]:
    """U, p, Holm's p and r of a test row, ``n/a`` where there was no test."""
    return (
        number(row["U"], ".1f"),
        number(row["p"], ".4f"),
        number(row["p_holm"], ".4f"),
        number(row["rank_biserial"], "+.2f"),
    )


def _notes(rows: list[dict], *names: str) -> list[str]:
    """The reasons for ``n/a`` in a table: a line per row that has one, named by ``names``."""
    notes = [f"- {', '.join(row[n] for n in names)}: {row['note']}" for row in rows if row["note"]]
    return ["", "n/a where no test could be made:", "", *notes] if notes else []


def _holm(rows: list[dict]) -> list[str]:
    """The line on Holm's adjustment under a table of tests; none for no test."""
    tested = sum(not math.isnan(row["p"]) for row in rows)
    if not tested:
        return []
    tests = "the one test" if tested == 1 else f"the {tested} tests"
    return ["", f"p (Holm): p adjusted by Holm's method for {tests} of this table taken together."]


def tables_markdown(
    table: list[dict],
    tests: list[dict],
    budget: list[dict],
    scale: str,
    counts: list[int],
    caveats: Sequence[str] = (),
    target: Sequence[float] = (0.0, 400.0),
    robot: tuple[str, float] = ("", 0.1),
) -> str:
    """``table1.md``: Table 1 with its notes, the rank tests and the equal-budget table.

    Args:
        table: rows of ``stats.table1``.
        tests: rows of ``stats.mann_whitney`` (no table when empty).
        budget: rows of ``stats.equal_budget`` (no table when empty).
        scale: the runs' scale, e.g. ``quick``.
        counts: how many runs each algorithm has.
        caveats: warnings (``gaitjax.report.caveats``), set under the first line.
        target: the runs' target point, block edges.
        robot: the runs' robot (its spec's name, "" for the paper's crab) and its block
            edge, metres; a robot other than the crab is named in the first line.

    Returns:
        The markdown, ending in a newline.
    """
    x, y = (f"{v:g}" for v in target)
    name, edge = robot
    on = f" on the robot `{name}` (not the paper's crab)" if name else ""
    lines = [
        f"Table 1 at scale `{scale}`{on}, {runs_per_algorithm(counts)}.  Fitness: the best "
        f"gait's distance to the target ({x}, {y}) in block edges (1 block edge = {edge:g} m) "
        "plus posture penalty; lower is better.  Progress: how far north the best gait "
        "ended, block edges from its start; larger is better.",
        *(["", "Warnings:", "", *(f"- {caveat}." for caveat in caveats)] if caveats else []),
        "",
        "| algorithm | fitness: mean (stdev) | fitness: best | progress: mean (stdev) "
        "| progress: farthest | speed | reached | paper: mean (stdev) | paper: best "
        "| paper: progress, mean / best | simulations per run | progress kept, worst case "
        "(median) | progress kept, 10th percentile of random robots (median) "
        "| foot slip (median) | peak joint speed |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in table:
        kept = (
            "— (none walks north)"
            if not row["walking_north"]
            else f"{100 * row['retained_median']:.0f} % ({row['walking_north']} of {row['runs']} "
            "walk north)"
        )
        # An algorithm beyond the paper's six has no figures of the paper: n/a.
        paper = (
            NA
            if math.isnan(row["paper_mean"])
            else f"{row['paper_mean']:.2f} ({row['paper_stdev']:.2f})"
        )
        progress = {"runs": row["runs"], "mean": row["progress_mean"]}
        progress["stdev"] = row["progress_stdev"]
        lines.append(
            f"| {row['algorithm']} | {mean_sd(row)} | {row['best']:.2f} "
            f"| {mean_sd(progress)} | {row['progress_best']:.2f} "
            f"| {row['speed_mean']:.3f} m/s | {row['reached']} of {row['runs']} "
            f"| {paper} | {number(row['paper_best'], '.2f')} "
            f"| {number(row['paper_progress_mean'], '.2f')} / "
            f"{number(row['paper_progress_best'], '.2f')} "
            f"| {row['simulations']:,} | {kept} | {percent(row['drawn_p10_median'])} "
            f"| {percent(row['foot_slip_median'])} | {row['peak_joint_speed']:.1f} rad/s |"
        )
    lines += [
        "",
        "Speed: mean over seeds of the progress over the whole simulation (start-up and "
        f"walk).  Reached: best gaits that ended within {REACHED:g} block edge of the "
        "target.  Paper: its Table 1, distances to its target 40 block edges north; its "
        "progress is 40 minus the distance, how much closer it got (for a walk due "
        "north, how far north).",
        "",
        "Progress kept: each best gait replayed under other physics (`gaitjax.analysis."
        "reality_gap`): one at a time, friction x0.7 and x1.3, masses x1.2, servo torque "
        "x0.8, one control step of latency, a 5 Hz low-pass on its targets, physics steps "
        "of half the size, the servo at 11.1 V (the MX-64 datasheet's 5.5 N·m and 58 rpm) "
        "and the MX-64 motor that Rhoban's BAM identified (4.9 N·m stall); the worst case "
        "is the progress under its worst perturbation over its nominal progress.  Random "
        f"robots: {len(DRAWN)} draws of friction x0.7–1.3, mass x1.0–1.2, torque x0.8–1.0, "
        "0–1 step of latency and a 5–50 Hz low-pass together, the same for every gait; "
        "the 10th percentile of the progress kept over them.  Both are medians over the "
        "seeds whose gait walks north (at least 1 block edge).  Foot slip: the share of "
        f"contact force on contacts sliding faster than {SLIP_SPEED * 100:g} cm/s during "
        "the walk, nominal physics.  Peak joint speed: the fastest hinge of any best "
        "gait, nominal physics (the servo's no-load speed is 6.6 rad/s; only a load that "
        "overhauls the motor moves a hinge faster).",
    ]
    if tests:
        lines += [
            "",
            "Two-tailed Mann-Whitney U tests of GP_co-evolution against each algorithm "
            "(rank-biserial r > 0: that algorithm's results are worse):",
            "",
            "| algorithm | U | p | p (Holm) | rank-biserial r |",
            "|---|---|---|---|---|",
        ]
        for row in tests:
            lines.append("| " + " | ".join((row["algorithm"], *_test_cells(row))) + " |")
        lines += [*_holm(tests), *_notes(tests, "algorithm")]
    if budget:
        lines += [
            "",
            f"At an equal budget: every run's best within its first {budget[0]['simulations']:,} "
            "simulations, tested (two-tailed Mann-Whitney) against the co-evolution of its "
            "own family:",
            "",
            "| algorithm | mean (stdev) | best | against | U | p | p (Holm) | rank-biserial r |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for row in budget:
            test = ("", "", "", "") if not row["against"] else _test_cells(row)
            cells = (
                row["algorithm"],
                mean_sd(row),
                f"{row['best']:.2f}",
                row["against"] or "—",
                *test,
            )
            lines.append("| " + " | ".join(cells) + " |")
        lines += [*_holm(budget), *_notes(budget, "algorithm")]
    return "\n".join(lines) + "\n"


def population_markdown(rows: list[dict]) -> str:
    """The table of the last step's batch (rows of ``stats.population``); empty where no
    run's history records it."""
    if not any(row["recorded"] for row in rows):
        return ""
    lines = [
        "",
        "The last step's whole batch, mean over seeds (the best alone hides how the rest "
        "do, and the batch mean is mostly posture penalty): its median fitness, the "
        "share that walked (no posture penalty, no divergence) and those walkers' mean "
        "fitness, over the seeds that had any:",
        "",
        "| algorithm | median | walkers | walkers' mean | seeds with walkers |",
        "|---|---|---|---|---|",
    ]
    notes: list[str] = []
    for row in rows:
        if row["recorded"] < row["runs"]:
            notes.append(
                f"- {row['algorithm']}: {row['recorded']} of its {row['runs']} runs record "
                "these columns (the others predate them)"
            )
        lines.append(
            f"| {row['algorithm']} | {number(row['median'], '.2f')} "
            f"| {percent(row['walkers_share'])} "
            f"| {number(row['walkers_mean'], '.2f')} "
            f"| {row['seeds_with_walkers']} of {row['recorded']} |"
        )
    return "\n".join([*lines, *([""] + notes if notes else [])]) + "\n"


def variants_markdown(rows: list[dict]) -> str:
    """The variants table that ``table1.md`` gains, from the rows of ``stats.variants``."""
    lines = [
        "",
        "Variants against the default settings (two-tailed Mann-Whitney; r > 0: the "
        "variant's results are worse).  A variant that scores another fitness (another "
        "target or walk) is compared on progress north, larger is better, its best the "
        "farthest; the others on fitness.  Rank: the algorithm's place by that mean "
        "among the variant's algorithms, with the default settings and with the "
        "variant's:",
        "",
        "| variant | algorithm | measure | runs | mean (stdev) | best | default mean | U | p "
        "| p (Holm) | r | rank: default → variant |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        rank = f"{number(row['rank_default'], '.0f')} → {number(row['rank_variant'], '.0f')}"
        lines.append(
            f"| {row['variant']} | {row['algorithm']} | {row['measure']} | {row['runs']} "
            f"| {mean_sd(row)} | {row['best']:.2f} | {number(row['default_mean'], '.2f')} | "
            + " | ".join(_test_cells(row))
            + f" | {rank} |"
        )
    lines += [*_holm(rows), *_notes(rows, "variant", "algorithm")]
    return "\n".join(lines) + "\n"
