"""Proportional tournament: R of the tournaments go to the smallest tree."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import gaitjax.gp as gp


@pytest.mark.parametrize("ratio", [0.0, 0.1, 0.35, 1.0])
def test_smaller_tree_wins_about_r_of_tournaments(ratio):
    # Two kinds of individual: small and unfit, large and fit.  A size tournament with
    # both kinds present picks a small one, a fitness tournament a large one.
    pop, n, k = 1000, 20000, 7
    small = np.arange(pop) % 2 == 0
    fitness = jnp.where(small, 1.0, 0.0)
    sizes = jnp.where(small, 3, 40)
    winners = gp.proportional_tournament(
        jax.random.key(0), fitness, sizes, n, tournament_size=k, parsimony_ratio=ratio
    )
    assert winners.shape == (n,) and winners.dtype == jnp.int32
    observed = small[np.asarray(winners)].mean()
    one_kind = 0.5**k  # all contestants small, or all large
    expected = ratio * (1 - one_kind) + (1 - ratio) * one_kind
    sigma = np.sqrt(expected * (1 - expected) / n)
    assert abs(observed - expected) <= 4.5 * sigma + 1e-12


def test_winners_are_the_best_of_their_criterion():
    # A tournament this large contains everybody with near certainty.
    pop = 16
    rng = np.random.default_rng(1)
    fitness = jnp.asarray(rng.permutation(pop).astype(np.float32))
    sizes = jnp.asarray(rng.permutation(pop) + 1)
    key = jax.random.key(2)
    by_fitness = gp.proportional_tournament(
        key, fitness, sizes, 50, tournament_size=400, parsimony_ratio=0.0
    )
    by_size = gp.proportional_tournament(
        key, fitness, sizes, 50, tournament_size=400, parsimony_ratio=1.0
    )
    assert np.all(np.asarray(by_fitness) == int(jnp.argmin(fitness)))
    assert np.all(np.asarray(by_size) == int(jnp.argmin(sizes)))


def test_ties_are_broken_by_the_other_criterion():
    pop = 12
    sizes = jnp.asarray([5, 5, 5, 9, 9, 9, 5, 9, 9, 9, 9, 9])
    fitness = jnp.asarray([3.0, 1.0, 2.0, 0.0, 0.0, 0.0, 4.0, 5, 5, 5, 5, 5])
    key = jax.random.key(3)
    # Size ties (size 5) are decided by fitness: index 1.
    by_size = gp.proportional_tournament(
        key, fitness, sizes, 30, tournament_size=300, parsimony_ratio=1.0
    )
    assert np.all(np.asarray(by_size) == 1)
    # Fitness ties (0.0) are decided by size: all size 9, so any of 3, 4, 5.
    by_fitness = gp.proportional_tournament(
        key, fitness, sizes, 300, tournament_size=300, parsimony_ratio=0.0
    )
    assert set(np.asarray(by_fitness).tolist()) <= {3, 4, 5}
    assert len(set(np.asarray(by_fitness).tolist())) == 3  # first drawn contestant: random
    del pop


def test_plain_tournament_pressure():
    # R = 0 is an ordinary tournament: P(winner rank <= r) = 1 - (1 - r/pop)^7.
    pop, n, k = 500, 20000, 7
    fitness = jnp.arange(pop, dtype=jnp.float32)
    sizes = jnp.ones(pop, jnp.int32)
    winners = np.asarray(
        gp.proportional_tournament(
            jax.random.key(4), fitness, sizes, n, tournament_size=k, parsimony_ratio=0.0
        )
    )
    for r in (50, 100, 250):
        expected = 1 - (1 - r / pop) ** k
        assert abs(np.mean(winners < r) - expected) < 4.5 * np.sqrt(expected * (1 - expected) / n)


def test_ratio_is_traced():
    fitness, sizes = jnp.zeros(40), jnp.ones(40, jnp.int32)

    def select(ratio):
        gp.proportional_tournament(
            jax.random.key(5), fitness, sizes, 8, tournament_size=7, parsimony_ratio=ratio
        )
        return gp.proportional_tournament._cache_size()

    # Python numbers, then float32 scalars as the algorithms pass them: a new value of
    # either kind compiles nothing new.
    assert select(0.2) == select(0.7)
    assert select(jnp.float32(0.2)) == select(jnp.float32(0.7))
