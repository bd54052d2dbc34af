"""The generational model (section 3.1.3): a whole new population from the old one.

Parents are drawn in pairs by a selection function and every pair makes two children
with a variation function.  The GP module, the sine populations and the composite
individuals all breed this way; they differ only in how they select and vary.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from gaitjax.evolution.pytree import population_size, take

#: ``select(key, n) -> int32[n]`` indices of selected parents.
Select = Callable[[jax.Array, int], jax.Array]
#: ``vary(key, a, b) -> (child_a, child_b)`` for pairs of parents with a leading axis.
Vary = Callable[[jax.Array, Any, Any], tuple[Any, Any]]


def generational_step(
    key: jax.Array, population: Any, select: Select, vary: Vary
) -> tuple[Any, jax.Array]:
    """Breeds a new population of the same size.

    Children ``2i`` and ``2i + 1`` come from the ``i``-th selected pair; child ``2i``
    mostly carries the first parent, child ``2i + 1`` the second.

    Args:
        key: PRNG key.
        population: pytree with leading axis (pop,).
        select: picks parents.
        vary: turns pairs of parents into pairs of children.

    Returns:
        ``(children, parents)``: the new population and, per child, the (pop,) index of
        the parent it mostly carries (co-evolution passes that parent's link on).
    """
    pop = population_size(population)
    pairs = (pop + 1) // 2
    select_key, vary_key = jax.random.split(key)
    chosen = select(select_key, 2 * pairs)
    first, second = chosen[:pairs], chosen[pairs:]
    child_a, child_b = vary(vary_key, take(population, first), take(population, second))

    def interleave(x, y):
        return jnp.stack([x, y], axis=1).reshape((2 * pairs,) + x.shape[1:])[:pop]

    return jax.tree.map(interleave, child_a, child_b), interleave(first, second)
