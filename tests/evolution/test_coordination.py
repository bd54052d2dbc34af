"""GA operators of the coordination module and the shared tournament selection."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from gaitjax.evolution import coordination as co
from gaitjax.evolution.selection import tournament

KEY = jax.random.key(0)


def test_random_coordinations_are_bits_and_unit_phases():
    c = co.random_coordination(KEY, 1000, legs=4, directions=True)
    assert set(np.unique(c.direction)) == {0, 1}
    assert 0 <= c.phase.min() and c.phase.max() <= 1
    assert not co.random_coordination(KEY, 100, legs=4, directions=False).direction.any()


@pytest.mark.parametrize("directions", [True, False])
def test_many_generations_keep_bits_bits_and_phases_in_range(directions):
    rates = co.CoordinationRates(jnp.float32(1.0), jnp.float32(0.5))
    population = co.random_coordination(KEY, 50, legs=4, directions=directions)
    fitness = jnp.arange(50.0)
    breed = jax.jit(co.breed, static_argnames=("n", "tournament_size", "directions"))
    for key in jax.random.split(KEY, 20):
        children = breed(
            key, population, fitness, n=50, rates=rates, tournament_size=3, directions=directions
        )
        population = children
    assert set(np.unique(population.direction)) <= ({0, 1} if directions else {0})
    assert 0 <= population.phase.min() and population.phase.max() <= 1


def test_blend_crossover_picks_its_five_choices_equally():
    n = 20000
    a = jnp.full((n, 1), 0.4)
    b = jnp.full((n, 1), 0.6)
    # All five choices {0.4, 0.6, 0.5, 0.3, 0.7} lie inside [0, 1]: clipping changes nothing.
    child = np.asarray(co.blend_crossover(KEY, a, b))[:, 0]
    choices = np.asarray(co.blend_choices(a[:1], b[:1]))[0, 0]
    np.testing.assert_allclose(sorted(choices), [0.3, 0.4, 0.5, 0.6, 0.7], atol=1e-6)
    counts = [(np.abs(child - c) < 1e-6).sum() for c in choices]
    assert sum(counts) == n
    assert stats.chisquare(counts).pvalue > 1e-3


def test_blend_crossover_clips_into_the_unit_interval():
    a = jnp.full((5000, 1), 0.1)
    b = jnp.full((5000, 1), 0.9)  # extrapolations -0.3 and 1.3 are clipped
    child = np.asarray(co.blend_crossover(KEY, a, b))
    assert child.min() == 0.0 and child.max() == 1.0


def test_one_point_crossover_takes_a_prefix_and_a_suffix():
    n = 6000
    a = jnp.zeros((n, 4), jnp.int32)
    b = jnp.ones((n, 4), jnp.int32)
    child = np.asarray(co.one_point_crossover(KEY, a, b))
    cut = (child == 0).sum(axis=1)
    # A prefix of zeros from a, then ones from b, cut between genes.
    np.testing.assert_array_equal(child, np.arange(4)[None] >= cut[:, None])
    assert set(np.unique(cut)) == {1, 2, 3}
    assert stats.chisquare(np.bincount(cut)[1:]).pvalue > 1e-3


def test_mutation_rate_and_fresh_phases():
    n = 20000
    c = co.Coordination(jnp.zeros((n, 4), jnp.int32), jnp.full((n, 4), 0.5))
    m = co.mutate(KEY, c, jnp.float32(0.25), directions=True)
    assert np.asarray(m.direction).mean() == pytest.approx(0.25, abs=0.01)
    changed = np.asarray(m.phase) != 0.5
    assert changed.mean() == pytest.approx(0.25, abs=0.01)
    fresh = np.asarray(m.phase)[changed]
    assert stats.kstest(fresh, "uniform").pvalue > 1e-3
    same = co.mutate(KEY, c, jnp.float32(0.0), directions=True)
    np.testing.assert_array_equal(same.phase, c.phase)


def test_tournament_win_probability():
    pop, size, n = 10, 3, 40000
    fitness = jnp.arange(pop, dtype=jnp.float32)
    winners = np.asarray(tournament(KEY, fitness, n, size=size))
    # The best wins when it is among the size contestants drawn with replacement.
    expected = 1 - (1 - 1 / pop) ** size
    assert (winners == 0).mean() == pytest.approx(expected, abs=0.01)


def test_breed_compiles_once_for_new_rates():
    breed = jax.jit(co.breed, static_argnames=("n", "tournament_size", "directions"))
    population = co.random_coordination(KEY, 50, legs=4, directions=True)
    fitness = jnp.zeros(50)
    sizes = []
    for rate in (0.1, 0.2, 0.3):
        rates = co.CoordinationRates(jnp.float32(0.9), jnp.float32(rate))
        breed(KEY, population, fitness, n=30, rates=rates, tournament_size=3, directions=True)
        sizes.append(breed._cache_size())  # the cache is shared by jits of one function
    assert sizes[0] == sizes[-1]
