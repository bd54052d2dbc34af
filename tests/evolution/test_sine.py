"""Sine representation: SBX, Gaussian mutation, bounds and the generational step."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax.evolution import sine
from gaitjax.evolution.generational import generational_step
from gaitjax.evolution.selection import tournament

KEY = jax.random.key(1)


def test_random_sines_are_within_bounds():
    x = np.asarray(sine.random_sines(KEY, (500, 12)))
    assert x.shape == (500, 12, 4)
    assert (x >= sine.LOWER).all() and (x <= sine.UPPER).all()


def test_sbx_children_are_symmetric_about_the_parents_mean():
    a = sine.random_sines(KEY, (1000, 3))
    b = sine.random_sines(jax.random.key(2), (1000, 3))
    c1, c2 = sine.sbx(jax.random.key(3), a, b, jnp.float32(15.0))
    np.testing.assert_allclose(0.5 * (c1 + c2), 0.5 * (a + b), atol=1e-5)
    # The spread factor is below 1 (children inside the parents) half of the time.
    inside = np.abs(np.asarray(c1 - c2)) <= np.abs(np.asarray(a - b)) + 1e-6
    assert inside.mean() == pytest.approx(0.5, abs=0.03)


def test_sbx_spread_shrinks_with_the_distribution_index():
    a, b = jnp.zeros((20000,)), jnp.ones((20000,))
    spread = [
        float(jnp.mean(jnp.abs(jnp.subtract(*sine.sbx(KEY, a, b, jnp.float32(eta))) - 1)))
        for eta in (2.0, 20.0)
    ]
    assert spread[1] < spread[0]


def test_gaussian_mutation_respects_bounds_and_rate():
    x = sine.random_sines(KEY, (5000, 3))
    wild = sine.gaussian_mutation(KEY, x, jnp.float32(1.0), jnp.float32(10.0))
    assert (np.asarray(wild) >= sine.LOWER).all() and (np.asarray(wild) <= sine.UPPER).all()
    some = np.asarray(sine.gaussian_mutation(KEY, x, jnp.float32(0.1), jnp.float32(0.01)))
    assert (some != np.asarray(x)).mean() == pytest.approx(0.1, abs=0.01)
    np.testing.assert_array_equal(sine.gaussian_mutation(KEY, x, jnp.float32(0), 1.0), x)


@partial(jax.jit, static_argnames="size")
def generation(key, genomes, fitness, rates, size):
    """One generation as the algorithms breed sine genomes: tournament, then ``vary``."""
    return generational_step(
        key,
        genomes,
        lambda k, n: tournament(k, fitness, n, size=size),
        lambda k, a, b: sine.vary(k, a, b, rates),
    )


def test_a_generation_keeps_shape_bounds_and_compiles_once():
    genomes = sine.random_sines(KEY, (31, 12))
    fitness = jnp.arange(31.0)
    sizes = []
    for eta in (5.0, 15.0):
        rates = sine.SineRates.of(sine.SineConfig(eta=eta))
        children, parents = generation(KEY, genomes, fitness, rates, 7)
        sizes.append(generation._cache_size())
    assert children.shape == genomes.shape and parents.shape == (31,)
    assert (np.asarray(children) >= sine.LOWER).all()
    assert (np.asarray(children) <= sine.UPPER).all()
    assert sizes[0] == sizes[1]  # new rates, no new compilation
    # Tournaments of 7 out of 31 favour the better (lower) half strongly.
    assert np.median(np.asarray(parents)) < 10


def test_vary_crosses_then_mutates_within_the_bounds():
    a = sine.random_sines(KEY, (2000, 3))
    b = sine.random_sines(jax.random.key(2), (2000, 3))
    copies = sine.vary(
        KEY, a, b, sine.SineRates.of(sine.SineConfig(crossover_rate=0.0, mutation_rate=0.0))
    )
    np.testing.assert_array_equal(copies[0], a)
    np.testing.assert_array_equal(copies[1], b)
    child_a, child_b = sine.vary(KEY, a, b, sine.SineRates.of(sine.SineConfig()))
    for child in (child_a, child_b):
        assert (np.asarray(child) >= sine.LOWER).all() and (np.asarray(child) <= sine.UPPER).all()
    assert (np.asarray(child_a) != np.asarray(a)).mean() > 0.3
