"""Ramped half-and-half: the documented depth ramp and the grow/full shape mix."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import gaitjax.gp as gp
from gaitjax.gp import program as prog
from gaitjax.gp.initialisation import max_nodes
from tests.gp.test_reference import CONFIG, decode, leaf_depths, node_depths, ramped, tree_depth

N = 800


def default_ramp(n):
    return gp.ramp(n, min_depth=CONFIG.init_min_depth, max_depth=CONFIG.init_max_depth)


@pytest.fixture(scope="module")
def population():
    programs = ramped(jax.random.key(0), (N, 3))
    ops, consts = np.asarray(programs.ops), np.asarray(programs.consts)
    trees = [[decode(ops[i, j], consts[i, j]) for j in range(3)] for i in range(N)]
    return programs, trees


def test_shapes_validity_and_constants(population):
    programs, _ = population
    assert programs.ops.shape == (N, 3, CONFIG.max_len)
    assert bool(gp.is_valid(programs).all())
    assert int(gp.sizes(programs).max()) <= max_nodes(5)
    ops, consts = np.asarray(programs.ops), np.asarray(programs.consts)
    assert np.all(consts[ops != prog.CONST] == 0.0)
    c = consts[ops == prog.CONST]
    assert c.min() >= -1.0 and c.max() < 1.0 and c.std() > 0.5


def test_ramp_cells_are_exact(population):
    depth, full = default_ramp(N)
    depth, full = np.asarray(depth), np.asarray(full)
    # The default depths 2..5, grow and full each: N / 8 individuals per cell.
    for d in range(2, 6):
        for method in (False, True):
            assert np.sum((depth == d) & (full == method)) == N // 8
    # Individual i: cell i mod 8 = (grow 2, full 2, grow 3, full 3, ...).
    np.testing.assert_array_equal(depth[:8], [2, 2, 3, 3, 4, 4, 5, 5])
    np.testing.assert_array_equal(full[:8], [False, True] * 4)


def test_full_trees_have_every_leaf_at_the_target_depth(population):
    _, trees = population
    depth, full = (np.asarray(x) for x in default_ramp(N))
    for i in np.flatnonzero(full):
        for tree in trees[i]:
            assert set(leaf_depths(tree)) == {depth[i]}
            assert all(not terminal for d, terminal in node_depths(tree) if d < depth[i])


def test_grow_trees_stay_within_the_target_depth_and_vary(population):
    _, trees = population
    depth, full = (np.asarray(x) for x in default_ramp(N))
    below, terminal_share = [], []
    for i in np.flatnonzero(~full):
        for tree in trees[i]:
            d = tree_depth(tree)
            assert 1 <= d <= depth[i]  # the root is always a function
            below.append(d < depth[i])
            inner = [t for k, t in node_depths(tree) if 0 < k < depth[i]]
            terminal_share.extend(inner)
    # Grow ends branches early: a terminal with probability 3/12 above the target depth.
    n = len(terminal_share)
    share = np.mean(terminal_share)
    assert abs(share - 0.25) < 4.5 * np.sqrt(0.25 * 0.75 / n)
    assert 0.2 < np.mean(below) < 0.9


def test_full_trees_are_larger_than_grow_trees(population):
    programs, _ = population
    size = np.asarray(gp.sizes(programs)).sum(axis=1)
    depth, full = (np.asarray(x) for x in default_ramp(N))
    for d in range(2, 6):
        assert size[(depth == d) & full].mean() > size[(depth == d) & ~full].mean()


def test_primitives_are_uniform():
    programs = ramped(jax.random.key(1), (2000,))
    ops = np.asarray(programs.ops)
    counts = np.bincount(ops[ops != prog.PAD], minlength=prog.NUM_OPS)
    terminals, functions = counts[list(prog.TERMINALS)], counts[list(prog.FUNCTIONS)]
    assert np.all(np.abs(terminals / terminals.sum() - 1 / 3) < 0.02)
    assert np.all(np.abs(functions / functions.sum() - 1 / 9) < 0.015)


def test_options_and_errors():
    programs = gp.ramped_half_and_half(
        jax.random.key(2), (40,), max_len=15, min_depth=1, max_depth=3
    )
    assert programs.ops.shape == (40, 15)
    depth = np.asarray(gp.depths(programs))
    assert depth.min() >= 1 and depth.max() <= 3
    with pytest.raises(ValueError, match="max_len"):
        gp.ramped_half_and_half(jax.random.key(2), (4,), max_len=14, min_depth=2, max_depth=3)
    with pytest.raises(ValueError, match="min_depth"):
        gp.ramped_half_and_half(jax.random.key(2), (4,), max_len=15, min_depth=0, max_depth=3)
    with pytest.raises(ValueError, match="min_depth"):
        gp.ramped_half_and_half(jax.random.key(2), (4,), max_len=15, min_depth=3, max_depth=2)


def test_compiled_once_per_shape():
    ramped(jax.random.key(3), (24, 3))
    compiled = gp.ramped_half_and_half._cache_size()
    ramped(jax.random.key(4), (24, 3))
    # A shape of numpy integers is the same static shape.
    ramped(jax.random.key(5), (np.int64(24), np.int32(3)))
    assert gp.ramped_half_and_half._cache_size() == compiled
