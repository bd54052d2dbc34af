"""The simulation cache: only unseen gaits are simulated, and a run is bit for bit the
same with it on, off, or so small that it forgets all the time."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS
from gaitjax.evolution.engine import Engine
from gaitjax.sim.cache import SimulationCache


class CountingPhysics:
    """A deterministic stand-in for the physics that records the batches it is given,
    and hands out views of one buffer that it reuses (as a real backend may)."""

    def __init__(self):
        self.batches: list[int] = []
        self._buffer = np.empty((0, 2))

    def __call__(self, targets: np.ndarray) -> np.ndarray:
        self.batches.append(len(targets))
        self._buffer = np.empty((len(targets), 2))
        self._buffer[:, 0] = targets.sum(axis=(1, 2))
        self._buffer[:, 1] = targets.max(axis=(1, 2))
        return self._buffer


def gaits(*seeds: int) -> np.ndarray:
    """One (steps=5, joints=3) target array per seed; equal seeds give equal gaits."""
    return np.stack([np.random.default_rng(s).normal(size=(5, 3)) for s in seeds]).astype(
        np.float32
    )


def test_only_unseen_gaits_are_simulated_and_results_are_the_physics_own():
    physics = CountingPhysics()
    cache = SimulationCache(physics, size=10)
    first = cache(gaits(1, 2, 1, 3))  # a repeat within the batch is simulated once
    second = cache(gaits(3, 4, 2))
    assert physics.batches == [3, 1]
    reference = CountingPhysics()
    np.testing.assert_array_equal(first, reference(gaits(1, 2, 1, 3)))
    np.testing.assert_array_equal(second, reference(gaits(3, 4, 2)))
    assert (cache.stats.simulations, cache.stats.simulated, cache.stats.hits) == (7, 4, 3)
    assert cache.stats.hit_rate == pytest.approx(3 / 7)
    assert len(cache) == 4


def test_the_least_recently_used_gait_is_forgotten_first():
    physics = CountingPhysics()
    cache = SimulationCache(physics, size=2)
    cache(gaits(1, 2))
    cache(gaits(1))  # 1 is now the more recent
    cache(gaits(3))  # forgets 2
    assert len(cache) == 2
    cache(gaits(1, 3))
    assert physics.batches == [2, 1]
    cache(gaits(2))
    assert physics.batches == [2, 1, 1]


def test_a_cache_of_size_zero_keeps_nothing_but_merges_repeats_within_a_batch():
    physics = CountingPhysics()
    cache = SimulationCache(physics, size=0)
    cache(gaits(5, 5))
    cache(gaits(5))
    assert physics.batches == [1, 1] and len(cache) == 0
    with pytest.raises(ValueError, match="at least 0"):
        SimulationCache(physics, size=-1)


def run_engine(algo: str, simulator, cache_size: int):
    config = cfg.override(
        cfg.default_config(algo, "smoke", seed=4), {"run.cache_simulations": cache_size}
    )
    engine = Engine.from_config(config, simulator)
    state = engine.init(config.seed)
    history = []
    for phase in engine.schedule:
        state, stats = engine.step(state, phase)
        history.append(jax.device_get(stats))
    return engine, jax.device_get(state), history


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_a_run_is_bit_for_bit_the_same_with_the_cache_on_off_or_tiny(algo, simulators):
    native = simulators["native"]
    runs = {size: run_engine(algo, native, size) for size in (0, 3, 2048)}
    assert runs[0][0].cache is None
    _, reference, reference_history = runs[0]
    for size in (3, 2048):
        engine, state, history = runs[size]
        for x, y in zip(jax.tree.leaves(reference), jax.tree.leaves(state), strict=True):
            np.testing.assert_array_equal(x, y)
        for a, b in zip(reference_history, history, strict=True):
            for x, y in zip(a, b, strict=True):
                np.testing.assert_array_equal(x, y)
        stats = engine.cache.stats
        assert stats.simulations == int(state.simulations)
        assert 0 < stats.simulated <= stats.simulations
    # The larger cache remembers at least what the tiny one does.
    assert runs[2048][0].cache.stats.hits >= runs[3][0].cache.stats.hits


def test_mjx_and_other_pure_physics_never_go_through_the_cache(simulators):
    config = cfg.default_config("sine", "smoke")
    assert Engine.from_config(config, simulators["mjx"]).cache is None
