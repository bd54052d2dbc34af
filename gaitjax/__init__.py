"""gaitjax: co-evolution of walking gaits for legged robots, vectorised in JAX.

Reproduces and extends Černý & Kubalík, *Analysis of Co-evolutionary Approach for
Robotic Gait Generation*: a GP module evolves one leg's motion (a tree per joint, each
a function of time), a GA module evolves how that motion is deployed to the legs, and
the two co-evolve; on the paper's crab-like quadruped, a hexapod, or a robot of one's
own declared in a spec (``gaitjax.robot.spec``).  Whole populations are simulated at once in
MuJoCo, through MJX or through MuJoCo's own C engine.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: The public API: name -> the module that defines it.  Imported on first use, so
#: that ``import gaitjax`` stays quick and starts no JAX (the command line sets up
#: XLA's logging before JAX starts).
_EXPORTS = {
    # A robot and its physics.
    "load_robot": "gaitjax.robot.model",
    "Robot": "gaitjax.robot.model",
    "load_spec": "gaitjax.robot.spec",
    "RobotSpec": "gaitjax.robot.spec",
    "make_simulator": "gaitjax.sim",
    "SimulationConfig": "gaitjax.sim",
    # Settings.
    "Config": "gaitjax.config",
    "default_config": "gaitjax.config",
    "override": "gaitjax.config",
    # Errors: every refusal of bad input is a GaitjaxError, one line for the user.
    "GaitjaxError": "gaitjax.errors",
    "UsageError": "gaitjax.errors",
    "ConfigError": "gaitjax.errors",
    "RunError": "gaitjax.errors",
    "ALGORITHMS": "gaitjax.evolution.registry",
    # Evolution: a whole run, or the pieces of one.
    "run_experiment": "gaitjax.runs.loop",
    "Progress": "gaitjax.runs.loop",
    "RunResult": "gaitjax.runs.loop",
    "make_algorithm": "gaitjax.algorithms",
    "make_builder": "gaitjax.algorithms",
    "Engine": "gaitjax.evolution.engine",
    # One gait, one run directory.
    "evaluate_gait": "gaitjax.api",
    "Score": "gaitjax.api",
    "read_run": "gaitjax.api",
    "RunDir": "gaitjax.runs.reader",
    "FitnessConfig": "gaitjax.robot.fitness",
    "evaluate_fitness": "gaitjax.robot.fitness",
    # Beyond the paper (its section 6): tasks and terrains are settings
    # (fitness.task, simulation.terrain, fitness.staged_seconds); these two build on runs.
    "primitive_config": "gaitjax.analysis.motion_primitives",
    "follow_waypoints": "gaitjax.analysis.navigate",
}

#: Literal, so that linters and type checkers read it; a test checks it is ``_EXPORTS``.
__all__ = [
    "ALGORITHMS",
    "Config",
    "ConfigError",
    "Engine",
    "FitnessConfig",
    "GaitjaxError",
    "Progress",
    "Robot",
    "RobotSpec",
    "RunDir",
    "RunError",
    "RunResult",
    "Score",
    "SimulationConfig",
    "UsageError",
    "default_config",
    "evaluate_fitness",
    "evaluate_gait",
    "follow_waypoints",
    "load_robot",
    "load_spec",
    "make_algorithm",
    "make_builder",
    "make_simulator",
    "override",
    "primitive_config",
    "read_run",
    "run_experiment",
]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value  # once imported, a plain attribute
        return value
    raise AttributeError(f"module 'gaitjax' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


if TYPE_CHECKING:  # what type checkers and IDEs see
    from gaitjax.algorithms import make_algorithm, make_builder
    from gaitjax.analysis.motion_primitives import primitive_config
    from gaitjax.analysis.navigate import follow_waypoints
    from gaitjax.api import Score, evaluate_gait, read_run
    from gaitjax.config import Config, default_config, override
    from gaitjax.errors import ConfigError, GaitjaxError, RunError, UsageError
    from gaitjax.evolution.engine import Engine
    from gaitjax.evolution.registry import ALGORITHMS
    from gaitjax.robot.fitness import FitnessConfig, evaluate_fitness
    from gaitjax.robot.model import Robot, load_robot
    from gaitjax.robot.spec import RobotSpec, load_spec
    from gaitjax.runs.loop import Progress, RunResult, run_experiment
    from gaitjax.runs.reader import RunDir
    from gaitjax.sim import SimulationConfig, make_simulator
