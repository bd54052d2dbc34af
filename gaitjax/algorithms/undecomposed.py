"""No decomposition (sections 4.1.2 and 4.2.3): one population whose individuals each
hold a joint function for every joint of the robot (12 on the paper's: 4 legs x 3
joints), bred by the family's own operators."""

from __future__ import annotations

import dataclasses

import jax

from gaitjax.algorithms.base import Params
from gaitjax.algorithms.single import OnePopulation


@dataclasses.dataclass(frozen=True)
class Undecomposed(OnePopulation):
    """A generational population of whole-robot genomes."""

    def random_individuals(self, key: jax.Array):
        leg_key, _ = jax.random.split(key)  # the split keeps composite's key stream
        return self.family.init(leg_key, (self.population, self.layout.joints))

    def genomes(self, population):
        return population

    def vary(self, key, a, b, params: Params):
        return self.family.vary(key, a, b, params.family)
