"""Terrains (gaitjax.robot.terrain): their geometry against MuJoCo's own ray casts, the
physics' stability on each, heights above the ground in the fitness, and a run on
stairs end to end with its replay."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import subprocess
import sys

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from gaitjax.analysis.replay import replay_run
from gaitjax.cli.run import main
from gaitjax.robot.fitness import FitnessConfig, evaluate_fitness
from gaitjax.robot.model import BLOCK_EDGE, load_robot
from gaitjax.robot.sanity import sanity_gait
from gaitjax.robot.terrain import ground_height, parse_terrain
from gaitjax.sim.common import SimulationConfig
from gaitjax.sim.native import NativeSimulator
from tests.shared import ROOT

TERRAINS = ["slope:5", "slope:10", "slope:-5", "slope:-10",
            "stairs:0.2", "stairs:0.5", "stairs:-0.2", "stairs:-0.5"]  # fmt: skip


@pytest.fixture(scope="module")
def walks():
    """The sanity gait's 12 s walk and the lying robot, on flat ground and on every
    terrain: positions in block edges and divergence flags."""
    c = FitnessConfig()
    times = np.arange(c.total_steps) / c.control_hz
    targets = np.stack([np.zeros((c.total_steps, 12)), sanity_gait(times)])
    out = {}
    for name in ["flat", *TERRAINS]:
        sim = NativeSimulator(load_robot(terrain=name), max_speed=20.0, nthread=2, chunk=0)
        try:
            rollout = sim.rollout(targets)
        finally:
            sim.close()
        out[name] = (np.asarray(rollout.position) / BLOCK_EDGE, np.asarray(rollout.diverged))
    return out


@pytest.mark.parametrize("name", TERRAINS)
def test_the_ground_height_is_the_surface_mujoco_sees(name):
    robot = load_robot(terrain=name)
    data = mujoco.MjData(robot.model)
    mujoco.mj_forward(robot.model, data)
    # Off the robot (20 block edges to its side), and never on a box's edge.
    for y in np.linspace(-29.9, 79.9, 311):
        geom = np.array([-1], np.int32)
        start = np.array([2.0, y * BLOCK_EDGE, 10.0])
        distance = mujoco.mj_ray(
            robot.model, data, start, np.array([0.0, 0.0, -1.0]), None, 1, -1, geom
        )
        surface = (10.0 - distance) / BLOCK_EDGE
        assert float(ground_height(jnp.float32(y), name)) == pytest.approx(surface, abs=1e-5), y


@pytest.mark.parametrize("name", TERRAINS)
def test_the_physics_stays_stable_on_every_terrain(walks, name):
    position, diverged = walks[name]
    assert not diverged.any()
    # Lying still, the robot stays on the flat start, whatever lies ahead.
    np.testing.assert_allclose(position[0, -1], walks["flat"][0][0, -1], atol=1e-6)
    # Walking, its torso stays above the ground beneath it.
    above = position[1, :, 2] - np.asarray(ground_height(jnp.asarray(position[1, :, 1]), name))
    assert above.min() > 0.4


def test_climbing_is_slower_and_descending_faster_than_the_flat(walks):
    north = {name: walks[name][0][1, -1, 1] for name in walks}
    assert north["slope:10"] < north["slope:5"] < north["flat"] < north["slope:-5"]
    assert north["slope:-5"] < north["slope:-10"]
    assert north["stairs:0.5"] < north["flat"]


def test_terrains_keep_mujoco_contacts_few_enough_for_mjx():
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        from mujoco import mjx

    def slots(name: str) -> int:
        data = mjx.make_data(mjx.put_model(load_robot(terrain=name).model))
        return int(data._impl.contact.dist.shape[0])

    flat = slots("flat")
    # One box adds one robot-box pair per robot geom: at most 7 boxes beyond the floor.
    assert all(slots(name) <= 8 * flat for name in ("slope:-10", "stairs:-0.5"))


def test_heights_in_the_fitness_are_above_the_ground():
    c = FitnessConfig(startup_seconds=1.0, walking_seconds=1.0)
    position = np.zeros((1, c.total_steps, 3), np.float32)
    position[..., 1] = np.linspace(0, 3.0, c.total_steps)  # 30 block edges north
    ground = np.asarray(ground_height(jnp.asarray(position[..., 1] / BLOCK_EDGE), "slope:-10"))
    position[..., 2] = (ground + 1.5) * BLOCK_EDGE  # 1.5 above the slope going down
    args = (jnp.asarray(position), jnp.zeros(1, bool), c)
    above = evaluate_fitness(*args, ground=jnp.asarray(ground * BLOCK_EDGE, jnp.float32))
    assert float(above.penalty[0]) == 0
    # Measured from the flat start's height, the same walk would be all penalty.
    assert float(evaluate_fitness(*args).penalty[0]) > 0


BAD = ["hill", "slope:0", "slope:45", "stairs:2", "stairs:", "slope:1e3", "flat:1", " slope:5",
       "flat\n", "slope:\u0665", "stairs:\uff10.\uff15"]  # fmt: skip


@pytest.mark.parametrize("bad", BAD)
def test_bad_terrains_are_refused(bad):
    with pytest.raises(ValueError, match="terrain"):
        parse_terrain(bad)
    with pytest.raises(ValueError, match="terrain"):
        SimulationConfig(terrain=bad)


def test_a_terrain_has_one_spelling_and_lies_on_the_papers_task_only():
    assert SimulationConfig(terrain="slope:+05").terrain == "slope:5"
    from gaitjax import config as cfg

    with pytest.raises(cfg.ConfigError, match="lies to the north"):
        cfg.override(
            cfg.default_config(), {"simulation.terrain": "slope:5", "fitness.task": "backward"}
        )


def test_the_flat_terrain_is_the_model_file_itself():
    path = load_robot().model_file
    assert load_robot(terrain="flat").model.ngeom == mujoco.MjModel.from_xml_path(str(path)).ngeom


def test_a_run_on_stairs_replays_on_its_stairs(tmp_path):
    run = tmp_path / "stairs"
    argv = ["--algo", "sine_coevolution", "--scale", "smoke", "--backend", "native",
            "--set", "simulation.terrain=stairs:0.2", "--out", str(run), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    record = json.loads((run / "config.json").read_text())
    assert record["config"]["simulation"]["terrain"] == "stairs:0.2"
    result = json.loads((run / "result.json").read_text())
    assert replay_run(run).fitness == result["fitness"]
    # The transfer table takes the paper's task on the flat only: this run is skipped.
    script = [sys.executable, "experiments/terrain_transfer.py", str(tmp_path)]
    done = subprocess.run([*script, "--out", str(tmp_path / "t")], cwd=ROOT,
                          capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 2 and "no finished runs of the paper's task" in done.stderr
    flat = tmp_path / "flat"
    assert main([*argv[:6], "--out", str(flat), "--quiet"]) == 0
    done = subprocess.run([*script, "--out", str(tmp_path / "t")], cwd=ROOT,
                          capture_output=True, text=True, check=True)  # fmt: skip
    assert "skipped 1 runs" in done.stderr
    rows = list(csv.DictReader((tmp_path / "t" / "transfer.csv").read_text().splitlines()))
    assert len(rows) == 9 and {r["run"] for r in rows} == {str(flat)}
    flat_row = next(r for r in rows if r["terrain"] == "flat")
    assert float(flat_row["fitness"]) == float(flat_row["recorded"])
