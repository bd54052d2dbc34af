"""Co-evolution of single-leg patterns and coordinations (Černý & Kubalík, section 3.3).

Two populations: single-leg patterns (GP trees or sine parameters), bred
generationally, and coordinations, bred by a steady-state GA.  Every leg pattern has
exactly one link to a coordination; a coordination may have 0 to many.

- Start: every leg pattern is linked to a uniformly random coordination.
- Leg phase (``legs``): a new generation of leg patterns; each child inherits the link
  of the parent whose other genes it carries, and is simulated with that coordination.
  The first leg phase evaluates the random initial population; each coordination then
  takes the best fitness among the patterns linked to it.
- GA phase (``coordinations``): ``coordination_children`` new coordinations, bred from
  the GA population by tournament, each simulated with ``coordination_candidates`` leg
  patterns: the population's best and others picked by tournament.  Its fitness is the
  best of those results.  The children are then inserted one by one, each in place of
  the then-worst coordination (steady state, section 3.2.3).  A child is linked to the
  candidate it did best with, when that beats the candidate's present pairing (a
  better pairing is never broken), or always with ``link_unconditionally``.  Leg
  patterns linked to a deleted coordination are relinked to the best coordination
  then in the population.
- Coordinations without any link are penalised (their fitness plus the worst fitness
  plus one), so they compete among themselves but always lose to linked ones.
- Schedule (section 5.2): ``startup_generations`` leg phases, then repeatedly
  ``generations_per_phase`` leg phases followed by one GA phase.

The children of one GA phase are bred from the GA population as it stands, so that
all their simulations run in one batch; their insertion is sequential, as in a
steady-state GA.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from gaitjax.algorithms.base import Batch, Params, Phase
from gaitjax.config import Config, EvolutionConfig, robot_spec
from gaitjax.evolution import coordination as co
from gaitjax.evolution.families import Family
from gaitjax.evolution.generational import generational_step
from gaitjax.evolution.pytree import select_tree, take
from gaitjax.evolution.selection import tournament
from gaitjax.robot.fitness import Fitness
from gaitjax.robot.gait import DecomposedGait
from gaitjax.robot.spec import Layout


class CoevolutionState(NamedTuple):
    """Attributes:
    legs: single-leg patterns, leading axes (n_legs, 3).
    leg_fitness: (n_legs,) fitness of each pattern with its linked coordination.
    links: (n_legs,) int32 index of each pattern's coordination.
    coordinations: (n_coordinations,) the GA population.
    coordination_fitness: (n_coordinations,) fitness set when each was made (not yet
        penalised for missing links).
    """

    legs: Any
    leg_fitness: jax.Array
    links: jax.Array
    coordinations: co.Coordination
    coordination_fitness: jax.Array


class GAPending(NamedTuple):
    """What the GA phase's tell needs: the children and who they were tried with."""

    children: co.Coordination
    candidates: jax.Array  # (children, candidates) leg indices


def penalised_fitness(fitness: jax.Array, links: jax.Array, worst_fitness: float) -> jax.Array:
    """Coordination fitness with unlinked ones pushed above every linked one.

    Args:
        fitness: (n_coordinations,) raw fitness, at most ``worst_fitness``.
        links: (n_legs,) the legs' links; entries ``>= n_coordinations`` are ignored.
        worst_fitness: the largest raw fitness there is.

    Returns:
        (n_coordinations,) fitness + (worst + 1 where unlinked).
    """
    has_link = jnp.zeros(fitness.shape[0], bool).at[links].set(True, mode="drop")
    return fitness + jnp.where(has_link, 0.0, worst_fitness + 1.0)


@dataclasses.dataclass(frozen=True)
class Coevolution:
    """Co-evolution of a family's single-leg patterns with coordinations."""

    family: Family
    evolution: EvolutionConfig
    coordination: co.CoordinationConfig
    worst_fitness: float
    layout: Layout

    @classmethod
    def from_config(cls, family: Family, config: Config) -> Coevolution:
        """The algorithm of ``config`` over ``family``."""
        return cls(
            family,
            config.evolution,
            config.coordination,
            config.fitness.worst_fitness,
            robot_spec(config).layout,
        )

    def params(self) -> Params:
        return Params(self.family.params(), co.CoordinationRates.of(self.coordination))

    def init(self, key: jax.Array) -> CoevolutionState:
        e = self.evolution
        leg_key, coordination_key, link_key = jax.random.split(key, 3)
        return CoevolutionState(
            legs=self.family.init(leg_key, (e.population, self.layout.leg_joints)),
            leg_fitness=jnp.zeros(e.population, jnp.float32),
            links=jax.random.randint(link_key, (e.population,), 0, e.coordination_population),
            coordinations=co.random_coordination(
                coordination_key,
                e.coordination_population,
                legs=self.layout.legs,
                directions=self.family.directions,
            ),
            coordination_fitness=jnp.zeros(e.coordination_population, jnp.float32),
        )

    @property
    def phases(self) -> dict[str, Phase]:
        e = self.evolution
        return {
            "legs": Phase("legs", e.population, self._ask_legs, self._tell_legs),
            "coordinations": Phase(
                "coordinations",
                e.coordination_children * e.coordination_candidates,
                self._ask_coordinations,
                self._tell_coordinations,
                counts_generation=False,
            ),
        }

    def schedule(self) -> list[str]:
        e = self.evolution
        out = []
        for g in range(1, e.generations + 1):
            out.append("legs")
            after_startup = g - e.startup_generations
            if after_startup > 0 and after_startup % e.generations_per_phase == 0:
                out.append("coordinations")
        return out

    def main_fitness(self, state: CoevolutionState) -> jax.Array:
        return state.leg_fitness

    # -- leg phase -------------------------------------------------------------

    def _ask_legs(self, key, state: CoevolutionState, params: Params, generation) -> Batch:
        size = self.evolution.tournament_size
        children, parents = generational_step(
            key,
            state.legs,
            lambda k, n: self.family.select(
                k, state.legs, state.leg_fitness, n, params.family, size
            ),
            lambda k, a, b: self.family.vary(k, a, b, params.family),
        )
        first = generation == 0
        legs = select_tree(first, state.legs, children)
        links = jnp.where(first, state.links, state.links[parents])
        gaits = DecomposedGait(legs, take(state.coordinations, links))
        return Batch(gaits=gaits, pending=links)

    def _tell_legs(self, state, batch: Batch, fitness: Fitness, generation) -> CoevolutionState:
        links = batch.pending
        n = self.evolution.coordination_population
        # After the first evaluation a coordination is worth its best linked pattern.
        best_linked = jax.ops.segment_min(fitness.total, links, num_segments=n)
        initial = jnp.minimum(best_linked, self.worst_fitness)
        return state._replace(
            legs=batch.gaits.leg,
            leg_fitness=fitness.total,
            links=links,
            coordination_fitness=jnp.where(generation == 0, initial, state.coordination_fitness),
        )

    # -- GA phase --------------------------------------------------------------

    def _ask_coordinations(self, key, state: CoevolutionState, params: Params, generation) -> Batch:
        e = self.evolution
        breed_key, candidate_key = jax.random.split(key)
        fitness = penalised_fitness(state.coordination_fitness, state.links, self.worst_fitness)
        children = co.breed(
            breed_key,
            state.coordinations,
            fitness,
            e.coordination_children,
            params.coordination,
            tournament_size=self.coordination.tournament_size,
            directions=self.family.directions,
        )
        best = jnp.argmin(state.leg_fitness).astype(jnp.int32)
        others = tournament(
            candidate_key,
            state.leg_fitness,
            e.coordination_children * (e.coordination_candidates - 1),
            size=e.tournament_size,
        ).reshape(e.coordination_children, e.coordination_candidates - 1)
        candidates = jnp.concatenate([jnp.full((e.coordination_children, 1), best), others], axis=1)
        child_of_pair = jnp.repeat(jnp.arange(e.coordination_children), e.coordination_candidates)
        gaits = DecomposedGait(
            take(state.legs, candidates.reshape(-1)), take(children, child_of_pair)
        )
        return Batch(gaits=gaits, pending=GAPending(children, candidates))

    def _tell_coordinations(self, state, batch: Batch, fitness: Fitness, generation):
        e = self.evolution
        pending: GAPending = batch.pending
        results = fitness.total.reshape(e.coordination_children, e.coordination_candidates)
        child_fitness = results.min(axis=1)
        best_column = results.argmin(axis=1)
        partner = jnp.take_along_axis(pending.candidates, best_column[:, None], axis=1)[:, 0]
        legs_index = jnp.arange(e.population)

        def insert(s: CoevolutionState, child):
            genome, value, leg = child
            slot = jnp.argmax(
                penalised_fitness(s.coordination_fitness, s.links, self.worst_fitness)
            )
            orphans = s.links == slot
            coordinations = jax.tree.map(lambda p, c: p.at[slot].set(c), s.coordinations, genome)
            coordination_fitness = s.coordination_fitness.at[slot].set(value)
            improves = (value < s.leg_fitness[leg]) | e.link_unconditionally
            links = jnp.where(improves & (legs_index == leg), slot, s.links)
            leg_fitness = s.leg_fitness.at[leg].set(jnp.where(improves, value, s.leg_fitness[leg]))
            orphans = orphans & ~(improves & (legs_index == leg))
            # Relink the deleted coordination's patterns to the best one now present.
            others = jnp.where(orphans, e.coordination_population, links)  # no link
            best = jnp.argmin(penalised_fitness(coordination_fitness, others, self.worst_fitness))
            links = jnp.where(orphans, best, links).astype(jnp.int32)
            return s._replace(
                coordinations=coordinations,
                coordination_fitness=coordination_fitness,
                links=links,
                leg_fitness=leg_fitness,
            ), None

        state, _ = jax.lax.scan(insert, state, (pending.children, child_fitness, partner))
        return state
