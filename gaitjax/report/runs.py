"""Loading finished run directories (``<algo>/seed<k>/``) for the report."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS
from gaitjax.rundir import HISTORY_COLUMNS, check_history, read_history


@dataclasses.dataclass
class Run:
    """One finished run directory.

    Attributes:
        path: the run directory.
        seed: its seed, from the directory's name.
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
    def trajectory(self) -> np.ndarray:
        """The best gait's trajectory (``best_trajectory.npy``), in metres."""
        return np.load(self.path / "best_trajectory.npy")

    @property
    def controls(self) -> np.ndarray:
        """The best gait's joint targets per control step (``best_controls.npy``)."""
        return np.load(self.path / "best_controls.npy")


#: The entries of ``result.json`` the report reads, with their types.
RESULT_FIELDS = {
    "fitness": (int, float),
    "distance": (int, float),
    "penalty": (int, float),
    "final_xy": list,
    "simulations": int,
    "gait": dict,
}


def load_runs(directory: Path) -> dict[str, list[Run]]:
    """Every finished run under ``directory``, by algorithm, in seed order.

    Args:
        directory: folder of ``<algo>/seed<k>/`` run directories; a run is finished when
            it holds ``result.json``.  Other folders (``seed3.bak``) are not runs.

    Returns:
        Algorithm key to its runs, in the registry's order; algorithms without a
        finished run are left out.

    Raises:
        ValueError: a finished run directory cannot be read, is not the run its name
            says, or the runs were made with settings that differ in more than the seed
            and, between algorithms, the population sizes (they would be averaged as if
            they were one experiment).
    """
    runs: dict[str, list[Run]] = {}
    for algo in ALGORITHMS:
        seeds = [p for p in (directory / algo).glob("seed*") if p.name[4:].isdigit()]
        for path in sorted(seeds, key=lambda p: int(p.name[4:])):
            if (path / "result.json").exists():
                runs.setdefault(algo, []).append(_load(path, algo))
    _check_same_settings(runs)
    return runs


def _load(path: Path, algo: str) -> Run:
    try:
        result = json.loads((path / "result.json").read_text())
        record = json.loads((path / "config.json").read_text())
        history = read_history(path / "history.csv")
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ValueError(f"{path}: unreadable run ({error})") from None
    if not isinstance(result, dict) or not isinstance(record, dict):
        raise ValueError(f"{path}: result.json and config.json must each hold an object")
    for name, kind in RESULT_FIELDS.items():
        if not isinstance(result.get(name), kind) or isinstance(result.get(name), bool):
            raise ValueError(f"{path}/result.json: {name!r} is missing or not a {kind}")
    xy = result["final_xy"]
    if len(xy) != 2 or not all(v is None or isinstance(v, (int, float)) for v in xy):
        raise ValueError(f"{path}/result.json: final_xy is not two numbers (or nulls)")
    if not all(math.isfinite(result[n]) for n in ("fitness", "distance", "penalty")):
        raise ValueError(f"{path}/result.json: a fitness entry is not finite")
    try:
        config = cfg.from_dict(record.get("config", {}))
    except (cfg.ConfigError, AttributeError) as error:
        raise ValueError(f"{path}/config.json: {error}") from None
    seed = int(path.name[4:])
    if (config.algo, config.seed) != (algo, seed):
        raise ValueError(
            f"{path}: holds the run of {config.algo} seed {config.seed}, not of its folder's"
        )
    _check_consistent(path, result, history, config)
    return Run(path=path, seed=seed, result=result, history=history, record=record)


def _check_consistent(path: Path, result: dict, history: list[dict], config: cfg.Config) -> None:
    """A run's files must tell one story: edits to any of them show as a contradiction."""
    if not history:
        raise ValueError(f"{path}/history.csv: no rows")
    rows = [[row.get(c) or "" for c in HISTORY_COLUMNS] for row in history]
    check_history(rows, path / "history.csv")
    last = history[-1]
    if [int(r[0]) for r in rows] != list(range(1, len(rows) + 1)):
        raise ValueError(f"{path}/history.csv: its steps are not 1, 2, 3, ...")
    if not math.isclose(result["fitness"], result["distance"] + result["penalty"], rel_tol=1e-5):
        raise ValueError(f"{path}/result.json: fitness is not distance + penalty")
    if not math.isclose(result["fitness"], float(last["best"]), rel_tol=1e-6, abs_tol=1e-6):
        raise ValueError(f"{path}: result.json's fitness is not history.csv's last best")
    if result["simulations"] != int(last["simulations"]):
        raise ValueError(f"{path}: result.json's simulations differ from history.csv's")
    for key in ("algo", "seed", "scale"):
        if key in result and result[key] != getattr(config, key):
            raise ValueError(f"{path}: result.json's {key} is not config.json's")


def _check_same_settings(runs: dict[str, list[Run]]) -> None:
    # Every pair: a setting that one algorithm ignores cannot stand for all the runs.
    every = [run for algo_runs in runs.values() for run in algo_runs]
    for i, run in enumerate(every):
        for other in every[:i]:
            differ = cfg.experiment_differences(run.record["config"], other.record["config"])
            if differ:
                raise ValueError(
                    f"{run.path} and {other.path} were made with other settings for "
                    f"{', '.join(differ)}; report them from separate folders (or one as a "
                    f"--variant)"
                )
