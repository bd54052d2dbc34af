"""Motion primitives (gaitjax.analysis.motion_primitives, gaitjax.algorithms.primitive):
coordinations re-evolved for frozen legs, at smoke scale, with resume and replay, and the command's
answers to bad input."""

from __future__ import annotations

import json
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.algorithms import make_algorithm
from gaitjax.analysis.motion_primitives import (
    budget,
    default_out,
    main,
    primitive_config,
    primitive_settings,
    source_config,
)
from gaitjax.analysis.navigate import follow_waypoints
from gaitjax.analysis.navigate import main as navigate
from gaitjax.analysis.replay import replay_run
from gaitjax.cli.run import main as experiment
from gaitjax.errors import RunError, UsageError
from gaitjax.evolution.engine import Engine
from gaitjax.runs.loop import run_experiment
from gaitjax.sim.standin import StandInSimulator


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A finished smoke run of GP co-evolution on the native backend."""
    run = tmp_path_factory.mktemp("primitives") / "source"
    argv = ["--algo", "gp_coevolution", "--scale", "smoke", "--backend", "native"]
    assert experiment([*argv, "--seed", "3", "--out", str(run), "--quiet"]) == 0
    return run


def test_frozen_legs_stay_frozen_and_the_ga_keeps_its_population(source):
    _, config = source_config(source)
    best = json.loads((source / "result.json").read_text())["gait"]["leg"]
    config = cfg.override(
        config,
        {
            "primitive.legs": json.dumps([best, best]),
            "primitive.generations": 3,
            "fitness.task": "turn_left",
        },
    )
    algorithm = make_algorithm(config)
    e = config.evolution
    assert algorithm.schedule() == ["initial"] + ["coordinations"] * 3
    assert algorithm.phases["initial"].batch == 2 * e.coordination_population
    assert algorithm.phases["coordinations"].batch == 2 * e.coordination_children
    engine = Engine.from_config(config, StandInSimulator())
    state = engine.init(config.seed)
    for phase in engine.schedule:
        batch = jax.jit(
            lambda s, k, p=engine.algorithm.phases[phase]: p.ask(
                k, s.algo, engine.params, s.generation
            )
        )(state, jax.random.PRNGKey(0))
        # Every gait of every batch is one of the frozen legs.
        for leaf, frozen in zip(
            jax.tree.leaves(batch.gaits.leg), jax.tree.leaves(algorithm.legs), strict=True
        ):
            assert bool(jnp.all(leaf == frozen[0]))
        state, _ = engine.step(state, phase)
    assert state.algo.fitness.shape == (e.coordination_population,)
    assert np.all(np.isfinite(np.asarray(state.algo.fitness)))


def test_a_primitive_matches_the_source_runs_budget(source):
    _, config = source_config(source)
    legs = [json.loads((source / "result.json").read_text())["gait"]["leg"]]
    primitive = cfg.override(
        config, dict(s.split("=", 1) for s in primitive_settings(config, legs, "backward", source))
    )
    e = config.evolution
    assert budget(config) - e.coordination_children < budget(primitive) <= budget(config)


def test_primitives_run_replay_skip_when_done_and_resume_when_cut_short(
    source, tmp_path, capsys, stop_after
):
    out = tmp_path / "prims"
    argv = [str(source), "--tasks", "turn_right,backward", "--legs", "2", "--out", str(out)]
    assert main([*argv, "--quiet"]) == 0
    for task in ("turn_right", "backward"):
        record = json.loads((out / task / "config.json").read_text())["config"]
        assert record["fitness"]["task"] == task
        frozen = json.loads(record["primitive"]["legs"])
        best = json.loads((source / "result.json").read_text())["gait"]["leg"]
        assert len(frozen) == 2 and frozen[0] == best and frozen[1] != best
        assert not record["primitive"]["source"].startswith("/")  # no host paths
        result = json.loads((out / task / "result.json").read_text())
        assert result["paper_name"] == f"GP_co-evolution primitive ({task})"
        assert replay_run(out / task).fitness == result["fitness"]
    # Frozen legs edited in config.json: the genome's leg is none of them any more.
    edited = tmp_path / "edited"
    shutil.copytree(out / "backward", edited, ignore=shutil.ignore_patterns("checkpoints"))
    record = json.loads((edited / "config.json").read_text())
    record["config"]["primitive"]["legs"] = json.dumps([["t", "t", "t"]])
    (edited / "config.json").write_text(json.dumps(record))
    with pytest.raises(RunError, match="none of the frozen legs"):
        replay_run(edited)
    capsys.readouterr()
    assert main([*argv, "--quiet"]) == 0
    assert capsys.readouterr().out.count("already finished") == 2
    # The folder holds 2-leg primitives: 1 leg is another primitive, refused.
    assert main([*argv[:-4], "--legs", "1", "--out", str(out), "--quiet"]) == 2
    assert "holds another run than this primitive" in capsys.readouterr().err
    # Cut short, the command resumes it and ends as the uninterrupted run did.
    cut = tmp_path / "cut"
    # Started from Python (the same config as the command's, or it would refuse the folder).
    config = primitive_config(source, "turn_right", legs=2)
    assert not run_experiment(config, cut / "turn_right", callback=stop_after(2)).finished
    assert main([*argv[:-2], "--tasks", "turn_right", "--out", str(cut), "--quiet"]) == 0
    np.testing.assert_array_equal(
        np.load(out / "turn_right" / "best_controls.npy"),
        np.load(cut / "turn_right" / "best_controls.npy"),
    )
    whole, resumed = (np.load(p / "turn_right" / "best_genome.npz") for p in (out, cut))
    assert sorted(whole) == sorted(resumed)
    for key in whole:
        np.testing.assert_array_equal(whole[key], resumed[key])
    # The path follower strings them together in MuJoCo.
    nav = tmp_path / "nav"
    argv = [str(source), "--waypoints", "0,5;5,5", "--primitives", str(out), "--seconds", "8"]
    assert navigate([*argv, "--out", str(nav)]) == 0
    record = json.loads((nav / "navigate.json").read_text())
    assert set(record["primitives"]) == {"forward", "turn_right", "backward"}
    assert len(record["waypoint_errors"]) == 2 and np.isfinite(record["worst_error"])
    assert (nav / "path.png").stat().st_size > 0
    again = follow_waypoints(source, "0,5;5,5", out, seconds=8)  # from Python: the same walk
    assert again.record["waypoint_errors"] == record["waypoint_errors"]
    # Primitives of another run's legs (here: their frozen legs edited) are refused.
    shutil.copytree(edited, out / "backward", dirs_exist_ok=True)
    with pytest.raises(UsageError, match="frozen legs are not"):
        follow_waypoints(source, "0,5;5,5", out, seconds=8)
    # An unfinished primitive (cut short, or its result lost) is named, never dropped.
    shutil.copytree(out / "turn_right", out / "turn_left")
    (out / "turn_left" / "result.json").unlink()
    with pytest.raises(UsageError, match="the primitive turn_left is unfinished"):
        follow_waypoints(source, "0,5;5,5", out, seconds=8)


def test_the_python_api_makes_a_primitives_config(source):
    import gaitjax

    config = gaitjax.primitive_config(source, "turn_left", seed=5)
    assert config.fitness.task == "turn_left" and config.seed == 5
    assert config.primitive.generations > 0 and len(json.loads(config.primitive.legs)) == 1


def test_a_schedule_too_long_for_memory_is_refused():
    with pytest.raises(cfg.ConfigError, match="at most"):
        cfg.override(cfg.default_config(), {"primitive.generations": 2**31 - 1})


def test_the_default_folder_lies_beside_the_run(source):
    assert default_out(source) == source.resolve().with_name("source-primitives")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--tasks", "moonwalk"], "unknown task moonwalk"),
        (["--tasks", ","], "no task"),
        (["--tasks", "backward,backward"], "named twice"),
        (["--tasks", "backward", "--legs", "0"], "at least 1"),
        (["--tasks", "backward", "--legs", "99"], "legs"),
    ],
)
def test_bad_arguments_are_one_line_and_status_2(source, args, message, capsys, tmp_path):
    assert main([str(source), *args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_a_run_that_is_no_coevolution_or_not_finished_is_refused(source, tmp_path, capsys):
    unfinished = tmp_path / "unfinished"
    shutil.copytree(source, unfinished, ignore=shutil.ignore_patterns("result.json"))
    assert main([str(unfinished), "--tasks", "backward"]) == 2
    assert "no result.json" in capsys.readouterr().err
    other = tmp_path / "composite"
    shutil.copytree(source, other)
    record = json.loads((other / "config.json").read_text())
    record["config"]["algo"] = "gp_composite"
    (other / "config.json").write_text(json.dumps(record))
    assert main([str(other), "--tasks", "backward"]) == 2
    assert "co-evolution run" in capsys.readouterr().err


@pytest.mark.parametrize("legs", ["[", "[]", '["x"]', '[["sin(t)", "t"]]', '[["t", "t", "(("]]'])
def test_bad_frozen_legs_are_refused_in_one_line(legs, capsys, tmp_path):
    argv = [
        "--algo",
        "gp_coevolution",
        "--scale",
        "smoke",
        "--set",
        f"primitive.legs={legs}",
        "--out",
        str(tmp_path / "run"),
        "--quiet",
    ]
    assert experiment(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "primitive.legs" in err and len(err.splitlines()) == 1
