"""Staged evaluation (Černý & Kubalík, section 6): short simulations first, the whole
one only for candidates that stand.

The paper's conclusion proposes evaluating "in a staged manner", so that a candidate
"first undergoes simple and short simulations".  With ``fitness.staged_seconds`` set
(0, the default, turns it off), every candidate of a batch is first simulated for the
start-up and ``staged_seconds`` of walking.  One that keeps its torso at
``min_height`` or above through that short walk, and does not diverge, is simulated
whole and scored as always; the others (culled) are not simulated further, and get

    culled fitness = distance_cap x (1 + the extra terms' weights)
                     + penalty x (low steps of the short walk) x walking / short walk

(the worst fitness where the short run diverged).  A fully simulated walker scores
at most ``distance_cap x (1 + weights)``, with no penalty, so a culled candidate
never ranks above one; among themselves, the culled rank by how long they stood.
The run's best gait is always one that was simulated whole, so it replays to its
fitness: each batch simulates whole at least the candidate that stood longest.  Only
host-side physics (native, ray) stages: culling changes the size of a batch, which an
MJX program cannot.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from gaitjax.robot.fitness import Fitness, FitnessConfig, low_steps


class ShortRun(NamedTuple):
    """What the short simulation says of each candidate, each (batch,).

    Attributes:
        stood: whether it goes on to the whole simulation.
        low_steps: walking steps of the short run with the torso below ``min_height``.
        diverged: whether the short run diverged.
    """

    stood: jax.Array
    low_steps: jax.Array
    diverged: jax.Array


def short_steps(config: FitnessConfig) -> int:
    """Control steps of the short simulation: the start-up and the short walk."""
    return config.startup_steps + round(config.staged_seconds * config.control_hz)


def short_run(position: jax.Array, diverged: jax.Array, config: FitnessConfig,
              ground: jax.Array | None = None) -> ShortRun:  # fmt: skip
    """Judges a batch of short simulations.

    Args:
        position: tracked positions in metres, (batch, ``short_steps``, 3).
        diverged: (batch,) bool from the simulator.
        config: fitness settings.
        ground: the ground's height beneath, (batch, steps) metres, on a terrain.

    Returns:
        The ``ShortRun``.
    """
    diverged = diverged | ~jnp.all(jnp.isfinite(position), axis=(1, 2))
    if ground is not None:  # heights above the ground beneath, as the whole run's
        position = position.at[..., 2].add(-ground)
    low = low_steps(position, config, short_steps(config) - config.startup_steps)
    low = jnp.where(diverged, 0, low).astype(jnp.float32)
    stood = ~diverged & (low == 0)
    # At least one goes on, the one that stood longest, so that every batch has a gait
    # simulated whole to be the run's best.
    longest = jnp.argmin(jnp.where(diverged, jnp.inf, low))
    stood = stood | (jnp.arange(stood.shape[0]) == longest)
    return ShortRun(stood=stood, low_steps=low, diverged=diverged)


def culled_fitness(short: ShortRun, config: FitnessConfig) -> Fitness:
    """The fitness of culled candidates (the module docstring's rule), each (batch,)."""
    walking = config.walking_steps
    short_walk = short_steps(config) - config.startup_steps
    floor = config.distance_cap * (1 + sum(config.extra_scales.values()))
    penalty = config.penalty * jnp.minimum(short.low_steps * (walking / short_walk), walking)
    total = jnp.where(short.diverged, config.worst_fitness, floor + penalty)
    return Fitness(
        total=total.astype(jnp.float32),
        distance=jnp.full_like(total, config.distance_cap, jnp.float32),
        penalty=jnp.where(short.diverged, 0.0, penalty).astype(jnp.float32),
        extra=jnp.zeros_like(total, jnp.float32),
        diverged=short.diverged,
    )


def merge(full: Fitness, culled: Fitness, stood: jax.Array) -> Fitness:
    """Each candidate's fitness: of its whole simulation where it stood, else culled."""
    return jax.tree.map(lambda a, b: jnp.where(stood, a, b), full, culled)
