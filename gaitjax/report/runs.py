"""Loading finished run directories (``<algo>/seed<k>/``) for the report."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from gaitjax.algorithms import ALGORITHMS
from gaitjax.rundir import read_history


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


def load_runs(directory: Path) -> dict[str, list[Run]]:
    """Every finished run under ``directory``, by algorithm, in seed order.

    Args:
        directory: folder of ``<algo>/seed<k>/`` run directories; a run is finished when
            it holds ``result.json``.

    Returns:
        Algorithm key to its runs, in the registry's order; algorithms without a
        finished run are left out.

    Raises:
        ValueError: a finished run directory cannot be read.
    """
    runs: dict[str, list[Run]] = {}
    for algo in ALGORITHMS:
        seeds = [p for p in (directory / algo).glob("seed*") if p.name[4:].isdigit()]
        for path in sorted(seeds, key=lambda p: int(p.name[4:])):
            if not (path / "result.json").is_file():
                continue
            try:
                run = Run(
                    path=path,
                    seed=int(path.name[4:]),
                    result=json.loads((path / "result.json").read_text()),
                    history=read_history(path / "history.csv"),
                    record=json.loads((path / "config.json").read_text()),
                )
            except (OSError, UnicodeDecodeError, ValueError) as error:
                raise ValueError(f"{path}: unreadable run ({error})") from None
            runs.setdefault(algo, []).append(run)
    return runs
