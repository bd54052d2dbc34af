"""The servo model in plain MuJoCo: the Dynamixel MX-64's no-load speed and stall torque.

The datasheet figures (``assets/crab_quadruped.xml``'s header): 6.0 N m stall torque and
63 rpm no-load speed at 12 V.  The model must reproduce both within 10 %.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from gaitjax.robot.model import DEFAULT_MODEL_FILE, JOINT_NAMES

STALL_TORQUE = 6.0  # N m, MX-64 at 12 V
NO_LOAD_SPEED = 63 * 2 * math.pi / 60  # rad/s, MX-64 at 12 V


@pytest.fixture(scope="module")
def floating():
    """The robot in free space: gravity off, so only the servos move it."""
    model = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_FILE))
    model.opt.gravity[:] = 0
    return model


@pytest.mark.parametrize("joint", ["nw_lift", "ne_knee", "sw_twist"])
def test_step_command_peaks_at_the_no_load_speed(floating, joint):
    data = mujoco.MjData(floating)
    k = JOINT_NAMES.index(joint)
    dof = floating.jnt_dofadr[floating.joint(joint).id]
    data.ctrl[k] = math.pi / 2  # a step from 0 to the end of the range
    peak = 0.0
    for _ in range(500):  # 2 s
        mujoco.mj_step(floating, data)
        peak = max(peak, abs(data.qvel[dof]))
    assert peak == pytest.approx(NO_LOAD_SPEED, rel=0.10)
    assert data.qpos[7 + k] == pytest.approx(math.pi / 2, abs=0.05)  # it gets there


def test_a_stalled_joint_gives_the_stall_torque():
    """A knee held at 0 by a rigid blocker while its servo drives towards pi/2: the torque
    on the blocker, once all is at rest, is the servo's stall torque."""
    text = DEFAULT_MODEL_FILE.read_text()
    blocker = '<equality><joint joint1="ne_knee" polycoef="0 0 0 0 0"/></equality>'
    model = mujoco.MjModel.from_xml_string(text.replace("<actuator>", blocker + "<actuator>"))
    model.opt.gravity[:] = 0
    data = mujoco.MjData(model)
    data.ctrl[JOINT_NAMES.index("ne_knee")] = math.pi / 2
    for _ in range(250):  # 1 s to settle
        mujoco.mj_step(model, data)
    dof = model.jnt_dofadr[model.joint("ne_knee").id]
    assert abs(data.qvel[dof]) < 1e-3 and abs(data.qpos[7 + 4]) < 0.01  # it is stalled
    held = -data.qfrc_constraint[dof]  # what the blocker (and the gear friction) hold
    assert held == pytest.approx(STALL_TORQUE, rel=0.10)


def test_the_torque_falls_along_the_motor_line(floating):
    """At half the no-load speed a fully driven servo gives half its stall torque."""
    data = mujoco.MjData(floating)
    data.ctrl[:] = math.pi / 2
    dofs = floating.jnt_dofadr[1:]
    data.qvel[dofs] = NO_LOAD_SPEED / 2
    mujoco.mj_forward(floating, data)
    servo = data.qfrc_actuator[dofs] + data.qfrc_passive[dofs]
    np.testing.assert_allclose(servo, STALL_TORQUE / 2, rtol=0.10)
    data.qvel[dofs] = NO_LOAD_SPEED
    mujoco.mj_forward(floating, data)
    servo = data.qfrc_actuator[dofs] + data.qfrc_passive[dofs]
    np.testing.assert_allclose(servo, 0.0, atol=0.1 * STALL_TORQUE)
