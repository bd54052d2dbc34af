"""Programs as infix formulas: ``parse`` and ``to_infix``.

The text form is how users read evolved gaits, e.g. ``max(sin(t * 0.5), -0.3) / pi``.

Grammar (usual precedence, binary operators left-associative)::

    expr    := term (("+" | "-") term)*
    term    := factor (("*" | "/") factor)*
    factor  := "-" NUMBER          a negative constant
             | "-" factor          negation (NEG)
             | NUMBER | "t" | "pi" | "π"
             | ("sin" | "cos") "(" expr ")"
             | ("max" | "min") "(" expr "," expr ")"
             | "(" expr ")"

``NUMBER`` is a decimal literal such as ``3``, ``0.5``, ``.5`` or ``1e-07``, read as the
nearest float32.  A minus sign directly before a number makes a negative constant, so
``-0.3`` is one ``CONST`` node and ``-(0.3)`` a ``NEG`` of a constant.  :func:`to_infix`
prints each number as the shortest decimal that reads back as the same float32 and puts
parentheses wherever the structure needs them, so ``parse(to_infix(p))`` is ``p`` node
for node, and evaluates identically.

The parser is recursive descent, one method of ``_Parser`` per production above, and
reports the first error with its position.  Nesting (parentheses, function calls and
negations together) is limited to 256 levels, a ``ValueError`` beyond: at most three
Python frames a level, that leaves room for the caller within Python's default recursion
limit of 1000, and 256 levels, twice the default program length (``GPConfig.max_len``),
are enough for any program of that length.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import jax.numpy as jnp
import numpy as np

from gaitjax.gp.config import GPConfig
from gaitjax.gp.program import (
    ADD,
    ARITY,
    CONST,
    COS,
    DIV,
    MAX,
    MIN,
    MUL,
    NEG,
    NUM_OPS,
    PAD,
    PI,
    SIN,
    SUB,
    Programs,
    T,
)

_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_π][A-Za-z_0-9]*)|(?P<symbol>[-+*/(),]))",
    re.ASCII,  # digits 0-9 only: "٣" is no number here, as nowhere in gaitjax
)
_BINARY = {"+": (ADD, 1), "-": (SUB, 1), "*": (MUL, 2), "/": (DIV, 2)}
_FUNCTIONS = {"sin": SIN, "cos": COS, "max": MAX, "min": MIN}
_FUNCTION_NAMES = {op: name for name, op in _FUNCTIONS.items()}
_SYMBOLS = {op: (symbol, precedence) for symbol, (op, precedence) in _BINARY.items()}
_NEG_PRECEDENCE = 3
_ATOM_PRECEDENCE = 4
#: Most parentheses, calls and negations open at once (3 Python frames at most each).
_MAX_NESTING = 256

_Token = tuple[str, str, int]  # (kind, text, position)


def _error(text: str, pos: int, message: str) -> ValueError:
    caret = " " * pos + "^"
    return ValueError(f"{message} at position {pos}:\n  {text}\n  {caret}")


def _tokens(text: str) -> list[_Token]:
    out, pos = [], 0
    while pos < len(text):
        if text[pos:].isspace():
            break
        match = _TOKEN.match(text, pos)
        if match is None or match.lastgroup is None:
            bad = pos + len(text[pos:]) - len(text[pos:].lstrip())
            raise _error(text, bad, f"unexpected character {text[bad]!r}")
        kind = match.lastgroup
        out.append((kind, match.group(kind), match.start(kind)))
        pos = match.end()
    return out


def _number(text: str, token: _Token, negative: bool) -> np.float32:
    with np.errstate(over="ignore"):
        value = np.float32(float(token[1]))
    if not np.isfinite(value):
        raise _error(text, token[2], f"number {token[1]} is out of float32 range")
    if _subnormal(value):
        # XLA on CPU flushes subnormals to zero, numpy does not: such a constant would
        # evaluate differently in the run and in a reference evaluation.
        raise _error(text, token[2], f"number {token[1]} is below float32's normal range; write 0")
    return -value if negative else value


class _Parser:
    """Recursive descent over the grammar above: one method per production.

    Nodes are appended in postfix order, each as soon as its operands are complete.
    """

    def __init__(self, text: str, max_len: int) -> None:
        self.text = text
        self.max_len = max_len
        self.tokens = _tokens(text)
        self.next = 0  # index of the next token
        self.depth = 0  # parentheses, calls and negations open now
        self.nodes: list[tuple[int, float]] = []

    def formula(self) -> list[tuple[int, float]]:
        """The whole text is one expr."""
        self.expr()
        token = self.peek()
        if token is not None:  # an expr ends at ')', ',' or the end
            if token[1] == ")":
                raise self.error(token[2], "unmatched ')'")
            raise self.error(token[2], "',' outside the arguments of a function")
        return self.nodes

    def expr(self) -> None:
        """expr := term (("+" | "-") term)*"""
        self.term()
        while (operator := self.take("+", "-")) is not None:
            self.term()
            self.emit(_BINARY[operator[1]][0], operator[2])

    def term(self) -> None:
        """term := factor (("*" | "/") factor)*"""
        self.factor()
        while (operator := self.take("*", "/")) is not None:
            self.factor()
            self.emit(_BINARY[operator[1]][0], operator[2])

    def factor(self) -> None:
        """factor := "-" NUMBER | "-" factor | NUMBER | "t" | "pi" | "π"
        | ("sin" | "cos") "(" expr ")" | ("max" | "min") "(" expr "," expr ")" | "(" expr ")"
        """
        token = self.advance()
        if token is None:
            raise self.error(len(self.text), "unexpected end of the formula, expected an operand")
        kind, value, pos = token
        after = self.peek()
        if value == "-" and after is not None and after[0] == "number":
            self.next += 1
            self.emit(CONST, pos, float(_number(self.text, after, True)))
        elif value == "-":
            with self.nested(pos):
                self.factor()
            self.emit(NEG, pos)
            return  # the innermost factor has checked the token after it
        elif kind == "number":
            self.emit(CONST, pos, float(_number(self.text, token, False)))
        elif value == "t":
            self.emit(T, pos)
        elif value in ("pi", "π"):
            self.emit(PI, pos)
        elif value in _FUNCTIONS:
            # Parsed here rather than in a method of its own: a nested call then costs
            # the same three Python frames (factor, expr, term) as a parenthesis.
            op, call = _FUNCTIONS[value], f"{value}("
            if after is None or after[1] != "(":
                where = len(self.text) if after is None else after[2]
                raise self.error(where, f"expected '(' after {value!r}")
            self.next += 1
            with self.nested(pos):
                self.expr()
                if ARITY[op] == 2:
                    self.closing(",", call, pos, f"{value} takes 2 arguments, got one")
                    self.expr()
                arguments = "2 arguments" if ARITY[op] == 2 else "1 argument"
                end = self.closing(")", call, pos, f"{value} takes {arguments}, got more")
            self.emit(op, end)
        elif kind == "name":
            raise self.error(pos, f"unknown name {value!r} (known: t, pi, sin, cos, max, min)")
        elif value == "(":
            with self.nested(pos):
                self.expr()
                self.closing(")", "(", pos, "',' outside the arguments of a function")
        else:
            message = f"expected a number, t, pi, a function or '(' but found {value!r}"
            raise self.error(pos, message)
        self.after_operand()

    def peek(self) -> _Token | None:
        return self.tokens[self.next] if self.next < len(self.tokens) else None

    def advance(self) -> _Token | None:
        token = self.peek()
        self.next += 1
        return token

    def take(self, *symbols: str) -> _Token | None:
        """The next token if it is one of ``symbols``, moving past it."""
        token = self.peek()
        if token is None or token[1] not in symbols:
            return None
        self.next += 1
        return token

    def closing(self, symbol: str, opening: str, pos: int, wrong: str) -> int:
        """Take the ``symbol`` (',' or ')') due after an expr inside ``opening`` at ``pos``.

        An expr ends at ')', ',' or the end, so the token is ``symbol``, the other one
        (error ``wrong``) or missing.  Returns the position of ``symbol``.
        """
        token = self.advance()
        if token is None:
            raise self.error(pos, f"this {opening!r} is never closed")
        if token[1] != symbol:
            raise self.error(token[2], wrong)
        return token[2]

    def after_operand(self) -> None:
        """An operand is followed by an operator, ')', ',' or the end.

        Checked at once, before the callers emit the operators waiting for this operand,
        so this error comes before the max_len error that those could cause.
        """
        token = self.peek()
        if token is not None and token[1] not in ("+", "-", "*", "/", ")", ","):
            message = f"expected an operator, ')' or the end but found {token[1]!r}"
            raise self.error(token[2], message)

    @contextmanager
    def nested(self, pos: int) -> Iterator[None]:
        """One more level of parentheses, calls and negations, opened at ``pos``."""
        if self.depth == _MAX_NESTING:
            message = f"more than {_MAX_NESTING} nested parentheses, calls and negations"
            raise self.error(pos, message)
        self.depth += 1
        yield
        self.depth -= 1

    def emit(self, op: int, pos: int, value: float = 0.0) -> None:
        self.nodes.append((op, value))
        if len(self.nodes) > self.max_len:
            raise self.error(pos, f"formula has more than max_len={self.max_len} nodes")

    def error(self, pos: int, message: str) -> ValueError:
        return _error(self.text, pos, message)


def parse(text: str | Sequence, max_len: int = GPConfig.max_len) -> Programs:
    """Turn an infix formula into a program.

    Args:
        text: A formula such as ``"max(sin(t * 0.5), -0.3) / pi"``, or a (nested)
            sequence of formulas, which gives programs with matching leading axes.
        max_len: Program length; by default the configuration's (``GPConfig``).

    Returns:
        ``Programs`` with arrays ``(max_len,)`` for one formula, ``shape + (max_len,)``
        for a nested sequence of shape ``shape``.

    Raises:
        ValueError: If the text is not a formula of the grammar above (the message gives
            the position), has more than ``max_len`` nodes or nests parentheses, calls
            and negations more than 256 deep.
    """
    if isinstance(text, str):
        nodes = _Parser(text, max_len).formula()
        ops = np.full(max_len, PAD, np.int32)
        consts = np.zeros(max_len, np.float32)
        for k, (op, value) in enumerate(nodes):
            ops[k], consts[k] = op, value
        return Programs(jnp.asarray(ops), jnp.asarray(consts))
    parts = [parse(item, max_len) for item in text]
    if not parts:
        raise ValueError("cannot parse an empty sequence of formulas")
    return Programs(jnp.stack([p.ops for p in parts]), jnp.stack([p.consts for p in parts]))


def _format_number(value: np.float32) -> str:
    # numpy prints a float32 as the shortest decimal that reads back as the same float32.
    # A subnormal is written 0 (with its sign), which is what XLA on CPU computes with
    # (it flushes them to zero) and what ``parse`` reads (it refuses subnormals).
    value = np.float32(value)
    if _subnormal(value):
        value = np.copysign(np.float32(0), value)
    return str(value)


def _subnormal(value: np.float32) -> bool:
    return value != 0 and abs(value) < np.finfo(np.float32).smallest_normal


def _infix_one(ops: np.ndarray, consts: np.ndarray) -> str:
    stack: list[tuple[str, int, bool]] = []  # (text, precedence, is a constant)
    for k, op in enumerate(ops.tolist()):
        if op == PAD:
            if any(o != PAD for o in ops[k:].tolist()):
                raise ValueError(f"invalid program: a node follows the padding at {k}")
            break
        if not 0 <= op < NUM_OPS:
            raise ValueError(f"invalid program: unknown opcode {op} at node {k}")
        need = int(ARITY[op])
        if len(stack) < need:
            raise ValueError(f"invalid program: node {k} pops an empty stack")
        args = [stack.pop() for _ in range(need)][::-1]
        if op == T:
            stack.append(("t", _ATOM_PRECEDENCE, False))
        elif op == PI:
            stack.append(("pi", _ATOM_PRECEDENCE, False))
        elif op == CONST:
            value = np.float32(consts[k])
            if not np.isfinite(value):
                raise ValueError(f"invalid program: constant {value} at node {k}")
            precedence = _NEG_PRECEDENCE if np.signbit(value) else _ATOM_PRECEDENCE
            stack.append((_format_number(value), precedence, True))
        elif op == NEG:
            text, precedence, is_const = args[0]
            # A bare number after '-' would read back as a negative constant.
            if precedence < _ATOM_PRECEDENCE or is_const:
                text = f"({text})"
            stack.append((f"-{text}", _NEG_PRECEDENCE, False))
        elif op in _FUNCTION_NAMES:
            call = f"{_FUNCTION_NAMES[op]}({', '.join(a[0] for a in args)})"
            stack.append((call, _ATOM_PRECEDENCE, False))
        else:
            symbol, precedence = _SYMBOLS[op]
            (left, lp, _), (right, rp, _) = args
            if lp < precedence:
                left = f"({left})"
            # Same precedence on the right needs parentheses (operators are
            # left-associative); a negation on the right gets them for legibility.
            if rp <= precedence or rp == _NEG_PRECEDENCE:
                right = f"({right})"
            stack.append((f"{left} {symbol} {right}", precedence, False))
    if len(stack) != 1:
        raise ValueError(f"invalid program: it leaves {len(stack)} values on the stack")
    return stack[0][0]


def to_infix(programs: Programs):
    """Turn programs back into infix formulas.

    Args:
        programs: ``Programs`` with arrays ``(max_len,)`` or ``(..., max_len)``.

    Returns:
        The formula as a ``str`` for one program; nested lists of strings matching the
        leading axes otherwise.

    Raises:
        ValueError: If a program is not valid.
    """
    ops, consts = np.asarray(programs.ops), np.asarray(programs.consts)

    def convert(o, c):
        if o.ndim == 1:
            return _infix_one(o, c)
        return [convert(oi, ci) for oi, ci in zip(o, c, strict=True)]

    return convert(ops, consts)
