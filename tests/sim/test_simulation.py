"""Both backends: the robot lies still, stands, walks the sanity gait, and they agree."""

from __future__ import annotations

import numpy as np
import pytest

from tests.shared import BACKENDS, REFERENCE

LYING, STANDING, SANITY = (REFERENCE.index(n) for n in ("lying", "standing", "sanity"))

#: Tracked positions of the two backends agree within this many block edges over the
#: reference batch.  Measured here on the MX-64 robot: 0.0001 lying, 0.0004 standing,
#: 0.07 walking the sanity gait 24.9 block edges (MJX runs in float32, native MuJoCo in
#: float64, and contacts amplify the difference).
BACKEND_TOLERANCE = 0.5


@pytest.mark.parametrize("backend", BACKENDS)
def test_zero_targets_lie_still_for_12_seconds(backend, reference_rollouts, robot):
    position, diverged = reference_rollouts[backend]
    assert position.shape[1] * robot.control_dt == pytest.approx(12.0)
    assert not diverged[LYING]
    moved = np.abs(position[LYING] - position[LYING, 0]).max() / 0.1
    assert moved < 0.02  # block edges
    assert position[LYING, :, 2].max() < 0.06  # lying: block centres at 0.05 m


@pytest.mark.parametrize("backend", BACKENDS)
def test_standing_pose_lifts_the_central_block(backend, reference_rollouts, fitness_config):
    position, diverged = reference_rollouts[backend]
    assert not diverged[STANDING]
    walking = position[STANDING, fitness_config.startup_steps :, 2] / fitness_config.block_edge
    assert walking.min() > fitness_config.min_height


@pytest.mark.parametrize("backend", BACKENDS)
def test_sanity_gait_walks_north(backend, reference_rollouts, fitness_config):
    position, diverged = reference_rollouts[backend]
    assert not diverged[SANITY]
    start = position[SANITY, fitness_config.startup_steps, :2] / fitness_config.block_edge
    end = position[SANITY, -1, :2] / fitness_config.block_edge
    assert end[1] - start[1] >= 1.0  # at least one block edge north in 10 s
    walking = position[SANITY, fitness_config.startup_steps :, 2] / fitness_config.block_edge
    assert walking.min() > fitness_config.min_height


def test_backends_agree(reference_rollouts):
    native, _ = reference_rollouts["native"]
    mjx, _ = reference_rollouts["mjx"]
    difference = np.abs(native - mjx).max() / 0.1
    assert difference < BACKEND_TOLERANCE


def test_native_results_do_not_depend_on_threads_or_chunks(robot, reference_targets):
    from gaitjax.sim.native import NativeSimulator

    one = NativeSimulator(robot, max_speed=20.0, nthread=1, chunk=0)
    chunked = NativeSimulator(robot, max_speed=20.0, nthread=2, chunk=2)
    short = reference_targets[:, :200]
    np.testing.assert_array_equal(one.rollout(short).position, chunked.rollout(short).position)
