"""The stack machine against the recursive reference evaluator."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import gaitjax.gp as gp
from gaitjax.gp import interpreter
from gaitjax.gp import program as prog
from tests.gp.test_reference import (
    CONFIG,
    SPECIAL_CONSTANTS,
    SPECIAL_TIMES,
    decode,
    encode,
    random_programs,
    reference_eval,
)

TIMES = np.concatenate(
    [SPECIAL_TIMES, np.random.default_rng(7).uniform(-20, 20, 17).astype(np.float32)]
)


def assert_same(actual, expected):
    """Bitwise-equal floats, except that any nan equals any nan and -0.0 equals 0.0."""
    np.testing.assert_array_equal(np.asarray(actual), np.asarray(expected))


def test_thousands_of_random_programs_match_the_reference():
    rng = np.random.default_rng(2024)
    ops, consts = random_programs(rng, 2000, CONFIG.max_len)
    programs = gp.Programs(jnp.asarray(ops), jnp.asarray(consts))
    fast = np.asarray(gp.evaluate(programs, TIMES))
    expected = np.stack(
        [reference_eval(decode(o, c), TIMES) for o, c in zip(ops, consts, strict=True)]
    )
    assert_same(fast, expected)
    # The protected division and the overflow paths were exercised.
    assert np.any(~np.isfinite(expected)) and np.any(np.isfinite(expected))


def test_evaluate_at_and_scan_match_evaluate():
    rng = np.random.default_rng(5)
    ops, consts = random_programs(rng, 240, 64)
    programs = gp.Programs(
        jnp.asarray(ops).reshape(20, 12, 64), jnp.asarray(consts).reshape(20, 12, 64)
    )
    shared = gp.evaluate(programs, TIMES)
    assert shared.shape == (20, 12, TIMES.size)
    assert_same(gp.evaluate_scan(programs, TIMES), shared)
    # Each program at its own times: shifted per program, checked program by program.
    shift = rng.uniform(-1, 1, (20, 12, 1)).astype(np.float32)
    own = gp.evaluate_at(programs, TIMES + shift)
    for i in (0, 7, 19):
        for j in (0, 5, 11):
            one = jax.tree.map(lambda x, i=i, j=j: x[i, j], programs)
            assert_same(own[i, j], gp.evaluate(one, TIMES + shift[i, j]))
    # The lockstep design (used on accelerators) agrees, with per-program times too.
    flat = gp.Programs(programs.ops.reshape(240, 64), programs.consts.reshape(240, 64))
    lockstep = interpreter._lockstep(flat.ops, flat.consts, (TIMES + shift).reshape(240, -1))
    assert_same(lockstep.reshape(own.shape), own)
    # Leading axes broadcast: one program set against a batch of time vectors.
    legs = gp.evaluate_at(
        jax.tree.map(lambda x: x[:, None], programs), jnp.stack([TIMES] * 4)[:, None]
    )
    assert legs.shape == (20, 4, 12, TIMES.size)
    assert_same(legs[:, 2], shared)


def test_vmap_folds_into_the_program_axis():
    rng = np.random.default_rng(6)
    ops, consts = random_programs(rng, 60, 32)
    programs = gp.Programs(
        jnp.asarray(ops).reshape(5, 4, 3, 32), jnp.asarray(consts).reshape(5, 4, 3, 32)
    )
    direct = gp.evaluate(programs, TIMES)
    assert_same(jax.vmap(gp.evaluate, in_axes=(0, None))(programs, TIMES), direct)
    nested = jax.vmap(jax.vmap(gp.evaluate, in_axes=(1, None)), in_axes=(0, None))
    assert_same(nested(programs, TIMES), direct.transpose(0, 2, 1, 3))
    # Batched times only, and both batched.
    batch_t = jnp.stack([TIMES, -TIMES, 2 * TIMES])
    one = jax.tree.map(lambda x: x[0, 0], programs)
    got = jax.vmap(gp.evaluate, in_axes=(None, 0))(one, batch_t)
    for k in range(3):
        assert_same(got[k], gp.evaluate(one, batch_t[k]))
    both = jax.vmap(gp.evaluate_at)(jax.tree.map(lambda x: x[:3, 0, 0], programs), batch_t)
    for k in range(3):
        assert_same(
            both[k], gp.evaluate(jax.tree.map(lambda x, k=k: x[k, 0, 0], programs), batch_t[k])
        )


def test_long_time_vectors_are_evaluated_in_blocks():
    rng = np.random.default_rng(8)
    ops, consts = random_programs(rng, 6, 32)
    programs = gp.Programs(jnp.asarray(ops), jnp.asarray(consts))
    t = np.linspace(-50, 50, 9001, dtype=np.float32)
    got = gp.evaluate(programs, t)
    assert got.shape == (6, 9001)
    sample = np.r_[0:9001:97, 4095, 4096, 8191, 8192, 9000]
    assert_same(got[:, sample], gp.evaluate_scan(programs, t[sample]))


def test_padding_and_empty_programs():
    # Garbage after the program must not matter; an all-padding program gives 0.
    program = prog.from_nodes([prog.T, (prog.CONST, 0.25), prog.MUL], 8)
    empty = prog.empty((), 8)
    out = gp.evaluate(jax.tree.map(lambda a, b: jnp.stack([a, b]), program, empty), TIMES)
    assert_same(out[0], reference_eval(decode(program.ops, program.consts), TIMES))
    assert_same(out[1], np.zeros_like(TIMES))


def test_division_guard_boundary():
    t = np.array([1e-6, -1e-6, 9.999999e-7, -9.999999e-7, 1.0000001e-6, 0.0, -0.0, 2.0], np.float32)
    program = prog.from_nodes([(prog.CONST, 3.0), prog.T, prog.DIV], 8)
    got = np.asarray(gp.evaluate(program, t))
    expected = np.where(
        np.abs(t) < np.float32(1e-6), np.float32(1.0), np.float32(3.0) / np.where(t == 0, 1, t)
    )
    assert_same(got, expected.astype(np.float32))
    assert got[2] == 1.0 and got[0] == np.float32(3.0) / np.float32(1e-6)


# Hypothesis: random trees built recursively, padded to one fixed shape so the
# interpreter compiles once for all examples.
_LEN = 64
_constants = st.one_of(
    st.floats(-1, 1, width=32),
    st.sampled_from(SPECIAL_CONSTANTS.tolist()),
    st.floats(-1e3, 1e3, width=32),
)
_leaves = st.one_of(
    st.just(("t",)), st.just(("pi",)), _constants.map(lambda c: ("const", np.float32(c)))
)


def _extend(children):
    unary = st.tuples(st.sampled_from(["neg", "sin", "cos"]), children)
    binary = st.tuples(st.sampled_from(["+", "-", "*", "/", "max", "min"]), children, children)
    return unary | binary


_trees = st.recursive(_leaves, _extend, max_leaves=16).filter(
    lambda tree: len(encode_list(tree)) <= _LEN
)


def encode_list(tree):
    """Postfix names of a tree (cheap size check for the filter)."""
    if tree[0] == "const" or len(tree) == 1:
        return [tree[0]]
    return [n for c in tree[1:] for n in encode_list(c)] + [tree[0]]


@settings(max_examples=150, deadline=None)
@given(tree=_trees, t=arrays(np.float32, 8, elements=st.floats(-1e4, 1e4, width=32)))
def test_hypothesis_trees_match_the_reference(tree, t):
    ops, consts = encode(tree, _LEN)
    got = gp.evaluate(gp.Programs(jnp.asarray(ops), jnp.asarray(consts)), t)
    assert_same(got, reference_eval(tree, t))


def test_second_call_does_not_recompile():
    rng = np.random.default_rng(9)
    ops, consts = random_programs(rng, 14, 40)
    first = gp.Programs(jnp.asarray(ops[:7]), jnp.asarray(consts[:7]))
    second = gp.Programs(jnp.asarray(ops[7:]), jnp.asarray(consts[7:]))
    t1 = np.linspace(0, 1, 33, dtype=np.float32)
    for fn, times in ((gp.evaluate, t1), (gp.evaluate_at, np.tile(t1, (7, 1)))):
        fn(first, times).block_until_ready()
        compiled = fn._cache_size()
        fn(second, times + 1).block_until_ready()
        assert fn._cache_size() == compiled


def test_invalid_programs_terminate_without_crashing():
    # Unknown opcodes, underflows, leftovers and nodes after padding: the result is
    # unspecified, but evaluation must finish and keep its shape.
    rng = np.random.default_rng(10)
    ops = rng.integers(-3, 20, (64, 24)).astype(np.int32)
    ops[::3, 5] = prog.PAD
    programs = gp.Programs(jnp.asarray(ops), jnp.asarray(rng.normal(size=(64, 24)), jnp.float32))
    t = np.linspace(0, 1, 7, dtype=np.float32)
    assert gp.evaluate(programs, t).shape == (64, 7)
    assert gp.evaluate_scan(programs, t).shape == (64, 7)
