"""One reader of a run directory: ``RunDir(path)``.

Every command and function that reads a run (``gaitjax.read_run``, the report, replay,
the reality gap, motion primitives, navigation) opens it as a ``RunDir``.  Each file is
read once, when first asked for, through the checked readers of
``gaitjax.runs.rundir`` (regular files only, bounded sizes, headers before data), and
every refusal is a ``RunError`` whose one line names the file.  The check that the
model file is still the one the run was made with (its sha256 in ``config.json``)
lives here, once.

The heavy imports (the config, the algorithms, MuJoCo) happen in the properties that
need them, so that a command can open a run before it chooses its GL platform.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gaitjax.errors import GaitjaxError, RunError
from gaitjax.runs import rundir

if TYPE_CHECKING:
    from gaitjax.algorithms.base import Algorithm
    from gaitjax.config import Config
    from gaitjax.robot.model import Robot

#: Tracked coordinates per control step.
COORDINATES = 3


class RunDir:
    """A run directory, finished or not, opened for reading.

    Args:
        path: the run directory.
        needs: files it must hold as regular files (``result.json`` for a finished
            run's reader); ``config.json`` always.

    Raises:
        RunError: ``path`` is no folder, holds no run, or lacks a file of ``needs``.
    """

    def __init__(self, path: str | Path, needs: tuple[str, ...] = ()):
        if not isinstance(path, str | os.PathLike):
            raise TypeError(f"path must be a str or pathlib.Path, got {type(path).__name__}")
        self.path = Path(path)
        if not self.path.is_dir():
            raise RunError(
                f"{self.path}: no such run directory"
                if not os.path.lexists(self.path)
                else f"{self.path} is not a folder"
            )
        if not os.path.lexists(self.path / rundir.CONFIG):
            raise RunError(f"{self.path} holds no run (no {rundir.CONFIG})")
        for name in (rundir.CONFIG, *needs):
            why = rundir.not_a_file(self.path / name)
            if why is not None:
                missing = why == "missing"
                raise RunError(
                    f"{self.path} is no finished run (no {name})"
                    if missing
                    else f"{self.path / name} is not a regular file ({why})"
                )

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def file(self, name: str) -> Path:
        return self.path / name

    def has(self, name: str) -> bool:
        """Whether the run holds ``name`` in any form: a file there but no regular one
        (a fifo, a device) counts, and is refused when read, not taken for absent."""
        return os.path.lexists(self.path / name)

    @functools.cached_property
    def record(self) -> dict:
        """``config.json`` as a whole: the config, versions, code commit, replay facts."""
        try:
            return rundir.read_record(self.path / rundir.CONFIG)
        except GaitjaxError as error:
            raise RunError(str(error)) from None

    @functools.cached_property
    def config(self) -> Config:
        """The run's settings."""
        from gaitjax import config as cfg

        try:
            return cfg.from_record(self.record["config"])
        except cfg.ConfigError as error:
            raise RunError(f"{self.path / rundir.CONFIG}: {error}") from None

    @functools.cached_property
    def history(self) -> list[dict]:
        """``history.csv``'s rows (bounded by the run's schedule); [] where absent."""
        if not self.has("history.csv"):
            return []
        return self._read(rundir.read_history, "history.csv", self.config.most_steps)

    @property
    def finished(self) -> bool:
        return self.has("result.json")

    @functools.cached_property
    def result(self) -> dict | None:
        """``result.json`` (an object) where the run finished, else None."""
        if not self.finished:
            return None
        result = self._read(rundir.read_json, "result.json")
        if not isinstance(result, dict):
            raise RunError(f"{self.path / 'result.json'}: not a run's result (no object)")
        return result

    def number(self, key: str) -> float:
        """A finite number of ``result.json`` (its ``fitness``, say)."""
        value = (self.result or {}).get(key)
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not abs(value) < 1e300  # a JSON integer too large for a float, NaN
        ):
            raise RunError(f"{self.path / 'result.json'}: holds no {key} (a finite number)")
        return float(value)

    @functools.cached_property
    def algorithm(self) -> Algorithm:
        """The run's algorithm, as its config makes it."""
        from gaitjax.algorithms import make_algorithm

        try:
            return make_algorithm(self.config)
        except ValueError as error:  # a primitive's frozen legs, edited unreadable
            raise RunError(f"{self.path / rundir.CONFIG}: {error}") from None

    @functools.cached_property
    def gait(self) -> Any:
        """The best gait at full precision (``best_genome.npz``), else None."""
        if not self.has(rundir.GENOME_FILE):
            return None
        from gaitjax.evolution.engine import gait_template
        from gaitjax.runs.genome import load_genome

        template = gait_template(self.algorithm)
        return self._read(load_genome, rundir.GENOME_FILE, template)

    @functools.cached_property
    def controls(self) -> np.ndarray | None:
        """The best gait's joint targets, (steps, joints) finite radians, else None."""
        from gaitjax.config import robot_spec

        if not self.has("best_controls.npy"):
            return None
        joints = robot_spec(self.config).layout.joints
        return self._read(rundir.read_steps, "best_controls.npy", joints, finite=True)

    @functools.cached_property
    def trajectory(self) -> np.ndarray | None:
        """The best gait's tracked positions, (steps, 3) metres, else None."""
        if not self.has("best_trajectory.npy"):
            return None
        return self._read(rundir.read_steps, "best_trajectory.npy", COORDINATES)

    @functools.cached_property
    def model_file(self) -> Path:
        """The model file the run names, checked to be the one it was made with.

        Raises:
            RunError: it is missing, or its bytes changed since the run (sha256).
        """
        from gaitjax.robot.model import model_path, model_sha256

        replay = self.record.get("replay")
        named = replay.get("model_file") if isinstance(replay, dict) else None
        recorded = replay.get("model_sha256") if isinstance(replay, dict) else None
        if not isinstance(named, str) or not named or not isinstance(recorded, str):
            raise RunError(
                f"{self.path / rundir.CONFIG}: records no model file and sha256 to check "
                "the model by"
            )
        path = model_path(named)
        if not path.is_file():
            raise RunError(f"{self.path}: its model {named} is not found")
        now = model_sha256(path)
        if now != recorded:
            raise RunError(
                f"{self.path}: the model file {path} (or a file it includes) changed since "
                "the run (sha256 "
                f"{recorded[:12]}... then, {now[:12]}... now); restore the file the run "
                "was made with to replay or resume it"
            )
        self._check_spec(replay)
        return path

    def _check_spec(self, replay: dict) -> None:
        """The robot spec the run records (runs before specs have none: the crab's)
        must be the one it was made with: another leg order is another robot."""
        from gaitjax.config import robot_spec

        recorded = replay.get("robot_sha256")
        if recorded is None:
            return
        try:
            now = robot_spec(self.config).sha256
        except ValueError as error:
            raise RunError(f"{self.path}: {error}") from None
        if now != recorded:
            raise RunError(
                f"{self.path}: the robot spec {self.config.simulation.robot} changed since "
                f"the run (sha256 {str(recorded)[:12]}... then, {now[:12]}... now); restore "
                "the spec the run was made with to replay or resume it"
            )

    @functools.cached_property
    def robot(self) -> Robot:
        """The run's robot (``gaitjax.config.robot_of``), its model checked first."""
        from gaitjax.config import robot_of

        self.model_file  # noqa: B018 (the check)
        try:
            robot = robot_of(self.config)
        except (FileNotFoundError, ValueError) as error:
            raise RunError(f"{self.path}: {error}") from None
        self._check_recipe(robot)
        return robot

    def _check_recipe(self, robot: Robot) -> None:
        """``config.json``'s ``replay`` section, the recipe for re-simulating the run in
        plain MuJoCo, must say what gaitjax simulates: an edited timestep or sensor
        would send a reader of the recipe to another simulation than the run's."""
        replay = self.record["replay"]
        simulated = {
            "timestep": robot.timestep,
            "substeps": robot.substeps,
            "control_hz": self.config.fitness.control_hz,
            "block_edge_m": self.config.fitness.block_edge,
            "tracked_site": robot.spec.tracked_site,
            "position_sensor": robot.spec.position_sensor,
        }
        for key, value in simulated.items():
            if key not in replay or replay[key] != value or type(replay[key]) is bool:
                raise RunError(
                    f"{self.path / rundir.CONFIG}: replay.{key} is {replay.get(key)!r}, where "
                    f"the run's robot and settings give {value!r}; it was edited: restore it"
                )

    def read_all(self) -> RunDir:
        """Reads every file the run holds now, so that a damaged one is refused here."""
        for name in ("config", "history", "result", "gait", "controls", "trajectory"):
            getattr(self, name)
        return self

    def _read(self, reader, name: str, *args, **kwargs):
        """``reader(path/name, ...)``, its refusals one ``RunError`` line naming the file."""
        try:
            return reader(self.path / name, *args, **kwargs)
        except RunError:
            raise
        except OSError as error:
            raise RunError(f"cannot read {self.path / name}: {error.strerror}") from None
        except (ValueError, GaitjaxError) as error:  # damaged, too long, not UTF-8
            text = str(error)
            raise RunError(
                text if str(self.path) in text else f"{self.path / name}: {text}"
            ) from None
