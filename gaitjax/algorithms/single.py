"""What the two one-population algorithms share: a generational population with
tournament selection (as the GP module, section 3.1.3), evaluated whole every
generation.  ``Composite`` and ``Undecomposed`` differ only in their individuals and
how they vary them.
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
from gaitjax.evolution.generational import generational_step
from gaitjax.evolution.pytree import select_tree
from gaitjax.robot.fitness import Fitness
from gaitjax.robot.spec import Layout


class PopulationState(NamedTuple):
    """Attributes:
    population: the individuals, leading axis (pop,).
    fitness: (pop,) their fitness (meaningless before the first evaluation).
    """

    population: Any
    fitness: jax.Array


@dataclasses.dataclass(frozen=True)
class OnePopulation:
    """A generational algorithm over one population; subclasses say what an individual is.

    Attributes:
        family: the representation family.
        population: population size (static).
        generations: generations, the random first one included.
        tournament_size: tournament of the population.
        coordination: GA settings (used by individuals that hold a coordination).
        layout: the robot's legs and joints per leg (static shapes).
    """

    family: Family
    population: int
    generations: int
    tournament_size: int
    coordination: co.CoordinationConfig
    layout: Layout

    @classmethod
    def from_config(cls, family: Family, config: Config) -> OnePopulation:
        """The algorithm of ``config`` over ``family``."""
        e = config.evolution
        return cls(
            family,
            e.population,
            e.generations,
            e.tournament_size,
            config.coordination,
            robot_spec(config).layout,
        )

    def params(self) -> Params:
        return Params(self.family.params(), co.CoordinationRates.of(self.coordination))

    def init(self, key: jax.Array) -> PopulationState:
        population = self.random_individuals(key)
        return PopulationState(population, jnp.zeros(self.population, jnp.float32))

    @property
    def phases(self) -> dict[str, Phase]:
        return {"generation": Phase("generation", self.population, self._ask, self._tell)}

    def schedule(self) -> list[str]:
        return ["generation"] * self.generations

    def main_fitness(self, state: PopulationState) -> jax.Array:
        return state.fitness

    # -- what an individual is -------------------------------------------------------

    def random_individuals(self, key: jax.Array) -> Any:
        """The random first population, leading axis (population,)."""
        raise NotImplementedError

    def genomes(self, population: Any) -> Any:
        """The family genomes that selection looks at (GP's parsimony counts their size)."""
        raise NotImplementedError

    def vary(self, key: jax.Array, a: Any, b: Any, params: Params) -> tuple[Any, Any]:
        """Pairs of parents to pairs of children."""
        raise NotImplementedError

    # -- the generation --------------------------------------------------------------

    def _ask(self, key, state: PopulationState, params: Params, generation) -> Batch:
        genomes = self.genomes(state.population)
        children, _ = generational_step(
            key,
            state.population,
            lambda k, n: self.family.select(
                k, genomes, state.fitness, n, params.family, self.tournament_size
            ),
            lambda k, a, b: self.vary(k, a, b, params),
        )
        # The first generation is the random initial population, evaluated as it is.
        population = select_tree(generation == 0, state.population, children)
        return Batch(gaits=population, pending=None)

    def _tell(self, state, batch: Batch, fitness: Fitness, generation) -> PopulationState:
        return PopulationState(batch.gaits, fitness.total)
