"""Random trees: Koza's grow and full methods and ramped half-and-half (section 3.1.3).

Trees are generated for a whole batch at once by one ``lax.scan`` that builds every
tree in prefix order, in lockstep: each step pops a pending node (its depth), picks its
primitive and pushes one pending child per argument.  The reverse of a prefix sequence
is the postfix program of the mirror-image tree, whose operands are swapped at every
node; since a node's children are drawn independently and identically, the mirror has
the same distribution, so the reversed sequence is used as the postfix program as is.

Primitive choice, as in Koza (1992) and DEAP's ``genGrow``/``genFull``:

* at the target depth, a terminal: ``t``, ``pi`` or a constant, each with probability
  1/3, constants uniform on [-1, 1) (the paper's ⟨−1, 1⟩);
* above it, *full* picks one of the 9 functions uniformly; *grow* picks uniformly from
  all 12 primitives (so a terminal with probability 3/12), except at the root, which is
  always a function.

So a *full* tree of target depth ``d`` has every leaf at depth exactly ``d``; a *grow*
tree has depth between 1 and ``d``.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from gaitjax.gp.program import (
    CONST,
    FUNCTIONS,
    PAD,
    TERMINALS,
    Programs,
    arity,
)

_FUNCTIONS = np.array(FUNCTIONS, np.int32)
_TERMINALS = np.array(TERMINALS, np.int32)
#: Probability that grow ends a branch early: terminals / all primitives.
_GROW_TERMINAL_PROB = len(TERMINALS) / (len(TERMINALS) + len(FUNCTIONS))


def max_nodes(depth: int) -> int:
    """Most nodes a tree of the given depth can have (a full binary tree)."""
    return 2 ** (depth + 1) - 1


@partial(jax.jit, static_argnames=("max_len", "max_depth"))
def generate(
    key: jax.Array,
    depth: jax.Array,
    full: jax.Array,
    *,
    max_len: int,
    max_depth: int,
) -> Programs:
    """Trees grown by the full or the grow method, each to its own target depth.

    Args:
        key: PRNG key.
        depth: int32[...] target depth of each tree, clipped to ``1 .. max_depth``.
        full: bool[...] True for the full method, False for grow.
        max_len: Program length; at least ``max_nodes(max_depth)`` (static).
        max_depth: Bound on ``depth``; sets the number of generation steps (static).

    Returns:
        ``Programs`` with arrays ``depth.shape + (max_len,)``.
    """
    steps = max_nodes(max_depth)
    if max_len < steps:
        raise ValueError(f"max_len={max_len} cannot hold a depth-{max_depth} tree ({steps} nodes)")
    lead = jnp.shape(depth)
    # Deeper targets would not fit in the fixed number of steps.
    depth = jnp.clip(jnp.reshape(jnp.asarray(depth, jnp.int32), -1), 1, max_depth)
    full = jnp.broadcast_to(jnp.asarray(full, bool), lead).reshape(-1)
    n = depth.shape[0]
    k_term, k_fun, k_leaf, k_const = jax.random.split(key, 4)
    draws = (
        jax.random.uniform(k_term, (steps, n)),
        jax.random.randint(k_fun, (steps, n), 0, len(FUNCTIONS)),
        jax.random.randint(k_leaf, (steps, n), 0, len(TERMINALS)),
        jax.random.uniform(k_const, (steps, n), minval=-1.0, maxval=1.0),
    )
    # Pending nodes never exceed one right sibling per level plus two children.
    capacity = max_depth + 2
    slots = jnp.arange(capacity, dtype=jnp.int32)
    rows = jnp.arange(n)

    def step(carry, draw):
        pending, count = carry
        u_term, fun, leaf, const = draw
        active = count > 0
        d = pending[rows, jnp.clip(count - 1, 0, capacity - 1)]
        terminal = (d >= depth) | (~full & (d > 0) & (u_term < _GROW_TERMINAL_PROB))
        op = jnp.where(terminal, jnp.asarray(_TERMINALS)[leaf], jnp.asarray(_FUNCTIONS)[fun])
        op = jnp.where(active, op, PAD)
        value = jnp.where(op == CONST, const, 0.0).astype(jnp.float32)
        k = arity(op)
        base = count - 1
        push = active[:, None] & (slots >= base[:, None]) & (slots < (base + k)[:, None])
        pending = jnp.where(push, (d + 1)[:, None], pending)
        count = jnp.where(active, base + k, count)
        return (pending, count), (op, value)

    init = (jnp.zeros((n, capacity), jnp.int32), jnp.ones(n, jnp.int32))
    _, (prefix_ops, prefix_consts) = lax.scan(step, init, draws)
    prefix_ops, prefix_consts = prefix_ops.T, prefix_consts.T
    size = jnp.sum(prefix_ops != PAD, axis=1)
    q = jnp.arange(max_len)
    src = jnp.clip(size[:, None] - 1 - q, 0, steps - 1)
    inside = q < size[:, None]
    ops = jnp.where(inside, jnp.take_along_axis(prefix_ops, src, axis=1), PAD)
    consts = jnp.where(inside, jnp.take_along_axis(prefix_consts, src, axis=1), 0.0)
    return Programs(ops.reshape(lead + (max_len,)), consts.reshape(lead + (max_len,)))


def ramp(n: int, *, min_depth: int, max_depth: int) -> tuple:
    """Target depth and method of each of ``n`` individuals under ramped half-and-half.

    Individual ``i`` falls in cell ``i mod (2 * number of depths)``: cells go grow then
    full at ``min_depth``, grow then full at ``min_depth + 1``, and so on, so every
    (depth, method) pair gets ``n / (2 * number of depths)`` individuals, up to one.

    Args:
        n: Number of individuals.
        min_depth: Smallest target depth.
        max_depth: Largest target depth.

    Returns:
        ``(depth, full)``: int32[n] target depths and bool[n] (True for full).
    """
    cells = 2 * (max_depth - min_depth + 1)
    cell = np.arange(n) % cells
    return jnp.asarray(min_depth + cell // 2, jnp.int32), jnp.asarray(cell % 2 == 1)


@partial(jax.jit, static_argnames=("shape", "max_len", "min_depth", "max_depth"))
def ramped_half_and_half(
    key: jax.Array,
    shape: tuple[int, ...],
    *,
    max_len: int,
    min_depth: int,
    max_depth: int,
) -> Programs:
    """Ramped half-and-half initialisation (section 3.1.3).

    The ramp runs over target depths ``min_depth .. max_depth`` (``gp.GPConfig``'s
    ``init_min_depth`` and ``init_max_depth``).  Half of the individuals of each depth
    are grown, half full (see :func:`ramp`).  All trees of one individual (the
    ``shape[1:]`` axes, e.g. its 3 joint trees) share its target depth and method, as
    each individual is built by one method in Koza's scheme.  Duplicates are not removed.

    Args:
        key: PRNG key.
        shape: Leading axes, individuals first, as a tuple (static): ``(500, 3)`` for a
            GP leg population.
        max_len: Program length; at least ``2 ** (max_depth + 1) - 1`` (static).
        min_depth: Smallest target depth, at least 1 (static).
        max_depth: Largest target depth (static).

    Returns:
        ``Programs`` with arrays ``shape + (max_len,)``.

    Raises:
        ValueError: If the depths are out of order or below 1, or ``max_len`` cannot
            hold a tree of ``max_depth``.
    """
    if not 1 <= min_depth <= max_depth:
        raise ValueError(f"need 1 <= min_depth <= max_depth, got {min_depth}, {max_depth}")
    depth, full = ramp(shape[0], min_depth=min_depth, max_depth=max_depth)
    extra = (1,) * (len(shape) - 1)
    depth = jnp.broadcast_to(depth.reshape((-1,) + extra), shape)
    full = jnp.broadcast_to(full.reshape((-1,) + extra), shape)
    return generate(key, depth, full, max_len=max_len, max_depth=max_depth)
