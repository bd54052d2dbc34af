"""The engine on the stand-in simulator, for every algorithm of the registry: the same
seed gives the same run, later steps compile nothing, and diverged simulations never
put NaN into the state."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS
from gaitjax.evolution.engine import Engine
from gaitjax.sim.standin import StandInSimulator

#: Programs built, as JAX reports them (its public monitoring hooks): compiled, or
#: loaded from the persistent compilation cache that the test session turns on.
COMPILATIONS: list[str] = []
BUILT = ("/jax/core/compile/backend_compile_duration", "/jax/compilation_cache/cache_hits")
jax.monitoring.register_event_duration_secs_listener(
    lambda event, seconds, **_: COMPILATIONS.append(event) if event in BUILT else None
)
jax.monitoring.register_event_listener(
    lambda event, **_: COMPILATIONS.append(event) if event in BUILT else None
)


def run(algo: str, simulator, seed: int = 0):
    """Runs a smoke-scale schedule; returns the engine, the final state and, per step,
    its phase and the compilations it caused."""
    config = cfg.default_config(algo, "smoke", seed=seed)
    engine = Engine.from_config(config, simulator)
    state = engine.init(seed)
    compiled = []
    for phase in engine.schedule:
        before = len(COMPILATIONS)
        state, stats = engine.step(state, phase)
        jax.block_until_ready(stats)
        compiled.append((phase, len(COMPILATIONS) - before))
        assert np.isfinite(float(stats.best))
        assert int(stats.step) == int(state.step) and int(stats.simulations) == int(
            state.simulations
        )
    return engine, state, compiled


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_same_seed_same_run_and_no_recompilation(algo):
    _, a, first = run(algo, StandInSimulator())
    _, b, _ = run(algo, StandInSimulator())
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
    # Each phase's step compiles at its first use and never again.
    seen = set()
    for phase, compilations in first:
        if phase in seen:
            assert compilations == 0, phase
        seen.add(phase)
    assert sum(c for _, c in first) > 0  # the listeners hear compilations at all


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_diverged_simulations_leave_no_nan_in_the_state(algo):
    # Every simulation with a target above 1.0 rad "diverges" (NaN positions).
    engine, state, _ = run(algo, StandInSimulator(diverge_above=1.0))
    worst = engine.fitness.worst_fitness
    assert int(state.diverged) > 0
    for leaf in jax.tree.leaves(state):
        leaf = np.asarray(leaf)
        if np.issubdtype(leaf.dtype, np.floating):
            assert np.isfinite(leaf).all()
    fitness = np.asarray(engine.algorithm.main_fitness(state.algo))
    assert (fitness <= worst).all()
