"""Composite individuals (sections 4.1.1 and 4.2.2): one population whose individuals
each hold a single-leg pattern and a coordination.

A child's leg pattern comes from the family's crossover of its parents' patterns, and
its coordination from the GA's crossover and mutation of theirs.  The two stay linked
whether or not the pairing is good (section 4.1.1).
"""

from __future__ import annotations

import dataclasses

import jax

from gaitjax.algorithms.base import Params
from gaitjax.algorithms.single import OnePopulation
from gaitjax.evolution import coordination as co
from gaitjax.robot.gait import DecomposedGait


@dataclasses.dataclass(frozen=True)
class Composite(OnePopulation):
    """A generational population of ``DecomposedGait`` individuals."""

    def random_individuals(self, key: jax.Array) -> DecomposedGait:
        leg_key, coordination_key = jax.random.split(key)
        return DecomposedGait(
            self.family.init(leg_key, (self.population, self.layout.leg_joints)),
            co.random_coordination(
                coordination_key,
                self.population,
                legs=self.layout.legs,
                directions=self.family.directions,
            ),
        )

    def genomes(self, population: DecomposedGait):
        return population.leg

    def vary(self, key, a: DecomposedGait, b: DecomposedGait, params: Params):
        leg_key, first_key, second_key = jax.random.split(key, 3)
        leg_a, leg_b = self.family.vary(leg_key, a.leg, b.leg, params.family)

        def coordination(k, x, y):
            return co.vary(k, x, y, params.coordination, directions=self.family.directions)

        return (
            DecomposedGait(leg_a, coordination(first_key, a.coordination, b.coordination)),
            DecomposedGait(leg_b, coordination(second_key, b.coordination, a.coordination)),
        )
