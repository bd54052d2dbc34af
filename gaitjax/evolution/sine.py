"""Sine-wave joint controllers, the baselines of Černý & Kubalík (section 4.2).

Every joint follows ``centre + amplitude * sin(2 pi * frequency * tau + phase)`` with
``tau`` the joint's (possibly shifted or negated) time in seconds.  A genome holds the
four parameters per joint: (..., joints, 4) in the order of ``PARAMS``; a single-leg
pattern has 3 joints (12 reals), the non-decomposed ``Sine`` genome 12 joints (48).

Variation (section 4.2.1): Simulated Binary Crossover (Deb & Agrawal, 1995) and
Gaussian mutation, both kept inside ``LOWER``..``UPPER``.  The operators take their
settings as arguments (``SineRates``); their defaults live in ``SineConfig`` only.
Parents are chosen by plain tournament (``gaitjax.evolution.selection``); ``SineFamily`` in
``gaitjax.evolution.families`` puts the two together for the algorithms.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaitjax.checks import at_least, probabilities
from gaitjax.robot.model import MAX_CADENCE

PARAMS = ("amplitude", "centre", "frequency", "phase")

#: Bounds per parameter.  Amplitude and centre span the joint range (targets are
#: clipped to +-pi/2 anyway); the frequency goes up to the MX-64's fastest half-range
#: swing, ``gaitjax.robot.model.MAX_CADENCE`` (2.10 Hz; 0 Hz holds the joint still); a
#: phase covers one turn.
LOWER = np.array([0.0, -np.pi / 2, 0.0, 0.0], np.float32)
UPPER = np.array([np.pi / 2, np.pi / 2, MAX_CADENCE, 2 * np.pi], np.float32)


@dataclasses.dataclass(frozen=True)
class SineConfig:
    """Sine variation settings; the paper names the operators only (section 4.2.1).

    Attributes:
        crossover_rate: probability that a pair of parents is crossed (else copied).
        gene_crossover_rate: within a crossed pair, per-gene probability of SBX (the
            customary 0.5 of Deb & Agrawal's multi-variable SBX).
        eta: SBX distribution index; 15 keeps children near their parents, as in
            Deb & Agrawal's experiments (they use 2 to 20).
        mutation_rate: per-gene probability of Gaussian mutation; 1/12, one gene of a
            12-gene leg pattern per child on average.
        sigma: Gaussian mutation standard deviation as a fraction of each gene's range.
        directions: whether coordinations of sine leg patterns evolve direction bits.
            The paper uses phases only, "because the direction does not make sense for
            the sine function" (section 4.2.1).  For a leg of several joints that is not
            so: reversing time mirrors the whole leg's motion, which no phase shift of
            the joints reproduces.  Off by default, as in the paper.
    """

    crossover_rate: float = 0.9
    gene_crossover_rate: float = 0.5
    eta: float = 15.0
    mutation_rate: float = 1.0 / 12.0
    sigma: float = 0.1
    directions: bool = False

    def __post_init__(self):
        probabilities(self, "crossover_rate", "gene_crossover_rate", "mutation_rate")
        at_least(self, eta=0, sigma=0)


class SineRates(NamedTuple):
    """Traced variation parameters (changing them recompiles nothing)."""

    crossover: jax.Array
    gene_crossover: jax.Array
    eta: jax.Array
    mutation: jax.Array
    sigma: jax.Array

    @classmethod
    def of(cls, config: SineConfig) -> SineRates:
        f = jnp.float32
        return cls(
            f(config.crossover_rate),
            f(config.gene_crossover_rate),
            f(config.eta),
            f(config.mutation_rate),
            f(config.sigma),
        )


def random_sines(key: jax.Array, shape: tuple[int, ...]) -> jax.Array:
    """Uniform random sine parameters, shaped ``shape + (4,)``, within the bounds."""
    return jax.random.uniform(key, shape + (4,), minval=LOWER, maxval=UPPER)


def sine_values(params: jax.Array, times: jax.Array) -> jax.Array:
    """Joint targets of sine controllers.

    Args:
        params: (..., 4) amplitude, centre, frequency (Hz), phase (radians).
        times: (..., T) each controller's own times in seconds, broadcastable against
            ``params[..., :1]``.

    Returns:
        (..., T) radians.
    """
    amplitude, centre, frequency, phase = (params[..., i : i + 1] for i in range(4))
    return centre + amplitude * jnp.sin(2 * jnp.pi * frequency * times + phase)


def sbx(key: jax.Array, a: jax.Array, b: jax.Array, eta: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Simulated Binary Crossover of every gene (Deb & Agrawal, 1995).

    The spread factor beta has density 0.5 (eta + 1) beta^eta below 1 and
    0.5 (eta + 1) / beta^(eta + 2) above; children are ``mean -+ beta * |a - b| / 2``,
    so they are symmetric about the parents' mean.

    Args:
        key: PRNG key.
        a, b: parents, any equal shapes.
        eta: distribution index (larger keeps children closer to the parents).

    Returns:
        ``(child_a, child_b)``, unclipped.
    """
    u = jax.random.uniform(key, a.shape)
    beta = jnp.where(
        u <= 0.5,
        (2 * u) ** (1 / (eta + 1)),
        (1 / jnp.maximum(2 * (1 - u), 1e-12)) ** (1 / (eta + 1)),
    )
    mean, half = 0.5 * (a + b), 0.5 * (b - a)
    return mean - beta * half, mean + beta * half


def gaussian_mutation(key: jax.Array, x: jax.Array, rate: jax.Array, sigma: jax.Array) -> jax.Array:
    """Adds N(0, (sigma * range)^2) to each gene with probability ``rate``, then clips.

    Args:
        key: PRNG key.
        x: (..., 4) sine parameters.
        rate: per-gene probability.
        sigma: standard deviation as a fraction of each parameter's range.

    Returns:
        Mutated parameters within ``LOWER``..``UPPER``.
    """
    which_key, noise_key = jax.random.split(key)
    mutate = jax.random.bernoulli(which_key, rate, x.shape)
    noise = sigma * (UPPER - LOWER) * jax.random.normal(noise_key, x.shape)
    return clip(jnp.where(mutate, x + noise, x))


def clip(x: jax.Array) -> jax.Array:
    """Clips sine parameters (..., 4) into their bounds."""
    return jnp.clip(x, LOWER, UPPER)


def crossover(
    key: jax.Array, a: jax.Array, b: jax.Array, rates: SineRates
) -> tuple[jax.Array, jax.Array]:
    """Crosses pairs of genomes with SBX; uncrossed pairs are copied.

    A pair is crossed with probability ``rates.crossover``, and then each gene with
    probability ``rates.gene_crossover``.

    Args:
        key: PRNG key.
        a, b: parents, (n, joints, 4).
        rates: variation parameters (``crossover``, ``gene_crossover``, ``eta``).

    Returns:
        ``(child_a, child_b)``, each (n, joints, 4) within the bounds.
    """
    pair_key, gene_key, sbx_key = jax.random.split(key, 3)
    pair = jax.random.bernoulli(pair_key, rates.crossover, a.shape[:1])
    gene = jax.random.bernoulli(gene_key, rates.gene_crossover, a.shape)
    do = pair.reshape((-1,) + (1,) * (a.ndim - 1)) & gene
    child_a, child_b = sbx(sbx_key, a, b, rates.eta)
    return clip(jnp.where(do, child_a, a)), clip(jnp.where(do, child_b, b))


def vary(
    key: jax.Array, a: jax.Array, b: jax.Array, rates: SineRates
) -> tuple[jax.Array, jax.Array]:
    """Pairs of parents to pairs of children: SBX, then Gaussian mutation.

    Args:
        key: PRNG key.
        a, b: parents, (n, joints, 4).
        rates: variation parameters.

    Returns:
        ``(child_a, child_b)``, each (n, joints, 4) within the bounds.
    """
    cross_key, mutate_a, mutate_b = jax.random.split(key, 3)
    child_a, child_b = crossover(cross_key, a, b, rates)
    return (
        gaussian_mutation(mutate_a, child_a, rates.mutation, rates.sigma),
        gaussian_mutation(mutate_b, child_b, rates.mutation, rates.sigma),
    )
