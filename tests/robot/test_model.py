"""The model: 17 blocks, 12 servo joints at +-pi/2, and clear errors for bad model files."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from gaitjax.robot.model import BLOCK_EDGE, JOINT_NAMES, load_robot
from tests.shared import ROOT


def test_model_has_17_blocks_and_12_servos(robot):
    model = robot.model
    # Every geom of the robot is a box made of whole blocks: the torso is 5 in a row.
    robot_geoms = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    volume = sum(np.prod(2 * model.geom_size[g]) for g in robot_geoms)
    assert volume / BLOCK_EDGE**3 == pytest.approx(17)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "torso")
    assert 2 * model.geom_size[torso] == pytest.approx([5 * BLOCK_EDGE, BLOCK_EDGE, BLOCK_EDGE])
    assert model.body_subtreemass[1] == pytest.approx(17 * 0.5)  # 0.5 kg blocks

    assert model.nu == 12
    np.testing.assert_allclose(model.actuator_ctrlrange, [[-np.pi / 2, np.pi / 2]] * 12, atol=1e-6)
    hinges = model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
    assert hinges.sum() == 12
    np.testing.assert_allclose(model.jnt_range[hinges], [[-np.pi / 2, np.pi / 2]] * 12, atol=1e-6)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(12)]
    assert tuple(names) == JOINT_NAMES


def test_only_robot_floor_contacts(robot):
    model = robot.model
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    for g in range(model.ngeom):
        if g != floor:  # robot geoms collide with the floor and never with each other
            assert model.geom_contype[g] & model.geom_conaffinity[floor]
            assert not model.geom_contype[g] & model.geom_conaffinity[g]


def test_control_rate_and_substeps(robot):
    assert robot.substeps * robot.timestep == pytest.approx(1 / 125)


def test_missing_model_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="model file not found"):
        load_robot(tmp_path / "nope.xml")


def test_model_without_the_servos_is_refused(tmp_path):
    path = tmp_path / "box.xml"
    path.write_text(
        "<mujoco><worldbody><body><freejoint/><geom size='.1 .1 .1' type='box'/>"
        "</body></worldbody></mujoco>"
    )
    with pytest.raises(ValueError, match="legs.nw.0.: no joint named .nw_lift."):
        load_robot(path)


def test_timestep_must_divide_the_control_period(tmp_path, robot):
    text = robot.model_file.read_text().replace('timestep="0.004"', 'timestep="0.003"')
    path = tmp_path / "odd.xml"
    path.write_text(text)
    with pytest.raises(ValueError, match="does not divide"):
        load_robot(path)


def test_a_relative_model_path_is_recorded_absolute(tmp_path, monkeypatch, robot):
    """A run of ``--set simulation.model_file=mine.xml`` resumed or replayed from another
    folder must find that file, not one of its name wherever the command starts."""
    from gaitjax.config import default_config, override

    (tmp_path / "mine.xml").write_bytes(robot.model_file.read_bytes())
    monkeypatch.chdir(tmp_path)
    config = override(default_config(), {"simulation.model_file": "mine.xml"})
    assert config.simulation.model_file == str(tmp_path / "mine.xml")
    # A shipped model keeps its bare name (valid when the checkout moves).
    assert default_config().simulation.model_file == "crab_quadruped.xml"
    monkeypatch.chdir("/")
    assert load_robot(config.simulation.model_file).model_file == tmp_path / "mine.xml"


def test_the_model_hash_covers_its_included_files(tmp_path):
    """An edit to a file the model includes changes the physics: its hash changes, so a
    resume or a replay of a run made with it is refused.  A model of one file hashes
    as its bytes (every committed run recorded that)."""
    import hashlib

    from gaitjax.robot.model import model_sha256

    source = ROOT / "examples" / "myrobot" / "myrobot.xml"
    text = source.read_text()
    assert model_sha256(source) == hashlib.sha256(source.read_bytes()).hexdigest()
    start, end = text.index("\n  <default>\n") + 1, text.index("\n  </default>\n") + 14
    (tmp_path / "defaults.xml").write_text(f"<mujoco>\n{text[start:end]}</mujoco>\n")
    model = tmp_path / "myrobot.xml"
    model.write_text(text[:start] + '  <include file="defaults.xml"/>\n' + text[end:])
    mujoco.MjModel.from_xml_path(str(model))  # MuJoCo reads it as the one-file model
    before = model_sha256(model)
    edited = (tmp_path / "defaults.xml").read_text().replace('friction="', 'friction="1', 1)
    assert edited != (tmp_path / "defaults.xml").read_text()
    (tmp_path / "defaults.xml").write_text(edited)
    assert model_sha256(model) != before
