"""Co-evolution bookkeeping (section 3.3.2) on the stand-in simulator: no physics."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.algorithms import FAMILIES, Batch, make_algorithm
from gaitjax.algorithms.coevolution import CoevolutionState, GAPending, penalised_fitness
from gaitjax.evolution.coordination import Coordination
from gaitjax.evolution.engine import Engine
from gaitjax.robot.fitness import Fitness
from gaitjax.sim.standin import StandInSimulator

SMALL = {
    "evolution.population": "12",
    "evolution.generations": "8",
    "evolution.coordination_population": "6",
    "evolution.startup_generations": "2",
    "evolution.generations_per_phase": "1",
    "evolution.coordination_children": "3",
    "evolution.coordination_candidates": "3",
}


def small_config(family: str, **extra: str) -> cfg.Config:
    return cfg.override(cfg.default_config(f"{family}_coevolution", "smoke"), {**SMALL, **extra})


def fitness_of(total) -> Fitness:
    total = jnp.asarray(total, jnp.float32)
    zeros = jnp.zeros_like(total)
    return Fitness(total, total, zeros, zeros, zeros.astype(bool))


@pytest.mark.parametrize("family", FAMILIES)
def test_every_leg_always_has_exactly_one_valid_link(family):
    config = small_config(family)
    engine = Engine.from_config(config, StandInSimulator())
    state = engine.init(config.seed)
    phases = []
    for phase in engine.schedule:
        phases.append(phase)
        state, _ = engine.step(state, phase)
        links = np.asarray(state.algo.links)
        assert links.shape == (12,)
        assert ((0 <= links) & (links < 6)).all()
        assert np.isfinite(np.asarray(state.algo.leg_fitness)).all()
        assert np.isfinite(np.asarray(state.algo.coordination_fitness)).all()
    # Start-up of 2 leg generations, then a GA phase after every further one.
    assert phases[:3] == ["legs", "legs", "legs"]
    assert phases.count("legs") == 8 and phases.count("coordinations") == 6
    assert int(state.simulations) == 8 * 12 + 6 * 3 * 3


def test_unlinked_coordinations_lose_to_linked_ones():
    raw = jnp.array([50.0, 40.0, 1.0, 2.0])
    links = jnp.array([0, 0, 1])  # coordinations 2 and 3 have no link
    worst = 1000.0
    penalised = np.asarray(penalised_fitness(raw, links, worst))
    assert penalised[2:].min() > penalised[:2].max()
    assert penalised[2] < penalised[3]  # among themselves they still compete
    np.testing.assert_allclose(penalised[:2], [50, 40])


def _ga_setup(family: str, **extra: str):
    config = small_config(
        family,
        **{
            "evolution.population": "6",
            "evolution.coordination_population": "4",
            "evolution.coordination_children": "1",
            "evolution.coordination_candidates": "2",
            **extra,
        },
    )
    algorithm = make_algorithm(config)
    state = algorithm.init(jax.random.PRNGKey(0))
    state = state._replace(
        leg_fitness=jnp.array([5.0, 6, 7, 8, 9, 10]),
        links=jnp.array([0, 0, 1, 1, 2, 3], jnp.int32),
        coordination_fitness=jnp.array([5.0, 7, 9, 10]),  # all linked; 3 is the worst
    )
    child = Coordination(jnp.array([[1, 1, 0, 0]], jnp.int32), jnp.array([[0.1, 0.2, 0.3, 0.4]]))
    pending = GAPending(children=child, candidates=jnp.array([[0, 4]], jnp.int32))
    return algorithm, state, pending


@pytest.mark.parametrize("family", FAMILIES)
def test_a_deleted_coordination_passes_its_legs_to_the_best_one(family):
    algorithm, state, pending = _ga_setup(family)
    tell = algorithm.phases["coordinations"].tell
    # The child does worse with both candidates than their present pairings: it links to
    # nobody.  It replaces the worst coordination (3), whose leg 5 goes to the best (0).
    new: CoevolutionState = tell(state, Batch(None, pending), fitness_of([20.0, 30.0]), 1)
    np.testing.assert_array_equal(new.links, [0, 0, 1, 1, 2, 0])
    np.testing.assert_array_equal(new.coordinations.phase[3], pending.children.phase[0])
    assert float(new.coordination_fitness[3]) == 20.0
    np.testing.assert_array_equal(new.leg_fitness, state.leg_fitness)


@pytest.mark.parametrize("family", FAMILIES)
def test_a_better_pairing_links_the_child_to_its_best_candidate(family):
    algorithm, state, pending = _ga_setup(family)
    tell = algorithm.phases["coordinations"].tell
    # With leg 0 the child scores 3, better than leg 0's 5: leg 0 now links to the child
    # (in slot 3), and leg 5, orphaned by the deletion, goes to the best: the child.
    new = tell(state, Batch(None, pending), fitness_of([3.0, 30.0]), 1)
    np.testing.assert_array_equal(new.links, [3, 0, 1, 1, 2, 3])
    assert float(new.leg_fitness[0]) == 3.0
    assert float(new.coordination_fitness[3]) == 3.0


@pytest.mark.parametrize("family", FAMILIES)
def test_linking_unconditionally_links_even_a_worse_pairing(family):
    """Section 4.1.1's reading: a new coordination is linked with its best candidate."""
    algorithm, state, pending = _ga_setup(family, **{"evolution.link_unconditionally": "true"})
    tell = algorithm.phases["coordinations"].tell
    # The same child as in the first test above, worse with both candidates: by default
    # it links to nobody; here leg 0 (its better candidate, 20 < 30) links to it anyway
    # and takes that pairing's fitness.  Leg 5, orphaned, goes to the best present (0).
    new = tell(state, Batch(None, pending), fitness_of([20.0, 30.0]), 1)
    np.testing.assert_array_equal(new.links, [3, 0, 1, 1, 2, 0])
    assert float(new.leg_fitness[0]) == 20.0


@pytest.mark.parametrize("family", FAMILIES)
def test_each_new_coordination_meets_the_best_leg(family):
    config = small_config(family)
    algorithm = make_algorithm(config)
    state = algorithm.init(jax.random.PRNGKey(1))
    state = state._replace(leg_fitness=jnp.arange(12.0)[::-1])  # leg 11 is the best
    phase = algorithm.phases["coordinations"]
    batch = phase.ask(jax.random.PRNGKey(2), state, algorithm.params(), 5)
    candidates = np.asarray(batch.pending.candidates)
    assert candidates.shape == (3, 3)
    assert (candidates[:, 0] == 11).all()


@pytest.mark.parametrize("family", FAMILIES)
def test_leg_children_inherit_their_parents_links(family):
    # Without crossover or mutation every child is a copy of its parent, and with one
    # coordination per leg the link names the parent.
    config = small_config(
        family,
        **{
            "evolution.coordination_population": "12",
            "gp.crossover_rate": "0",
            "sine.crossover_rate": "0",
            "sine.mutation_rate": "0",
        },
    )
    algorithm = make_algorithm(config)
    state = algorithm.init(jax.random.PRNGKey(3))
    state = state._replace(links=jnp.arange(12, dtype=jnp.int32), leg_fitness=jnp.arange(12.0))
    batch = algorithm.phases["legs"].ask(jax.random.PRNGKey(4), state, algorithm.params(), 1)
    links = np.asarray(batch.pending)
    assert len(set(links.tolist())) < 12  # selection picked some parents twice
    for child, parent in enumerate(links):
        for c, p in zip(jax.tree.leaves(batch.gaits.leg), jax.tree.leaves(state.legs), strict=True):
            np.testing.assert_array_equal(c[child], p[parent])
        np.testing.assert_array_equal(
            batch.gaits.coordination.phase[child], state.coordinations.phase[parent]
        )
