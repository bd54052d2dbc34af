"""Subtree crossover and mutation: valid children made of exactly one subtree of each parent."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import gaitjax.gp as gp
from gaitjax.gp import program as prog
from gaitjax.gp.crossover import _pick
from tests.gp.test_reference import (
    CONFIG,
    decode,
    ramped,
    random_programs,
    subtree_spans,
    tree_depth,
)


def crossover(key, a, b, max_depth=CONFIG.max_depth):
    return gp.crossover(key, a, b, max_depth=max_depth, internal_prob=CONFIG.internal_prob)


def nodes(ops, consts):
    """Hashable node list of one program (constants compared bit for bit)."""
    n = int((ops != prog.PAD).sum())
    return tuple(zip(ops[:n].tolist(), consts[:n].view(np.int32).tolist(), strict=True))


def splices(child, receiver, receiver_ops):
    """Every ``(start, root, inserted)`` with child = receiver[:start] + inserted + rest."""
    out = []
    for start, root in subtree_spans(receiver_ops):
        tail = len(receiver) - root - 1
        end = len(child) - tail
        if (
            end >= start
            and child[:start] == receiver[:start]
            and child[end:] == receiver[root + 1 :]
        ):
            out.append((start, root, child[start:end]))
    return out


def check_pair(ca, cb, a, b, a_ops, b_ops):
    """Children of one tree pair are parents or exact subtree swaps; returns the kind."""
    b_subtrees = {b[s : r + 1]: (s, r) for s, r in subtree_spans(b_ops)}
    changed_a, changed_b = ca != a, cb != b
    if changed_a:
        options = [x for x in splices(ca, a, a_ops) if x[2] in b_subtrees]
        assert options, "child a is not a with one subtree replaced by a subtree of b"
        if changed_b:
            # Both accepted: the same two subtrees were swapped.
            consistent = any(
                cb == b[:s_b] + a[s_a : r_a + 1] + b[r_b + 1 :]
                for s_a, r_a, inserted in options
                for s_b, r_b in subtree_spans(b_ops)
                if b[s_b : r_b + 1] == inserted
            )
            assert consistent, "the children did not swap the same subtrees"
    if changed_b:
        a_subtrees = {a[s : r + 1] for s, r in subtree_spans(a_ops)}
        assert any(x[2] in a_subtrees for x in splices(cb, b, b_ops))
    return changed_a, changed_b


def run_crossover(key, a, b, max_depth):
    ca, cb = crossover(key, a, b, max_depth)
    assert ca.ops.shape == a.ops.shape and cb.ops.shape == b.ops.shape
    arrays = [np.asarray(x) for x in (*a, *b, *ca, *cb)]
    a_ops, a_c, b_ops, b_c, ca_ops, ca_c, cb_ops, cb_c = arrays
    stats = {"changed": 0, "unchanged": 0}
    for i in range(a_ops.shape[0]):
        differing = set()
        for j in range(a_ops.shape[1]):
            pa, pb = nodes(a_ops[i, j], a_c[i, j]), nodes(b_ops[i, j], b_c[i, j])
            qa, qb = nodes(ca_ops[i, j], ca_c[i, j]), nodes(cb_ops[i, j], cb_c[i, j])
            changed = check_pair(qa, qb, pa, pb, a_ops[i, j], b_ops[i, j])
            if any(changed):
                differing.add(j)
            stats["changed"] += sum(changed)
            stats["unchanged"] += 2 - sum(changed)
        assert len(differing) <= 1, "crossover touched more than one tree of a pair"
    for child in (ca, cb):
        assert bool(gp.is_valid(child).all())
        heights = prog.stack_heights(child)
        assert int(heights.min()) >= 0 and int(heights.max()) <= (child.max_len + 1) // 2
    return ca, cb, stats


def test_children_of_ramped_parents():
    a = ramped(jax.random.key(0), (300, 3))
    b = ramped(jax.random.key(1), (300, 3))
    ca, cb, stats = run_crossover(jax.random.key(2), a, b, CONFIG.max_depth)
    assert stats["changed"] > 450  # almost every pair recombines
    for child in (ca, cb):
        assert int(gp.depths(child).max()) <= CONFIG.max_depth


def test_limits_replace_children_by_parents():
    # Long, deep random parents in a short program: many children would not fit.
    length, max_depth = 48, 12
    rng = np.random.default_rng(4)
    ops, consts = random_programs(rng, 600, length)
    ok = np.array([tree_depth(decode(o, c)) <= max_depth for o, c in zip(ops, consts, strict=True)])
    ops, consts = ops[ok][:480], consts[ok][:480]
    programs = gp.Programs(
        jnp.asarray(ops).reshape(160, 3, length), jnp.asarray(consts).reshape(160, 3, length)
    )
    a = jax.tree.map(lambda x: x[:80], programs)
    b = jax.tree.map(lambda x: x[80:], programs)
    ca, cb, stats = run_crossover(jax.random.key(5), a, b, max_depth)
    assert stats["changed"] > 20 and stats["unchanged"] > 20
    for child in (ca, cb):
        assert int(gp.sizes(child).max()) <= length
        assert int(gp.depths(child).max()) <= max_depth


def test_single_tree_individuals_and_tree_choice():
    a = ramped(jax.random.key(6), (200,))
    b = ramped(jax.random.key(7), (200,))
    ca, cb = crossover(jax.random.key(8), a, b)
    assert ca.ops.shape == (200, CONFIG.max_len)
    # With 12 trees, the recombined tree index is uniform.
    a12 = ramped(jax.random.key(9), (1200, 12))
    b12 = ramped(jax.random.key(10), (1200, 12))
    ca12, _ = crossover(jax.random.key(11), a12, b12)
    touched = np.asarray(jnp.any(ca12.ops != a12.ops, axis=-1))
    assert touched.sum(axis=1).max() <= 1
    counts = touched.sum(axis=0)
    assert counts.min() > 50 and counts.max() < 150  # about 100 each (minus no-ops)


def test_crossover_points_follow_koza_90_10():
    program = gp.parse("max(sin(t * 0.5), -0.3) / pi + t")
    ops = jnp.broadcast_to(program.ops, (40000, program.max_len))
    picks = np.asarray(_pick(jax.random.key(12), ops, 0.9))
    arity = np.asarray(prog.ARITY)[np.asarray(program.ops)]
    n = int((np.asarray(program.ops) != prog.PAD).sum())
    internal = [i for i in range(n) if arity[i] > 0]
    leaves = [i for i in range(n) if arity[i] == 0]
    freq = np.bincount(picks, minlength=n)[:n] / len(picks)
    assert abs(freq[internal].sum() - 0.9) < 0.01
    np.testing.assert_allclose(freq[internal], 0.9 / len(internal), atol=0.01)
    np.testing.assert_allclose(freq[leaves], 0.1 / len(leaves), atol=0.01)
    # A lone terminal has no internal node: its leaf is picked.
    lone = jnp.broadcast_to(gp.parse("t").ops, (100, CONFIG.max_len))
    assert np.all(np.asarray(_pick(jax.random.key(13), lone, 0.9)) == 0)


def test_mutation_is_off_at_rate_0_and_replaces_one_subtree():
    parents = ramped(jax.random.key(14), (200, 3))

    def mutate(rate):
        return gp.mutate(
            jax.random.key(15), parents, rate=rate, max_depth=CONFIG.max_depth, subtree_depth=2
        )

    same = mutate(0.0)  # the paper's setting, and the configuration's default
    np.testing.assert_array_equal(same.ops, parents.ops)
    mutated = mutate(1.0)
    assert bool(gp.is_valid(mutated).all())
    p_ops, p_c = np.asarray(parents.ops), np.asarray(parents.consts)
    m_ops, m_c = np.asarray(mutated.ops), np.asarray(mutated.consts)
    changed = 0
    for i in range(200):
        differing = [
            j for j in range(3) if nodes(m_ops[i, j], m_c[i, j]) != nodes(p_ops[i, j], p_c[i, j])
        ]
        assert len(differing) <= 1
        for j in differing:
            child, parent = nodes(m_ops[i, j], m_c[i, j]), nodes(p_ops[i, j], p_c[i, j])
            options = splices(child, parent, p_ops[i, j])
            fresh = []
            for _, _, inserted in options:
                o = np.array([op for op, _ in inserted] + [0], np.int32)
                c = np.array([v for _, v in inserted] + [0], np.int32).view(np.float32)
                try:
                    fresh.append(1 <= tree_depth(decode(o, c)) <= 2)
                except ValueError:
                    fresh.append(False)
            assert any(fresh), "mutant is not the parent with one subtree regrown"
            changed += 1
    assert changed > 150


@pytest.mark.parametrize("fn", ["crossover", "mutate"])
def test_compiled_once_per_shape(fn):
    a = ramped(jax.random.key(16), (30, 3))
    b = ramped(jax.random.key(17), (30, 3))
    # New values of the traced settings compile nothing new.
    if fn == "crossover":
        jitted = gp.crossover
        jax.block_until_ready(crossover(jax.random.key(0), a, b))
        compiled = jitted._cache_size()
        jax.block_until_ready(gp.crossover(jax.random.key(1), b, a, max_depth=9, internal_prob=0.5))
    else:
        jitted = gp.mutate
        depth = CONFIG.mutation_depth
        jax.block_until_ready(
            gp.mutate(
                jax.random.key(0), a, rate=0.5, max_depth=CONFIG.max_depth, subtree_depth=depth
            )
        )
        compiled = jitted._cache_size()
        jax.block_until_ready(
            gp.mutate(jax.random.key(1), b, rate=0.1, max_depth=9, subtree_depth=depth)
        )
    assert jitted._cache_size() == compiled
