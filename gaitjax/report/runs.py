"""Finding and loading the finished run directories under a folder, whatever its layout.

A run directory holds ``config.json`` and ``history.csv`` (``gaitjax.runs.rundir``); it is
finished when it also holds ``result.json``.  ``find_runs`` looks for them at any depth:
``runs/<algo>-<scale>-seed<k>-<time>/`` of ``python -m gaitjax.experiment``,
``<algo>/seed<k>/`` of ``experiments/run.py``, or folders named anyhow.  Within a
folder named after an algorithm (the runner's ``<algo>/``) only ``seed<k>`` folders are
runs, as the runner names them: a copy such as ``seed3.bak`` is skipped.  A run's
algorithm and seed come from its ``config.json``; a name that states them (the
runner's ``<algo>/seed<k>``, the experiment's ``<algo>-<scale>-seed<k>-<time>``) must
agree with it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import re
from pathlib import Path

import numpy as np

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS
from gaitjax.errors import RunError
from gaitjax.runs.reader import RunDir
from gaitjax.runs.rundir import (
    CONFIG,
    RUN_FILES,
    check_history,
    is_run_directory,
    not_a_file,
)

#: How deep below the report's folder run directories are looked for.
MAX_DEPTH = 32
#: The runner's name of a run directory inside its ``<algo>/`` folder.
SEED_NAME = re.compile(r"seed(\d+)")
#: The experiment's default name of a run directory (``gaitjax.experiment``).
EXPERIMENT_NAME = re.compile(r"([a-z_]+)-([a-z]+)-seed(\d+)-\d{8}-\d{6}")


@dataclasses.dataclass
class Run:
    """One finished run directory.

    Attributes:
        path: the run directory.
        seed: its seed, from its ``config.json``.
        result: ``result.json``.
        history: ``history.csv``, one dict per row.
        record: ``config.json``.
    """

    path: Path
    seed: int
    result: dict
    history: list[dict]
    record: dict

    @property
    def algo(self) -> str:
        """Its algorithm's key (``gaitjax.algorithms.ALGORITHMS``)."""
        return self.record["config"]["algo"]

    @functools.cached_property
    def settings(self) -> dict:
        """Its config as today's ``gaitjax.config.as_dict`` writes it, in JSON form: keys
        added since the run have their defaults (``gaitjax.config.normalised``)."""
        return cfg.normalised(self.record["config"])

    @property
    def trajectory(self) -> np.ndarray:
        """The best gait's trajectory (``best_trajectory.npy``), (steps, 3) in metres.

        Raises:
            RunError: the file is missing, unreadable, or not (steps, 3) floats, or it
                does not end where ``result.json``'s ``final_xy`` says (edited, or
                overwritten with NaN); the message names it.  Positions of diverged
                physics may be NaN, where the result's are too.
        """
        trajectory = self._array("trajectory")
        where = self.path / "best_trajectory.npy"
        steps = cfg.from_record(self.record["config"]).fitness.total_steps
        if len(trajectory) != steps:
            raise RunError(f"{where}: {len(trajectory)} rows, where the run has {steps} steps")
        edge = self.record["replay"].get("block_edge_m")
        if isinstance(edge, bool) or not isinstance(edge, int | float) or not 0 < edge < 1e6:
            raise RunError(f"{self.path / CONFIG}: replay.block_edge_m is {edge!r}, no length")
        final = np.asarray(self.result["final_xy"], dtype=np.float64)
        finite = np.all(np.isfinite(trajectory), axis=1)
        # Physics that diverges stays diverged: only the rows after it may be NaN.
        diverged_from = int(np.argmin(finite)) if not finite.all() else len(finite)
        if not finite[0] or finite[diverged_from:].any():
            raise RunError(f"{where}: holds NaN or infinite positions among finite ones; damaged")
        if finite.all() and final.shape == (2,) and np.all(np.isfinite(final)):
            # final_xy is the trajectory's end in block edges, as the run divided it
            # (float32 metres over the block edge): exactly.
            end = trajectory[-1, :2] / edge
            if not np.array_equal(end.astype(np.float64), final):
                raise RunError(
                    f"{where}: does not end where result.json's final_xy says "
                    f"({final[0]:.3f}, {final[1]:.3f}); it was edited or damaged"
                )
        return trajectory

    @property
    def controls(self) -> np.ndarray:
        """The best gait's joint targets per control step (``best_controls.npy``)."""
        return self._array("controls")

    def _array(self, name: str) -> np.ndarray:
        value = getattr(RunDir(self.path), name)
        if value is None:
            raise RunError(f"{self.path / f'best_{name}.npy'}: missing")
        return value


#: The entries of ``result.json`` the report reads, with their types.
RESULT_FIELDS = {
    "fitness": (int, float),
    "distance": (int, float),
    "penalty": (int, float),
    "final_xy": list,
    "simulations": int,
    "gait": dict,
}


def find_runs(directory: Path) -> tuple[list[Path], list[str]]:
    """The finished run directories under ``directory``, and what was passed over.

    Args:
        directory: a run directory, or a folder holding run directories at any depth
            up to ``MAX_DEPTH``.  Folders whose name starts with a dot are not searched
            (one that holds a finished run is named among those passed over), nor are
            run directories (their ``checkpoints/``).

    Returns:
        The finished run directories, in path order; and one line per run directory
        left out: unfinished (no ``result.json``), or not named ``seed<k>`` inside an
        ``<algo>/`` folder.

    Raises:
        FileNotFoundError: ``directory`` is not a folder.
        ValueError: a finished run (a folder with ``result.json`` and other files of a
            run) whose ``result.json``, ``config.json`` or ``history.csv`` is missing or
            no regular file (a folder, a link to nothing, a fifo), or folders nested
            deeper than ``MAX_DEPTH``; the message is one line that names it.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"{directory}: no such folder")
    found: list[Path] = []
    passed: list[str] = []
    seen: set[Path] = set()
    # Depth first in path order, on a stack of its own: a tree nested a thousand deep
    # would overflow Python's.
    stack = [(directory, 0)]
    while stack:
        folder, depth = stack.pop()
        if folder.resolve() in seen:  # a link back up the tree
            continue
        seen.add(folder.resolve())
        _check_finished_files(folder)
        if is_run_directory(folder):
            if folder.parent.name in ALGORITHMS and not SEED_NAME.fullmatch(folder.name):
                passed.append(f"{folder} (not named seed<k> in an <algo>/ folder)")
            elif not os.path.lexists(folder / "result.json"):
                passed.append(f"{folder} (unfinished: no result.json)")
            else:
                found.append(folder)
            continue
        children = [c for c in sorted(folder.iterdir()) if c.is_dir() and c.name[0] != "."]
        for hidden in sorted(c for c in folder.iterdir() if c.is_dir() and c.name[0] == "."):
            if _holds_a_finished_run(hidden):  # not searched, but never passed over silently
                passed.append(f"{hidden} (a hidden folder, not searched: it holds a run)")
        if children and depth == MAX_DEPTH:
            raise ValueError(
                f"{directory} holds folders more than {MAX_DEPTH} deep (in {folder.name}/); "
                "no layout of runs nests so deep: report a folder of runs"
            )
        stack += [(child, depth + 1) for child in reversed(children)]
    return found, passed


def _holds_a_finished_run(folder: Path) -> bool:
    """Whether ``folder`` holds a finished run (a ``result.json``) at any depth up to
    ``MAX_DEPTH`` (``.old/<date>/<algo>/seed<k>``, say)."""
    top = len(folder.parts)
    for where, subfolders, files in os.walk(folder):
        if "result.json" in files:
            return True
        if len(Path(where).parts) - top >= MAX_DEPTH:
            subfolders.clear()
    return False


def _check_finished_files(folder: Path) -> None:
    """A finished run's files must be there and be files: one is never passed over.

    A folder is taken for a finished run where it holds ``result.json`` and another of
    a run's files (``gaitjax.runs.rundir.RUN_FILES``, ``config.json``), whatever their kind.
    """
    entries = (CONFIG, *RUN_FILES)
    if not os.path.lexists(folder / "result.json") or not any(
        os.path.lexists(folder / name) for name in entries if name != "result.json"
    ):
        return
    for name in (CONFIG, "history.csv", "result.json"):
        why = not_a_file(folder / name)
        if why is not None:
            raise ValueError(f"{folder}: a finished run (result.json) whose {name} is {why}")


def load_run(path: Path) -> Run:
    """Reads and checks one finished run directory.

    Raises:
        RunError: it cannot be read, its files contradict each other, or its name
            states another algorithm, scale or seed than its ``config.json``.
    """
    opened = RunDir(path, needs=("result.json", "history.csv"))
    result, record = opened.result, opened.record
    for name, kind in RESULT_FIELDS.items():
        if not isinstance(result.get(name), kind) or isinstance(result.get(name), bool):
            kinds = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
            raise ValueError(f"{path}/result.json: {name!r} is missing or not a {kinds}")
    xy = result["final_xy"]
    if len(xy) != 2 or not all(v is None or isinstance(v, (int, float)) for v in xy):
        raise ValueError(f"{path}/result.json: final_xy is not two numbers (or nulls)")
    # Runs before the extra fitness terms (FitnessConfig.extra_terms) record no "extra".
    extra = result.get("extra", 0.0)
    if not isinstance(extra, (int, float)) or isinstance(extra, bool):
        raise ValueError(f"{path}/result.json: 'extra' is not a number")
    # A JSON integer may be too large for a float: beyond 1e300 counts as not finite.
    if not all(
        abs(result[n]) < 1e300 and math.isfinite(result[n])
        for n in ("fitness", "distance", "penalty", *(("extra",) if "extra" in result else ()))
    ):
        raise ValueError(f"{path}/result.json: a fitness entry is not finite")
    config, history = opened.config, opened.history
    _check_name(path, config)
    _check_consistent(path, result, history, config)
    return Run(path=path, seed=config.seed, result=result, history=history, record=record)


def _check_name(path: Path, config: cfg.Config) -> None:
    """A name that states the run's algorithm and seed must be its ``config.json``'s."""
    seed_name = SEED_NAME.fullmatch(path.name)
    named = EXPERIMENT_NAME.fullmatch(path.name)
    if path.parent.name in ALGORITHMS and seed_name:
        stated = (path.parent.name, int(seed_name[1]))
        if (config.algo, config.seed) != stated:
            raise ValueError(
                f"{path}: holds the run of {config.algo} seed {config.seed}, not of its folder's"
            )
    elif named and named[1] in ALGORITHMS and named[2] in cfg.SCALES:
        stated = (named[1], named[2], int(named[3]))
        if (config.algo, config.scale, config.seed) != stated:
            raise ValueError(
                f"{path}: holds the run of {config.algo} at scale {config.scale} seed "
                f"{config.seed}, not the one its name says"
            )


def _check_consistent(path: Path, result: dict, history: list[dict], config: cfg.Config) -> None:
    """A run's files must tell one story: edits to any of them show as a contradiction."""
    if not history:
        raise ValueError(f"{path}/history.csv: no rows")
    check_history(history, path / "history.csv")
    last = history[-1]
    if [int(r["step"]) for r in history] != list(range(1, len(history) + 1)):
        raise ValueError(f"{path}/history.csv: its steps are not 1, 2, 3, ...")
    # A run whose every simulation diverged holds the worst fitness, which is no sum.
    worst = math.isclose(result["fitness"], config.fitness.worst_fitness, rel_tol=1e-6)
    # Runs before the extra terms record none: their fitness is distance + penalty.
    parts = result["distance"] + result["penalty"] + result.get("extra", 0.0)
    summed = math.isclose(result["fitness"], parts, rel_tol=1e-5)
    if not (summed or worst):
        raise ValueError(f"{path}/result.json: fitness is not distance + penalty + extra")
    final, f = result["final_xy"], config.fitness
    if f.task == "reach" and None not in final:  # the distance is where the gait ended
        ended = min(math.dist(final, f.target), f.distance_cap)
        if not math.isclose(ended, result["distance"], rel_tol=1e-5, abs_tol=1e-4):
            raise ValueError(
                f"{path}/result.json: its distance is not final_xy's distance from the target"
            )
    if not math.isclose(result["fitness"], float(last["best"]), rel_tol=1e-6, abs_tol=1e-6):
        raise ValueError(f"{path}: result.json's fitness is not history.csv's last best")
    if result["simulations"] != int(last["simulations"]):
        raise ValueError(f"{path}: result.json's simulations differ from history.csv's")
    for key in ("algo", "seed", "scale"):
        if key in result and result[key] != getattr(config, key):
            raise ValueError(f"{path}: result.json's {key} is not config.json's")
