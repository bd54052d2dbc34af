"""The evaluation rules stated for result.json say what the code does."""

from __future__ import annotations

import json

import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS
from gaitjax.gp.interpreter import evaluate
from gaitjax.gp.program import DIV_EPS, DIV_FALLBACK, PI_VALUE
from gaitjax.gp.text import parse
from gaitjax.robot.rules import evaluation_rules


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_every_algorithm_states_its_rules_as_json(algo):
    config = cfg.default_config(algo, "quick")
    rules = json.loads(json.dumps(evaluation_rules(config), allow_nan=False))
    family, decomposition = ALGORITHMS[algo]
    assert rules["time"]["control_hz"] == config.fitness.control_hz
    assert rules["time"]["steps"] == config.fitness.total_steps
    assert rules["clip"]["limit_rad"] == float(np.float32(np.pi / 2))
    assert ("protected_division" in rules) == (family == "gp")
    assert ("cyclic_time" in rules) == (family == "gp")
    assert ("coordination" in rules) == (decomposition != "none")
    if decomposition != "none":
        assert rules["coordination"]["period_s"] == config.gait.period
        assert "s_l = -1" in rules["coordination"]["rule"]


def test_the_issues_example_divides_by_almost_zero_and_gives_1():
    # sin(float32(pi)) is not 0 but -8.7e-08; times -0.82 it is below DIV_EPS.
    divisor = np.sin(PI_VALUE) * np.float32(-0.82)
    assert 0 < abs(divisor) < DIV_EPS
    value = evaluate(parse("cos(pi) / (sin(pi) * -0.82)"), jnp.asarray([0.0, 1.0, 5.0]))
    np.testing.assert_array_equal(np.asarray(value), DIV_FALLBACK)
    rules = evaluation_rules(cfg.default_config("gp", "quick"))["protected_division"]
    assert rules == {"epsilon": float(DIV_EPS), "value": 1.0, "rule": rules["rule"]}
    assert "a / b is 1 where |b| < 1e-06" in rules["rule"]
