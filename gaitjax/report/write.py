"""``report``: every table and figure of a folder of runs, written into that folder."""

from __future__ import annotations

import warnings
from pathlib import Path

from gaitjax.report.figures import convergence, figure4
from gaitjax.report.render import figure3
from gaitjax.report.runs import load_runs
from gaitjax.report.stats import (
    REFERENCE,
    equal_budget,
    mann_whitney,
    reality_gaps,
    table1,
    variants,
)
from gaitjax.report.tables import csv_text, tables_markdown, variants_markdown
from gaitjax.rundir import write_atomic


def report(
    directory: Path, render: bool = True, variant_dirs: dict[str, Path] | None = None
) -> dict:
    """Writes every table and figure into ``directory``; returns what it wrote.

    Args:
        directory: folder of ``<algo>/seed<k>/`` run directories.
        render: render Figure 3 (needs OpenGL; see ``gaitjax.report.render``).  Where
            rendering fails, a warning says so and the rest is written.
        variant_dirs: label to a folder of runs made with another setting, compared
            with ``directory``'s runs of the same algorithm (``variants.csv``).

    Returns:
        ``directory``, the names ``written``, and the rows of ``table1``, ``tests``
        (Mann-Whitney), ``equal_budget`` and ``variants``.

    Raises:
        FileNotFoundError: ``directory``, or a variant's folder, holds no finished run.
        ValueError: a run directory cannot be read.
    """
    runs = load_runs(directory)
    if not runs:
        raise FileNotFoundError(f"no finished runs under {directory} (expected <algo>/seed<k>/)")
    others = {}
    for label, folder in (variant_dirs or {}).items():
        others[label] = load_runs(folder)
        if not others[label]:
            raise FileNotFoundError(f"variant {label}: no finished runs under {folder}")
    first = next(iter(runs.values()))[0]
    scale = first.result["scale"]
    counts = sorted({len(r) for r in runs.values()})
    seeds = str(counts[0]) if len(counts) == 1 else f"{counts[0]}–{counts[-1]}"
    gaps = reality_gaps(runs)
    table, tests, budget = table1(runs, gaps), mann_whitney(runs), equal_budget(runs)
    write_atomic(directory / "reality_gap.csv", csv_text(gaps).encode())
    write_atomic(directory / "table1.csv", csv_text(table).encode())
    write_atomic(directory / "mannwhitney.csv", csv_text(tests).encode())
    write_atomic(directory / "equal_budget.csv", csv_text(budget).encode())
    target = tuple(first.record["config"]["fitness"]["target"])
    markdown = tables_markdown(table, tests, budget, scale, seeds, target)
    compared = variants(runs, others)
    if others:
        write_atomic(directory / "variants.csv", csv_text(compared).encode())
        markdown += variants_markdown(compared)
    write_atomic(directory / "table1.md", markdown.encode())
    figure4(runs, target, directory / "figure4_trajectories.png")
    convergence(runs, directory / "convergence.png")
    written = ["table1.md", "table1.csv", "mannwhitney.csv", "equal_budget.csv", "reality_gap.csv"]
    written += ["variants.csv"] if others else []
    written += ["figure4_trajectories.png", "convergence.png"]
    if render:
        reference = runs.get(REFERENCE) or next(iter(runs.values()))
        best = min(reference, key=lambda r: r.result["fitness"])
        try:
            figure3(best, directory / "figure3_filmstrip.png", directory / "figure3_gait.gif")
            written += ["figure3_filmstrip.png", "figure3_gait.gif"]
        except Exception as error:  # noqa: BLE001 - no OpenGL here: say so and go on
            warnings.warn(
                f"Figure 3 not rendered ({type(error).__name__}: {error}); offscreen rendering "
                "needs OpenGL, e.g. Debian's libosmesa6 with MUJOCO_GL=osmesa",
                stacklevel=2,
            )
    return {
        "directory": str(directory),
        "written": written,
        "table1": table,
        "tests": tests,
        "equal_budget": budget,
        "variants": compared,
    }
