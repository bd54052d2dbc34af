"""Subtree crossover (section 3.1.2) and subtree mutation, on postfix arrays.

A subtree of a postfix program is a contiguous span ending at its root, and its start
follows from the stack-height prefix sums (``program.subtree_start``), so swapping
subtrees is two gathers and a select per child: no per-node Python and no recursion.

Individuals may have several trees (a GP leg has one per joint, arrays
``(pop, trees, max_len)``).  Crossover then draws one tree index per pair, uniformly,
and swaps subtrees between the two parents' trees of that index, copying the other
trees: the trees control different joints, so only trees of the same joint are
recombined, as in branch-typed crossover of multi-tree GP.

Crossover points follow Koza (1992): an internal node with probability
``internal_prob`` (his 90/10 rule by default, see ``gp.GPConfig``), otherwise a leaf;
uniformly within the chosen class.  A child longer than ``max_len`` or deeper than
``max_depth`` is replaced by the parent whose tree it received a subtree into (DEAP's
``staticLimit``).

The paper uses no mutation; :func:`mutate` exists for experiments and runs only where
``gp.GPConfig.mutation_rate`` is positive.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from gaitjax.gp.initialisation import generate
from gaitjax.gp.program import PAD, Programs, arity, depths, sizes, subtree_start


def _pick(key: jax.Array, ops: jax.Array, internal_prob) -> jax.Array:
    """One node position per program (N, L) -> (N,), Koza-style or, if None, uniform."""
    k_class, k_index = jax.random.split(key)
    node = ops != PAD
    if internal_prob is None:
        mask = node
    else:
        internal = node & (arity(ops) > 0)
        want = jax.random.uniform(k_class, ops.shape[:1]) < internal_prob
        use_internal = want & jnp.any(internal, axis=1)
        mask = jnp.where(use_internal[:, None], internal, node & ~internal)
    count = jnp.sum(mask, axis=1)
    r = jnp.floor(jax.random.uniform(k_index, ops.shape[:1]) * count).astype(jnp.int32)
    r = jnp.minimum(r, count - 1)
    # Position of the r-th (0-based) True of the mask.
    return jnp.argmax(jnp.cumsum(mask, axis=1) > r[:, None], axis=1).astype(jnp.int32)


def splice(
    receiver: Programs,
    start: jax.Array,
    end: jax.Array,
    donor: Programs,
    donor_start: jax.Array,
    donor_end: jax.Array,
) -> tuple[Programs, jax.Array]:
    """Replace ``receiver[start:end+1]`` by ``donor[donor_start:donor_end+1]``.

    Args:
        receiver: ``Programs`` (N, L).
        start: int32[N] first position of the span to remove.
        end: int32[N] last position of the span to remove.
        donor: ``Programs`` (N, L2) to take the inserted span from.
        donor_start: int32[N] first position of the inserted span.
        donor_end: int32[N] last position of the inserted span.

    Returns:
        ``(child, size)``: ``Programs`` (N, L), truncated at L if longer, and int32[N]
        the child's untruncated node count.
    """
    length = receiver.max_len
    q = jnp.arange(length, dtype=jnp.int32)[None, :]
    start, end = start[:, None], end[:, None]
    inserted = (donor_end - donor_start + 1)[:, None]
    size = sizes(receiver)[:, None] - (end - start + 1) + inserted
    from_donor = (q >= start) & (q < start + inserted)
    after = q - inserted + end - start + 1  # receiver position of a node after the span
    receiver_index = jnp.clip(jnp.where(q < start, q, after), 0, length - 1)
    donor_index = jnp.clip(donor_start[:, None] + q - start, 0, donor.max_len - 1)
    keep = q < size

    def take(r, d, fill):
        picked = jnp.where(
            from_donor,
            jnp.take_along_axis(d, donor_index, axis=1),
            jnp.take_along_axis(r, receiver_index, axis=1),
        )
        return jnp.where(keep, picked, fill)

    child = Programs(take(receiver.ops, donor.ops, PAD), take(receiver.consts, donor.consts, 0.0))
    return child, size[:, 0]


def _as_multi(programs: Programs) -> tuple[Programs, bool]:
    if programs.ops.ndim == 2:
        return jax.tree.map(lambda x: x[:, None], programs), True
    if programs.ops.ndim != 3:
        raise ValueError(f"expected programs (individuals, [trees,] max_len), got {programs.shape}")
    return programs, False


def _take_tree(programs: Programs, k: jax.Array) -> Programs:
    return jax.tree.map(lambda x: jnp.take_along_axis(x, k[:, None, None], axis=1)[:, 0], programs)


def _put_tree(programs: Programs, k: jax.Array, tree: Programs) -> Programs:
    here = (jnp.arange(programs.ops.shape[1]) == k[:, None])[..., None]
    return jax.tree.map(lambda x, t: jnp.where(here, t[:, None], x), programs, tree)


def _within_limits(child: Programs, size: jax.Array, max_depth) -> jax.Array:
    return (size <= child.max_len) & (depths(child) <= max_depth)


@jax.jit
def crossover(
    key: jax.Array,
    a: Programs,
    b: Programs,
    *,
    max_depth: jax.Array,
    internal_prob: jax.Array,
) -> tuple[Programs, Programs]:
    """Standard subtree-swapping crossover of pairs of individuals.

    Pair ``i`` is ``(a[i], b[i])``; its children are ``child_a[i]``, which is ``a[i]``
    with one subtree replaced by one of ``b[i]``'s, and ``child_b[i]``, the reverse, both
    at the same tree index.

    Args:
        key: PRNG key.
        a: First parents, ``Programs`` (N, trees, max_len) or (N, max_len).
        b: Second parents, shaped like ``a``.
        max_depth: int32 scalar, depth limit of children.
        internal_prob: float32 scalar, probability that a crossover point is an
            internal node.

    Both settings are traced: new values compile nothing new.

    Returns:
        ``(child_a, child_b)``, each shaped like ``a``; a child over a limit is a copy of
        its parent (``child_a[i]`` of ``a[i]``).
    """
    a, single = _as_multi(a)
    b, _ = _as_multi(b)
    k_tree, k_a, k_b = jax.random.split(key, 3)
    k = jax.random.randint(k_tree, a.ops.shape[:1], 0, a.ops.shape[1])
    ta, tb = _take_tree(a, k), _take_tree(b, k)
    end_a, end_b = _pick(k_a, ta.ops, internal_prob), _pick(k_b, tb.ops, internal_prob)
    start_a, start_b = subtree_start(ta, end_a), subtree_start(tb, end_b)
    ca, size_a = splice(ta, start_a, end_a, tb, start_b, end_b)
    cb, size_b = splice(tb, start_b, end_b, ta, start_a, end_a)
    ok_a = _within_limits(ca, size_a, max_depth)
    ok_b = _within_limits(cb, size_b, max_depth)
    ca = jax.tree.map(lambda c, p: jnp.where(ok_a[:, None], c, p), ca, ta)
    cb = jax.tree.map(lambda c, p: jnp.where(ok_b[:, None], c, p), cb, tb)
    child_a, child_b = _put_tree(a, k, ca), _put_tree(b, k, cb)
    if single:
        child_a, child_b = (jax.tree.map(lambda x: x[:, 0], c) for c in (child_a, child_b))
    return child_a, child_b


@partial(jax.jit, static_argnames=("subtree_depth",))
def mutate(
    key: jax.Array,
    programs: Programs,
    *,
    rate: jax.Array,
    max_depth: jax.Array,
    subtree_depth: int,
) -> Programs:
    """Subtree mutation: replace a random subtree by a freshly grown one.

    Each individual mutates with probability ``rate``; the mutated tree index and node
    are uniform, and the new subtree is grown (grow method) to depth ``subtree_depth``,
    as DEAP's ``mutUniform``.  A result over the limits keeps the original.

    Args:
        key: PRNG key.
        programs: ``Programs`` (N, trees, max_len) or (N, max_len).
        rate: float32 scalar, per-individual mutation probability (traced).
        max_depth: int32 scalar, depth limit (traced).
        subtree_depth: Target depth of the new subtrees (static).

    Returns:
        ``Programs`` shaped like ``programs``.
    """
    programs, single = _as_multi(programs)
    n, trees, length = programs.ops.shape
    k_do, k_tree, k_node, k_new = jax.random.split(key, 4)
    do = jax.random.uniform(k_do, (n,)) < rate
    k = jax.random.randint(k_tree, (n,), 0, trees)
    tree = _take_tree(programs, k)
    end = _pick(k_node, tree.ops, None)
    start = subtree_start(tree, end)
    depth = jnp.full((n,), subtree_depth, jnp.int32)
    fresh = generate(k_new, depth, False, max_len=length, max_depth=subtree_depth)
    child, size = splice(tree, start, end, fresh, jnp.zeros_like(end), sizes(fresh) - 1)
    ok = do & _within_limits(child, size, max_depth)
    tree = jax.tree.map(lambda c, p: jnp.where(ok[:, None], c, p), child, tree)
    out = _put_tree(programs, k, tree)
    return jax.tree.map(lambda x: x[:, 0], out) if single else out
