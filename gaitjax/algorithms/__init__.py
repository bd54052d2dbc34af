"""The six algorithms of Table 1: the grid {GP, sine} x {co-evolution, composite, none}.

``ALGORITHMS`` (from ``gaitjax.evolution.registry``) maps each ``--algo`` key to its (family,
decomposition) cell; ``make_algorithm(config)`` builds the cell: the family from
``gaitjax.evolution.families``, the decomposition from ``DECOMPOSITION_CLASSES``.  A new family
or decomposition adds a row or a column, and the tests, parametrised over the
registry, cover it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from gaitjax.algorithms.base import Algorithm, Batch, Params, Phase
from gaitjax.algorithms.coevolution import Coevolution
from gaitjax.algorithms.composite import Composite
from gaitjax.algorithms.primitive import FrozenLegs
from gaitjax.algorithms.undecomposed import Undecomposed
from gaitjax.config import Config, robot_spec
from gaitjax.evolution.families import Family, make_family
from gaitjax.evolution.registry import ALGORITHMS, DECOMPOSITIONS, FAMILIES, PAPER_NAMES
from gaitjax.robot.gait import GaitBuilder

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
    """The algorithm of ``config.algo``, built from ``config``; with frozen legs
    (``config.primitive.legs``), the GA-only search of a motion primitive."""
    _, decomposition = ALGORITHMS[config.algo]
    family = config_family(config)
    if config.primitive.legs:
        return FrozenLegs.from_config(family, config, frozen_legs(family, config))
    return DECOMPOSITION_CLASSES[decomposition].from_config(family, config)


def config_family(config: Config) -> Family:
    """The representation family of ``config.algo``, for its robot's legs."""
    family_name, _ = ALGORITHMS[config.algo]
    leg_joints = robot_spec(config).layout.leg_joints
    return make_family(family_name, config.gp, config.sine, leg_joints=leg_joints)


def frozen_legs(family: Family, config: Config):
    """The legs of ``config.primitive.legs`` as one genome, leading axes (k, joints per leg).

    Raises:
        ValueError: a leg is not a readable single-leg pattern of the family.
    """
    legs = []
    for i, description in enumerate(config.primitive.leg_descriptions()):
        try:
            leg = family.from_description(description)
        except ValueError as error:
            # The first line: a formula's caret display does not fit a one-line error.
            first = (str(error).splitlines() or [""])[0].rstrip(":")
            raise ValueError(f"primitive.legs: leg {i}: {first}") from None
        joints = robot_spec(config).layout.leg_joints
        if jax.tree.leaves(leg)[0].shape[0] != joints:
            raise ValueError(f"primitive.legs: leg {i} has not {joints} joints")
        legs.append(leg)
    return jax.tree.map(lambda *x: jnp.stack(x), *legs)


def make_builder(config: Config) -> GaitBuilder:
    """The gait builder of ``config``: how its algorithm's gaits become joint targets."""
    return GaitBuilder(
        family=config_family(config),
        steps=config.fitness.total_steps,
        control_hz=config.fitness.control_hz,
        period=config.gait.period,
        cyclic_time=config.gait.cyclic_time,
        layout=robot_spec(config).layout,
    )
