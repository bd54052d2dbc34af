"""The report's matplotlib figures: Figure 4's trajectories and the convergence curves.

The figures are built as ``matplotlib.figure.Figure`` objects, not through pyplot, so
that making one selects no backend and registers nothing process-wide; each is saved
as PNG through Agg.  Every run's trajectory line is labelled ``seed <k>``, and every
convergence line with its algorithm's paper name, so what a figure shows can be read
back from it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gaitjax.algorithms import ALGORITHMS, PAPER_NAMES
from gaitjax.report.runs import Run
from gaitjax.runs.rundir import write_atomic

#: Resolution of the saved PNGs, dots per inch.
DPI = 110


def png_bytes(fig: Figure) -> bytes:
    """``fig`` as PNG at ``DPI``, without a timestamp or software tag: the same bytes
    for the same figure."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    return buffer.getvalue()


def save_png(fig: Figure, path: Path) -> None:
    """Writes ``png_bytes(fig)`` to ``path``."""
    write_atomic(path, png_bytes(fig))


def trajectories_figure(runs: dict[str, list[Run]], target: tuple[float, float]) -> Figure:
    """Every run's best-gait trajectory, one panel per algorithm, on equal axes.

    Args:
        runs: runs by algorithm; a panel per algorithm here, in the registry's order
            (an algorithm without runs has none).
        target: the runs' target point, in block edges, drawn as a star where it is
            not far beyond every path.

    Returns:
        Rows of up to 3 panels (2 x 3 for all six), titled with the paper's names; a
        run's path is the line labelled ``seed <k>``, the start a black dot.
    """
    trajectories = {
        algo: [r.trajectory[:, :2] / r.record["replay"]["block_edge_m"] for r in algo_runs]
        for algo, algo_runs in runs.items()
    }
    target = np.asarray(target)
    paths = np.concatenate([t for ts in trajectories.values() for t in ts])
    # Diverged physics can leave NaN positions: drawn as gaps, left out of the frame.
    paths = paths[np.isfinite(paths).all(axis=1)]
    paths = paths if len(paths) else np.zeros((1, 2))
    # A target far beyond every path (e.g. one set out of reach) would shrink the paths
    # to nothing: then the panels frame the paths and name the target instead.
    target_shown = np.linalg.norm(target) <= 2 * np.linalg.norm(paths, axis=1).max()
    points = np.concatenate([paths, [[0, 0]]] + ([target[None]] if target_shown else []))
    low, high = points.min(axis=0) - 2, points.max(axis=0) + 2
    # Panels at least half as wide as tall, centred on the start, so paths stay legible.
    half_width = max(np.abs([low[0], high[0]]).max(), 0.25 * (high[1] - low[1]))
    low[0], high[0] = -half_width, half_width
    shown = [algo for algo in ALGORITHMS if algo in runs]
    columns = min(3, len(shown))
    rows = -(-len(shown) // columns)
    # 11 x 7.5 inches for the full 2 x 3 grid; never narrower than its title.
    fig = Figure(figsize=(max(11 * columns / 3, 6.0), 3.75 * rows))
    grid = fig.subplots(rows, columns, sharex=True, sharey=True, squeeze=False)
    for ax in grid.flat[len(shown) :]:  # the last row's spare cells
        ax.remove()
    axes = grid.flat[: len(shown)]
    for ax, algo in zip(axes, shown, strict=True):
        for run, t in zip(runs[algo], trajectories[algo], strict=True):
            ax.plot(t[:, 0], t[:, 1], lw=1, label=f"seed {run.seed}")
        ax.plot(0, 0, "ko", ms=4, label="start")
        if target_shown:
            ax.plot(*target, "r*", ms=10, label="target")
        ax.set_title(PAPER_NAMES[algo])
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    for i, ax in enumerate(axes):
        if i + columns >= len(shown):  # no panel below it
            ax.set_xlabel("x (block edges)")
            ax.xaxis.set_tick_params(labelbottom=True)
        if i % columns == 0:
            ax.set_ylabel("y, north (block edges)")
    where = "target: star" if target_shown else f"target ({target[0]:g}, {target[1]:g}) beyond"
    fig.suptitle(f"Trajectories of each run's best gait (start: dot, {where})")
    fig.tight_layout()
    return fig


def convergence_figure(runs: dict[str, list[Run]]) -> Figure:
    """Best fitness so far against simulations: the median over seeds with the
    interquartile band (a min-max band hides the others' bands behind one bad seed).

    Args:
        runs: runs by algorithm.

    Returns:
        One axes: per algorithm a line labelled with its paper name (the median over its
        seeds at 200 budgets) and a band from the 25th to the 75th percentile; fitness
        on a log axis where it spans more than a factor of 10 (a posture penalty, say),
        else on a linear one (distances to a far target).
    """
    fig = Figure(figsize=(8, 5))
    ax = fig.subplots()
    low, high = np.inf, -np.inf
    for algo, algo_runs in runs.items():
        most = max(int(r.history[-1]["simulations"]) for r in algo_runs)
        grid = np.linspace(0, most, 200)
        curves = []
        for r in algo_runs:
            sims = np.array([int(h["simulations"]) for h in r.history])
            best = np.array([float(h["best"]) for h in r.history])
            index = np.searchsorted(sims, grid, side="right") - 1
            curves.append(np.where(index >= 0, best[np.maximum(index, 0)], np.nan))
        curves = np.array(curves)
        valid = grid >= max(int(r.history[0]["simulations"]) for r in algo_runs)
        quartiles = np.nanpercentile(curves[:, valid], [25, 50, 75], axis=0)
        (line,) = ax.plot(grid[valid], quartiles[1], label=PAPER_NAMES[algo])
        ax.fill_between(grid[valid], quartiles[0], quartiles[2], color=line.get_color(), alpha=0.15)
        low, high = min(low, np.nanmin(quartiles)), max(high, np.nanmax(quartiles))
    ax.set_xlabel("simulations")
    ax.set_ylabel("best fitness so far (lower is better)")
    if 0 < low and high > 10 * low:
        ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title("Convergence: median over seeds, band from the 25th to the 75th percentile")
    fig.tight_layout()
    return fig


def figure4(runs: dict[str, list[Run]], target: tuple[float, float], path: Path) -> None:
    """Writes ``trajectories_figure(runs, target)`` to ``path`` (the paper's Figure 4)."""
    save_png(trajectories_figure(runs, target), path)


def convergence(runs: dict[str, list[Run]], path: Path) -> None:
    """Writes ``convergence_figure(runs)`` to ``path``."""
    save_png(convergence_figure(runs), path)
