"""The six algorithms of Table 1: the grid {GP, sine} x {co-evolution, composite, none}.

``ALGORITHMS`` (from ``gaitjax.grid``) maps each ``--algo`` key to its (family,
decomposition) cell; ``make_algorithm(config)`` builds the cell: the family from
``gaitjax.families``, the decomposition from ``DECOMPOSITION_CLASSES``.  A new family
or decomposition adds a row or a column, and the tests, parametrised over the
registry, cover it.
"""

from __future__ import annotations

from gaitjax.algorithms.base import Algorithm, Batch, Params, Phase
from gaitjax.algorithms.coevolution import Coevolution
from gaitjax.algorithms.composite import Composite
from gaitjax.algorithms.undecomposed import Undecomposed
from gaitjax.config import Config
from gaitjax.families import make_family
from gaitjax.gait import GaitBuilder
from gaitjax.grid import ALGORITHMS, DECOMPOSITIONS, FAMILIES, PAPER_NAMES

#: Decomposition -> its algorithm class (each has ``from_config(family, config)``).
DECOMPOSITION_CLASSES = {
    "coevolution": Coevolution,
    "composite": Composite,
    "none": Undecomposed,
}

__all__ = [
    "ALGORITHMS",
    "DECOMPOSITIONS",
    "DECOMPOSITION_CLASSES",
    "FAMILIES",
    "PAPER_NAMES",
    "Algorithm",
    "Batch",
    "Params",
    "Phase",
    "make_algorithm",
    "make_builder",
]


def make_algorithm(config: Config) -> Algorithm:
    """The algorithm of ``config.algo``, built from ``config``."""
    family_name, decomposition = ALGORITHMS[config.algo]
    family = make_family(family_name, config.gp, config.sine)
    return DECOMPOSITION_CLASSES[decomposition].from_config(family, config)


def make_builder(config: Config) -> GaitBuilder:
    """The gait builder of ``config``: how its algorithm's gaits become joint targets."""
    family_name, _ = ALGORITHMS[config.algo]
    return GaitBuilder(
        family=make_family(family_name, config.gp, config.sine),
        steps=config.fitness.total_steps,
        control_hz=config.fitness.control_hz,
        period=config.gait.period,
        cyclic_time=config.gait.cyclic_time,
    )
