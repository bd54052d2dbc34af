"""The encoding's helpers: sizes, validity, depths and subtree spans."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

import gaitjax.gp as gp
from gaitjax.gp import program as prog
from tests.gp.test_reference import decode, random_programs, subtree_spans, tree_depth, tree_size


@pytest.fixture(scope="module")
def random_batch():
    ops, consts = random_programs(np.random.default_rng(11), 400, 64)
    return ops, consts, gp.Programs(jnp.asarray(ops), jnp.asarray(consts))


def test_sizes_and_depths_match_the_decoded_trees(random_batch):
    ops, consts, programs = random_batch
    trees = [decode(o, c) for o, c in zip(ops, consts, strict=True)]
    np.testing.assert_array_equal(gp.sizes(programs), [tree_size(t) for t in trees])
    np.testing.assert_array_equal(gp.depths(programs), [tree_depth(t) for t in trees])
    # Leading axes are kept.
    assert gp.depths(
        gp.Programs(programs.ops.reshape(20, 20, 64), programs.consts.reshape(20, 20, 64))
    ).shape == (20, 20)


def test_subtree_start_matches_simulated_spans(random_batch):
    ops, _, programs = random_batch
    spans = [(i, s, root) for i in range(len(ops)) for s, root in subtree_spans(ops[i])]
    index, starts, roots = (jnp.array(column, jnp.int32) for column in zip(*spans, strict=True))
    repeated = gp.Programs(programs.ops[index], programs.consts[index])
    np.testing.assert_array_equal(prog.subtree_start(repeated, roots), starts)


def test_valid_programs_fit_the_stack(random_batch):
    _, _, programs = random_batch
    assert bool(gp.is_valid(programs).all())
    heights = prog.stack_heights(programs)
    assert int(heights.min()) >= 0
    assert int(heights.max()) <= (programs.max_len + 1) // 2


@pytest.mark.parametrize(
    ("nodes", "valid"),
    [
        ([prog.T], True),
        ([prog.T, prog.SIN, prog.PI, prog.ADD], True),
        ([], False),  # empty
        ([prog.T, prog.T], False),  # two values left
        ([prog.ADD], False),  # underflow
        ([prog.T, prog.ADD, prog.T], False),  # underflow in the middle
        ([prog.T, prog.PAD, prog.SIN], False),  # node after padding
        ([prog.T, 13], False),  # unknown opcode
        ([prog.T, -1], False),
    ],
)
def test_is_valid_on_hand_built_programs(nodes, valid):
    assert bool(gp.is_valid(prog.from_nodes(nodes, 8))) is valid


def test_from_nodes_and_empty():
    program = prog.from_nodes([prog.T, (prog.CONST, -0.5), prog.MUL], 6)
    np.testing.assert_array_equal(program.ops, [prog.T, prog.CONST, prog.MUL, 0, 0, 0])
    np.testing.assert_array_equal(program.consts, [0, -0.5, 0, 0, 0, 0])
    assert program.max_len == 6 and program.shape == ()
    assert prog.empty((3, 2), 5).ops.shape == (3, 2, 5)
    with pytest.raises(ValueError):
        prog.from_nodes([prog.T] * 7, 6)
