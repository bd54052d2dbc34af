"""GP leg patterns with an evolved cadence (``gp.cadence``, issue 27)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax import gp
from gaitjax.algorithms import make_builder
from gaitjax.evolution.coordination import Coordination
from gaitjax.evolution.families import (
    Cadenced,
    CadencedGPFamily,
    GPFamily,
    exact_float,
    make_family,
)
from gaitjax.evolution.sine import SineConfig
from gaitjax.robot import gait
from gaitjax.robot.model import MAX_CADENCE, MIN_CADENCE

CONFIG = gp.GPConfig(cadence=True)
FAMILY = CadencedGPFamily(CONFIG)
LOW, HIGH = np.float32(MIN_CADENCE), np.float32(MAX_CADENCE)


def leg(formulas: list[str], hz: float) -> Cadenced:
    """One leg pattern (3 joints) with cadence ``hz``, leading axis (1,)."""
    programs = gp.parse(formulas, CONFIG.max_len)
    return Cadenced(jax.tree.map(lambda x: x[None], programs), jnp.full((1, 1), hz, jnp.float32))


def test_the_setting_picks_the_family():
    assert isinstance(make_family("gp", CONFIG, SineConfig()), CadencedGPFamily)
    assert type(make_family("gp", gp.GPConfig(), SineConfig())) is GPFamily


def test_random_cadences_lie_in_the_sine_range_one_per_leg():
    for joints, legs in ((3, 1), (12, 4)):
        genome = FAMILY.init(jax.random.key(0), (500, joints))
        assert genome.programs.ops.shape[:2] == (500, joints)
        assert genome.cadence.shape == (500, legs)
        c = np.asarray(genome.cadence)
        assert (c >= LOW).all() and (c <= HIGH).all()
        assert c.min() < 0.3 and c.max() > 1.9  # uniform over the range, not a point


def test_a_leg_pattern_repeats_with_its_own_period():
    genome = leg(["t", "t * 2", "sin(t)"], 0.8)
    times = gait.control_times(1500, 125)
    values = np.asarray(FAMILY.joint_values(genome, jnp.broadcast_to(times, (1, 3, 1500))))
    period = 1 / np.float32(0.8)  # 1.25 s
    wrapped = np.mod(np.asarray(times), period)
    np.testing.assert_allclose(values[0, 0], wrapped, atol=1e-5)
    np.testing.assert_allclose(values[0, 1], 2 * wrapped, atol=1e-5)
    steps = 625  # four periods, 5 s of control steps at 125 Hz
    np.testing.assert_allclose(values[0, 2, :-steps], values[0, 2, steps:], atol=1e-3)


def test_a_phase_shifts_a_leg_by_a_share_of_its_own_period():
    builder = make_builder(cfg.default_config("gp_composite", "smoke"))
    builder = type(builder)(FAMILY, 1500, 125, builder.period, builder.cyclic_time, builder.layout)
    pattern = leg(["sin(t * 5)", "t", "0.1"], 0.5)  # a period of 2 s
    coordination = Coordination(jnp.zeros((1, 4), jnp.int32), jnp.array([[0, 0.5, 0, 0.25]]))
    targets = np.asarray(builder.targets(gait.DecomposedGait(pattern, coordination)))[0]
    shift = 125  # half of 2 s
    np.testing.assert_allclose(targets[:-shift, 3:6], targets[shift:, 0:3], atol=1e-4)
    faster = leg(["sin(t * 5)", "t * 0.5", "0.1"], 1.25)  # a period of 0.8 s
    targets = np.asarray(builder.targets(gait.DecomposedGait(faster, coordination)))[0]
    quarter = 25  # a phase of 0.25: 0.2 s, 25 control steps
    apart = np.abs(targets[:-quarter, 9:12] - targets[quarter:, 0:3]).max(axis=1) > 1e-3
    assert apart.sum() <= 3  # the float32 wrap may fall a step apart at a few period ends


def test_children_keep_their_trees_and_get_cadences_in_range():
    parents = FAMILY.init(jax.random.key(1), (400, 3))
    a = jax.tree.map(lambda x: x[:200], parents)
    b = jax.tree.map(lambda x: x[200:], parents)
    child_a, child_b = jax.jit(FAMILY.vary)(jax.random.key(2), a, b, FAMILY.params())
    for child in (child_a, child_b):
        c = np.asarray(child.cadence)
        assert c.shape == (200, 1) and (c >= LOW).all() and (c <= HIGH).all()
    pa, pb = np.asarray(a.cadence), np.asarray(b.cadence)
    ca = np.asarray(child_a.cadence)
    # Most first children keep or blend their parents' cadences (crossover 0.9, fresh
    # 1/8): each choice of equation (2), then the clip.
    lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
    choices = np.stack([pa, pb, (pa + pb) / 2, lo - (hi - lo) / 2, hi + (hi - lo) / 2], -1)
    choices = np.clip(choices, LOW, HIGH)
    from_parents = np.isclose(choices, ca[..., None], atol=1e-6).any(-1)
    assert 0.8 < from_parents.mean() < 0.95  # the rest fresh (1/8, some by chance alike)
    assert (ca == pa).mean() > 0.1  # copies (and the blend choice p1) keep the first's


def test_the_readable_form_gives_back_the_very_genome():
    genome = FAMILY.init(jax.random.key(3), (1, 12))
    one = jax.tree.map(lambda x: x[0], genome)
    text = FAMILY.describe(one)
    assert [j["cadence_hz"] for j in text[:3]] == [exact_float(one.cadence[0])] * 3
    back = FAMILY.from_description(text)
    for x, y in zip(jax.tree.leaves(back), jax.tree.leaves(one), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.parametrize(
    "joints, message",
    [
        (["t", "t", "t"], "formula"),
        ([{"formula": "t", "cadence_hz": h} for h in (1.0, 1.0, 1.5)], "share one cadence"),
        ([{"formula": "t", "cadence_hz": 9.0}] * 3, "must lie in"),
        ([{"formula": "t", "cadence_hz": "fast"}] * 3, "formula"),
    ],
)
def test_a_bad_readable_form_is_refused_in_one_line(joints, message):
    with pytest.raises(ValueError, match=message):
        FAMILY.from_description(joints)


def test_a_genome_file_keeps_every_cadence_of_the_range(tmp_path):
    """A cadence above pi/2 Hz (a sine amplitude's bound, not a cadence's) is a genome
    like any other: its file reads back, and one beyond the range is refused."""
    from gaitjax.robot.model import MAX_CADENCE, MIN_CADENCE
    from gaitjax.runs.genome import load_genome, save_genome

    one = jax.tree.map(lambda x: x[0], FAMILY.init(jax.random.key(5), (1, 3)))
    for cadence in (MIN_CADENCE, 2.0, MAX_CADENCE):
        genome = one._replace(cadence=jnp.full((1,), cadence, jnp.float32))
        save_genome(tmp_path / "g.npz", genome)
        back = load_genome(tmp_path / "g.npz", genome)
        np.testing.assert_array_equal(np.asarray(back.cadence), np.asarray(genome.cadence))
    save_genome(tmp_path / "g.npz", one._replace(cadence=jnp.full((1,), 3.0, jnp.float32)))
    with pytest.raises(ValueError, match="cadences outside"):
        load_genome(tmp_path / "g.npz", one)
