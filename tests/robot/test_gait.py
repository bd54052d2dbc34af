"""Gait assembly against hand computations and against the hand-written sanity gait."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from gaitjax.evolution import sine
from gaitjax.evolution.coordination import Coordination
from gaitjax.robot import gait
from gaitjax.robot.sanity import SANITY_FREQUENCY, SANITY_KNEE, SANITY_LIFT, sanity_gait

PERIOD = 2.0
TIMES = gait.control_times(1500, 125)


def leg_pattern(lift=(0.0, 0.0), knee=(0.0, 0.0), phase=(0.0, 0.0), f=SANITY_FREQUENCY):
    """Sine single-leg pattern (3, 4): (centre, amplitude) of lift and knee, twist 0."""
    return jnp.array(
        [[lift[1], lift[0], f, phase[0]], [knee[1], knee[0], f, phase[1]], [0, 0, 0, 0]],
        jnp.float32,
    )


def assemble(pattern, direction, phase):
    coord = Coordination(jnp.array([direction], jnp.int32), jnp.array([phase], jnp.float32))
    fn = jax.jit(gait.assemble_decomposed, static_argnums=(0, 3))
    gaits = gait.DecomposedGait(pattern[None], coord)
    return np.asarray(fn(sine.sine_values, gaits, TIMES, PERIOD))[0]


def test_mirrored_leg_gets_negated_time():
    pattern = leg_pattern(lift=(0.3, 0.5), knee=(-0.2, 0.4), phase=(0.3, 1.1))
    targets = assemble(pattern, [1, 0, 0, 0], [0.0, 0.0, 0.0, 0.0])
    t = np.asarray(TIMES)
    f = lambda tau: np.asarray(sine.sine_values(pattern, jnp.asarray(tau)))  # noqa: E731
    np.testing.assert_allclose(targets[:, 0:3], f(-t).T, atol=1e-5)  # leg 0 mirrored
    np.testing.assert_allclose(targets[:, 3:6], f(t).T, atol=1e-5)  # leg 1 direct


def test_phase_of_one_half_shifts_by_half_a_period():
    pattern = leg_pattern(lift=(0.3, 0.5), knee=(-0.2, 0.4), phase=(0.3, 1.1), f=0.37)
    targets = assemble(pattern, [0, 0, 0, 0], [0.0, 0.5, 0.0, 0.2])
    shift = int(0.5 * PERIOD * 125)  # 125 control steps
    np.testing.assert_allclose(targets[:-shift, 3:6], targets[shift:, 0:3], atol=1e-4)
    fifth = round(0.2 * PERIOD * 125)
    np.testing.assert_allclose(targets[:-fifth, 9:12], targets[fifth:, 0:3], atol=1e-4)


def test_sine_full_assembly_matches_the_formula_and_clips():
    genomes = sine.random_sines(jax.random.key(0), (3, 12))
    targets = np.asarray(
        jax.jit(gait.assemble_full, static_argnums=0)(sine.sine_values, genomes, TIMES)
    )
    a, c, f, p = (np.asarray(genomes)[..., i] for i in range(4))
    t = np.asarray(TIMES)[None, :, None]
    expected = c[:, None] + a[:, None] * np.sin(2 * np.pi * f[:, None] * t + p[:, None])
    np.testing.assert_allclose(targets, np.clip(expected, -np.pi / 2, np.pi / 2), atol=1e-4)
    assert targets.shape == (3, 1500, 12)
    assert np.abs(targets).max() <= np.pi / 2


def test_the_sanity_gait_is_a_decomposed_gait():
    # The sanity gait: north legs direct, south legs reversed, diagonals half a period apart.
    pattern = leg_pattern(lift=SANITY_LIFT, knee=SANITY_KNEE, phase=(0.0, np.pi / 2))
    targets = assemble(pattern, [0, 0, 1, 1], [0.0, 0.5, 0.5, 0.0])
    np.testing.assert_allclose(targets, sanity_gait(np.asarray(TIMES)), atol=1e-4)


def test_cyclic_time_makes_gp_patterns_repeat_with_the_period():
    """``gait.cyclic_time``: GP trees see time modulo the period; sine waves are unchanged."""
    from gaitjax import config as cfg
    from gaitjax import gp
    from gaitjax.algorithms import make_builder

    def targets(algo, leg, cyclic):
        config = cfg.default_config(algo, "smoke")
        config = cfg.override(config, {"gait.cyclic_time": cyclic})
        coordination = Coordination(jnp.array([[0, 1, 0, 1]], jnp.int32), jnp.full((1, 4), 0.3))
        gaits = gait.DecomposedGait(jax.tree.map(lambda x: x[None], leg), coordination)
        return np.asarray(make_builder(config).targets(gaits))[0]

    ramp = gp.parse(["t * 0.5", "0.5 - t * 0.3", "-(t * 0.2)"])
    # Phase 0.3 shifts by 0.6 s and mirrored legs run at negative times: both wrap
    # within the smoke scale's 1.6 s.
    raw, cyclic = targets("gp_coevolution", ramp, False), targets("gp_coevolution", ramp, True)
    assert raw.shape == cyclic.shape
    wrapped = np.abs(np.diff(cyclic, axis=0)).max(axis=1) > 0.1  # the jump at each wrap
    assert wrapped.any() and not (np.abs(np.diff(raw, axis=0)) > 0.1).any()
    # Between wraps the cyclic pattern is the raw one shifted by whole periods: the
    # derivative matches everywhere but at the jumps.
    np.testing.assert_allclose(
        np.diff(cyclic, axis=0)[~wrapped], np.diff(raw, axis=0)[~wrapped], atol=1e-5
    )
    pattern = leg_pattern(lift=(0.3, 0.5), knee=(-0.2, 0.4), f=0.37)
    np.testing.assert_array_equal(
        targets("sine_coevolution", pattern, False), targets("sine_coevolution", pattern, True)
    )
