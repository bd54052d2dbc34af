"""The report's tables as text: CSV, and the markdown of ``table1.md``."""

from __future__ import annotations

import csv
import io

import numpy as np

from gaitjax.report.stats import PAPER_TARGET


def csv_text(rows: list[dict]) -> str:
    """Rows as CSV, the first row's keys as the header; empty text for no rows."""
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    return buffer.getvalue()


def mean_sd(row: dict) -> str:
    """``mean (stdev)``, with a dash for the stdev of a single run."""
    sd = "—" if np.isnan(row["stdev"]) else f"{row['stdev']:.2f}"
    return f"{row['mean']:.2f} ({sd})"


def tables_markdown(
    table: list[dict],
    tests: list[dict],
    budget: list[dict],
    scale: str,
    seeds: str,
    target: tuple[float, float] = PAPER_TARGET,
) -> str:
    """``table1.md``: Table 1 with its notes, the rank tests and the equal-budget table.

    Args:
        table: rows of ``stats.table1``.
        tests: rows of ``stats.mann_whitney`` (no table when empty).
        budget: rows of ``stats.equal_budget`` (no table when empty).
        scale: the runs' scale, e.g. ``quick``.
        seeds: how many seeds per algorithm, e.g. ``6`` or ``5–6``.
        target: the runs' target; a note says so when it is not the paper's.

    Returns:
        The markdown, ending in a newline.
    """
    note = []
    if tuple(target) != PAPER_TARGET:
        note = [
            f"The target here is ({target[0]:g}, {target[1]:g}), the paper's "
            f"({PAPER_TARGET[0]:g}, {PAPER_TARGET[1]:g}): its columns are not comparable."
        ]
    lines = [
        f"Table 1 at scale `{scale}`, {seeds} seeds per algorithm (best distance to the "
        "target in block edges plus posture penalty; lower is better).",
        *note,
        "",
        "| algorithm | ours: mean (stdev) | ours: best | paper: mean (stdev) | paper: best "
        "| simulations per run | progress kept, worst case (median) | peak joint speed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in table:
        kept = (
            "— (none walks north)"
            if not row["walking_north"]
            else f"{100 * row['retained_median']:.0f} % ({row['walking_north']} of {row['runs']} "
            "walk north)"
        )
        lines.append(
            f"| {row['algorithm']} | {mean_sd(row)} | {row['best']:.2f} "
            f"| {row['paper_mean']:.2f} ({row['paper_stdev']:.2f}) | {row['paper_best']:.2f} "
            f"| {row['simulations']:,} | {kept} | {row['peak_joint_speed']:.1f} rad/s |"
        )
    lines += [
        "",
        "Progress kept: each best gait replayed with friction x0.7 and x1.3, masses "
        "x1.2, servo torque x0.8, one control step of latency, a 5 Hz low-pass on its "
        "targets and physics steps of half the size (`gaitjax.reality_gap`); the "
        "northward progress under its worst perturbation over its nominal progress, "
        "median over the seeds whose gait walks north (at least 1 block edge).  Peak "
        "joint speed: the fastest hinge of any best gait, nominal physics (the servo's "
        "no-load speed is 6.6 rad/s; only a load that overhauls the motor moves a hinge "
        "faster).",
    ]
    if tests:
        lines += [
            "",
            "Two-tailed Mann-Whitney U tests of GP_co-evolution against each algorithm "
            "(rank-biserial r > 0: that algorithm's results are worse):",
            "",
            "| algorithm | U | p | rank-biserial r |",
            "|---|---|---|---|",
        ]
        for row in tests:
            cells = (row["algorithm"], f"{row['U']:.1f}", f"{row['p']:.4f}")
            lines.append("| " + " | ".join(cells) + f" | {row['rank_biserial']:+.2f} |")
    if budget:
        lines += [
            "",
            f"At an equal budget: every run's best within its first {budget[0]['simulations']:,} "
            "simulations, tested (two-tailed Mann-Whitney) against the co-evolution of its "
            "own family:",
            "",
            "| algorithm | mean (stdev) | best | against | U | p | rank-biserial r |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in budget:
            test = (
                ("", "", "")
                if not row["against"]
                else (f"{row['U']:.1f}", f"{row['p']:.4f}", f"{row['rank_biserial']:+.2f}")
            )
            cells = (
                row["algorithm"],
                mean_sd(row),
                f"{row['best']:.2f}",
                row["against"] or "—",
                *test,
            )
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def variants_markdown(rows: list[dict]) -> str:
    """The variants table that ``table1.md`` gains, from the rows of ``stats.variants``."""
    lines = [
        "",
        "Variants against the default settings (two-tailed Mann-Whitney; r > 0: the "
        "variant's results are worse):",
        "",
        "| variant | algorithm | runs | mean (stdev) | best | default mean | U | p | r |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['variant']} | {row['algorithm']} | {row['runs']} "
            f"| {mean_sd(row)} | {row['best']:.2f} "
            f"| {row['default_mean']:.2f} | {row['U']:.1f} | {row['p']:.4f} "
            f"| {row['rank_biserial']:+.2f} |"
        )
    return "\n".join(lines) + "\n"
