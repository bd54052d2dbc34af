"""The experiment command end to end at smoke scale: every algorithm on both backends,
resume after an interruption, and replay of the best gait in plain MuJoCo."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
import tarfile

import mujoco
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS
from gaitjax.analysis.replay import replay_run
from gaitjax.cli.run import main
from gaitjax.robot.fitness import FitnessConfig, evaluate_fitness
from gaitjax.robot.model import model_path, model_sha256
from gaitjax.robot.spec import load_spec, shipped_robots
from gaitjax.runs.genome import run_controls
from gaitjax.runs.loop import run_experiment
from gaitjax.runs.rundir import HISTORY_COLUMNS, read_history
from tests.shared import ROOT

RUN_FILES = (
    "config.json",
    "history.csv",
    "result.json",
    "best_controls.npy",
    "best_trajectory.npy",
    "best_genome.npz",
    "checkpoints",
)


def load_result(run):
    return json.loads((run / "result.json").read_text())


#: Algorithms also run end to end on MJX: one of each family, the paper's algorithm
#: and the best sine one.  Every algorithm's jitted whole step (the path MJX takes) runs
#: on the pure stand-in physics (test_engine, test_distributed), and MJX's physics in a
#: step is the same program for every algorithm, so the other four would each compile
#: some 30 s to test nothing new.  These two take 1 to 2 minutes each on 2 cores (MJX
#: compiles every phase's program): the slow tier.
MJX_END_TO_END = ("gp_coevolution", "sine_composite")


@pytest.mark.parametrize(
    ("robot", "algo", "backend"),
    [(robot, algo, "native") for robot in shipped_robots() for algo in ALGORITHMS]
    + [pytest.param("crab", algo, "mjx", marks=pytest.mark.slow) for algo in MJX_END_TO_END],
)
def test_every_algorithm_runs_at_smoke_scale(robot, algo, backend, tmp_path):
    """On every robot shipped, so that a robot added to ``gaitjax/assets`` is tested."""
    run = tmp_path / "run"
    argv = ["--algo", algo, "--scale", "smoke", "--backend", backend, "--out", str(run)]
    argv += [] if robot == "crab" else ["--set", f"simulation.robot={robot}"]
    assert main([*argv, "--quiet"]) == 0
    for name in RUN_FILES:
        assert (run / name).exists(), name
    result = load_result(run)
    history = read_history(run / "history.csv")
    assert list(history[0]) == list(HISTORY_COLUMNS)
    assert result["simulations"] == int(history[-1]["simulations"]) > 0
    assert result["fitness"] == pytest.approx(float(history[-1]["best"]))
    assert np.isfinite(result["fitness"])
    assert result["extra"] == 0  # no extra fitness terms by default
    assert result["fitness"] == pytest.approx(result["distance"] + result["penalty"], rel=1e-5)
    previous = 0
    for row in history:  # each step's batch beyond its best, where the penalty hides it
        batch, previous = int(row["simulations"]) - previous, int(row["simulations"])
        assert 0 <= int(row["walkers"]) + int(row["diverged"]) <= batch
        assert float(row["batch_best"]) <= float(row["median"])
        assert (row["walkers_mean"] == "") == (row["walkers"] == "0")
        if row["walkers_mean"]:
            assert float(row["batch_best"]) <= float(row["walkers_mean"])
    record = json.loads((run / "config.json").read_text())
    assert record["backend"] == backend
    assert record["config"]["algo"] == algo
    assert set(record["replay"]) >= {"model_file", "substeps", "control_hz", "tracked_site"}
    fitness = record["config"]["fitness"]
    assert set(fitness) >= {"target", "min_height", "penalty", "startup_seconds", "block_edge"}
    controls = np.load(run / "best_controls.npy")
    steps = FitnessConfig(**{**fitness, "target": tuple(fitness["target"])}).total_steps
    assert controls.shape == (steps, load_spec(robot).layout.joints)
    assert np.load(run / "best_trajectory.npy").shape == (steps, 3)
    # The stored genome rebuilds the very controls the run simulated, bit for bit.
    np.testing.assert_array_equal(run_controls(run), controls)
    commit = record["code"]["commit"]
    assert commit is None or (len(commit) == 40 and int(commit, 16) >= 0)
    gait = result["gait"]
    assert ("leg" in gait) == (ALGORITHMS[algo][1] != "none")
    if "leg" in gait:
        assert len(gait["coordination"]["phase"]) == load_spec(robot).layout.legs
    if ALGORITHMS[algo][0] == "gp":
        formulas = gait["leg"] if "leg" in gait else gait["joints"]
        assert all(isinstance(f, str) and f for f in formulas)
    # It replays from its genome on its own backend bit for bit; on MJX that takes the
    # size of the batch that found the best gait, whose arithmetic MJX's depends on.
    replayed = replay_run(run)
    assert (replayed.backend, replayed.bit_for_bit) == (backend, True), replayed.line()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """A native smoke run of GP co-evolution, start to end."""
    run = tmp_path_factory.mktemp("whole") / "run"
    config = cfg.default_config("gp_coevolution", "smoke", seed=7)
    config = cfg.override(config, {"simulation.backend": "native"})
    run_experiment(config, run)
    return config, run


def test_resumed_run_ends_exactly_as_an_uninterrupted_one(uninterrupted, tmp_path, stop_after):
    config, whole = uninterrupted
    run = tmp_path / "run"
    first = run_experiment(config, run, callback=stop_after(3))
    assert (first.finished, first.steps, first.result) == (False, 3, None)
    assert not (run / "result.json").exists()
    assert run_experiment(config, run, resume=True, callback=stop_after(2)).steps == 5
    assert main(["--resume", str(run), "--quiet"]) == 0  # the CLI finishes it
    a, b = load_result(whole), load_result(run)
    for key in ("fitness", "distance", "penalty", "gait", "simulations", "final_xy"):
        assert a[key] == b[key], key
    np.testing.assert_array_equal(
        np.load(whole / "best_controls.npy"), np.load(run / "best_controls.npy")
    )
    rows = read_history(run / "history.csv")
    assert [r["step"] for r in rows] == [str(i) for i in range(1, len(rows) + 1)]
    whole_rows = read_history(whole / "history.csv")
    for column in ("best", "median", "walkers", "walkers_mean"):
        assert [r[column] for r in rows] == [r[column] for r in whole_rows], column


def test_an_extra_fitness_term_is_recorded_and_survives_resume(tmp_path, monkeypatch, stop_after):
    """A user's term, named by module:function, is in config.json and result.json, and
    a resumed run (which reads its settings from config.json) scores with it still."""
    (tmp_path / "user_terms.py").write_text(
        "import jax.numpy as jnp\n"
        "def sideways(position, config):\n"
        "    return jnp.abs(position[:, -1, 0]) / config.block_edge\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = ["--algo", "sine", "--scale", "smoke", "--seed", "2", "--quiet"]
    extra = ["--set", "fitness.extra_terms=user_terms:sideways=3,bounce=1"]
    whole = tmp_path / "whole"
    assert main([*argv, *extra, "--out", str(whole)]) == 0
    record = json.loads((whole / "config.json").read_text())
    # Recorded in one spelling, whatever spaces and number forms were typed.
    assert record["config"]["fitness"]["extra_terms"] == "user_terms:sideways=3.0, bounce=1.0"
    result = load_result(whole)
    assert result["extra"] > 0
    parts = result["distance"] + result["penalty"] + result["extra"]
    assert result["fitness"] == pytest.approx(parts, rel=1e-5)
    final_x = abs(np.load(whole / "best_trajectory.npy")[-1, 0]) / cfg.FitnessConfig().block_edge
    assert result["extra"] >= 3 * final_x * (1 - 1e-5)
    config = cfg.from_dict(record["config"])
    run = tmp_path / "resumed"
    assert not run_experiment(config, run, callback=stop_after(2)).finished
    assert main(["--resume", str(run), "--quiet"]) == 0
    assert load_result(run)["fitness"] == result["fitness"]
    assert load_result(run)["extra"] == result["extra"]


def test_replaying_the_best_controls_in_plain_mujoco_gives_the_fitness(uninterrupted):
    _, run = uninterrupted
    record = json.loads((run / "config.json").read_text())
    replay = record["replay"]
    path = model_path(replay["model_file"])
    assert replay["model_sha256"] == model_sha256(path)
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.opt.timestep == pytest.approx(replay["timestep"])
    data = mujoco.MjData(model)
    sensor = model.sensor(replay["position_sensor"])
    positions = []
    for row in np.load(run / "best_controls.npy"):
        data.ctrl[:] = row
        for _ in range(replay["substeps"]):
            mujoco.mj_step(model, data)
        positions.append(data.sensordata[sensor.adr[0] : sensor.adr[0] + 3].copy())
    positions = np.asarray(positions)
    np.testing.assert_allclose(positions, np.load(run / "best_trajectory.npy"), atol=1e-6)
    fitness_settings = dict(record["config"]["fitness"])
    fitness_settings["target"] = tuple(fitness_settings["target"])
    fitness = evaluate_fitness(
        positions[None].astype(np.float32), np.zeros(1, bool), FitnessConfig(**fitness_settings)
    )
    assert float(fitness.total[0]) == pytest.approx(load_result(run)["fitness"], abs=1e-4)


def _campaign_module():
    path = ROOT / "experiments" / "campaign.py"
    spec = importlib.util.spec_from_file_location("campaign", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["campaign"] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


def test_a_run_moved_by_its_committed_checkpoint_ends_as_an_uninterrupted_one(
    uninterrupted, tmp_path, stop_after
):
    """The campaign's promise (experiments/campaign.py): a run directory as git holds it
    (config, history and ``resume.tar.gz``, no checkpoints) resumes on another machine
    bit for bit, also when its history runs ahead of the checkpoint."""
    campaign = _campaign_module()
    config, whole = uninterrupted
    here = tmp_path / "here" / "run"
    run_experiment(config, here, callback=stop_after(3))
    assert campaign.snapshot(here) and not campaign.snapshot(here)  # nothing newer
    assert campaign.snapshot_step(here) == 3
    with tarfile.open(here / campaign.SNAPSHOT) as tar:  # it names no machine's folders
        names = [m for m in tar.getmembers() if m.isfile()]
        assert any(m.name.endswith("commit_success.txt") for m in names)
        assert not any(str(tmp_path).encode() in tar.extractfile(m).read() for m in names)
    run_experiment(config, here, resume=True, callback=stop_after(1))  # history: 4 rows
    there = tmp_path / "there" / "run"
    there.mkdir(parents=True)
    for name in ("config.json", "history.csv", campaign.SNAPSHOT):
        shutil.copy(here / name, there / name)
    assert len(read_history(there / "history.csv")) == 4
    assert campaign.restore(there) and not campaign.restore(there)
    assert main(["--resume", str(there), "--quiet"]) == 0
    a, b = load_result(whole), load_result(there)
    for key in ("fitness", "distance", "penalty", "gait", "simulations", "final_xy"):
        assert a[key] == b[key], key
    np.testing.assert_array_equal(
        np.load(whole / "best_controls.npy"), np.load(there / "best_controls.npy")
    )
    assert [r["best"] for r in read_history(there / "history.csv")] == [
        r["best"] for r in read_history(whole / "history.csv")
    ]
    assert not campaign.snapshot(there) and not campaign.restore(there)  # finished


def test_campaign_status_counts_every_run_and_starts_nothing(capsys):
    campaign = _campaign_module()
    names = sorted(p.stem for p in (ROOT / "experiments" / "campaigns").glob("*.json"))
    assert campaign.main(["--status"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == names
    for name, line in zip(names, lines, strict=True):
        grid = campaign.load(name)
        runs = campaign.run_dirs(grid)
        assert f"{sum(campaign.finished(r) for r in runs)} of {len(runs)} finished" in line
    with pytest.raises(SystemExit) as exit_info:
        campaign.main([])
    assert exit_info.value.code == 2 and capsys.readouterr().err.count("\n") == 1
