"""Tournament selection of the GA and the sine populations (fitness minimised).

Tournament selection picks the best of ``size`` uniformly drawn individuals
(sections 3.2.2 and 5.2).  The GA's steady-state replacement (section 3.2.3) lives
with co-evolution, which links and relinks leg patterns as it replaces
(``gaitjax.algorithms.coevolution``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def tournament(key: jax.Array, fitness: jax.Array, n: int, *, size: int) -> jax.Array:
    """Tournament selection, lower fitness wins.

    Args:
        key: PRNG key.
        fitness: (pop,) finite fitness values.
        n: number of winners to draw (static).
        size: tournament size (static), contestants drawn with replacement.

    Returns:
        (n,) int32 indices of the winners.
    """
    contestants = jax.random.randint(key, (n, size), 0, fitness.shape[0])
    best = jnp.argmin(fitness[contestants], axis=1)
    return jnp.take_along_axis(contestants, best[:, None], axis=1)[:, 0].astype(jnp.int32)
