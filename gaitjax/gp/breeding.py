"""Variation of the GP module: how selected pairs of parents make children (section 3.1.3).

A generation of the generational model is ``gaitjax.evolution.generational.generational_step``
with proportional tournaments (:mod:`.selection`) choosing the parents and
:func:`vary` turning each selected pair into two children: by subtree crossover with
probability ``crossover_rate`` and copied otherwise (reproduction), then, only when
``mutation_rate > 0``, subtree-mutated.  The old population is discarded entirely;
keeping the best individual found so far is the engine's job.  ``gaitjax.evolution.families``'
``GPFamily`` is where the algorithms find the two operators and their settings.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import lax

from gaitjax.gp.crossover import crossover, mutate
from gaitjax.gp.program import Programs


@partial(jax.jit, static_argnames=("mutation_depth",))
def vary(
    key: jax.Array,
    a: Programs,
    b: Programs,
    *,
    crossover_rate: jax.Array,
    mutation_rate: jax.Array,
    max_depth: jax.Array,
    internal_prob: jax.Array,
    mutation_depth: int,
) -> tuple[Programs, Programs]:
    """Children of parent pairs: crossover with probability ``crossover_rate``, else copies.

    Pair ``i`` is ``(a[i], b[i])``.  ``child_a[i]`` keeps ``a[i]``'s trees but the one
    crossover changed, ``child_b[i]`` keeps ``b[i]``'s.  Then, if ``mutation_rate > 0``,
    each child is subtree-mutated with that probability; at 0 (the paper's setting)
    mutation is skipped at run time.

    Args:
        key: PRNG key.
        a: First parents, ``Programs`` (n, trees, max_len) or (n, max_len).
        b: Second parents, shaped like ``a``.
        crossover_rate: float32 scalar, probability that a pair is recombined rather
            than copied.
        mutation_rate: float32 scalar, per-child subtree mutation probability.
        max_depth: int32 scalar, depth limit of children.
        internal_prob: float32 scalar, probability that a crossover point is an
            internal node.
        mutation_depth: Depth of the subtrees grown by mutation (static).

    The four scalars are traced: new values compile nothing new.

    Returns:
        ``(child_a, child_b)``, each shaped like ``a``.
    """
    pairs = a.ops.shape[0]
    k_cross, k_do, k_mutate = jax.random.split(key, 3)
    ca, cb = crossover(k_cross, a, b, max_depth=max_depth, internal_prob=internal_prob)
    recombine = jax.random.uniform(k_do, (pairs,)) < crossover_rate

    def choose(child, parent):
        return jnp.where(recombine.reshape((pairs,) + (1,) * (child.ndim - 1)), child, parent)

    children = jax.tree.map(
        lambda x, y: jnp.concatenate([x, y]),
        jax.tree.map(choose, ca, a),
        jax.tree.map(choose, cb, b),
    )
    children = lax.cond(
        mutation_rate > 0,
        lambda c: mutate(
            k_mutate, c, rate=mutation_rate, max_depth=max_depth, subtree_depth=mutation_depth
        ),
        lambda c: c,
        children,
    )
    return jax.tree.map(lambda x: x[:pairs], children), jax.tree.map(lambda x: x[pairs:], children)
