"""The stack machine that evaluates postfix programs at vectors of times.

Design.  A program's nodes run one after another, each over *all* of its time samples
at once: a node is one vector operation on a ``(T,)`` row of a ``(stack, T)`` buffer, so
its cost is that of a fused vector kernel, and ``T`` (1,500 samples for a 12 s gait at
125 Hz) amortises the per-node control flow.  Programs run one after another inside one
``lax.fori_loop``, and each program's nodes inside a ``lax.while_loop`` that stops at its
last node, so padding costs nothing.

Dispatch on the opcode is done *without* ``lax.switch``: on XLA:CPU a conditional copies
its operands in and out (about as costly as the operation itself here) and a branch of
more than one operation runs several times slower.  Instead the node loop is a sweep of
four inner ``while_loop``\\ s, each running a maximal run of consecutive nodes of one
kind, with one branch-free kernel per kind:

* terminals (``t``, ``pi``, constants): one select, written to the new top of stack;
* arithmetic (``neg`` and the six binary operators): all seven computed and selected in
  one fused pass, far cheaper than one ``sin``;
* ``sin`` runs and ``cos`` runs, in place on the top of stack.

An inner loop whose first node is of another kind costs one scalar test, so a sweep
handles at least one node.  The plain design, a ``lax.scan`` over nodes vmapped over
programs and times (:func:`evaluate_scan`), computes every primitive at every node and
sample and gathers and scatters a per-sample stack.  It is the baseline of
``benchmarks/gp_throughput.py``, which measured it two orders of magnitude slower than
the node-serial design on CPU, and it is what ``_prefer_lockstep`` picks on
accelerators, on reasoning alone: no speed of either design has been measured on an
accelerator.

Batching.  The public functions flatten all leading axes into one program axis.  The
core is a ``jax.custom_batching.custom_vmap`` whose rule folds a ``vmap``\\ ped axis into
that program axis too, so ``jax.vmap(evaluate)`` runs the same loops instead of
batching them into selects over all branches.  Time vectors longer than
:data:`TIME_BLOCK` samples are evaluated block by block, so that the stack rows a node
touches stay in cache.

Semantics are float32 throughout; division is protected as in ``program.DIV_EPS`` and
``program.DIV_FALLBACK``.  Results are exact, not approximate, against a recursive
evaluator that applies the same ``jax.numpy`` primitives to float32 arrays
(``tests/gp/test_interpreter.py``).  Values may overflow to ``inf`` or become ``nan``
(e.g. ``sin`` of ``inf``); they are returned as computed, and callers that need finite
joint targets must clip them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.custom_batching import custom_vmap

from gaitjax.gp.program import (
    ADD,
    ARITY,
    BINARY,
    CONST,
    COS,
    DIV,
    DIV_EPS,
    DIV_FALLBACK,
    MAX,
    MIN,
    MUL,
    NEG,
    NUM_OPS,
    PAD,
    PI,
    PI_VALUE,
    SIN,
    SUB,
    TERMINALS,
    Programs,
)
from gaitjax.gp.program import T as TIME

#: Time vectors longer than this are evaluated in blocks of this many samples.
TIME_BLOCK = 4096

_ARITY = np.asarray(ARITY)
_IS_TERMINAL = np.isin(np.arange(NUM_OPS), TERMINALS)
_IS_ARITH = np.isin(np.arange(NUM_OPS), (NEG,) + BINARY)


def apply_op(op, x: jax.Array, y: jax.Array, t: jax.Array, c) -> jax.Array:
    """One primitive, elementwise: the semantics every evaluator here shares.

    Args:
        op: Opcode (a Python int or a traced scalar).
        x: Left operand (second from the top of the stack).
        y: Right operand of a binary node, the operand of a unary node (the top).
        t: Times.
        c: The node's constant.

    Returns:
        The node's value, broadcast like the operands.
    """
    cases = {
        TIME: lambda: t,
        PI: lambda: jnp.full_like(t, PI_VALUE),
        CONST: lambda: jnp.full_like(t, c),
        NEG: lambda: -y,
        SIN: lambda: jnp.sin(y),
        COS: lambda: jnp.cos(y),
        ADD: lambda: x + y,
        SUB: lambda: x - y,
        MUL: lambda: x * y,
        DIV: lambda: jnp.where(jnp.abs(y) < DIV_EPS, DIV_FALLBACK, x / y),
        MAX: lambda: jnp.maximum(x, y),
        MIN: lambda: jnp.minimum(x, y),
    }
    if isinstance(op, int):
        return cases[op]()
    values = [f() for f in cases.values()]
    return jnp.select([op == k for k in cases], values, jnp.zeros_like(values[-1]))


def _arith(op: jax.Array, x: jax.Array, y: jax.Array) -> jax.Array:
    # Every arithmetic primitive on the whole row, then one select chain: XLA fuses it
    # into a single pass over memory.
    r = -y
    for k in BINARY:
        r = jnp.where(op == k, apply_op(k, x, y, y, 0.0), r)
    return r


def _run(ops: jax.Array, consts: jax.Array, times: jax.Array) -> jax.Array:
    """Evaluate programs (P, L) at times (P, T) or shared times (1, T) -> (P, T)."""
    n, length = ops.shape
    samples = times.shape[-1]
    capacity = (length + 1) // 2
    own_times = times.shape[0] != 1 or n == 1
    size = jnp.sum(ops != PAD, axis=1, dtype=jnp.int32)
    arity = jnp.asarray(_ARITY)
    is_terminal = jnp.asarray(_IS_TERMINAL)
    is_arith = jnp.asarray(_IS_ARITH)

    def program(p, carry):
        out, stack = carry
        n_p = size[p]
        t = lax.dynamic_index_in_dim(times, p, keepdims=False) if own_times else times[0]

        def op_at(j):
            # Clipping only matters for invalid programs (unknown opcodes).
            return jnp.clip(ops[p, jnp.minimum(j, length - 1)], 0, NUM_OPS - 1)

        def row(st, i):
            return lax.dynamic_index_in_dim(st, jnp.clip(i, 0, capacity - 1), keepdims=False)

        def put(st, value, i):
            return lax.dynamic_update_index_in_dim(st, value, jnp.clip(i, 0, capacity - 1), 0)

        def terminal(c):
            j, sp, st = c
            op = op_at(j)
            value = jnp.where(op == TIME, t, jnp.where(op == PI, PI_VALUE, consts[p, j]))
            return j + 1, sp + 1, put(st, value, sp)

        def arithmetic(c):
            j, sp, st = c
            op = op_at(j)
            dst = sp - arity[op]
            return j + 1, dst + 1, put(st, _arith(op, row(st, sp - 2), row(st, sp - 1)), dst)

        def unary(fn):
            def step(c):
                j, sp, st = c
                return j + 1, sp, put(st, fn(row(st, sp - 1)), sp - 1)

            return step

        def run_of(kind, step):
            def cond(c):
                return (c[0] < n_p) & kind(op_at(c[0]))

            return lambda c: lax.while_loop(cond, step, c)

        def sweep(c):
            start = c[0]
            c = run_of(lambda o: is_terminal[o], terminal)(c)
            c = run_of(lambda o: is_arith[o], arithmetic)(c)
            c = run_of(lambda o: o == SIN, unary(jnp.sin))(c)
            j, sp, st = run_of(lambda o: o == COS, unary(jnp.cos))(c)
            # Only a PAD inside an invalid program matches no kind: skip it, so that
            # every sweep advances and the loop ends on any input.
            return jnp.where(j == start, j + 1, j), sp, st

        # The stack is not cleared between programs: a valid program writes every slot
        # before reading it.  An empty program evaluates to 0.
        _, _, stack = lax.while_loop(lambda c: c[0] < n_p, sweep, (0, 0, stack))
        result = jnp.where(n_p > 0, stack[0], 0.0)
        return lax.dynamic_update_index_in_dim(out, result, p, 0), stack

    init = (jnp.zeros((n, samples), jnp.float32), jnp.zeros((capacity, samples), jnp.float32))
    return lax.fori_loop(0, n, program, init)[0]


def _blocked(ops: jax.Array, consts: jax.Array, times: jax.Array) -> jax.Array:
    """``_run`` with long time vectors cut into blocks, evaluated one after another."""
    samples = times.shape[-1]
    if samples <= TIME_BLOCK:
        return _run(ops, consts, times)
    blocks = -(-samples // TIME_BLOCK)
    padded = jnp.pad(times, ((0, 0), (0, blocks * TIME_BLOCK - samples)))
    per_block = padded.reshape(times.shape[0], blocks, TIME_BLOCK).transpose(1, 0, 2)
    out = lax.map(lambda block: _run(ops, consts, block), per_block)  # (blocks, P, B)
    return out.transpose(1, 0, 2).reshape(ops.shape[0], -1)[:, :samples]


def _scan_one(ops: jax.Array, consts: jax.Array, t: jax.Array) -> jax.Array:
    """The plain design for one program at one time: a scan over its nodes."""
    capacity = (ops.shape[0] + 1) // 2
    arity = jnp.asarray(_ARITY)

    def step(carry, node):
        sp, stack = carry
        op, c = node
        op = jnp.clip(op, 0, NUM_OPS - 1)
        x = stack[jnp.clip(sp - 2, 0, capacity - 1)]
        y = stack[jnp.clip(sp - 1, 0, capacity - 1)]
        dst = jnp.clip(sp - arity[op], 0, capacity - 1)
        stack = jnp.where(op == PAD, stack, stack.at[dst].set(apply_op(op, x, y, t, c)))
        return (jnp.where(op == PAD, sp, dst + 1), stack), None

    init = (jnp.int32(0), jnp.zeros(capacity, jnp.float32))
    (_, stack), _ = lax.scan(step, init, (ops, consts))
    return stack[0]


def _lockstep(ops: jax.Array, consts: jax.Array, times: jax.Array) -> jax.Array:
    """The plain design on programs (P, L) at times (P, T) or shared times (1, T)."""
    per_time = jax.vmap(_scan_one, in_axes=(None, None, 0))
    shared = times.shape[0] == 1 and ops.shape[0] != 1
    per_program = jax.vmap(per_time, in_axes=(0, 0, None if shared else 0))
    if shared:
        return per_program(ops, consts, times[0])
    return per_program(ops, consts, jnp.broadcast_to(times, (ops.shape[0], times.shape[-1])))


def _prefer_lockstep() -> bool:
    """Whether to evaluate in lockstep (the plain design) rather than node by node.

    Measured: on CPU the node-serial loops win by two orders of magnitude
    (``benchmarks/gp_throughput.py``), and on CPU the two designs give identical results
    (``tests/gp/test_interpreter.py``).  Not measured: either design's speed on an
    accelerator.  The lockstep design is chosen there because each node of the
    node-serial loops would cost at least one kernel launch, while the lockstep design
    is one fused program over every program and sample; running the benchmark on an
    accelerator would settle it.  The choice is made when tracing, from the default
    backend.
    """
    return jax.default_backend() != "cpu"


def _evaluate(ops: jax.Array, consts: jax.Array, times: jax.Array) -> jax.Array:
    return _lockstep(ops, consts, times) if _prefer_lockstep() else _blocked(ops, consts, times)


def _fold(axis_size: int, in_batched, *args):
    """Move a vmapped axis into the program axis of every argument: (B, P, ...) -> (B*P, ...)."""
    folded = []
    for batched, x in zip(in_batched, args, strict=True):
        if not batched:
            x = jnp.broadcast_to(x, (axis_size,) + x.shape)
        folded.append(x.reshape((-1,) + x.shape[2:]))
    return folded


@custom_vmap
def _evaluate_own(ops: jax.Array, consts: jax.Array, times: jax.Array) -> jax.Array:
    return _evaluate(ops, consts, times)


@_evaluate_own.def_vmap
def _evaluate_own_vmap(axis_size, in_batched, ops, consts, times):
    out = _evaluate_own(*_fold(axis_size, in_batched, ops, consts, times))
    return out.reshape((axis_size, -1) + out.shape[1:]), True


@custom_vmap
def _evaluate_shared(ops: jax.Array, consts: jax.Array, t: jax.Array) -> jax.Array:
    return _evaluate(ops, consts, t[None])


@_evaluate_shared.def_vmap
def _evaluate_shared_vmap(axis_size, in_batched, ops, consts, t):
    ops_b, consts_b, t_b = in_batched
    if t_b:
        # Each batch member has its own times: give every program its member's times.
        n = ops.shape[-2]
        times = jnp.broadcast_to(t[:, None, :], (axis_size, n, t.shape[-1]))
        out = _evaluate_own(*_fold(axis_size, (ops_b, consts_b, True), ops, consts, times))
    else:
        ops, consts = _fold(axis_size, (ops_b, consts_b), ops, consts)
        out = _evaluate_shared(ops, consts, t)
    return out.reshape((axis_size, -1) + out.shape[1:]), True


@jax.jit
def evaluate(programs: Programs, t: jax.Array) -> jax.Array:
    """Evaluate programs at a shared vector of times.

    Args:
        programs: ``Programs`` with arrays ``(..., max_len)``, any leading axes.
        t: float32[T] times (anything of shape (T,) that converts to float32).

    Returns:
        float32[..., T]: ``out[..., i]`` is the program's value at ``t[i]``.
    """
    t = jnp.asarray(t, jnp.float32)
    lead, length = programs.shape, programs.max_len
    ops = programs.ops.reshape(-1, length)
    consts = programs.consts.reshape(-1, length).astype(jnp.float32)
    return _evaluate_shared(ops, consts, t).reshape(lead + t.shape)


@jax.jit
def evaluate_at(programs: Programs, times: jax.Array) -> jax.Array:
    """Evaluate each program at its own vector of times.

    The gait assembly uses this to run leg ``l``'s trees at that leg's phase-shifted
    and possibly negated times.  Leading axes broadcast against each other.

    Args:
        programs: ``Programs`` with arrays ``(..., max_len)``.
        times: float32[..., T], leading axes broadcastable with the programs'.

    Returns:
        float32[..., T] over the broadcast leading axes.
    """
    times = jnp.asarray(times, jnp.float32)
    lead = jnp.broadcast_shapes(programs.shape, times.shape[:-1])
    length, samples = programs.max_len, times.shape[-1]
    ops = jnp.broadcast_to(programs.ops, lead + (length,)).reshape(-1, length)
    consts = jnp.broadcast_to(programs.consts, lead + (length,)).reshape(-1, length)
    times = jnp.broadcast_to(times, lead + (samples,)).reshape(-1, samples)
    return _evaluate_own(ops, consts.astype(jnp.float32), times).reshape(lead + (samples,))


@jax.jit
def evaluate_scan(programs: Programs, t: jax.Array) -> jax.Array:
    """The plain design: a scan over nodes, vmapped over programs and times.

    Same semantics and results as :func:`evaluate`, some hundred times slower on CPU;
    kept as a baseline for the benchmark and a second implementation for the tests.

    Args:
        programs: ``Programs`` with arrays ``(..., max_len)``.
        t: float32[T] times.

    Returns:
        float32[..., T].
    """
    t = jnp.asarray(t, jnp.float32)
    lead, length = programs.shape, programs.max_len
    ops = programs.ops.reshape(-1, length)
    consts = programs.consts.reshape(-1, length).astype(jnp.float32)
    return _lockstep(ops, consts, t[None]).reshape(lead + t.shape)
