"""Every committed run replays in plain MuJoCo, from its own directory, to its fitness.

The committed results under ``experiments/results/`` must be what the committed code
and model compute: each run names its model, whose bytes must be today's model, and
its best controls must simulate to the fitness in its ``result.json``.  No best gait
may drive a hinge beyond what the servo's torque-speed line allows.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import rollout

from gaitjax.robot.fitness import FitnessConfig, evaluate_fitness
from gaitjax.robot.model import (
    ORIENTATION_SENSOR,
    initial_state,
    load_robot,
    model_path,
    model_sha256,
)
from gaitjax.robot.tasks import needs_yaw, yaw_of_quaternion
from gaitjax.robot.terrain import ground_height
from tests.shared import ROOT

RESULTS = ROOT / "experiments" / "results"
NO_LOAD_SPEED = 63 * 2 * np.pi / 60  # rad/s, Dynamixel MX-64 datasheet at 12 V
RUNS = sorted(p.parent for p in RESULTS.rglob("result.json"))
NAVIGATIONS = sorted(RESULTS.rglob("navigate.json"))


def test_committed_results_exist():
    assert RUNS, f"no committed runs under {RESULTS}"


@pytest.mark.parametrize("run", RUNS, ids=[str(r.relative_to(RESULTS)) for r in RUNS])
def test_a_committed_run_replays_to_its_fitness(run):
    record = json.loads((run / "config.json").read_text())
    result = json.loads((run / "result.json").read_text())
    replay = record["replay"]
    path = model_path(replay["model_file"])
    assert not Path(replay["model_file"]).is_absolute()  # no machine's paths
    assert replay["model_sha256"] == model_sha256(path), "run made on another model"
    assert record["code"]["commit"] and record["code"]["dirty"] is False
    fitness_settings = record["config"]["fitness"]
    task = fitness_settings.get("task", "reach")
    terrain = record["config"]["simulation"].get("terrain", "flat")
    # The model file itself; a turning task adds its orientation sensor and a terrain
    # its boxes, as the run's loader did (gaitjax.robot.model.load_robot).
    robot = record["config"]["simulation"].get("robot", "crab")  # older runs: the crab's
    loaded = load_robot(path, orientation=needs_yaw(task), terrain=terrain, robot=robot)
    model = loaded.model
    controls = np.load(run / "best_controls.npy")
    sub = replay["substeps"]
    states, sensors = rollout.rollout(
        model,
        mujoco.MjData(model),
        initial_state(model)[None],
        control=np.repeat(controls, sub, axis=0)[None],
    )
    adr = model.sensor(replay["position_sensor"]).adr[0]
    position = sensors[0, sub - 1 :: sub, adr : adr + 3]
    np.testing.assert_allclose(position, np.load(run / "best_trajectory.npy"), atol=1e-6)
    settings = dict(fitness_settings)
    settings["target"] = tuple(settings["target"])
    yaw = ground = None
    if needs_yaw(task):
        adr = model.sensor(ORIENTATION_SENSOR).adr[0]
        yaw = yaw_of_quaternion(jnp.asarray(sensors[0, sub - 1 :: sub, adr : adr + 4]))[None]
    position = position.astype(np.float32)
    if terrain != "flat":
        edge = np.float32(loaded.spec.block_edge)
        ground = ground_height(jnp.asarray(position[:, 1]) / edge, terrain)[None] * edge
    fitness = evaluate_fitness(
        position[None], np.zeros(1, bool), FitnessConfig(**settings), yaw=yaw, ground=ground
    )
    assert float(fitness.total[0]) == pytest.approx(result["fitness"], abs=1e-4)

    # The servo's torque-speed line (force range over back-EMF damping) ends at the
    # MX-64's no-load speed from its datasheet.  A hinge may still move faster when
    # the load overhauls the motor (the 8.5 kg robot falling onto a leg, the body
    # turning over a planted foot: measured up to 1.5 times the no-load speed); the
    # servo must then brake, never drive.
    qpos = states[0, :, 1 + 7 : 1 + model.nq]
    qvel = states[0, :, 1 + model.nq + 6 : 1 + model.nq + model.nv]
    hinge = model.jnt_dofadr[1:]
    stall = model.actuator_forcerange[:, 1]
    damping = model.dof_damping[hinge]
    np.testing.assert_allclose(stall / damping, NO_LOAD_SPEED, rtol=0.01)
    ctrl = np.repeat(controls, sub, axis=0)
    # State k is after physics step k; step k + 1 applies ctrl k + 1 to it.
    q, w, u = qpos[:-1], qvel[:-1], ctrl[1:]
    servo = np.clip(model.actuator_gainprm[:, 0] * (u - q), -stall, stall) - damping * w
    fast = np.abs(w) > 1.01 * NO_LOAD_SPEED  # the model's line ends within 1 % of it
    assert (servo[fast] * w[fast] <= 0).all()


@pytest.mark.parametrize(
    "record", NAVIGATIONS, ids=[str(r.parent.relative_to(RESULTS)) for r in NAVIGATIONS]
)
def test_a_committed_navigation_replays(record):
    from gaitjax.analysis.navigate import follow_waypoints, replay_arguments

    recorded = json.loads(record.read_text())
    assert recorded["code"]["commit"] and recorded["code"]["dirty"] is False
    # Its paths are relative to its folder: no machine's folders.
    assert not Path(recorded["run"]).is_absolute()
    again = follow_waypoints(**replay_arguments(recorded, record.parent)).record
    assert again["choices"] == recorded["choices"]
    assert again["waypoint_errors"] == recorded["waypoint_errors"]


def test_the_docs_hold_the_beyond_the_paper_tables_the_committed_runs_give():
    import sys

    sys.path.insert(0, str(RESULTS.parent))
    import beyond

    made = beyond.tables(RESULTS, "quick", simulate=False)
    assert beyond.into_page(beyond.PAGE.read_text(), made) == beyond.PAGE.read_text(), (
        f"{beyond.PAGE.name}'s tables are not the committed runs': run python experiments/beyond.py"
    )
    assert (RESULTS / "beyond.md").read_text() == beyond.document("quick", made)


def test_the_readme_holds_table_1_of_the_committed_report():
    import sys

    sys.path.insert(0, str(RESULTS.parent))
    import beyond

    readme = RESULTS.parent.parent / "README.md"
    made = {"table1": beyond.headline(beyond.TABLE1.read_text())}
    assert "| Sine_composite |" in made["table1"]
    text = readme.read_text()
    assert beyond.into_page(text, made, beyond.README_MARKERS) == text, (
        "the README's Table 1 is not the committed report's: run python experiments/beyond.py"
    )


def test_beyond_on_damaged_input_is_one_line_and_status_2(tmp_path):
    import subprocess
    import sys

    page = tmp_path / "beyond.md"
    page.write_text("no markers\n")
    script = RESULTS.parent / "beyond.py"
    base = [sys.executable, str(script), "--no-simulate", "--page", str(page)]
    for results in (tmp_path / "none", tmp_path):  # missing; no terrain/transfer.csv
        done = subprocess.run(
            [*base, "--results", str(results), "--out", str(tmp_path / "b.md")],
            capture_output=True,
            text=True,
        )
        assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
        assert "Traceback" not in done.stderr
    assert page.read_text() == "no markers\n" and not (tmp_path / "b.md").exists()


def test_beyond_refuses_a_navigation_whose_errors_are_not_numbers(tmp_path, monkeypatch):
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("beyond", RESULTS.parent / "beyond.py")
    beyond = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "beyond", beyond)  # its dataclasses look it up there
    spec.loader.exec_module(beyond)
    (tmp_path / "run").mkdir()
    config = {"config": {"scale": "quick", "seed": 0, "algo": "gp_coevolution"}}
    (tmp_path / "run" / "config.json").write_text(json.dumps(config))
    record = {"run": "../run", "waypoints": [[0, 20]], "waypoint_errors": [1.0]}
    record |= {"choices": ["forward"], "seconds": 10, "mean_error": 1.0, "worst_error": 1.0}
    (tmp_path / "nav").mkdir()
    (tmp_path / "nav" / "navigate.json").write_text(json.dumps(record))
    assert "| 1.00 | 1.00 |" in beyond.navigation_table(tmp_path, "quick")
    for key, value in [("mean_error", float("nan")), ("worst_error", float("inf"))]:
        (tmp_path / "nav" / "navigate.json").write_text(json.dumps(record | {key: value}))
        with pytest.raises(ValueError, match="finite numbers"):
            beyond.navigation_table(tmp_path, "quick")


def test_the_committed_table_1_tests_are_what_the_committed_runs_give():
    # The report's statistics, regenerated from the runs as the provenance page's report command
    # makes them; the reality gaps (a minute of simulation) stay with the full report.
    from gaitjax.report.groups import load_experiment
    from gaitjax.report.stats import (
        MANN_WHITNEY_COLUMNS,
        equal_budget,
        mann_whitney,
        population,
        variants,
    )
    from gaitjax.report.tables import csv_text

    folder = RESULTS / "near_target" / "quick"
    runs = load_experiment(folder).runs
    readings = ("raw_time", "link_unconditionally")
    others = {name: load_experiment(RESULTS / name / "quick").runs for name in readings}
    made = {
        "mannwhitney.csv": csv_text(mann_whitney(runs), MANN_WHITNEY_COLUMNS),
        "equal_budget.csv": csv_text(equal_budget(runs)),
        "population.csv": csv_text(population(runs)),
        "variants.csv": csv_text(variants(runs, others)),
    }
    for name, text in made.items():
        rerun = "rerun the report command of docs/results/provenance.md"
        assert (folder / name).read_text() == text, f"{name}: {rerun}"
