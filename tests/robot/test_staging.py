"""Staged evaluation (gaitjax.robot.staging): a culled candidate never ranks above a walker,
every batch simulates one gait whole, and a staged run replays to its fitness."""

from __future__ import annotations

import json

import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax.analysis.replay import replay_run
from gaitjax.cli.run import main
from gaitjax.robot.fitness import FitnessConfig, evaluate_fitness
from gaitjax.robot.staging import culled_fitness, merge, short_run, short_steps

EDGE = FitnessConfig().block_edge


def config(**changes) -> FitnessConfig:
    return FitnessConfig(startup_seconds=0.4, walking_seconds=2.0, staged_seconds=0.4, **changes)


def random_walks(rng, c: FitnessConfig, n: int) -> np.ndarray:
    """(n, steps, 3) metres: wandering xy; heights that stay up, fall early or late."""
    steps = c.total_steps
    xy = np.cumsum(rng.normal(0, 0.02, (n, steps, 2)), axis=1)
    height = np.full((n, steps), 1.5)
    fall = rng.integers(c.startup_steps, steps + 40, n)  # beyond the end: never falls
    for i, f in enumerate(fall):
        height[i, f:] = 0.5
    return (np.concatenate([xy, height[..., None]], axis=-1) * EDGE).astype(np.float32)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("extra", ["", "bounce=3"])
def test_a_culled_candidate_never_ranks_above_a_walker(seed, extra):
    c = config(extra_terms=extra)
    rng = np.random.default_rng(seed)
    position = jnp.asarray(random_walks(rng, c, 64))
    diverged = jnp.asarray(rng.random(64) < 0.05)
    short = short_run(position[:, : short_steps(c)], diverged, c)
    whole = evaluate_fitness(position, diverged, c)
    staged = merge(whole, culled_fitness(short, c), short.stood)
    total = np.asarray(staged.total)
    stood = np.asarray(short.stood)
    walkers = stood & (np.asarray(whole.penalty) == 0) & ~np.asarray(whole.diverged)
    assert walkers.any() and (~stood).any()
    assert total[walkers].max() < total[~stood].min()
    # Among the culled, standing longer ranks better; a diverged one ranks last.
    low = np.asarray(short.low_steps)
    culled = ~stood & ~np.asarray(short.diverged)
    order = np.argsort(low[culled], kind="stable")
    assert np.all(np.diff(total[culled][order]) >= 0)
    assert np.all(total[~stood & np.asarray(short.diverged)] == c.worst_fitness)
    assert total.max() <= c.worst_fitness


def test_the_one_that_stood_longest_goes_on_even_when_all_fall():
    c = config()
    position = np.zeros((3, short_steps(c), 3), np.float32)
    position[..., 2] = 0.05  # lying
    position[1, : c.startup_steps + 20, 2] = 0.15  # stands a little longer
    short = short_run(jnp.asarray(position), jnp.zeros(3, bool), c)
    assert np.asarray(short.stood).tolist() == [False, True, False]


@pytest.mark.parametrize("bad", [-1.0, 2.0, 5.0, 0.001, 1.999])
def test_bad_staged_seconds_are_refused(bad):
    with pytest.raises(ValueError, match="staged_seconds"):
        FitnessConfig(startup_seconds=0.4, walking_seconds=2.0, staged_seconds=bad)


def test_a_staged_run_saves_physics_records_it_and_replays(tmp_path, capsys):
    run = tmp_path / "staged"
    argv = ["--algo", "sine_composite", "--scale", "smoke", "--backend", "native",
            "--set", "fitness.staged_seconds=0.2", "--out", str(run), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads((run / "result.json").read_text())
    s = result["staging"]
    assert s["candidates"] == result["simulations"] >= s["simulated_whole"] >= 1
    smoke = FitnessConfig(startup_seconds=0.4, walking_seconds=1.2, staged_seconds=0.2)
    expected = s["candidates"] * short_steps(smoke) + s["simulated_whole"] * smoke.total_steps
    assert s["control_steps"] == expected
    assert replay_run(run).fitness == result["fitness"]
    # MJX simulates whole batches: refused before any work, in one line.
    capsys.readouterr()
    refused = ["--algo", "sine_composite", "--scale", "smoke", "--backend", "mjx", "--set",
               "fitness.staged_seconds=0.2", "--out", str(tmp_path / "mjx"), "--quiet"]  # fmt: skip
    assert main(refused) == 2
    err = capsys.readouterr().err.strip()
    assert "staged" in err and len(err.splitlines()) == 1


def test_a_resumed_staged_run_counts_its_staging_from_the_start(tmp_path, stop_after):
    from gaitjax import config as cfg
    from gaitjax.runs.loop import run_experiment

    config = cfg.override(
        cfg.default_config("sine_composite", "smoke"),
        {"fitness.staged_seconds": 0.2, "run.checkpoint_every": 1, "simulation.backend": "native"},
    )
    whole = run_experiment(config, tmp_path / "whole")
    assert not run_experiment(config, tmp_path / "cut", callback=stop_after(2)).finished
    resumed = run_experiment(config, tmp_path / "cut", resume=True)
    assert resumed.result["staging"] == whole.result["staging"]
    assert resumed.result["fitness"] == whole.result["fitness"]
