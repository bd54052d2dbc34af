"""One generational step, and a short run showing that the engine evolves.

A GP generation is ``generational_step`` with the GP family's selection (proportional
tournaments) and variation (``gp.vary``), the way the algorithms breed.
"""

from __future__ import annotations

import dataclasses
import inspect

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import gaitjax.gp as gp
from gaitjax.config import EvolutionConfig
from gaitjax.evolution.families import GPFamily
from gaitjax.evolution.generational import generational_step
from tests.gp.test_reference import CONFIG, ramped

# One (odd) population shape for all tests here, so the operators compile once.
POP = 63
TOURNAMENT_SIZE = EvolutionConfig().tournament_size


def generation(key, programs, fitness, config=CONFIG):
    """One generation as the algorithms breed it: ``(children, parents)``."""
    family = GPFamily(config)
    params = family.params()
    return generational_step(
        key,
        programs,
        lambda k, n: family.select(k, programs, fitness, n, params, TOURNAMENT_SIZE),
        lambda k, a, b: family.vary(k, a, b, params),
    )


def vary(key, a, b, **changes):
    """``gp.vary`` with the default settings but ``changes``, as the GP family calls it."""
    family = GPFamily(dataclasses.replace(CONFIG, **changes))
    return family.vary(key, a, b, family.params())


def test_children_inherit_from_the_recorded_parent():
    programs = ramped(jax.random.key(0), (POP, 3))
    fitness = jax.random.uniform(jax.random.key(1), (POP,))
    children, parents = generation(jax.random.key(2), programs, fitness)
    assert children.ops.shape == programs.ops.shape and parents.shape == (POP,)
    assert parents.dtype == jnp.int32 and int(parents.min()) >= 0 and int(parents.max()) < POP
    assert bool(gp.is_valid(children).all())
    # All trees but at most one (the crossover tree) are the recorded parent's.
    same = np.asarray(jnp.all(children.ops == programs.ops[parents], axis=-1))
    assert np.all(same.sum(axis=1) >= 2)
    assert np.mean(same.all(axis=1)) < 0.5  # most children were recombined
    # Without crossover every child is a copy of its parent.
    no_crossover = dataclasses.replace(CONFIG, crossover_rate=0.0)
    copies, parents = generation(jax.random.key(2), programs, fitness, no_crossover)
    np.testing.assert_array_equal(copies.ops, programs.ops[parents])
    np.testing.assert_array_equal(copies.consts, programs.consts[parents])


def test_pure_and_deterministic():
    programs = ramped(jax.random.key(3), (POP, 3))
    fitness = jax.random.uniform(jax.random.key(4), (POP,))
    first = generation(jax.random.key(5), programs, fitness)
    again = generation(jax.random.key(5), programs, fitness)
    other = generation(jax.random.key(6), programs, fitness)
    for x, y in zip(jax.tree.leaves(first), jax.tree.leaves(again), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(first[1], other[1])


def test_mutation_rate_switches_mutation_on():
    programs = ramped(jax.random.key(7), (POP, 3))
    fitness = jnp.zeros(POP)
    no_crossover = dataclasses.replace(CONFIG, crossover_rate=0.0)
    copies, parents = generation(jax.random.key(8), programs, fitness, no_crossover)
    mutating = dataclasses.replace(no_crossover, mutation_rate=1.0)
    mutants, parents_m = generation(jax.random.key(8), programs, fitness, mutating)
    np.testing.assert_array_equal(parents, parents_m)
    assert bool(gp.is_valid(mutants).all())
    assert np.mean(np.any(np.asarray(mutants.ops != copies.ops), axis=(1, 2))) > 0.8


def test_rates_do_not_recompile():
    programs = ramped(jax.random.key(9), (POP, 3))
    fitness = jnp.zeros(POP)
    operators = (gp.vary, gp.proportional_tournament)
    # The defaults first, then every traced setting changed.
    generation(jax.random.key(10), programs, fitness)
    compiled = [op._cache_size() for op in operators]
    changed = dataclasses.replace(
        CONFIG,
        parsimony_ratio=0.5,
        crossover_rate=0.3,
        mutation_rate=0.2,
        max_depth=9,
        internal_prob=0.5,
    )
    generation(jax.random.key(11), programs, fitness + 1, changed)
    assert [op._cache_size() for op in operators] == compiled


def test_a_short_run_evolves_towards_a_target():
    # Symbolic regression of a gait-like curve: the best error must fall a lot.
    t = jnp.linspace(0.0, 6.0, 64)
    target = jnp.sin(2.0 * t) * 0.5 + 0.3

    @jax.jit
    def errors(programs):
        out = gp.evaluate(programs, t)[:, 0]
        return jnp.nan_to_num(jnp.mean((out - target) ** 2, axis=-1), nan=1e6, posinf=1e6)

    programs = ramped(jax.random.key(0), (500, 1))
    fitness = errors(programs)
    first_best = float(fitness.min())
    best = first_best
    key = jax.random.key(100)
    for _ in range(30):
        key, k = jax.random.split(key)
        programs, _ = generation(k, programs, fitness)
        fitness = errors(programs)
        best = min(best, float(fitness.min()))
    # Over 8 seeds this run ends between 0.005 and 0.51 of the initial best error.
    assert best < 0.6 * first_best


def test_vary_crosses_or_copies_pairs():
    a = ramped(jax.random.key(14), (POP, 3))
    b = ramped(jax.random.key(15), (POP, 3))
    ca, cb = vary(jax.random.key(16), a, b)
    assert ca.ops.shape == a.ops.shape and cb.ops.shape == b.ops.shape
    assert bool(gp.is_valid(ca).all()) and bool(gp.is_valid(cb).all())
    # Each child keeps all but at most one tree of its own parent.
    for child, parent in ((ca, a), (cb, b)):
        same = np.asarray(jnp.all(child.ops == parent.ops, axis=-1))
        assert np.all(same.sum(axis=1) >= 2)
    compiled = gp.vary._cache_size()
    copies = vary(jax.random.key(17), a, b, crossover_rate=0.0, max_depth=8)
    assert gp.vary._cache_size() == compiled
    np.testing.assert_array_equal(copies[0].ops, a.ops)
    np.testing.assert_array_equal(copies[1].ops, b.ops)
    mutants = vary(jax.random.key(17), a, b, crossover_rate=0.0, mutation_rate=1.0)
    assert np.mean(np.any(np.asarray(mutants[0].ops != a.ops), axis=(1, 2))) > 0.8


def test_config_defaults_and_checks():
    config = gp.GPConfig()
    assert config.init_max_depth == 5 and config.mutation_rate == 0.0  # the paper's
    assert (config.init_min_depth, config.max_depth, config.max_len) == (2, 17, 128)
    assert (config.crossover_rate, config.internal_prob) == (0.9, 0.9)  # Koza's
    assert (config.parsimony_ratio, config.mutation_depth) == (0.2, 2)
    programs = ramped(jax.random.key(18), (POP, 3), config)
    children, _ = generation(jax.random.key(19), programs, jnp.zeros(POP), config)
    assert bool(gp.is_valid(children).all())
    for bad in (
        {"parsimony_ratio": 1.5},
        {"crossover_rate": -0.1},
        {"internal_prob": 2.0},
        {"mutation_rate": float("nan")},
        {"init_min_depth": 0},
        {"init_min_depth": 6},
        {"max_len": 62},
        {"max_depth": 4},
        {"mutation_depth": 0},
        {"mutation_depth": 7},
    ):
        with pytest.raises(ValueError, match=next(iter(bad))):
            gp.GPConfig(**bad)


@pytest.mark.parametrize(
    "operator",
    [
        gp.vary,
        gp.crossover,
        gp.mutate,
        gp.proportional_tournament,
        gp.ramped_half_and_half,
        gp.generate,
        gp.ramp,
    ],
)
def test_operators_have_no_defaults_of_their_own(operator):
    # GPConfig is the one home of every default; the public operators are the jitted
    # functions themselves.
    parameters = inspect.signature(operator).parameters.values()
    assert all(p.default is inspect.Parameter.empty for p in parameters)
    if operator is not gp.ramp:
        assert hasattr(operator, "_cache_size")  # a jitted function, not a wrapper
