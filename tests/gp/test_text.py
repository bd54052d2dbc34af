"""Infix text form: parse, to_infix, round trips and error messages."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gaitjax.gp as gp
from gaitjax.gp import program as prog
from tests.gp.test_reference import CONFIG, decode, random_programs, reference_eval


def nodes_of(program):
    ops, consts = np.asarray(program.ops), np.asarray(program.consts)
    n = int((ops != prog.PAD).sum())
    return [(int(o), float(c)) for o, c in zip(ops[:n], consts[:n], strict=True)]


def test_the_issue_example():
    program = gp.parse("max(sin(t * 0.5), -0.3) / pi")
    assert program.ops.shape == (CONFIG.max_len,)  # by default, the configuration's
    c = float(np.float32(0.5)), float(np.float32(-0.3))
    assert nodes_of(program) == [
        (prog.T, 0.0),
        (prog.CONST, c[0]),
        (prog.MUL, 0.0),
        (prog.SIN, 0.0),
        (prog.CONST, c[1]),
        (prog.MAX, 0.0),
        (prog.PI, 0.0),
        (prog.DIV, 0.0),
    ]
    assert gp.to_infix(program) == "max(sin(t * 0.5), -0.3) / pi"


@pytest.mark.parametrize(
    ("text", "canonical"),
    [
        ("t-(t-t)", "t - (t - t)"),
        ("(t-t)-t", "t - t - t"),
        ("t/(t*t)", "t / (t * t)"),
        ("t*t/t", "t * t / t"),
        ("-t*pi", "-t * pi"),
        ("-(t*pi)", "-(t * pi)"),
        ("--t", "-(-t)"),
        ("-(0.3)", "-(0.3)"),
        ("t - -0.3", "t - (-0.3)"),
        ("((((t))))", "t"),
        ("  π +1e-07 ", "pi + 1e-07"),
        ("-0.0", "-0.0"),
        ("min(-t, -(-0.5)) * -2", "min(-t, -(-0.5)) * (-2.0)"),
        ("cos(.5) + 3.", "cos(0.5) + 3.0"),
        ("t + t * t", "t + t * t"),
        ("(t + t) * t", "(t + t) * t"),
    ],
)
def test_canonical_printing(text, canonical):
    program = gp.parse(text)
    assert gp.to_infix(program) == canonical
    assert nodes_of(gp.parse(canonical)) == nodes_of(program)


def test_negative_number_is_one_constant_and_negation_is_neg():
    assert nodes_of(gp.parse("-0.3")) == [(prog.CONST, float(np.float32(-0.3)))]
    assert [op for op, _ in nodes_of(gp.parse("-(0.3)"))] == [prog.CONST, prog.NEG]
    assert [op for op, _ in nodes_of(gp.parse("-t*t"))] == [prog.T, prog.NEG, prog.T, prog.MUL]


def test_round_trip_on_random_programs():
    ops, consts = random_programs(np.random.default_rng(3), 1500, CONFIG.max_len)
    programs = gp.Programs(jnp.asarray(ops), jnp.asarray(consts))
    texts = gp.to_infix(programs)
    assert isinstance(texts, list) and len(texts) == 1500
    back = gp.parse(texts)
    # Node for node, constants bit for bit; so the evaluation is identical too.
    np.testing.assert_array_equal(back.ops, ops)
    np.testing.assert_array_equal(np.asarray(back.consts).view(np.int32), consts.view(np.int32))
    t = np.linspace(-4, 4, 9, dtype=np.float32)
    np.testing.assert_array_equal(gp.evaluate(back, t), gp.evaluate(programs, t))
    for i in (0, 1, 2):
        np.testing.assert_array_equal(
            gp.evaluate(gp.parse(texts[i]), t), reference_eval(decode(ops[i], consts[i]), t)
        )


def test_leading_axes():
    programs = gp.parse([["t", "pi"], ["sin(t)", "-1.5"]], max_len=8)
    assert programs.ops.shape == (2, 2, 8)
    assert gp.to_infix(programs) == [["t", "pi"], ["sin(t)", "-1.5"]]


@settings(max_examples=300, deadline=None)
@given(st.floats(width=32, allow_nan=False, allow_infinity=False))
def test_numbers_round_trip_as_float32(x):
    program = prog.from_nodes([(prog.CONST, x)], 4)
    back = gp.parse(gp.to_infix(program), max_len=4)
    # Subnormals come back as zeros of their sign: XLA on CPU flushes them to zero.
    if abs(np.float32(x)) < np.finfo(np.float32).smallest_normal:
        x = np.copysign(np.float32(0), np.float32(x))
    assert np.asarray(back.consts)[0].view(np.int32) == np.float32(x).view(np.int32)


@pytest.mark.parametrize(
    ("text", "position", "phrase"),
    [
        ("", 0, "unexpected end"),
        ("t +", 3, "unexpected end"),
        ("(t", 0, "never closed"),
        ("sin(t", 0, "'sin(' is never closed"),
        ("t)", 1, "unmatched ')'"),
        ("2t", 1, "expected an operator"),
        ("t $ 2", 2, "unexpected character '$'"),
        ("foo(t)", 0, "unknown name 'foo'"),
        ("sin t", 4, "expected '(' after 'sin'"),
        ("sin(t, pi)", 5, "sin takes 1 argument"),
        ("max(t)", 5, "max takes 2 arguments"),
        ("max(t, t, t)", 8, "max takes 2 arguments"),
        ("t, t", 1, "',' outside"),
        ("3 + * 4", 4, "expected a number"),
        ("+t", 0, "expected a number"),
        ("1e39", 0, "out of float32 range"),
        ("nan", 0, "unknown name"),
        ("()", 1, "expected a number"),
        ("1 +", 3, "unexpected end"),
        ("--", 2, "unexpected end"),
        ("*t", 0, "expected a number, t, pi, a function or '(' but found '*'"),
        ("t t", 2, "expected an operator, ')' or the end but found 't'"),
        ("sin(t) t", 7, "expected an operator"),
        ("(t))", 3, "unmatched ')'"),
        ("((t)", 0, "this '(' is never closed"),
        ("max(t, t", 0, "this 'max(' is never closed"),
        ("max(t,", 6, "unexpected end"),
        ("sin(t, t)", 5, "sin takes 1 argument, got more"),
        ("max((t, t))", 6, "',' outside"),
        ("t,", 1, "',' outside"),
        (",", 0, "expected a number"),
        ("sin", 3, "expected '(' after 'sin'"),
        ("t + y", 4, "unknown name 'y'"),
        ("-1e39", 1, "out of float32 range"),
        ("t + 1e-45", 4, "below float32's normal range"),
        ("-1e-39", 1, "below float32's normal range"),
        ("(" * 300 + "t" + ")" * 300, 256, "more than 256 nested"),
    ],
)
def test_errors_say_where(text, position, phrase):
    with pytest.raises(ValueError, match="position") as info:
        gp.parse(text)
    message = str(info.value)
    assert phrase in message
    assert f"at position {position}:" in message
    assert message.splitlines()[-1] == "  " + " " * position + "^"


def test_too_many_nodes_and_deep_nesting():
    with pytest.raises(ValueError, match="max_len=8"):
        gp.parse("t + t + t + t + t", max_len=8)
    assert gp.to_infix(gp.parse("(" * 256 + "t" + ")" * 256)) == "t"
    chain = "sin(" * 127 + "t" + ")" * 127
    assert gp.to_infix(gp.parse(chain)) == chain
    # Nesting deeper than 256 is a clean error, never a RecursionError.
    with pytest.raises(ValueError, match="more than 256 nested .* at position 256:"):
        gp.parse("(" * 20000 + "t" + ")" * 20000)


@pytest.mark.parametrize(
    ("opening", "closing", "depth", "nodes"),
    [
        # Each '(', call and '-' (negation) is one level: 256 levels parse.
        ("(", ")", 256, 1),
        ("sin(", ")", 256, 257),
        ("max(t, ", ")", 256, 513),
        ("-", "", 256, 257),
        ("-(", ")", 128, 129),
    ],
)
def test_nesting_is_limited_to_256_levels(opening, closing, depth, nodes):
    def nest(n):
        return opening * n + "t" + closing * n

    def parse_deep_in_the_stack(text, frames=100):
        # The deepest formula leaves room for the caller's own frames.
        if frames:
            return parse_deep_in_the_stack(text, frames - 1)
        return gp.parse(text, max_len=1024)

    assert len(nodes_of(parse_deep_in_the_stack(nest(depth)))) == nodes
    # One more level, or thousands, is a clean error at the opening of level 257.
    position = depth * len(opening)
    for n in (depth + 1, 5000):
        with pytest.raises(ValueError, match="more than 256 nested") as info:
            parse_deep_in_the_stack(nest(n))
        assert f"at position {position}:" in str(info.value)
        assert str(info.value).splitlines()[-1] == "  " + " " * position + "^"


def test_round_trip_at_the_deepest_nesting_of_max_len_programs():
    # 127 negations print as -(-(...-t)): 253 levels, still within the limit.
    for nodes in ([prog.T] + [prog.NEG] * 127, [prog.T] + [prog.COS] * 127):
        program = prog.from_nodes(nodes, CONFIG.max_len)
        assert nodes_of(gp.parse(gp.to_infix(program))) == nodes_of(program)


@pytest.mark.parametrize(
    ("text", "max_len", "position", "phrase"),
    [
        ("t + t + t + t + t", 8, 14, "max_len=8"),  # the last '+'
        ("t * t + t", 3, 8, "max_len=3"),  # the last 't'
        ("t * t + t", 4, 6, "max_len=4"),  # the '+'
        ("sin(t)", 1, 5, "max_len=1"),  # a call is emitted at its ')'
        ("--t", 2, 0, "max_len=2"),  # the outer negation
        ("-0.5 * t", 2, 5, "max_len=2"),  # '-0.5' is one node
        ("-t t", 1, 3, "expected an operator"),  # found before the NEG is emitted
        ("t + t t", 2, 6, "expected an operator"),
    ],
)
def test_max_len_errors_say_which_node(text, max_len, position, phrase):
    with pytest.raises(ValueError, match=phrase) as info:
        gp.parse(text, max_len=max_len)
    assert f"at position {position}:" in str(info.value)


def test_to_infix_rejects_invalid_programs():
    for nodes in ([prog.T, prog.T], [prog.ADD], []):
        with pytest.raises(ValueError, match="invalid program"):
            gp.to_infix(prog.from_nodes(nodes, 4))
    with pytest.raises(ValueError, match="invalid program"):
        gp.to_infix(prog.from_nodes([(prog.CONST, np.inf)], 4))


@settings(max_examples=400, deadline=None)
@given(st.text(alphabet="tpisncoamx()+-*/,.0123456789eπ \t", max_size=40))
def test_any_text_parses_or_raises_value_error(text):
    try:
        program = gp.parse(text, max_len=32)
    except ValueError as error:
        assert "position" in str(error)
    else:
        assert bool(gp.is_valid(program))
        assert nodes_of(gp.parse(gp.to_infix(program), max_len=32)) == nodes_of(program)
