"""Tasks (gaitjax.robot.tasks): every task's term on synthetic trajectories, the orientation
sensor that turning tasks read, and a turning task end to end with its replay."""

from __future__ import annotations

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.analysis.replay import replay_run
from gaitjax.cli.run import main
from gaitjax.robot.fitness import FitnessConfig, evaluate_fitness
from gaitjax.robot.model import load_robot
from gaitjax.robot.tasks import TASKS, TURNS, needs_yaw, task_target, yaw_of_quaternion
from gaitjax.sim.native import NativeSimulator

EDGE = FitnessConfig().block_edge


def config(**changes) -> FitnessConfig:
    # Short walks: 1 s of start-up, 2 s of walking at 125 Hz.
    return FitnessConfig(startup_seconds=1.0, walking_seconds=2.0, **changes)


def straight_walk(c: FitnessConfig, end_xy, height=1.5) -> np.ndarray:
    """(1, steps, 3) metres: from the origin to ``end_xy`` block edges, body raised."""
    t = np.linspace(0, 1, c.total_steps)[None, :, None]
    xy = t * np.asarray(end_xy, float)[None, None, :]
    z = np.full_like(t, height)
    return (np.concatenate([xy, z], axis=-1) * c.block_edge).astype(np.float32)


def score(c, position, yaw=None):
    fitness = evaluate_fitness(
        jnp.asarray(position),
        jnp.zeros(position.shape[0], bool),
        c,
        None if yaw is None else jnp.asarray(yaw, jnp.float32),
    )
    return float(fitness.total[0]), float(fitness.distance[0])


@pytest.mark.parametrize(
    "task, heading",
    [
        ("reach", (0, 1)),
        ("backward", (0, -1)),
        ("sideways_left", (-1, 0)),
        ("sideways_right", (1, 0)),
    ],
)
def test_a_heading_task_is_won_by_walking_its_way_and_lost_by_walking_north(task, heading):
    c = config(task=task)
    reach = c.target[1]  # the default target is due north
    end = (heading[0] * reach, heading[1] * reach)
    assert task_target(task, c.target) == pytest.approx(end)
    assert score(c, straight_walk(c, end))[1] == pytest.approx(0, abs=1e-3)
    # Walking north, the paper's way, misses every other heading by the target's offset.
    north = score(c, straight_walk(c, (0, reach)))[1]
    expected = math.dist((0, reach), end)
    assert north == pytest.approx(expected, rel=1e-5)


def test_reach_is_the_papers_arithmetic_bit_for_bit():
    c = config()
    rng = np.random.default_rng(0)
    position = rng.normal(0, 0.5, (5, c.total_steps, 3)).astype(np.float32)
    fitness = evaluate_fitness(jnp.asarray(position), jnp.zeros(5, bool), c)
    final = jnp.asarray(position)[:, -1, :2] / c.block_edge
    paper = jnp.minimum(jnp.linalg.norm(final - jnp.asarray(c.target), axis=-1), c.distance_cap)
    np.testing.assert_array_equal(np.asarray(fitness.distance), np.asarray(paper))


def yaw_ramp(c: FitnessConfig, degrees: float) -> np.ndarray:
    """(1, steps) yaw that turns by ``degrees`` over the walking period, wrapped."""
    walk = np.concatenate(
        [np.zeros(c.startup_steps), np.linspace(0, math.radians(degrees), c.walking_steps)]
    )
    return np.angle(np.exp(1j * walk))[None]


@pytest.mark.parametrize("task", sorted(TURNS))
@pytest.mark.parametrize("degrees", [90.0, 270.0])
def test_a_turning_task_scores_the_angle_turned_through_whole_turns(task, degrees):
    c = config(task=task, turn_degrees=degrees)
    still = straight_walk(c, (0, 0))
    sign = TURNS[task]
    # The right turn, even past half a revolution (the yaw wraps at pi): a zero term.
    assert score(c, still, yaw_ramp(c, sign * degrees))[1] == pytest.approx(0, abs=1e-3)
    # The wrong way: twice the angle missed; standing still: the angle itself.
    wrong = score(c, still, yaw_ramp(c, -sign * degrees))[1]
    assert wrong == pytest.approx(c.yaw_scale * 2 * math.radians(degrees), rel=1e-4)
    none = score(c, still, yaw_ramp(c, 0.0))[1]
    assert none == pytest.approx(c.yaw_scale * math.radians(degrees), rel=1e-4)


def test_a_turn_with_drift_pays_for_the_drift_and_the_posture_penalty_still_counts():
    c = config(task="turn_left")
    yaw = yaw_ramp(c, 90.0)
    drifting = straight_walk(c, (3, 4))
    assert score(c, drifting, yaw)[1] == pytest.approx(
        5 * (c.walking_steps - 1) / (c.total_steps - 1), rel=1e-4
    )
    lying = straight_walk(c, (0, 0), height=0.5)
    total, distance = score(c, lying, yaw)
    assert total == pytest.approx(distance + c.penalty * c.walking_steps, rel=1e-6)


def test_a_turning_task_without_a_recorded_yaw_is_refused_with_a_reason():
    c = config(task="turn_right")
    with pytest.raises(ValueError, match="yaw"):
        score(c, straight_walk(c, (0, 0)))


def test_a_diverged_yaw_gets_the_worst_fitness():
    c = config(task="turn_left")
    yaw = yaw_ramp(c, 90.0)
    yaw[0, 10] = np.nan
    assert score(c, straight_walk(c, (0, 0)), yaw)[0] == c.worst_fitness


@pytest.mark.parametrize(
    "bad",
    [{"task": "moonwalk"}, {"turn_degrees": 0.0}, {"turn_degrees": 1000.0}, {"yaw_scale": -1.0}],
)
def test_bad_task_settings_are_refused(bad):
    with pytest.raises(ValueError):
        config(**bad)


def test_quaternions_give_their_yaw():
    for degrees in (-170.0, -90.0, 0.0, 45.0, 179.0):
        half = math.radians(degrees) / 2
        q = jnp.asarray([math.cos(half), 0.0, 0.0, math.sin(half)])
        assert float(yaw_of_quaternion(q)) == pytest.approx(math.radians(degrees), abs=1e-6)


def test_the_orientation_sensor_changes_no_physics(reference_targets, reference_rollouts):
    """The paper's task runs its model untouched; the turning tasks add a sensor, and
    the physics of both is the same, bit for bit."""
    plain = load_robot()
    turning = cfg.robot_of(cfg.override(cfg.default_config(), {"fitness.task": "turn_left"}))
    assert turning.model.nsensordata == plain.model.nsensordata + 4
    assert cfg.robot_of(cfg.default_config()).model.nsensordata == plain.model.nsensordata
    sim = NativeSimulator(turning, max_speed=20.0, nthread=2, chunk=0)
    try:
        rollout = sim.rollout(reference_targets)
    finally:
        sim.close()
    np.testing.assert_array_equal(np.asarray(rollout.position), reference_rollouts["native"][0])
    yaw = np.asarray(rollout.yaw)
    assert yaw.shape == reference_targets.shape[:2] and np.all(np.abs(yaw) <= math.pi)
    assert abs(yaw[0, -1]) < 0.1  # lying still it keeps its heading


def test_every_task_is_named_in_the_config_help():
    help_text = {k.key: k.meaning for k in cfg.key_help()}["fitness.task"]
    assert all(task in help_text for task in TASKS)
    assert [t for t in TASKS if needs_yaw(t)] == sorted(TURNS)


def test_a_turning_task_runs_resumes_its_settings_and_replays(tmp_path, capsys):
    run = tmp_path / "turn"
    argv = [
        "--algo",
        "sine_coevolution",
        "--scale",
        "smoke",
        "--backend",
        "native",
        "--set",
        "fitness.task=turn_right",
        "--out",
        str(run),
        "--quiet",
    ]
    assert main(argv) == 0
    record = json.loads((run / "config.json").read_text())
    assert record["config"]["fitness"]["task"] == "turn_right"
    result = json.loads((run / "result.json").read_text())
    assert np.isfinite(result["fitness"])
    replayed = replay_run(run)
    assert replayed.fitness == result["fitness"]
    # The task is part of what the run is: resuming under another is refused.
    capsys.readouterr()
    assert main(["--resume", str(run), "--set", "fitness.task=turn_left", "--quiet"]) == 2
    assert "fitness.task" in capsys.readouterr().err
