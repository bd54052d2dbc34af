"""Shared, session-scoped fixtures: the robot, both simulators and one reference batch.

MJX compiles once per batch shape (about 15 s here), so every test that simulates on
MJX uses the one reference batch below and its results are computed once.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np
import pytest

from gaitjax.robot.fitness import FitnessConfig
from gaitjax.robot.model import load_robot
from gaitjax.robot.sanity import sanity_gait, standing_pose
from gaitjax.runs import compile_cache
from gaitjax.sim.common import SimulationConfig

# The commands' compilation cache (gaitjax.runs.compile_cache) goes to a folder of this test
# session, not the user's: set before any test starts a command, inherited by
# subprocesses, so a session's runs of one shape compile it once.
os.environ.setdefault("GAITJAX_COMPILE_CACHE", tempfile.mkdtemp(prefix="gaitjax-test-jit-"))

# The same cache serves this process too, from the first test on: engines of one shape
# built by different tests (the simulation cache on, off and tiny, say) compile it once.
# A loaded program is the very executable compiled, so no result changes.
compile_cache.enable(compile_cache.directory(), "tests")


@pytest.fixture(scope="session")
def robot():
    return load_robot()


@pytest.fixture(scope="session")
def fitness_config():
    return FitnessConfig()


@pytest.fixture(scope="session")
def simulators(robot):
    from gaitjax.sim.mjx import MjxSimulator
    from gaitjax.sim.native import NativeSimulator

    config = SimulationConfig()
    sims = {
        "native": NativeSimulator(robot, max_speed=config.max_speed, nthread=2, chunk=0),
        "mjx": MjxSimulator(robot, max_speed=config.max_speed),
    }
    yield sims
    sims["native"].close()


@pytest.fixture(scope="session")
def reference_targets(fitness_config):
    steps = fitness_config.total_steps
    times = np.arange(steps) / fitness_config.control_hz
    return np.stack(
        [np.zeros((steps, 12)), np.tile(standing_pose(), (steps, 1)), sanity_gait(times)]
    )


@pytest.fixture(scope="session")
def reference_rollouts(simulators, reference_targets):
    """Each backend's ``Rollout`` of the reference batch, as numpy arrays."""
    out = {}
    for name, sim in simulators.items():
        rollout = sim.rollout(reference_targets)
        out[name] = (np.asarray(rollout.position), np.asarray(rollout.diverged))
    return out


@pytest.fixture(scope="session")
def stop_after():
    """``stop_after(n)``: a run callback that stops the run after n steps of this call."""

    def make(n: int):
        seen = []

        def callback(progress) -> bool:
            seen.append(progress.step)
            return len(seen) >= n

        return callback

    return make
