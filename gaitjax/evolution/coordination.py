"""The GA module's coordination strategies (Černý & Kubalík, section 3.2).

A coordination deploys one single-leg motion pattern to the robot's legs, four on the
paper's.  Its chromosome is ``[d1..d4 | phi1..phi4]`` (equation 1): a direction bit per leg
(1 = reverse: the leg's joint functions get negated time, a mirrored motion, so legs
on one side pull while the others push) and a phase in <0, 1> per leg, which shifts
the leg's motion within one gait period.  Sine patterns use the phases only
(section 4.2.1): their direction bits stay 0.

Operators (section 3.2.2): one-point crossover on the bits, the blend crossover of
equation (2) on the phases, bit-flip mutation, and phase mutation by a fresh uniform
value.  Parents are chosen by tournament (``CoordinationConfig.tournament_size``,
section 5.2); the GA is steady state (section 3.2.3, see
``gaitjax.algorithms.coevolution``).  The operators take their settings as arguments;
their defaults live in ``CoordinationConfig`` only.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from gaitjax.checks import at_least, probabilities
from gaitjax.evolution.pytree import take
from gaitjax.evolution.selection import tournament


class Coordination(NamedTuple):
    """Coordination strategies; leading axes are free.

    Attributes:
        direction: (..., legs) int32, 0 direct, 1 reverse.
        phase: (..., legs) float32 in [0, 1].
    """

    direction: jax.Array
    phase: jax.Array


@dataclasses.dataclass(frozen=True)
class CoordinationConfig:
    """GA settings.  The paper gives the tournament size only (section 5.2).

    Whether direction bits evolve is the family's choice (``Family.directions``).

    Attributes:
        tournament_size: tournament of the GA population (section 5.2: 3).
        crossover_rate: probability that a child comes from crossover rather than a copy
            of its first parent.  Not in the paper; 0.9 is the customary GA value.
        mutation_rate: per-gene probability of a bit flip or a fresh phase.  Not in the
            paper; 1/8, one of the 8 genes per child on average, the customary 1/L.
    """

    tournament_size: int = 3
    crossover_rate: float = 0.9
    mutation_rate: float = 0.125

    def __post_init__(self):
        at_least(self, tournament_size=1)
        probabilities(self, "crossover_rate", "mutation_rate")


class CoordinationRates(NamedTuple):
    """Traced rates (changing them recompiles nothing)."""

    crossover: jax.Array
    mutation: jax.Array

    @classmethod
    def of(cls, config: CoordinationConfig) -> CoordinationRates:
        return cls(jnp.float32(config.crossover_rate), jnp.float32(config.mutation_rate))


def random_coordination(key: jax.Array, n: int, *, legs: int, directions: bool) -> Coordination:
    """Uniformly random coordinations (section 3.2.3).

    Args:
        key: PRNG key.
        n: how many (static).
        legs: the robot's legs (static): bits and phases per coordination.
        directions: draw direction bits; otherwise all 0 (``Family.directions``).

    Returns:
        ``Coordination`` with leading axis (n,).
    """
    bit_key, phase_key = jax.random.split(key)
    direction = jax.random.bernoulli(bit_key, 0.5, (n, legs)).astype(jnp.int32)
    if not directions:
        direction = jnp.zeros_like(direction)
    return Coordination(direction, jax.random.uniform(phase_key, (n, legs)))


def one_point_crossover(key: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array:
    """One-point crossover of bit strings: the child takes ``a`` before a cut and ``b`` after.

    Args:
        key: PRNG key.
        a, b: (n, L) parents.

    Returns:
        (n, L) children; the cut lies between genes, at 1..L-1.
    """
    length = a.shape[-1]
    cut = jax.random.randint(key, a.shape[:-1] + (1,), 1, length)
    return jnp.where(jnp.arange(length) < cut, a, b)


def blend_choices(a: jax.Array, b: jax.Array) -> jax.Array:
    """The five candidate child phases of equation (2), stacked on a new last axis.

    ``{p1, p2, (p1 + p2) / 2, min - range / 2, max + range / 2}``, range = |p1 - p2|;
    not yet brought back into [0, 1].
    """
    low, high = jnp.minimum(a, b), jnp.maximum(a, b)
    half_range = 0.5 * (high - low)
    return jnp.stack([a, b, 0.5 * (a + b), low - half_range, high + half_range], axis=-1)


def blend_crossover(
    key: jax.Array, a: jax.Array, b: jax.Array, low: float = 0.0, high: float = 1.0
) -> jax.Array:
    """Blend crossover of phases (equation 2): each child phase is one of the five choices
    picked uniformly, then clipped into [0, 1] ("adjusted to fall into the interval of
    admissible values").

    Args:
        key: PRNG key.
        a, b: (n, L) parent phases in [0, 1].
        low, high: the admissible interval, [0, 1] for phases (another real gene bred
            the same way, such as a cadence, gives its own).

    Returns:
        (n, L) child phases in [low, high].
    """
    choice = jax.random.randint(key, a.shape + (1,), 0, 5)
    picked = jnp.take_along_axis(blend_choices(a, b), choice, axis=-1)[..., 0]
    return jnp.clip(picked, low, high)


def crossover(
    key: jax.Array, a: Coordination, b: Coordination, rate: jax.Array, *, directions: bool
) -> Coordination:
    """Crossover of coordinations: one-point on bits, blend on phases (section 3.2.2).

    Args:
        key: PRNG key.
        a, b: parents with leading axis (n,).
        rate: probability of crossover; otherwise the child copies ``a``.
        directions: whether bits evolve (False keeps them as they are).

    Returns:
        (n,) children.
    """
    do_key, bit_key, phase_key = jax.random.split(key, 3)
    do = jax.random.bernoulli(do_key, rate, a.phase.shape[:-1])[..., None]
    direction = (
        one_point_crossover(bit_key, a.direction, b.direction) if directions else a.direction
    )
    phase = blend_crossover(phase_key, a.phase, b.phase)
    return Coordination(jnp.where(do, direction, a.direction), jnp.where(do, phase, a.phase))


def mutate(key: jax.Array, c: Coordination, rate: jax.Array, *, directions: bool) -> Coordination:
    """Bit-flip mutation of directions and fresh uniform phases, each gene with ``rate``.

    Args:
        key: PRNG key.
        c: coordinations with leading axis (n,).
        rate: per-gene mutation probability.
        directions: whether bits evolve.

    Returns:
        Mutated coordinations, bits still bits and phases in [0, 1].
    """
    flip_key, phase_key, fresh_key = jax.random.split(key, 3)
    direction = c.direction
    if directions:
        flip = jax.random.bernoulli(flip_key, rate, direction.shape)
        direction = jnp.where(flip, 1 - direction, direction)
    renew = jax.random.bernoulli(phase_key, rate, c.phase.shape)
    phase = jnp.where(renew, jax.random.uniform(fresh_key, c.phase.shape), c.phase)
    return Coordination(direction, phase)


def vary(
    key: jax.Array, a: Coordination, b: Coordination, rates: CoordinationRates, *, directions: bool
) -> Coordination:
    """Crossover of ``a`` with ``b`` followed by mutation: how every new coordination is made."""
    cross_key, mutate_key = jax.random.split(key)
    child = crossover(cross_key, a, b, rates.crossover, directions=directions)
    return mutate(mutate_key, child, rates.mutation, directions=directions)


def breed(
    key: jax.Array,
    population: Coordination,
    fitness: jax.Array,
    n: int,
    rates: CoordinationRates,
    *,
    tournament_size: int,
    directions: bool,
) -> Coordination:
    """Makes ``n`` new coordinations from tournament-selected parents.

    Args:
        key: PRNG key.
        population: (pop,) coordinations.
        fitness: (pop,) their fitness, minimised (unlinked ones already penalised).
        n: children to make (static).
        rates: crossover and mutation rates.
        tournament_size: static.
        directions: whether bits evolve.

    Returns:
        (n,) children, to be evaluated and inserted in the place of the worst
        (``gaitjax.algorithms.coevolution``).
    """
    first_key, second_key, vary_key = jax.random.split(key, 3)
    first = tournament(first_key, fitness, n, size=tournament_size)
    second = tournament(second_key, fitness, n, size=tournament_size)
    return vary(
        vary_key, take(population, first), take(population, second), rates, directions=directions
    )
