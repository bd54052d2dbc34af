"""The rules that turn a run's genomes into joint targets, stated for ``result.json``.

``result.json`` shows the best gait's formulas or sine parameters; what those mean
depends on rules in the code: float32 arithmetic, protected division, the clip to the
joints' range, the time base and the gait period, what a direction bit and a phase do.
``evaluation_rules(config)`` states them for one run, every number read from the
constants and settings the code uses, so a reader can evaluate a formula by hand.

For example ``cos(pi) / (sin(pi) * -0.82)`` evaluates to 1: ``pi`` is float32(pi),
which is not quite pi, so ``sin(pi)`` is -8.742278e-08 and the divisor 7.17e-08, below
the protection threshold of 1e-06, where protected division returns 1.  Without the
protection the quotient would be -1.4e7, clipped to -pi/2.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitjax.config import Config, robot_spec
from gaitjax.evolution.families import make_family
from gaitjax.evolution.registry import ALGORITHMS
from gaitjax.evolution.sine import PARAMS
from gaitjax.gp.program import DIV_EPS, DIV_FALLBACK, PI_VALUE
from gaitjax.robot.model import JOINT_LIMIT, MAX_CADENCE, MIN_CADENCE


def evaluation_rules(config: Config) -> dict[str, Any]:
    """How the run of ``config`` evaluates a gait into joint targets, for ``result.json``.

    Args:
        config: the run's config.

    Returns:
        A JSON-ready dict: ``arithmetic``, ``time``, ``joint_functions``, ``clip``, and
        where they apply ``cyclic_time``, ``coordination`` and ``protected_division``.
    """
    family_name, decomposition = ALGORITHMS[config.algo]
    spec = robot_spec(config)
    family = make_family(family_name, config.gp, config.sine, spec.layout.leg_joints)
    fitness, period = config.fitness, config.gait.period
    limit = float(np.float32(JOINT_LIMIT))
    rules: dict[str, Any] = {
        "arithmetic": "float32 throughout (times, joint functions, targets)",
        "time": {
            "control_hz": fitness.control_hz,
            "steps": fitness.total_steps,
            "startup_steps": fitness.startup_steps,
            "rule": (
                f"joint functions are sampled at t_k = k / {fitness.control_hz} s for k = 0 .. "
                f"{fitness.total_steps - 1}, computed in float64 and rounded to float32; t = 0 "
                f"is the start of the start-up period (the robot lying at rest), the walk "
                f"scored is the last {fitness.walking_steps} steps"
            ),
        },
    }
    joints = ", ".join(spec.joint_names)
    if family_name == "gp":
        rules["joint_functions"] = (
            f"one GP tree of the time per joint; pi is float32(pi) = {float(PI_VALUE)!r}"
        )
        rules["protected_division"] = {
            "epsilon": float(DIV_EPS),
            "value": float(DIV_FALLBACK),
            "rule": (
                f"a / b is {float(DIV_FALLBACK):g} where |b| < {float(DIV_EPS):g} (in "
                f"float32), else the float32 quotient"
            ),
        }
    else:
        parameters = dict(zip(PARAMS, ("A", "c", "f", "p"), strict=True))
        rules["joint_functions"] = (
            "one sine wave per joint, c + A * sin(2 pi f tau + p) with tau in seconds ("
            + ", ".join(f"{v} = {k}" for k, v in parameters.items())
            + ")"
        )
    cadenced = family_name == "gp" and config.gp.cadence
    if cadenced:
        rules["cadence"] = {
            "range_hz": [float(np.float32(MIN_CADENCE)), float(np.float32(MAX_CADENCE))],
            "rule": (
                "each leg pattern's joint functions get tau mod (1 / cadence_hz) s, its own "
                "period, after any phase shift and negation (the joints' cadence_hz)"
            ),
        }
    if not family.periodic:
        rules["cyclic_time"] = {
            "on": config.gait.cyclic_time,
            "period_s": period,
            "rule": (
                f"each joint function gets tau mod {period:g} s, in [0, {period:g}), "
                f"after any phase shift and negation"
                if config.gait.cyclic_time
                else "each joint function gets tau itself (cyclic time off)"
            ),
        }
    if decomposition != "none":
        shift = "the leg pattern's period 1 / cadence_hz" if cadenced else f"{period:g} s"
        rules["coordination"] = {
            "legs": list(spec.legs),
            "period_s": None if cadenced else period,
            "directions_evolve": family.directions,
            "rule": (
                f"one leg pattern of {len(spec.roles)} joint functions ({', '.join(spec.roles)}) "
                f"runs on every leg l at tau_l(t) = s_l * (t + phi_l * {shift}): "
                f"direction d_l = 1 (reverse) gives s_l = -1, the pattern in negated time "
                f"(a mirrored motion), d_l = 0 gives s_l = +1; the phase phi_l in [0, 1] "
                f"shifts the leg by phi_l gait periods"
            ),
        }
    rules["targets"] = f"{len(spec.joint_names)} joint targets, leg-major: {joints}"
    rules["clip"] = {
        "limit_rad": limit,
        "rule": (
            f"every target is clipped to [-{limit!r}, {limit!r}] rad, the joints' range; "
            f"NaN becomes 0 and +-inf the nearer limit"
        ),
    }
    return rules
