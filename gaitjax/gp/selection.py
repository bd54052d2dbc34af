"""Tournament selection with Proportional Tournament bloat control (section 3.1.2).

In the Proportional Tournament of Luke & Panait (used by Černý & Kubalík after Panait &
Luke, 2004) each tournament is, with probability ``R`` (``parsimony_ratio``), decided by
size, the smallest contestant winning, and otherwise by fitness.  Ties are broken by the
other criterion (lexicographic parsimony), then by the first drawn contestant, which is a
uniformly random one.  Contestants are drawn uniformly with replacement, as in ECJ and
DEAP.

The paper gives no ``R``; its value, 0.2, and the measurements behind it are at
``gp.GPConfig.parsimony_ratio``.  It is a traced argument, so runs may vary it without
recompiling.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp


@partial(jax.jit, static_argnames=("n", "tournament_size"))
def proportional_tournament(
    key: jax.Array,
    fitness: jax.Array,
    sizes: jax.Array,
    n: int,
    *,
    tournament_size: int,
    parsimony_ratio: jax.Array,
) -> jax.Array:
    """Select ``n`` individuals by proportional tournament; fitness is minimised.

    Args:
        key: PRNG key.
        fitness: float32[pop], lower is better; finite.
        sizes: int32[pop] total node count of each individual (over all its trees).
        n: Number of tournaments (selected indices), static.
        tournament_size: Contestants per tournament, static.
        parsimony_ratio: float32 scalar, probability ``R`` that a tournament is decided
            by size; traced, so a new value compiles nothing new.

    Returns:
        int32[n] indices of the winners.
    """
    k_draw, k_kind = jax.random.split(key)
    pop = fitness.shape[0]
    contestants = jax.random.randint(k_draw, (n, tournament_size), 0, pop)
    fit = fitness[contestants]
    size = sizes[contestants].astype(jnp.float32)
    by_size = (jax.random.uniform(k_kind, (n,)) < parsimony_ratio)[:, None]
    primary = jnp.where(by_size, size, fit)
    secondary = jnp.where(by_size, fit, size)
    tied = primary == jnp.min(primary, axis=1, keepdims=True)
    winner = jnp.argmin(jnp.where(tied, secondary, jnp.inf), axis=1)
    return jnp.take_along_axis(contestants, winner[:, None], axis=1)[:, 0].astype(jnp.int32)
