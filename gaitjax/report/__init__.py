"""The paper's results from run directories alone: ``python -m gaitjax.report DIR``.

``DIR`` holds run directories at any depth (``runs``): ``runs/<algo>-<scale>-seed<k>-<time>/``
as ``python -m gaitjax.experiment`` writes them, ``<algo>/seed<k>/`` as
``experiments/run.py`` does, folders of any other name, or ``DIR`` is one run
directory.  Runs are grouped by their settings other than the seed (``groups``):
Table 1 takes one group per algorithm (its only one, or the one made with the default
settings), and the other groups are compared with it as variants.  Runs that cannot
form one table, reruns of one seed and, as before, runs of one ``experiments/run.py``
results folder that differ in their settings are refused with a one-line error.  The
report writes into ``DIR``:

- ``table1.md``, ``table1.csv``: Table 1 of the paper (mean best, standard deviation,
  overall best per algorithm; lower is better), the paper's figures beside ours, and
  warnings (``caveats``, also issued as ``ReportWarning``, which the command prints on
  stderr): fewer than 5 runs of an algorithm, scale or fitness settings other than the
  paper's, no test possible, run directories left out;
- ``mannwhitney.csv`` (and a table in ``table1.md``): two-tailed Mann-Whitney U tests
  of GP_co-evolution against each other algorithm here, with p-values, Holm's adjusted
  p-values and effect sizes; ``n/a`` and a note where a test cannot be made, and no
  rows (a warning instead) without GP_co-evolution runs;
- ``equal_budget.csv`` (and a table in ``table1.md``): every run cut at the smallest
  budget any run spent, each algorithm tested against its own family's co-evolution;
- ``variants.csv`` (and a table in ``table1.md``), where there are variants: each
  tested against the same algorithm's runs of Table 1;
- ``figure4_trajectories.png``: a panel per algorithm here (six for all), every
  run's best gait from the start towards the target, on equal axes (the paper's
  Figure 4);
- ``convergence.png``: best fitness against simulations used, mean and band over seeds;
- ``reality_gap.csv``: every run's best gait replayed under perturbed physics
  (``gaitjax.analysis.reality_gap``): the northward progress it keeps under each perturbation,
  the worst case, and its peak joint speed; Table 1 gains each algorithm's median over
  seeds of the worst case;
- ``figure3_filmstrip.png``, ``figure3_gait.gif``: the best GP_co-evolution gait (of
  the first algorithm here where there is none), named in ``table1.md``, rendered
  offscreen (the paper's Figure 3; needs an OpenGL: on a machine without a
  display, Debian's ``libosmesa6``, which this command selects with ``MUJOCO_GL=osmesa``).

All of them are renamed into place together once all were written; one of these
that an earlier report wrote and this one does not (``variants.csv``, Figure 3) is
deleted.

A statistic without a value (the deviation of one run, a test with too few runs) is
written ``n/a``.

The package, by job: ``runs`` (finding and loading run directories), ``groups``
(sorting them by setting), ``stats`` (the numbers), ``caveats`` (the warnings),
``tables`` (markdown and CSV), ``figures`` (matplotlib), ``render`` (offscreen MuJoCo
and the GIF), ``write`` (``report``, all of them into a folder) and ``__main__`` (the
command).

From Python, ``gaitjax.report.report(DIR)`` writes the same files.  It leaves the GL
backend to its caller: MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first
imported, so to render without a display set ``MUJOCO_GL=osmesa`` (or ``egl``) in the
environment, or in ``os.environ`` before the first import of mujoco or of a gaitjax
module that imports it (this package's functions do).  Importing the package itself
imports none of its modules, nor mujoco, and changes no process-wide state: the names
below are loaded from their modules on first use, which is what lets the command choose
the backend before mujoco is imported.
"""

from __future__ import annotations

import importlib
from typing import Any

#: Each public name, and the module of this package that defines it.
_EXPORTS = {
    "Run": "runs",
    "find_runs": "runs",
    "load_run": "runs",
    "Experiment": "groups",
    "load_experiment": "groups",
    "load_runs": "groups",
    "sort_runs": "groups",
    "ReportWarning": "caveats",
    "caveats_of": "caveats",
    "COEVOLUTION_OF": "stats",
    "PAPER_TABLE1": "stats",
    "PAPER_TARGET": "stats",
    "REFERENCE": "stats",
    "best_within": "stats",
    "equal_budget": "stats",
    "holm": "stats",
    "mann_whitney": "stats",
    "rank_test": "stats",
    "reality_gaps": "stats",
    "summary": "stats",
    "table1": "stats",
    "variants": "stats",
    "csv_text": "tables",
    "mean_sd": "tables",
    "tables_markdown": "tables",
    "variants_markdown": "tables",
    "convergence": "figures",
    "convergence_figure": "figures",
    "figure4": "figures",
    "png_bytes": "figures",
    "save_png": "figures",
    "trajectories_figure": "figures",
    "figure3": "render",
    "render_frames": "render",
    "report": "write",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
