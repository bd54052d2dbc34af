"""``report``: every table and figure of a folder of runs, written into that folder."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

from gaitjax import config as cfg
from gaitjax.algorithms import PAPER_NAMES
from gaitjax.errors import GaitjaxError, UsageError
from gaitjax.report.caveats import ReportWarning, caveats_of, robot_label
from gaitjax.report.figures import convergence_figure, png_bytes, trajectories_figure
from gaitjax.report.groups import load_experiment
from gaitjax.report.render import figure3
from gaitjax.report.runs import Run
from gaitjax.report.stats import (
    MANN_WHITNEY_COLUMNS,
    REFERENCE,
    equal_budget,
    mann_whitney,
    population,
    reality_gaps,
    table1,
    variants,
)
from gaitjax.report.tables import (
    csv_text,
    population_markdown,
    tables_markdown,
    variants_markdown,
)
from gaitjax.runs import rundir
from gaitjax.runs.rundir import not_a_file, write_atomic

#: Figure 3's files, which ``figure3`` writes.
FIGURE3 = ("figure3_filmstrip.png", "figure3_gait.gif")
#: Every file the report writes.  One it does not write this time (``variants.csv``
#: without variants, Figure 3 unrendered) is deleted where an earlier report wrote it
#: (``MANIFEST``): no output of an earlier report stands beside this one's.  A file of
#: the same name that no report wrote (a user's ``variants.csv``, a replay's GIF) is
#: neither replaced nor deleted: the report refuses to start.
OUTPUTS = (
    "table1.md",
    "table1.csv",
    "mannwhitney.csv",
    "equal_budget.csv",
    "reality_gap.csv",
    "population.csv",
    "variants.csv",
    "figure4_trajectories.png",
    "convergence.png",
    *FIGURE3,
)


#: The report's note, in its folder, of the sha256 of each output it wrote.
MANIFEST = ".report-outputs.json"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _earlier_outputs(directory: Path) -> dict[str, list[str]]:
    """Each output name to the sha256s an earlier report wrote there (``MANIFEST``); {}
    where no report noted any.  A file at an output's name that the manifest does not
    list is no report's that can be shown, and is never replaced.

    Raises:
        UsageError: the manifest is damaged (not a file, not JSON of the right form).
    """
    manifest = directory / MANIFEST
    if not os.path.lexists(manifest):
        return {}
    try:
        recorded = rundir.read_json(manifest)
    except (OSError, ValueError, GaitjaxError):
        recorded = None
    if not isinstance(recorded, dict) or not all(
        isinstance(shas, list) and all(isinstance(v, str) for v in shas)
        for shas in recorded.values()
    ):
        raise UsageError(
            f"{manifest}: damaged (the report's note of the files it wrote); remove it, and "
            "move away the outputs of the earlier report, to report this folder again"
        )
    return {name: shas for name, shas in recorded.items() if name in OUTPUTS}


def _check_outputs(directory: Path, earlier: dict[str, list[str]]) -> None:
    """Every output's name must be free, or a file an earlier report wrote, so that
    renaming the new outputs into place or deleting an old one cannot fail halfway,
    and never replaces or deletes a file of the user's.

    Raises:
        IsADirectoryError: a folder (or another non-file) stands at an output's name.
        UsageError: a file that no report wrote stands there.
    """
    for name in OUTPUTS:
        path = directory / name
        why = not_a_file(path)
        if why not in (None, "missing", "a link to nothing"):
            raise IsADirectoryError(
                errno.EISDIR, f"the report writes a file where {why} stands", str(path)
            )
        if why is None and _sha256(path) not in earlier.get(name, []):
            raise UsageError(
                f"{path}: a file that no report wrote stands where the report writes "
                f"{name}; move it away (the report replaces only its own outputs, "
                f"listed in {MANIFEST})"
            )


def _figure3(runs: dict[str, list[Run]], folder: Path) -> str | None:
    """Renders Figure 3 of the best run of ``REFERENCE`` (or of the first algorithm
    here, where it has none) into ``folder``.

    Returns:
        The lines of ``table1.md`` that say which run it films; None where it could not
        be rendered (a warning says why).

    Raises:
        OSError: a file could not be written (a full disk): no warning stands for that.
    """
    reference = runs.get(REFERENCE) or next(iter(runs.values()))
    best = min(reference, key=lambda r: r.result["fitness"])
    try:
        figure3(best, *(folder / name for name in FIGURE3))
    except OSError:
        raise
    except Exception as error:  # noqa: BLE001 - no OpenGL here: say so and go on
        warnings.warn(
            f"Figure 3 not rendered ({type(error).__name__}: {error}); offscreen rendering "
            "needs OpenGL: Debian's libegl1 (MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa)",
            stacklevel=3,
        )
        return None
    return (
        f"\nFigure 3 ({', '.join(FIGURE3)}): the best gait of {PAPER_NAMES[best.algo]}, "
        f"seed {best.seed}, fitness {best.result['fitness']:.2f}, from {best.path}.\n"
    )


def report(
    directory: Path,
    render: bool = True,
    variant_dirs: dict[str, Path] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Writes every table and figure into ``directory``; returns what it wrote.

    Args:
        directory: a folder of run directories, in any layout; its runs are grouped
            by setting (``gaitjax.report.groups``): Table 1 takes one group per
            algorithm, and the other groups are compared with it as variants.
        render: render Figure 3 (needs OpenGL; see ``gaitjax.report.render``).  Where
            rendering fails, a warning says so and the rest is written.
        variant_dirs: label to a folder of runs made with another setting, compared
            with ``directory``'s runs of the same algorithm (``variants.csv``).
        progress: called with (runs checked, runs) as the reality gap re-simulates
            each run, the report's long part, or None.

    Returns:
        ``directory``, the names ``written``, the rows of ``table1``, ``tests``
        (Mann-Whitney), ``equal_budget``, ``variants`` and ``population`` (the last
        step's batch), and the ``caveats``, each
        also issued as a ``ReportWarning`` and written in ``table1.md``.

    Raises:
        FileNotFoundError: ``directory``, or a variant's folder, holds no finished run.
        ValueError: a run directory cannot be read, or the runs cannot be sorted into
            one table (``gaitjax.report.groups``).
        UsageError: ``directory`` lies inside a run directory.
    """
    directory = Path(directory)
    # A run directory is a folder of one run; a folder inside one (its checkpoints/, say)
    # would get outputs among a run's files.
    if not rundir.is_run_directory(directory):
        rundir.refuse_run_directory(directory, "the report's folder")
    experiment = load_experiment(directory)
    runs = experiment.runs
    if not runs:
        left = f"; left out: {'; '.join(experiment.passed)}" if experiment.passed else ""
        raise FileNotFoundError(
            f"no finished runs under {directory} (run directories with result.json, "
            f"config.json and history.csv){left}"
        )
    tasks = sorted({r.settings["fitness"]["task"] for group in runs.values() for r in group})
    if tasks != ["reach"]:
        # Table 1 is the paper's task: its fitness a distance to a target, its columns
        # the paper's.  A turn's score beside them would read as a distance.
        raise ValueError(
            f"{directory}: Table 1's runs are of fitness.task={', '.join(tasks)}, not the "
            "paper's reach: their fitness is no distance to a target, and Table 1 would "
            "set it beside the paper's; each run's result.json and `gaitjax replay` say "
            "how it scored"
        )
    others = {}
    for label, folder in (variant_dirs or {}).items():
        variant = load_experiment(folder)
        if not variant.runs:
            raise FileNotFoundError(f"variant {label}: no finished runs under {folder}")
        if variant.variants:
            raise ValueError(
                f"variant {label}: {folder} holds runs of more than one setting (also "
                f"{', '.join(variant.variants)}); a --variant folder holds one"
            )
        others[label] = variant.runs
        shared = [a for a in variant.runs if a in runs]
        if shared and not any(
            cfg.experiment_differences(variant.runs[a][0].settings, runs[a][0].settings)
            for a in shared
        ):  # a copy of the folder, or reruns: p = 1 would read as a finding
            warnings.warn(
                f"variant {label}: its runs have the same settings as the report's own "
                "(a copy, or reruns?); compared all the same",
                ReportWarning,
                stacklevel=2,
            )
    others |= experiment.variants
    first = next(iter(runs.values()))[0]
    scale = first.result["scale"]
    gaps = reality_gaps(runs, progress)
    table, tests, budget = table1(runs, gaps), mann_whitney(runs), equal_budget(runs)
    notes = caveats_of(experiment, tests)
    for note in notes:
        warnings.warn(note, ReportWarning, stacklevel=2)
    # Everything is made before anything is written, so that a run that fails a figure
    # leaves the folder's earlier report whole rather than half replaced.
    target = tuple(first.settings["fitness"]["target"])
    counts = [len(r) for r in runs.values()]
    batches = population(runs)
    compared = variants(runs, others)
    simulation, fitness = first.settings["simulation"], first.settings["fitness"]
    robot = (robot_label(simulation.get("robot", "crab")), fitness["block_edge"])
    markdown = tables_markdown(table, tests, budget, scale, counts, notes, target, robot)
    markdown += population_markdown(batches)
    markdown += variants_markdown(compared) if others else ""
    files = {
        "table1.csv": csv_text(table).encode(),
        "mannwhitney.csv": csv_text(tests, MANN_WHITNEY_COLUMNS).encode(),
        "equal_budget.csv": csv_text(budget).encode(),
        "reality_gap.csv": csv_text(gaps).encode(),
        "population.csv": csv_text(batches).encode(),
        **({"variants.csv": csv_text(compared).encode()} if others else {}),
        "figure4_trajectories.png": png_bytes(trajectories_figure(runs, target)),
        "convergence.png": png_bytes(convergence_figure(runs)),
    }
    earlier = _earlier_outputs(directory)
    _check_outputs(directory, earlier)
    # Every output is made in a hidden folder first and renamed into place only when
    # all were: a full disk leaves the earlier report whole, never new tables beside
    # old figures.  The folder's dot keeps it out of the search for runs.
    # Staging folders a killed report left (SIGKILL, a power cut): outputs only.
    ours = (*OUTPUTS, MANIFEST)
    rundir.remove_killed_staging(
        directory, ".report-", lambda name: name in ours or name.endswith(".gaitjax-tmp")
    )
    staging = Path(tempfile.mkdtemp(dir=directory, prefix=".report-"))
    try:
        filmed = _figure3(runs, staging) if render else None
        files = {"table1.md": (markdown + (filmed or "")).encode()} | files
        for name, content in files.items():
            try:
                write_atomic(staging / name, content)
            except OSError as error:  # a full disk names no file: name the output
                raise OSError(error.errno, error.strerror, str(directory / name)) from None
        written = [*files, *(FIGURE3 if filmed else ())]
        made = {name: _sha256(staging / name) for name in written}
        # Noted before the outputs move, old and new alike: a report cut short between
        # the renames leaves each output one the manifest names.
        both = {n: [*earlier.get(n, []), *([made[n]] if n in made else [])] for n in OUTPUTS}
        write_atomic(directory / MANIFEST, json.dumps(both, indent=1).encode())
        for name in written:
            os.replace(staging / name, directory / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    # What an earlier report wrote and this one does not (variants.csv of a report
    # with variants, Figure 3 of one that rendered) must not stand beside it.
    for name in OUTPUTS:
        if name not in written:
            (directory / name).unlink(missing_ok=True)  # checked above: the report's own
    write_atomic(
        directory / MANIFEST, json.dumps({n: [made[n]] for n in written}, indent=1).encode()
    )
    return {
        "directory": str(directory),
        "written": written,
        "table1": table,
        "tests": tests,
        "equal_budget": budget,
        "variants": compared,
        "population": batches,
        "caveats": notes,
    }
