"""The encoding of GP trees: fixed-size postfix programs.

A tree is a postfix (reverse Polish) program: its nodes in post-order, children before
their parent and the root last.  It is stored in two parallel arrays of a fixed length
``max_len`` (the last axis):

* ``ops``: int32 opcodes.  The program occupies positions ``0 .. size-1``; every
  position after it holds ``PAD``.  A ``PAD`` never precedes a node.
* ``consts``: float32.  ``consts[i]`` is the value of node ``i`` where ``ops[i] ==
  CONST`` and ``0.0`` everywhere else (padding included), so that equal trees have
  equal arrays.

Opcodes, with the primitive set of Černý & Kubalík, section 3.1.1:

| code | name | arity | meaning (``a`` is the left operand, ``b`` the right one) |
|---|---|---|---|
| 0 | ``PAD`` | -- | padding, no node |
| 1 | ``T`` | 0 | the time ``t`` |
| 2 | ``PI`` | 0 | π (``float32(pi)``) |
| 3 | ``CONST`` | 0 | the real constant ``consts[i]``, drawn from ⟨−1, 1⟩ |
| 4 | ``NEG`` | 1 | ``-a`` |
| 5 | ``SIN`` | 1 | ``sin(a)`` |
| 6 | ``COS`` | 1 | ``cos(a)`` |
| 7 | ``ADD`` | 2 | ``a + b`` |
| 8 | ``SUB`` | 2 | ``a - b`` |
| 9 | ``MUL`` | 2 | ``a * b`` |
| 10 | ``DIV`` | 2 | ``a / b``, or ``1.0`` where ``abs(b) < 1e-6`` (Koza's protection) |
| 11 | ``MAX`` | 2 | ``max(a, b)`` |
| 12 | ``MIN`` | 2 | ``min(a, b)`` |

Run as a stack machine, a node of arity ``k`` pops ``k`` values (the right operand on
top) and pushes one, so its *stack effect* is ``1 - k``.  A program is *valid* when it
is non-empty, left-aligned (no node after a ``PAD``), every opcode is known, no node
pops from a stack holding fewer than its arity values, and exactly one value is left at
the end.  A valid program of ``n`` nodes never holds more than ``(n + 1) // 2`` values.

Sizes and depths: the *size* of a tree is its number of nodes; its *depth* is the
number of edges on its longest root-to-leaf path (Koza's and DEAP's convention: a lone
terminal has depth 0, ``sin(t)`` depth 1).

A population is a :class:`Programs` whose arrays have leading axes, e.g.
``(pop, 3, max_len)`` for GP legs (three joint trees per individual) or
``(pop, 12, max_len)`` for non-decomposed GP.  Every function here reads ``max_len``
from the array shapes, so it is static under ``jax.jit`` and a configuration can
change it; its default, like every GP default, is a field of ``gp.GPConfig``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

PAD, T, PI, CONST, NEG, SIN, COS, ADD, SUB, MUL, DIV, MAX, MIN = range(13)

#: Number of opcodes, ``PAD`` included.
NUM_OPS = 13

#: Printable name of each opcode (``PAD`` has none).
OP_NAMES = ("", "t", "pi", "const", "neg", "sin", "cos", "+", "-", "*", "/", "max", "min")

#: Arity of each opcode; ``PAD`` counts as 0 but, unlike a terminal, pushes nothing.
ARITY = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2, 2, 2], dtype=np.int32)

#: Change in stack height caused by each opcode: +1 terminal, 0 unary, -1 binary, 0 PAD.
STACK_EFFECT = np.array([0, 1, 1, 1, 0, 0, 0, -1, -1, -1, -1, -1, -1], dtype=np.int32)

TERMINALS = (T, PI, CONST)
UNARY = (NEG, SIN, COS)
BINARY = (ADD, SUB, MUL, DIV, MAX, MIN)
FUNCTIONS = UNARY + BINARY

#: Protected division returns ``DIV_FALLBACK`` where the divisor's magnitude is below this.
DIV_EPS = np.float32(1e-6)

#: What protected division returns for a divisor smaller than ``DIV_EPS`` (Koza's 1).
DIV_FALLBACK = np.float32(1.0)

#: The π terminal's value.
PI_VALUE = np.float32(np.pi)


class Programs(NamedTuple):
    """A batch of postfix programs (see the module docstring for the encoding).

    Attributes:
        ops: int32[..., max_len] opcodes, ``PAD`` after each program's last node.
        consts: float32[..., max_len] constant values, 0.0 where the node is not
            ``CONST``.
    """

    ops: jax.Array
    consts: jax.Array

    @property
    def max_len(self) -> int:
        """The fixed program length (the last axis)."""
        return self.ops.shape[-1]

    @property
    def shape(self) -> tuple[int, ...]:
        """The leading (batch) axes."""
        return tuple(self.ops.shape[:-1])


def empty(shape: tuple[int, ...], max_len: int) -> Programs:
    """All-padding programs (not valid; a starting point for building programs).

    Args:
        shape: Leading axes.
        max_len: Program length.

    Returns:
        ``Programs`` with arrays shaped ``shape + (max_len,)``.
    """
    full = tuple(shape) + (max_len,)
    return Programs(jnp.zeros(full, jnp.int32), jnp.zeros(full, jnp.float32))


def from_nodes(nodes, max_len: int) -> Programs:
    """One program from a postfix list of nodes (a plain-Python constructor for tests).

    Args:
        nodes: Sequence of opcodes or ``(CONST, value)`` pairs in postfix order.
        max_len: Program length.

    Returns:
        ``Programs`` shaped ``(max_len,)``.

    Raises:
        ValueError: If there are more than ``max_len`` nodes.
    """
    if len(nodes) > max_len:
        raise ValueError(f"{len(nodes)} nodes do not fit in max_len={max_len}")
    ops = np.zeros(max_len, np.int32)
    consts = np.zeros(max_len, np.float32)
    for i, node in enumerate(nodes):
        if isinstance(node, tuple):
            ops[i], consts[i] = CONST, node[1]
        else:
            ops[i] = node
    return Programs(jnp.asarray(ops), jnp.asarray(consts))


def _lookup(table: np.ndarray, ops: jax.Array) -> jax.Array:
    # Out-of-range opcodes (only in invalid programs) read as PAD instead of wrapping.
    return jnp.asarray(table)[jnp.clip(ops, 0, NUM_OPS - 1)]


def arity(ops: jax.Array) -> jax.Array:
    """Arity of each node: int32 array shaped like ``ops`` (0 for ``PAD``)."""
    return _lookup(ARITY, ops)


def sizes(programs: Programs) -> jax.Array:
    """Number of nodes of each program.

    Args:
        programs: ``Programs`` with arrays ``(..., max_len)``.

    Returns:
        int32[...] node counts.
    """
    return jnp.sum(programs.ops != PAD, axis=-1, dtype=jnp.int32)


def stack_heights(programs: Programs) -> jax.Array:
    """Stack height *before* each node runs (the exclusive prefix sum of stack effects).

    Args:
        programs: ``Programs`` with arrays ``(..., max_len)``.

    Returns:
        int32[..., max_len + 1]: entry ``i`` is the height before node ``i``, the last
        entry the height after the whole program.
    """
    effect = _lookup(STACK_EFFECT, programs.ops)
    inclusive = jnp.cumsum(effect, axis=-1, dtype=jnp.int32)
    zero = jnp.zeros(inclusive.shape[:-1] + (1,), jnp.int32)
    return jnp.concatenate([zero, inclusive], axis=-1)


def is_valid(programs: Programs) -> jax.Array:
    """Whether each program is a valid postfix program (see the module docstring).

    Args:
        programs: ``Programs`` with arrays ``(..., max_len)``.

    Returns:
        bool[...].
    """
    ops = programs.ops
    known = jnp.all((ops >= 0) & (ops < NUM_OPS), axis=-1)
    node = ops != PAD
    # Left-aligned: once a PAD is seen, no node may follow.
    aligned = jnp.all(node[..., 1:] <= node[..., :-1], axis=-1)
    heights = stack_heights(programs)
    no_underflow = jnp.all(heights[..., :-1] >= arity(ops), axis=-1)
    one_result = heights[..., -1] == 1
    return known & aligned & no_underflow & one_result & node[..., 0]


def subtree_start(programs: Programs, root: jax.Array) -> jax.Array:
    """First position of the subtree whose root is at position ``root``.

    In postfix order a subtree is a contiguous span ending at its root.  The stack
    holds ``h`` values before the span starts and ``h + 1`` after its root, and more
    than ``h`` before every other node of the span, so the start is the last position
    ``s <= root`` with height ``h`` before it.

    Args:
        programs: ``Programs`` with arrays ``(..., max_len)`` (valid programs).
        root: int32[...] root positions, each a node of its program.

    Returns:
        int32[...] start positions.
    """
    heights = stack_heights(programs)
    root = jnp.asarray(root, jnp.int32)
    after = jnp.take_along_axis(heights, (root + 1)[..., None], axis=-1)
    positions = jnp.arange(programs.max_len, dtype=jnp.int32)
    candidate = (positions <= root[..., None]) & (heights[..., :-1] == after - 1)
    return jnp.max(jnp.where(candidate, positions, -1), axis=-1)


def depths(programs: Programs) -> jax.Array:
    """Depth of each tree (edges on its longest root-to-leaf path; a leaf has depth 0).

    Runs the stack machine on subtree heights instead of values, all programs in
    lockstep over the ``max_len`` positions.

    Args:
        programs: ``Programs`` with arrays ``(..., max_len)`` (valid programs; the result
            for an invalid one is unspecified).

    Returns:
        int32[...] depths.
    """
    lead = programs.shape
    ops = programs.ops.reshape(-1, programs.max_len)
    n, length = ops.shape
    capacity = (length + 1) // 2
    slots = jnp.arange(capacity, dtype=jnp.int32)
    rows = jnp.arange(n)

    def step(carry, op):
        stack, sp = carry
        k = arity(op)
        top = stack[rows, jnp.clip(sp - 1, 0, capacity - 1)]
        second = stack[rows, jnp.clip(sp - 2, 0, capacity - 1)]
        height = jnp.where(k == 0, 0, jnp.where(k == 1, top + 1, jnp.maximum(top, second) + 1))
        dst = sp - k
        write = (op != PAD)[:, None] & (slots == dst[:, None])
        stack = jnp.where(write, height[:, None], stack)
        sp = jnp.where(op != PAD, dst + 1, sp)
        return (stack, sp), None

    init = (jnp.zeros((n, capacity), jnp.int32), jnp.zeros(n, jnp.int32))
    (stack, _), _ = lax.scan(step, init, ops.T)
    return stack[:, 0].reshape(lead)
