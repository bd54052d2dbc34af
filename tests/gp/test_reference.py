"""Plain-Python references for the GP engine's tests, and tests of the references.

* :func:`decode` turns a postfix program into a nested tuple tree, independently of
  the engine's array helpers.
* :func:`reference_eval` evaluates such a tree recursively.  It mirrors float32
  semantics on this backend by applying each primitive with eager ``jax.numpy`` on
  float32 arrays: XLA:CPU flushes subnormals to zero and has its own ``sin``/``cos``,
  so numpy float32 would differ from any XLA evaluator by ulps (and division could
  blow such ulps up), whereas with the same elementwise kernels the comparison can be
  exact.  What is checked is everything the stack machine adds: operand order, stack
  handling, protected division, padding and dispatch.
* :func:`random_programs` makes random valid postfix programs of every shape (deep
  unary chains, long programs up to ``max_len``, left- and right-leaning trees) with
  constants that hit the division guard's boundary.
* :data:`CONFIG` and :func:`ramped`: the default GP settings, which the operators take
  as arguments, for tests that do not vary them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import gaitjax.gp as gp
from gaitjax.gp import program as prog

#: The default GP settings (the operators have no defaults of their own).
CONFIG = gp.GPConfig()


def ramped(key: jax.Array, shape: tuple[int, ...], config: gp.GPConfig = CONFIG) -> gp.Programs:
    """Ramped half-and-half initialisation with the settings of ``config``."""
    return gp.ramped_half_and_half(
        key,
        shape,
        max_len=config.max_len,
        min_depth=config.init_min_depth,
        max_depth=config.init_max_depth,
    )


# --- decoding ------------------------------------------------------------------------

_NAMES = {
    prog.T: "t",
    prog.PI: "pi",
    prog.NEG: "neg",
    prog.SIN: "sin",
    prog.COS: "cos",
    prog.ADD: "+",
    prog.SUB: "-",
    prog.MUL: "*",
    prog.DIV: "/",
    prog.MAX: "max",
    prog.MIN: "min",
}
_ARITY = {prog.T: 0, prog.PI: 0, prog.CONST: 0, prog.NEG: 1, prog.SIN: 1, prog.COS: 1}


def decode(ops, consts):
    """Nested tuple tree of a valid postfix program, e.g. ``("+", ("t",), ("const", 0.5))``.

    Raises:
        ValueError: If the program is not valid.
    """
    ops, consts = np.asarray(ops).tolist(), np.asarray(consts, np.float32)
    n = next((i for i, op in enumerate(ops) if op == prog.PAD), len(ops))
    if any(op != prog.PAD for op in ops[n:]):
        raise ValueError("node after padding")
    stack = []
    for i in range(n):
        op = ops[i]
        k = _ARITY.get(op, 2)
        if op not in _NAMES and op != prog.CONST:
            raise ValueError(f"bad opcode {op}")
        if len(stack) < k:
            raise ValueError("underflow")
        args = [stack.pop() for _ in range(k)][::-1]
        node = ("const", np.float32(consts[i])) if op == prog.CONST else (_NAMES[op], *args)
        stack.append(node)
    if len(stack) != 1:
        raise ValueError(f"{len(stack)} values left")
    return stack[0]


def encode(tree, max_len=CONFIG.max_len):
    """Postfix ``(ops, consts)`` numpy arrays of a nested tuple tree (inverse of decode)."""
    codes = {name: op for op, name in _NAMES.items()}
    ops, consts = [], []
    todo = [(tree, False)]
    while todo:  # iterative post-order
        node, expanded = todo.pop()
        if expanded or len(node) == 1 or node[0] == "const":
            ops.append(prog.CONST if node[0] == "const" else codes[node[0]])
            consts.append(node[1] if node[0] == "const" else 0.0)
        else:
            todo.append((node, True))
            todo.extend((child, False) for child in reversed(node[1:]))
    assert len(ops) <= max_len
    o = np.zeros(max_len, np.int32)
    c = np.zeros(max_len, np.float32)
    o[: len(ops)], c[: len(ops)] = ops, consts
    return o, c


def tree_size(tree) -> int:
    return 1 if tree[0] == "const" else 1 + sum(tree_size(c) for c in tree[1:])


def tree_depth(tree) -> int:
    if tree[0] == "const" or len(tree) == 1:
        return 0
    return 1 + max(tree_depth(c) for c in tree[1:])


def leaf_depths(tree, depth=0):
    """Depths of all leaves."""
    if tree[0] == "const" or len(tree) == 1:
        return [depth]
    return [d for c in tree[1:] for d in leaf_depths(c, depth + 1)]


def node_depths(tree, depth=0):
    """``(depth, is_terminal)`` of every node."""
    if tree[0] == "const" or len(tree) == 1:
        return [(depth, True)]
    return [(depth, False)] + [x for c in tree[1:] for x in node_depths(c, depth + 1)]


def subtree_spans(ops) -> list[tuple[int, int]]:
    """``(start, root)`` of the subtree rooted at every node, by explicit simulation."""
    ops = np.asarray(ops).tolist()
    starts = []  # stack of subtree start positions
    spans = []
    for i, op in enumerate(ops):
        if op == prog.PAD:
            break
        k = _ARITY.get(op, 2)
        first = starts[-k] if k else i
        del starts[len(starts) - k :]
        starts.append(first)
        spans.append((first, i))
    return spans


# --- reference evaluation ------------------------------------------------------------


def reference_eval(tree, t):
    """Recursive float32 evaluation of a nested tuple tree at times ``t``.

    Returns:
        float32 numpy array shaped like ``t``.
    """
    t = jnp.asarray(t, jnp.float32)

    def ev(node):
        name = node[0]
        if name == "t":
            return t
        if name == "pi":
            return jnp.full(t.shape, np.float32(np.pi), jnp.float32)
        if name == "const":
            return jnp.full(t.shape, node[1], jnp.float32)
        args = [ev(c) for c in node[1:]]
        if name == "neg":
            return -args[0]
        if name == "sin":
            return jnp.sin(args[0])
        if name == "cos":
            return jnp.cos(args[0])
        a, b = args
        if name == "+":
            return a + b
        if name == "-":
            return a - b
        if name == "*":
            return a * b
        if name == "/":
            # Koza's protection, spelled out from the issue: 1.0 where |b| < 1e-6.
            protected = jnp.abs(b) < np.float32(1e-6)
            return jnp.where(protected, np.float32(1.0), a / jnp.where(protected, 1.0, b))
        if name == "max":
            return jnp.maximum(a, b)
        if name == "min":
            return jnp.minimum(a, b)
        raise AssertionError(name)

    return np.asarray(ev(tree), np.float32)


# --- random programs -----------------------------------------------------------------

#: Constants that exercise the division guard and float edge cases.
SPECIAL_CONSTANTS = np.array(
    [0.0, -0.0, 1e-6, -1e-6, 9.999999e-7, -9.999999e-7, 1.0000001e-6, 1e-7, 1.0, -1.0, 0.5],
    np.float32,
)

#: Times that exercise zero, tiny values, and overflow into inf and nan.
SPECIAL_TIMES = np.array(
    [0.0, -0.0, 1e-7, -1e-7, 1e-6, 0.5, 1.0, -1.0, np.pi, 2.5, -3.75, 10.0, 1e4, -3e5, 1e19],
    np.float32,
)


def random_programs(rng: np.random.Generator, n: int, max_len: int = CONFIG.max_len):
    """``n`` random valid postfix programs as numpy ``(ops, consts)`` of shape (n, max_len).

    Sizes are spread over 1 .. max_len; each program draws its own mix of terminals,
    unary and binary operators, so chains, bushy trees and everything between appear.
    """
    ops = np.zeros((n, max_len), np.int32)
    consts = np.zeros((n, max_len), np.float32)
    for i in range(n):
        size = int(rng.choice([rng.integers(1, 16), rng.integers(1, max_len + 1)]))
        weights = rng.dirichlet([1.0, 1.0, 1.0])  # terminal, unary, binary
        height = 0
        for k in range(size):
            rest = size - k - 1  # positions after this one

            def reachable(h, rest=rest):
                # One value can still be left at the end from height h.
                return 1 <= h <= rest + 1 or (h == 0 and rest >= 1)

            allowed = [
                reachable(height + 1),
                height >= 1 and reachable(height),
                height >= 2 and reachable(height - 1),
            ]
            w = np.where(allowed, weights + 1e-3, 0.0)
            kind = rng.choice(3, p=w / w.sum())
            if kind == 0:
                op = rng.choice(prog.TERMINALS)
                height += 1
            elif kind == 1:
                op = rng.choice(prog.UNARY)
            else:
                op = rng.choice(prog.BINARY)
                height -= 1
            ops[i, k] = op
            if op == prog.CONST:
                special = rng.random() < 0.3
                value = rng.choice(SPECIAL_CONSTANTS) if special else rng.uniform(-1, 1)
                consts[i, k] = value
        assert height == 1, (i, size, height)
    return ops, consts


# --- tests of the references ---------------------------------------------------------


def test_decode_and_encode_are_inverse():
    rng = np.random.default_rng(0)
    ops, consts = random_programs(rng, 200, 64)
    for o, c in zip(ops, consts, strict=True):
        o2, c2 = encode(decode(o, c), 64)
        np.testing.assert_array_equal(o2, o)
        np.testing.assert_array_equal(c2.view(np.int32), c.view(np.int32))


def test_random_programs_cover_shapes():
    rng = np.random.default_rng(1)
    ops, consts = random_programs(rng, 300, 128)
    trees = [decode(o, c) for o, c in zip(ops, consts, strict=True)]
    sizes = np.array([tree_size(t) for t in trees])
    depths = np.array([tree_depth(t) for t in trees])
    assert sizes.min() == 1 and sizes.max() > 100
    assert depths.max() > 40  # long unary chains
    assert np.any(consts == np.float32(1e-6)) and np.any(consts == 0)


@pytest.mark.parametrize(
    ("nodes", "expected"),
    [
        ([prog.T, (prog.CONST, 0.5), prog.SUB], lambda t: t - np.float32(0.5)),
        ([(prog.CONST, 0.5), prog.T, prog.SUB], lambda t: np.float32(0.5) - t),
        ([prog.T, prog.T, prog.DIV], lambda t: np.where(np.abs(t) < 1e-6, 1.0, 1.0)),
        ([prog.PI, prog.T, prog.T, prog.SUB, prog.DIV], lambda t: np.ones_like(t)),
        ([prog.T, (prog.CONST, 2.0), prog.DIV], lambda t: t / np.float32(2.0)),
        ([(prog.CONST, 3.0), (prog.CONST, 1e-6), prog.DIV], lambda t: np.full_like(t, 3e6)),
        ([(prog.CONST, 3.0), (prog.CONST, -9e-7), prog.DIV], lambda t: np.ones_like(t)),
        ([prog.T, prog.NEG, prog.PI, prog.MAX], lambda t: np.maximum(-t, np.float32(np.pi))),
        ([prog.T, (prog.CONST, -1.0), prog.MIN], lambda t: np.minimum(t, -1.0)),
    ],
)
def test_reference_on_hand_computed_formulas(nodes, expected):
    t = np.array([-2.0, 0.0, 1e-7, 0.5, 3.0], np.float32)
    program = prog.from_nodes(nodes, 16)
    got = reference_eval(decode(program.ops, program.consts), t)
    np.testing.assert_allclose(got, np.asarray(expected(t), np.float32), rtol=1e-6)


def test_decode_rejects_invalid():
    for nodes in ([prog.T, prog.T], [prog.ADD], [prog.T, prog.ADD], []):
        program = prog.from_nodes(nodes, 8)
        with pytest.raises(ValueError):
            decode(program.ops, program.consts)
