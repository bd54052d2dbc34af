"""The reality-gap check: replays match the simulator, and it tells robust gaits apart."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.analysis import reality_gap as gap
from gaitjax.robot.model import (
    BLOCK_EDGE,
    DEFAULT_MODEL,
    DEFAULT_MODEL_FILE,
    model_path,
    model_sha256,
)
from gaitjax.robot.sanity import standing_pose
from tests.shared import REFERENCE

STEPS = 1500
TIMES = np.arange(STEPS) / 125


def shuffle_gait() -> np.ndarray:
    """Standing, with the feet twisting at 6 Hz: a slow shuffle north, measured robust."""
    targets = np.tile(standing_pose(), (STEPS, 1))
    for leg in range(4):
        targets[:, 3 * leg + 1] = np.pi / 2 if leg < 2 else 0.6
        targets[:, 3 * leg + 2] = np.sin(2 * np.pi * 6 * TIMES + (0 if leg in (0, 3) else np.pi))
    return targets


def test_the_nominal_replay_is_the_native_simulation(reference_targets, reference_rollouts):
    sanity = REFERENCE.index("sanity")
    result = gap.replay(DEFAULT_MODEL, reference_targets[sanity], 2, 125, perturbations=())
    assert result.names == ("nominal",)
    native, _ = reference_rollouts["native"]
    np.testing.assert_allclose(result.position[0], native[sanity], atol=1e-6)


def test_each_perturbation_changes_what_it_names():
    model = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_FILE))
    by_name = {p.name: p for p in gap.PERTURBATIONS}
    changed = {}
    for name in ("friction x0.7", "mass x1.2", "torque x0.8"):
        copy = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_FILE))
        by_name[name].model(copy)
        changed[name] = copy
    np.testing.assert_allclose(changed["friction x0.7"].geom_friction[:, 0], 0.35)
    np.testing.assert_allclose(changed["mass x1.2"].body_mass[1:], 1.2 * model.body_mass[1:])
    weak = changed["torque x0.8"]
    np.testing.assert_allclose(weak.actuator_forcerange, 0.8 * model.actuator_forcerange)
    np.testing.assert_allclose(weak.actuator_gainprm[:, 0], 0.8 * model.actuator_gainprm[:, 0])
    # The weaker motor's line keeps its no-load speed: stall torque / damping is unchanged.
    hinge = model.jnt_dofadr[1:]
    np.testing.assert_allclose(
        weak.actuator_forcerange[:, 1] / weak.dof_damping[hinge],
        model.actuator_forcerange[:, 1] / model.dof_damping[hinge],
    )
    step = np.zeros((5, 12))
    step[2:] = 1.0
    late = by_name["latency 1 step"].controls(step, 125)
    np.testing.assert_array_equal(late[3:], 1.0)
    np.testing.assert_array_equal(late[:3], 0.0)
    smooth = by_name["low-pass 5 Hz"].controls(np.ones((125, 12)), 125)
    # A first-order 5 Hz filter reaches 1 - 1/e of a step in 1 / (2 pi 5) s = 4 steps.
    assert 0.55 < smooth[3, 0] < 0.7 and smooth[-1, 0] == pytest.approx(1.0)


def test_heavier_blocks_simulate_as_a_model_built_heavier(tmp_path):
    """The mass perturbation updates what MuJoCo derives from masses at compile time."""
    text = DEFAULT_MODEL_FILE.read_text()
    for light, heavy in [('mass="0.5"', 'mass="0.6"'), ('mass="2.5"', 'mass="3.0"')]:
        assert light in text
        text = text.replace(light, heavy)
    heavy_model = tmp_path / "heavy.xml"
    heavy_model.write_text(text)
    gait = shuffle_gait()[:500]
    mass = next(p for p in gap.PERTURBATIONS if p.name == "mass x1.2")
    scaled = gap.replay(DEFAULT_MODEL, gait, 2, 125, perturbations=(mass,))
    built = gap.replay(heavy_model, gait, 2, 125, perturbations=())
    np.testing.assert_allclose(scaled.position[1], built.position[0], atol=1e-6)


def test_a_diverging_perturbation_keeps_nothing_and_is_named():
    def explode(model):
        model.actuator_gainprm[:, 0] *= 1e6
        model.actuator_biasprm[:, 1] *= 1e6
        model.actuator_forcerange *= 1e6
        model.dof_damping[:] = 0

    unstable = gap.Perturbation("unstable servos", model=explode)
    report = gap.gap_report(gap.replay(DEFAULT_MODEL, shuffle_gait(), 2, 125, (unstable,)))
    assert report.nominal > 5
    assert report.diverged == ("unstable servos",)
    assert report.retained["unstable servos"] == 0.0 and report.worst == 0.0
    assert np.isnan(report.progress["unstable servos"])


def test_a_robust_gait_keeps_its_progress():
    report = gap.gap_report(gap.replay(DEFAULT_MODEL, shuffle_gait(), 2, 125))
    assert report.nominal > 5  # block edges north
    assert report.worst >= 0.7, report.retained


def test_the_sanity_trot_is_not_robust_to_a_heavier_robot(reference_targets):
    """The hand-written trot swings the torso up at the servos' limit: 20 % more mass or
    20 % less torque and it no longer walks; friction and timing do not matter to it."""
    sanity = reference_targets[REFERENCE.index("sanity")]
    report = gap.gap_report(gap.replay(DEFAULT_MODEL, sanity, 2, 125))
    assert report.nominal > 10
    assert report.retained["mass x1.2"] < 0.3 and report.retained["torque x0.8"] < 0.3
    assert report.retained["latency 1 step"] > 0.9 and report.retained["friction x0.7"] > 0.9
    assert report.worst == min(report.retained.values())


def test_a_gait_that_does_not_walk_north_has_nothing_to_retain():
    lying = np.zeros((STEPS, 12))
    report = gap.gap_report(gap.replay(DEFAULT_MODEL, lying, 2, 125))
    assert abs(report.nominal) < gap.MIN_PROGRESS
    assert np.isnan(report.worst) and all(np.isnan(v) for v in report.retained.values())
    assert report.as_dict()["worst_retained"] is None  # JSON has no NaN
    assert report.diverged == ()


def make_run(folder, controls, recorded_controls=None, **replay):
    """A run directory whose result.json holds where ``recorded_controls`` (default:
    ``controls``) end, as a run records it."""
    folder.mkdir()
    sha = model_sha256(model_path(DEFAULT_MODEL))
    facts = {"model_file": DEFAULT_MODEL, "substeps": 2, "control_hz": 125, "model_sha256": sha}
    facts.update(replay)
    config = cfg.as_dict(cfg.default_config("sine", "smoke"))
    (folder / "config.json").write_text(json.dumps({"config": config, "replay": facts}))
    np.save(folder / "best_controls.npy", controls)
    recorded = controls if recorded_controls is None else recorded_controls
    final_xy = [0.0, 0.0]
    if recorded.ndim == 2 and recorded.shape[1] == 12 and np.isfinite(recorded).all():
        nominal = gap.replay(DEFAULT_MODEL, recorded.astype(np.float64), 2, 125)
        final_xy = (nominal.position[0, -1, :2] / BLOCK_EDGE).tolist()
    (folder / "result.json").write_text(json.dumps({"final_xy": final_xy}))
    return folder


def test_the_command_reports_a_run_and_refuses_a_non_run(tmp_path, capsys):
    run = make_run(tmp_path / "run", shuffle_gait()[:250])
    out = tmp_path / "gap.json"
    assert gap.main([str(run), "--json", str(out)]) == 0
    assert "worst case retained" in capsys.readouterr().out
    assert set(json.loads(out.read_text())[str(run)]) >= {"retained", "worst_retained"}
    assert gap.main([str(tmp_path / "nothing")]) == 2
    assert "no such run directory" in capsys.readouterr().err
    # --json must not overwrite the run's own files, nor be a folder or a device (the
    # rename of an atomic write would replace /dev/full with a file)
    for bad in (run / "config.json", tmp_path, Path("/dev/full")):
        try:
            code = gap.main([str(run), "--json", str(bad)])
        except SystemExit as exit_info:  # refused by the parser
            code = exit_info.code
        assert code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert Path("/dev/full").is_char_device()
    assert "replay" in json.loads((run / "config.json").read_text())


GOOD = shuffle_gait()[:250]


@pytest.mark.parametrize(
    "controls, replay, config_text",
    [
        (np.zeros(0), {}, None),  # empty controls
        (GOOD[:, :11], {}, None),  # 11 joints
        (GOOD[0], {}, None),  # one dimension
        (GOOD.astype(np.int64), {}, None),  # not floats
        (np.where(np.arange(250)[:, None] == 100, np.nan, GOOD), {}, None),  # NaN
        (GOOD, {"control_hz": 0}, None),
        (GOOD, {"substeps": "2"}, None),
        (GOOD, {"model_file": None}, None),
        (GOOD, {"model_sha256": "0" * 64}, None),  # made on another model
        (GOOD, {"model_sha256": None}, None),  # no model to trust
        (GOOD, {"control_hz": True}, None),
        (GOOD, {"substeps": 4}, None),  # replays another gait than the run's
        (GOOD.astype(np.float16), {}, None),  # lost precision
        (GOOD, {}, "[1, 2]"),  # no record
        (GOOD, {}, "{oops"),  # no JSON
        (GOOD, {}, '{"replay": null}'),
        (GOOD, {}, '{"config": {"algo": "nope"}, "replay": {}}'),  # no run's config
    ],
)
def test_the_command_refuses_a_damaged_run_in_one_line(
    tmp_path, capsys, controls, replay, config_text
):
    run = make_run(tmp_path / "run", controls, **replay)
    if config_text is not None:
        (run / "config.json").write_text(config_text)
    assert gap.main([str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("python -m gaitjax.analysis.reality_gap: error:")


def test_controls_that_are_not_the_runs_are_refused(tmp_path, capsys):
    run = make_run(tmp_path / "run", GOOD[:100], recorded_controls=GOOD)
    assert gap.main([str(run)]) == 2
    assert "does not replay to result.json's final position" in capsys.readouterr().err


def test_a_run_whose_best_gait_diverged_is_checked_not_refused(tmp_path, capsys):
    # A model under which every gait diverges: its run's best is a worst fitness, and
    # replaying it diverges the same way, which is no disagreement of the run's files.
    text = model_path(DEFAULT_MODEL).read_text()
    assert text.count('integrator="implicitfast"') == 1
    model = tmp_path / "falls_apart.xml"
    model.write_text(
        text.replace('integrator="implicitfast"', 'integrator="Euler" gravity="0 0 -1e7"')
    )
    nominal = gap.replay(str(model), GOOD.astype(np.float64), 2, 125)
    assert nominal.diverged[0]
    run = make_run(tmp_path / "run", GOOD, model_file=str(model), model_sha256=model_sha256(model))
    final_xy = (nominal.position[0, -1, :2] / BLOCK_EDGE).tolist()
    (run / "result.json").write_text(json.dumps({"final_xy": final_xy}))
    assert gap.main([str(run)]) == 0, capsys.readouterr().err


def test_standing_does_not_slip_and_the_trot_does(reference_targets):
    stand, sanity = (reference_targets[REFERENCE.index(n)] for n in ("standing", "sanity"))
    shares = [
        gap.replay(DEFAULT_MODEL, t, 2, 125, perturbations=(), startup_steps=250).slip
        for t in (stand, sanity)
    ]
    assert shares[0] < 0.05  # planted feet: the force rests on contacts that stay put
    assert shares[1] > 0.2  # the hand-written trot drags its feet through each stride


def _motor_of(perturbation) -> tuple[float, float]:
    """Stall torque (N m) and no-load speed (rpm) of the model's servos under it."""
    model = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_FILE))
    perturbation.model(model)
    hinges = model.jnt_dofadr[model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE]
    stall = float(model.actuator_forcerange[:, 1].max())
    return stall, stall / float(model.dof_damping[hinges].max()) * 60 / (2 * np.pi)


def test_the_other_motors_are_the_datasheets_and_bams():
    by_name = {p.name: p for p in gap.PERTURBATIONS}
    nominal = _motor_of(gap.Perturbation("nominal"))
    assert nominal == pytest.approx((6.0, 63.0), abs=0.1)  # the datasheet's 12 V row
    assert _motor_of(by_name["servo 11.1 V"]) == pytest.approx((5.5, 58.0), abs=0.3)
    stall, rpm = _motor_of(by_name["BAM motor"])
    assert stall == pytest.approx(4.93, abs=0.01)  # kt V / R, 18 % below the datasheet
    assert stall / (rpm * 2 * np.pi / 60) == pytest.approx(0.666, abs=0.001)  # kt^2 / R


def test_the_random_robots_are_drawn_within_bounds_and_alike_for_every_gait():
    base = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_FILE))
    first, second = gap.draw_perturbations(), gap.draw_perturbations()
    assert len(first) == gap.DRAWS >= 16
    frictions = []
    for a, b in zip(first, second, strict=True):
        ma, mb = copy.deepcopy(base), copy.deepcopy(base)
        a.model(ma)
        b.model(mb)
        np.testing.assert_array_equal(ma.geom_friction, mb.geom_friction)
        np.testing.assert_array_equal(ma.body_mass, mb.body_mass)
        ratio = ma.geom_friction[:, 0] / base.geom_friction[:, 0]
        frictions.append(ratio[0])
        assert 0.7 <= ratio.min() and ratio.max() <= 1.3
        mass = ma.body_mass[1:] / base.body_mass[1:]
        assert 1.0 <= mass.min() and mass.max() <= 1.2
        torque = ma.actuator_forcerange[:, 1] / base.actuator_forcerange[:, 1]
        assert 0.8 <= torque.min() and torque.max() <= 1.0
    assert np.ptp(frictions) > 0.3  # drawn, not one value


def test_the_random_robots_give_a_tenth_percentile_beside_the_worst_case(reference_targets):
    sanity = reference_targets[REFERENCE.index("sanity")]
    result = gap.replay(DEFAULT_MODEL, sanity, 2, 125, gap.PERTURBATIONS[:2] + gap.DRAWN[:10])
    report = gap.gap_report(result)
    drawn = [v for k, v in report.retained.items() if gap.is_draw(k)]
    assert len(drawn) == 10
    assert report.drawn == pytest.approx(np.percentile(drawn, 10))
    assert report.worst == min(report.retained[p.name] for p in gap.PERTURBATIONS[:2])
