"""Motion primitives by re-evolving coordination only (Černý & Kubalík, section 6).

The paper's conclusion proposes that a robot changes "the direction of its motion
just by evolving new leg-synchronizing strategy in GA-module for the fixed single-leg
motion patterns".  This algorithm does that: the single-leg patterns of a finished
co-evolution run are frozen (its best leg, or its best k), and only coordinations
evolve, by the paper's GA module (section 3.2.3) and its operators
(``gaitjax.evolution.coordination``), on the primitive's task (``gaitjax.robot.tasks``).

- Initial phase (``initial``): every coordination of a random population is simulated
  with every frozen leg; its fitness is the best of those.
- GA phase (``coordinations``): ``coordination_children`` children bred by tournament,
  each simulated with every frozen leg and worth the best result; they are inserted one
  by one, each in place of the then-worst coordination (steady state, as in the
  co-evolution's GA phase).
- Schedule: the initial phase, then ``primitive.generations`` GA phases.

A gait is a frozen leg with a coordination: a ``DecomposedGait``, so a primitive run
has the files, checkpoints, resume and replay of any run.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from gaitjax.algorithms.base import Batch, Params, Phase
from gaitjax.config import Config, robot_spec
from gaitjax.evolution import coordination as co
from gaitjax.evolution.families import Family
from gaitjax.evolution.pytree import take
from gaitjax.robot.fitness import Fitness
from gaitjax.robot.gait import DecomposedGait
from gaitjax.robot.spec import Layout


class PrimitiveState(NamedTuple):
    """Attributes:
    coordinations: (n_coordinations,) the GA population.
    fitness: (n_coordinations,) each one's best fitness over the frozen legs.
    """

    coordinations: co.Coordination
    fitness: jax.Array


@dataclasses.dataclass(frozen=True)
class FrozenLegs:
    """Coordinations evolved for fixed single-leg patterns.

    Attributes:
        family: the legs' representation.
        legs: the frozen patterns, leading axes (k, 3).
        n_legs: k (static).
        population: coordinations in the GA population.
        children: coordinations bred per GA phase.
        generations: GA phases after the initial one.
        coordination: the GA's settings.
        layout: the robot's legs and joints per leg (static shapes).
    """

    family: Family
    legs: Any
    n_legs: int
    population: int
    children: int
    generations: int
    coordination: co.CoordinationConfig
    layout: Layout

    @classmethod
    def from_config(cls, family: Family, config: Config, legs: Any) -> FrozenLegs:
        """The primitive of ``config`` over ``legs`` (leading axes (k, 3))."""
        e = config.evolution
        return cls(
            family=family,
            legs=legs,
            n_legs=int(jax.tree.leaves(legs)[0].shape[0]),
            population=e.coordination_population,
            children=e.coordination_children,
            generations=config.primitive.generations,
            coordination=config.coordination,
            layout=robot_spec(config).layout,
        )

    def params(self) -> Params:
        return Params(self.family.params(), co.CoordinationRates.of(self.coordination))

    def init(self, key: jax.Array) -> PrimitiveState:
        return PrimitiveState(
            coordinations=co.random_coordination(
                key, self.population, legs=self.layout.legs, directions=self.family.directions
            ),
            fitness=jnp.zeros(self.population, jnp.float32),
        )

    @property
    def phases(self) -> dict[str, Phase]:
        return {
            "initial": Phase(
                "initial", self.population * self.n_legs, self._ask_initial, self._tell_initial
            ),
            "coordinations": Phase(
                "coordinations",
                self.children * self.n_legs,
                self._ask_children,
                self._tell_children,
            ),
        }

    def schedule(self) -> list[str]:
        return ["initial"] + ["coordinations"] * self.generations

    def main_fitness(self, state: PrimitiveState) -> jax.Array:
        return state.fitness

    def _with_every_leg(self, coordinations: co.Coordination) -> DecomposedGait:
        """Each coordination with each frozen leg, coordination-major: (n x k,)."""
        n = jax.tree.leaves(coordinations)[0].shape[0]
        legs = jnp.tile(jnp.arange(self.n_legs), n)
        which = jnp.repeat(jnp.arange(n), self.n_legs)
        return DecomposedGait(take(self.legs, legs), take(coordinations, which))

    def _best_over_legs(self, fitness: Fitness) -> jax.Array:
        return fitness.total.reshape(-1, self.n_legs).min(axis=1)

    def _ask_initial(self, key, state: PrimitiveState, params: Params, generation) -> Batch:
        return Batch(gaits=self._with_every_leg(state.coordinations), pending=None)

    def _tell_initial(self, state, batch: Batch, fitness: Fitness, generation) -> PrimitiveState:
        return state._replace(fitness=self._best_over_legs(fitness))

    def _ask_children(self, key, state: PrimitiveState, params: Params, generation) -> Batch:
        children = co.breed(
            key,
            state.coordinations,
            state.fitness,
            self.children,
            params.coordination,
            tournament_size=self.coordination.tournament_size,
            directions=self.family.directions,
        )
        return Batch(gaits=self._with_every_leg(children), pending=children)

    def _tell_children(self, state, batch: Batch, fitness: Fitness, generation):
        def insert(s: PrimitiveState, child):
            genome, value = child
            slot = jnp.argmax(s.fitness)
            return s._replace(
                coordinations=jax.tree.map(lambda p, c: p.at[slot].set(c), s.coordinations, genome),
                fitness=s.fitness.at[slot].set(value),
            ), None

        state, _ = jax.lax.scan(insert, state, (batch.pending, self._best_over_legs(fitness)))
        return state
