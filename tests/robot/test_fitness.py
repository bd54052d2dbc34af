"""The fitness on synthetic trajectories."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax.robot.fitness import FitnessConfig, evaluate_fitness

CONFIG = FitnessConfig()
EDGE = CONFIG.block_edge
NORTH = CONFIG.target[1]  # the default target, due north (section 5.1)


def trajectory(final_xy=(0.0, 0.0), height=1.5):
    """A straight walk from the origin to final_xy (block edges) at a constant height."""
    steps = CONFIG.total_steps
    fraction = np.linspace(0, 1, steps)[:, None]
    xy = fraction * np.asarray(final_xy)[None] * EDGE
    z = np.full((steps, 1), height * EDGE)
    return np.concatenate([xy, z], axis=1)


def score(*trajectories, diverged=None):
    position = jnp.asarray(np.stack(trajectories), jnp.float32)
    if diverged is None:
        diverged = np.zeros(len(trajectories), bool)
    return evaluate_fitness(position, jnp.asarray(diverged), CONFIG)


def test_distance_to_the_target_in_block_edges():
    assert CONFIG.target[0] == 0
    walks = [(0, 0), (0, NORTH), (3, NORTH + 4), (0, -10)]
    fit = score(*(trajectory(w) for w in walks))
    np.testing.assert_allclose(fit.total, [NORTH, 0, 5, NORTH + 10], atol=1e-4)
    np.testing.assert_allclose(fit.penalty, 0)


def test_each_low_walking_step_costs_the_penalty():
    low = trajectory((0, 20))
    low[-7:, 2] = 0.5 * EDGE  # 7 steps lying at the end
    low[: CONFIG.startup_steps, 2] = 0.5 * EDGE  # lying during start-up is free
    fit = score(low)
    assert fit.penalty[0] == pytest.approx(7 * CONFIG.penalty)
    assert fit.total[0] == pytest.approx(NORTH - 20 + 7 * CONFIG.penalty, rel=1e-5)


def test_crawling_loses_to_any_elevated_walk():
    crawl_to_target = trajectory((0, 40), height=0.5)
    walk_away = trajectory((0, -40), height=1.5)
    fit = score(crawl_to_target, walk_away)
    assert fit.total[0] > fit.total[1]


def test_diverged_or_nan_simulations_get_the_finite_worst_fitness():
    nan = trajectory((0, 40))
    nan[500:] = np.nan
    far = trajectory((0, 1e6), height=0.0)
    fit = score(trajectory((0, 40)), nan, trajectory((0, 30)), far, diverged=[0, 0, 1, 0])
    assert np.isfinite(np.asarray(fit.total)).all()
    np.testing.assert_array_equal(fit.diverged, [False, True, True, False])
    worst = CONFIG.worst_fitness
    np.testing.assert_allclose(fit.total[1:3], worst)
    assert fit.total[3] < worst  # far and low, but a real simulation: capped below the worst


def test_wrong_number_of_steps_is_refused():
    with pytest.raises(ValueError, match="steps"):
        score(trajectory()[:-1])


# -- extra terms named by config ----------------------------------------------------


def score_with(config, *trajectories, diverged=None):
    position = jnp.asarray(np.stack(trajectories), jnp.float32)
    flags = np.zeros(len(trajectories), bool) if diverged is None else np.asarray(diverged)
    return evaluate_fitness(position, jnp.asarray(flags), config)


def test_without_extra_terms_the_fitness_is_the_papers_bit_for_bit():
    walks = (trajectory((0, 20)), trajectory((3, 44), height=0.7))
    a, b = score(*walks), score_with(FitnessConfig(extra_terms=" , "), *walks)
    np.testing.assert_array_equal(a.total, b.total)
    np.testing.assert_array_equal(a.extra, 0)


def test_the_bounce_term_weighs_in_a_bouncing_body():
    level, bouncing = trajectory((0, 20)), trajectory((0, 20))
    bouncing[::2, 2] += 0.1 * EDGE  # up and down by a tenth of a block every step
    config = FitnessConfig(extra_terms="bounce=10")
    fit = score_with(config, level, bouncing)
    np.testing.assert_allclose(fit.extra, [0, 10 * 0.1], atol=1e-4)
    np.testing.assert_allclose(fit.total, fit.distance + fit.penalty + fit.extra, rtol=1e-6)
    assert config.worst_fitness == CONFIG.worst_fitness + 10 * CONFIG.distance_cap


def test_a_term_from_a_module_is_imported_clipped_and_never_beats_the_worst(tmp_path, monkeypatch):
    (tmp_path / "my_terms.py").write_text(
        "import jax.numpy as jnp\n"
        "def far_x(position, config):\n"
        "    return jnp.abs(position[:, -1, 0]) / config.block_edge\n"
        "def broken(position, config):\n"
        "    return jnp.full(position.shape[:1], jnp.nan)\n"
        "def huge(position, config):\n"
        "    return jnp.full(position.shape[:1], 1e30)\n"
        "def per_step(position, config):\n"
        "    return position[:, :, 0]\n"
        "def two(position, config):\n"
        "    return jnp.zeros(2)\n"
        "def host(position, config):\n"
        "    import numpy\n"
        "    return numpy.asarray(position)[:, -1, 0]\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    from gaitjax.robot.fitness import check_extra_terms

    config = FitnessConfig(extra_terms="my_terms:far_x=2, my_terms:broken=1, my_terms:huge=1")
    check_extra_terms(config)
    fit = score_with(config, trajectory((3, 40)), trajectory((0, 40)), diverged=[0, 1])
    cap = CONFIG.distance_cap
    # far_x 3 x 2, NaN counts as the cap, 1e30 is clipped to the cap.
    assert fit.extra[0] == pytest.approx(6 + cap + cap, rel=1e-5)
    assert fit.total[0] < fit.total[1] == pytest.approx(config.worst_fitness)
    with pytest.raises(ValueError, match="one number per simulation"):
        check_extra_terms(FitnessConfig(extra_terms="my_terms:per_step=1"))
    with pytest.raises(ValueError, match="for a batch of 3"):  # ignores the batch
        check_extra_terms(FitnessConfig(extra_terms="my_terms:two=1"))
    with pytest.raises(ValueError, match="must use jax.numpy") as refused:
        check_extra_terms(FitnessConfig(extra_terms="my_terms:host=1"))
    assert "\n" not in str(refused.value)
    with pytest.raises(ValueError, match="has no function nothing"):
        check_extra_terms(FitnessConfig(extra_terms="my_terms:nothing=1"))
    with pytest.raises(ValueError, match="cannot import no_such_module"):
        check_extra_terms(FitnessConfig(extra_terms="no_such_module:f=1"))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("bounce", "not name=weight"),
        ("bounce=-1", "must be 0 or a number"),
        ("bounce=nan", "must be 0 or a number"),
        ("bounce=1,bounce=2", "named twice"),
        ("posture=3", "the paper's own term"),
        ("wobble=1", "no term 'wobble'"),
        ("a b:c=1", "not name=weight"),
        ("bounce=1_000", "must be 0 or a number"),
        ("bounce=\u0663", "must be 0 or a number"),  # an Arabic-Indic 3
        ("bounce=1e-45", "must be 0 or a number"),
    ],
)
def test_bad_extra_terms_are_refused(text, message):
    with pytest.raises(ValueError, match=message):
        FitnessConfig(extra_terms=text)


def test_extra_terms_are_recorded_in_one_spelling():
    assert FitnessConfig(extra_terms=" bounce = 1 ,m.n:f=2.50").extra_terms == (
        "bounce=1.0, m.n:f=2.5"
    )
    assert FitnessConfig(extra_terms="bounce=-0").extra_terms == "bounce=0.0"
