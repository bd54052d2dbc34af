"""Representation families: what a joint function is and how a population of them breeds.

The paper's six algorithms are the grid {GP, sine} x {co-evolution, composite, none}.
This module is the first axis: a family says how to draw random joint functions, how
to evaluate them at given times, and how to select and vary them.  The second axis,
the decomposition, lives in ``gaitjax.algorithms`` and works with any family.

A family's genome for ``joints`` joint functions has leading axes (n, joints):
``gp.Programs`` (n, joints, max_len) for GP, float32 (n, joints, 4) for sine.  GP
with an evolved cadence (``gp.cadence``) adds one gene per leg pattern of k joints (3
on the paper's robot): ``Cadenced`` of programs (n, joints, max_len) and cadences
(n, joints // k).
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from gaitjax import gp
from gaitjax.evolution import sine
from gaitjax.evolution.coordination import blend_crossover
from gaitjax.evolution.selection import tournament
from gaitjax.robot.model import MAX_CADENCE, MIN_CADENCE


class Family(Protocol):
    """The interface every representation family implements."""

    #: Whether coordinations of this family's leg patterns evolve direction bits.
    directions: bool
    #: Whether its joint functions are periodic by construction (sine waves are, GP
    #: trees are not; see ``gaitjax.robot.gait.GaitConfig.cyclic_time``).
    periodic: bool

    def params(self) -> Any:
        """Traced variation parameters (a pytree of scalars)."""

    def init(self, key: jax.Array, shape: tuple[int, int]) -> Any:
        """Random genomes with leading axes ``shape`` = (n, joints)."""

    def joint_values(self, genome: Any, times: jax.Array) -> jax.Array:
        """Joint functions (..., joints) evaluated at their own times (..., joints, T)."""

    def select(
        self, key: jax.Array, genome: Any, fitness: jax.Array, n: int, params: Any, size: int
    ) -> jax.Array:
        """``n`` parent indices by tournament of ``size`` (fitness minimised)."""

    def vary(self, key: jax.Array, a: Any, b: Any, params: Any) -> tuple[Any, Any]:
        """Pairs of parents (n, joints, ...) to pairs of children."""

    def describe(self, genome: Any) -> list:
        """One individual's joint functions (joints, ...) in readable form."""

    def from_description(self, joints: list) -> Any:
        """The genome (joints, ...) of ``describe``'s readable form (formulas, parameters)."""

    def period(self, leg: Any) -> jax.Array | None:
        """The gait period (batch,) in seconds of leg patterns (batch, joints, ...) that
        carry their own, over which a coordination's phase shifts a leg; None where the
        family has none (the gait's ``period`` then holds)."""


class GPParams(NamedTuple):
    """Traced GP variation parameters."""

    parsimony_ratio: jax.Array
    crossover_rate: jax.Array
    mutation_rate: jax.Array
    max_depth: jax.Array
    internal_prob: jax.Array


@dataclasses.dataclass(frozen=True)
class GPFamily:
    """Joint functions as GP trees (section 3.1)."""

    config: gp.GPConfig
    directions: bool = True
    periodic: bool = False

    def params(self) -> GPParams:
        c = self.config
        return GPParams(
            jnp.float32(c.parsimony_ratio),
            jnp.float32(c.crossover_rate),
            jnp.float32(c.mutation_rate),
            jnp.int32(c.max_depth),
            jnp.float32(c.internal_prob),
        )

    def init(self, key: jax.Array, shape: tuple[int, int]) -> gp.Programs:
        c = self.config
        return gp.ramped_half_and_half(
            key, shape, max_len=c.max_len, min_depth=c.init_min_depth, max_depth=c.init_max_depth
        )

    def joint_values(self, genome: gp.Programs, times: jax.Array) -> jax.Array:
        return gp.evaluate_at(genome, times)

    def select(self, key, genome, fitness, n, params, size):
        # Proportional tournament (section 3.1.2): the parsimony criterion is the size
        # of the whole individual, all its trees together.
        total = gp.sizes(genome).reshape(fitness.shape[0], -1).sum(axis=1)
        return gp.proportional_tournament(
            key, fitness, total, n, tournament_size=size, parsimony_ratio=params.parsimony_ratio
        )

    def vary(self, key, a, b, params):
        return gp.vary(
            key,
            a,
            b,
            crossover_rate=params.crossover_rate,
            mutation_rate=params.mutation_rate,
            max_depth=params.max_depth,
            internal_prob=params.internal_prob,
            mutation_depth=self.config.mutation_depth,
        )

    def describe(self, genome: gp.Programs) -> list:
        return gp.to_infix(genome)

    def from_description(self, joints: list) -> gp.Programs:
        # Formulas print constants exactly as float32 (``gp.to_infix``), so parsing the
        # readable form gives back the very program.
        if not isinstance(joints, list | tuple) or not all(isinstance(j, str) for j in joints):
            raise ValueError(
                "GP joints must be a list of formulas (text); a sine gait needs a sine "
                "algorithm's config (e.g. default_config('sine'), or read_run(DIR).config)"
            )
        return gp.parse(list(joints), self.config.max_len)

    def period(self, leg: gp.Programs) -> None:
        return None


class Cadenced(NamedTuple):
    """GP leg patterns with an evolved cadence each.

    Attributes:
        programs: ``gp.Programs`` (n, joints, max_len).
        cadence: float32 (n, joints // k) Hz, one per leg pattern of k joints, in
            [``MIN_CADENCE``, ``MAX_CADENCE``].
    """

    programs: gp.Programs
    cadence: jax.Array


@dataclasses.dataclass(frozen=True)
class CadencedGPFamily(GPFamily):
    """GP trees whose leg pattern repeats with an evolved cadence (issue 27).

    A leg pattern's three trees see time wrapped over its own period, ``tau mod (1 /
    cadence)``, as fixed-period GP sees ``tau mod gait.period``; a coordination's phase
    shifts a leg by a share of that period (section 3.2.1: "one period of the
    corresponding single-leg motion").  The cadence spans the sine frequencies' range
    (``gaitjax.robot.model.MAX_CADENCE``; at least ``MIN_CADENCE``, one cycle per walk), so
    that Table 1's GP-against-sine question compares functions, not cadences.  It is
    bred with its trees: the first child of a pair keeps the first parent's cadence,
    the second the second's, each (with the GP crossover rate) replaced by one of the
    blend choices of equation (2), section 3.2.2, clipped into the range; then each is
    replaced by a fresh uniform cadence with ``cadence_mutation_rate``.
    """

    periodic: bool = True  # it wraps its own time
    #: Joints per leg pattern, k: the robot's (``gaitjax.robot.spec.Layout``).
    leg_joints: int = 3

    def init(self, key: jax.Array, shape: tuple[int, int]) -> Cadenced:
        tree_key, cadence_key = jax.random.split(key)
        legs = self._legs(shape[1])
        cadence = jax.random.uniform(
            cadence_key, (shape[0], legs), minval=MIN_CADENCE, maxval=MAX_CADENCE
        )
        return Cadenced(super().init(tree_key, shape), cadence)

    def joint_values(self, genome: Cadenced, times: jax.Array) -> jax.Array:
        per_joint = jnp.repeat(genome.cadence, self.leg_joints, axis=-1)  # (..., joints)
        period = 1.0 / per_joint[..., None]
        return gp.evaluate_at(genome.programs, jnp.mod(times, period))

    def select(self, key, genome, fitness, n, params, size):
        return super().select(key, genome.programs, fitness, n, params, size)

    def vary(self, key, a, b, params):
        tree_key, do_key, pick_key, fresh_key, new_key = jax.random.split(key, 5)
        programs_a, programs_b = super().vary(tree_key, a.programs, b.programs, params)
        pairs = a.cadence.shape[0]
        cross = jax.random.uniform(do_key, (2, pairs, 1)) < params.crossover_rate
        parents = jnp.stack([a.cadence, b.cadence])
        # Both children choose among the blend choices of (a, b), each its own pick.
        pair = (
            jnp.broadcast_to(a.cadence, parents.shape),
            jnp.broadcast_to(b.cadence, parents.shape),
        )
        blended = blend_crossover(pick_key, *pair, MIN_CADENCE, MAX_CADENCE)
        child = jnp.where(cross, blended, parents)
        renew = jax.random.uniform(fresh_key, child.shape) < self.config.cadence_mutation_rate
        fresh = jax.random.uniform(new_key, child.shape, minval=MIN_CADENCE, maxval=MAX_CADENCE)
        child = jnp.where(renew, fresh, child)  # all three within the range
        return Cadenced(programs_a, child[0]), Cadenced(programs_b, child[1])

    def describe(self, genome: Cadenced) -> list:
        formulas = gp.to_infix(genome.programs)
        cadence = np.repeat(np.asarray(genome.cadence), self.leg_joints)
        return [
            {"formula": f, "cadence_hz": exact_float(c)}
            for f, c in zip(formulas, cadence, strict=True)
        ]

    def from_description(self, joints: list) -> Cadenced:
        try:
            formulas = [joint["formula"] for joint in joints]
            cadence = np.asarray([float(j["cadence_hz"]) for j in joints], np.float64)
        except (KeyError, TypeError, ValueError, OverflowError):
            raise ValueError(
                'GP joints with a cadence must each give {"formula": text, "cadence_hz": '
                "number} (gp.cadence=true)"
            ) from None
        programs = super().from_description(formulas)
        legs = cadence.astype(np.float32).reshape(self._legs(len(joints)), self.leg_joints)
        if not (legs == legs[:, :1]).all():
            raise ValueError("the joints of one leg pattern must share one cadence_hz")
        low, high = np.float32(MIN_CADENCE), np.float32(MAX_CADENCE)
        if not ((legs >= low) & (legs <= high)).all():
            raise ValueError(f"cadence_hz must lie in [{low}, {high}]")
        return Cadenced(programs, jnp.asarray(legs[:, 0]))

    def period(self, leg: Cadenced) -> jax.Array:
        return 1.0 / leg.cadence[..., 0]

    def _legs(self, joints: int) -> int:
        """Leg patterns of k joints in a genome of ``joints`` joint functions."""
        if joints % self.leg_joints:
            raise ValueError(
                f"a cadenced genome holds whole legs of {self.leg_joints} joints, got "
                f"{joints} joints"
            )
        return joints // self.leg_joints


@dataclasses.dataclass(frozen=True)
class SineFamily:
    """Joint functions as sine waves (section 4.2); coordinations use phases only."""

    config: sine.SineConfig
    periodic: bool = True

    @property
    def directions(self) -> bool:
        return self.config.directions

    def params(self) -> sine.SineRates:
        return sine.SineRates.of(self.config)

    def init(self, key: jax.Array, shape: tuple[int, int]) -> jax.Array:
        return sine.random_sines(key, shape)

    def joint_values(self, genome: jax.Array, times: jax.Array) -> jax.Array:
        return sine.sine_values(genome, times)

    def select(self, key, genome, fitness, n, params, size):
        return tournament(key, fitness, n, size=size)

    def vary(self, key, a, b, params):
        return sine.vary(key, a, b, params)

    def describe(self, genome: jax.Array) -> list:
        values = np.asarray(genome)
        return [
            {name: exact_float(v) for name, v in zip(sine.PARAMS, joint, strict=True)}
            for joint in values
        ]

    def period(self, leg: jax.Array) -> None:
        return None

    def from_description(self, joints: list) -> jax.Array:
        def number(value: Any) -> bool:
            return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))

        wanted = set(sine.PARAMS)
        if not all(
            isinstance(joint, Mapping)
            and set(joint) == wanted
            and all(number(v) for v in joint.values())
            for joint in joints
        ):
            raise ValueError(
                f"sine joints must each give {', '.join(sine.PARAMS)} as numbers, and "
                "nothing else; a GP gait (formulas) needs a GP algorithm's config"
            )
        try:
            rows = np.asarray([[float(joint[name]) for name in sine.PARAMS] for joint in joints])
        except OverflowError:  # an int beyond any float: 10**400
            raise ValueError("sine parameters must be finite float32 numbers") from None
        with np.errstate(over="ignore"):
            rows = rows.astype(np.float32)
        if not np.all(np.isfinite(rows)):
            raise ValueError("sine parameters must be finite float32 numbers")
        low, high = np.asarray(sine.LOWER), np.asarray(sine.UPPER)
        if not np.all((rows >= low) & (rows <= high)):
            bounds = ", ".join(
                f"{name} {lo:g} to {hi:g}"
                for name, lo, hi in zip(sine.PARAMS, low, high, strict=True)
            )
            raise ValueError(f"sine parameters lie outside their bounds ({bounds})")
        return jnp.asarray(rows)


def exact_float(value: Any) -> float:
    """A float32 as the shortest decimal that reads back as the same float32: short in
    JSON, and exact (a rounded phase or constant is another gait to contact physics)."""
    return float(str(np.float32(value)))


def make_family(
    name: str, gp_config: gp.GPConfig, sine_config: sine.SineConfig, leg_joints: int = 3
) -> Family:
    """The family called ``name`` ("gp" or "sine") with its settings, for legs of
    ``leg_joints`` joints (the robot's; 3 on the paper's)."""
    if name == "gp":
        if gp_config.cadence:
            return CadencedGPFamily(gp_config, leg_joints=leg_joints)
        return GPFamily(gp_config)
    if name == "sine":
        return SineFamily(sine_config)
    raise ValueError(f"unknown family {name!r}")
