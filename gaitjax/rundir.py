"""A run directory: what an experiment writes, each file written atomically.

    config.json         the resolved config, package versions, backend, replay facts
    history.csv         one row per step of the schedule, appended as the run goes
    result.json         the best gait and its fitness, written at the end
    best_controls.npy   (steps, 12) joint targets of the best gait, start-up included
    best_trajectory.npy (steps, 3) the tracked position of its simulation, metres
    checkpoints/<step>/ orbax checkpoints of the whole evolution state

Every file but the history is written to a temporary name and renamed, so a killed
run never leaves a half-written one; the history is appended row by row, and a resumed
run cuts it back to its checkpoint's step (``History``).
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

HISTORY_COLUMNS = (
    "step",
    "phase",
    "generation",
    "simulations",
    "best",
    "batch_best",
    "mean",
    "diverged",
    "elapsed_s",
)


def write_atomic(path: Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp makes files private
        with os.fdopen(handle, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_json(path: Path, value: Any) -> None:
    write_atomic(path, (json.dumps(value, indent=2, allow_nan=False) + "\n").encode())


def write_npy(path: Path, array: np.ndarray) -> None:
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array))
    write_atomic(path, buffer.getvalue())


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_atomic(path, buffer.getvalue())


class History:
    """``history.csv``, one row appended per step (``HISTORY_COLUMNS``).

    Args:
        path: the file.
        upto: None to start a new history; else the step a run resumes from: rows of
            later steps (written after that checkpoint, or cut short by a kill) are
            dropped.

    Raises:
        ValueError: resuming and the file lacks a row of a step up to ``upto``.
    """

    def __init__(self, path: Path, upto: int | None = None):
        self.path = Path(path)
        kept: list[list[str]] = []
        if upto is not None:
            with open(self.path, newline="") as file:
                rows = list(csv.reader(file))[1:]
            kept = [r for r in rows if len(r) == len(HISTORY_COLUMNS) and _step(r) <= upto]
            if [_step(r) for r in kept] != list(range(1, upto + 1)):
                raise ValueError(f"{self.path}: does not hold the rows of steps 1 to {upto}")
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(HISTORY_COLUMNS)
        writer.writerows(kept)
        write_atomic(self.path, buffer.getvalue().encode())
        #: elapsed seconds at the last kept row (0 for a new history).
        self.elapsed = float(kept[-1][-1]) if kept else 0.0
        #: the step of the last row written.
        self.last_step = upto or 0
        self._file = open(self.path, "a", newline="")  # noqa: SIM115 - open while the run goes
        self._writer = csv.writer(self._file, lineterminator="\n")

    def append(self, row: list) -> None:
        """Appends a row whose first entry is its step."""
        self._writer.writerow(row)
        self._file.flush()
        self.last_step = int(row[0])

    def sync(self) -> None:
        """Puts the rows so far on disk (before a checkpoint that refers to them)."""
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def _step(row: list[str]) -> int:
    try:
        return int(row[0])
    except ValueError:
        return -1


def read_history(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def holds_run(directory: Path) -> bool:
    """Whether ``directory`` already holds (part of) a run."""
    directory = Path(directory)
    return any((directory / name).exists() for name in ("config.json", "checkpoints"))
