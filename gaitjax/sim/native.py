"""Native backend: MuJoCo's C engine through ``mujoco.rollout`` on a persistent thread pool.

On a CPU this is the fast backend: each thread owns an ``MjData`` and steps whole
simulations, so the only Python work per call is a loop over chunks of the batch.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Iterator, Sequence

import jax
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from gaitjax.robot.model import Robot, initial_state
from gaitjax.sim.common import Rollout, SensorLayout, sensor_decoder

_log = logging.getLogger(__name__)


def _quiet_warning(message: str) -> None:
    # MuJoCo's own handler prints every instability warning and appends it to
    # MUJOCO_LOG.TXT in the working directory.  A diverged simulation is an expected
    # outcome of evolution: the simulator flags it and the run counts it instead.
    _log.debug("MuJoCo: %s", message)


@contextlib.contextmanager
def quiet_warnings() -> Iterator[None]:
    """MuJoCo's warnings go to this module's debug log while the block runs, and the
    process's own handler (MuJoCo's warning handler is process-wide) is restored."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_quiet_warning)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def hold(model: mujoco.MjModel, data: mujoco.MjData, control: np.ndarray, substeps: int) -> None:
    """One control step as every backend takes it: ``control`` held for ``substeps``
    physics steps.  Warnings are the caller's (``quiet_warnings``)."""
    data.ctrl[:] = control
    for _ in range(substeps):
        mujoco.mj_step(model, data)


def at_rest(model: mujoco.MjModel) -> mujoco.MjData:
    """A fresh ``MjData`` of ``model`` at its initial state, its positions and sensors
    computed (``mj_forward``)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


def rollout_models(
    models: Sequence[mujoco.MjModel],
    datas: Sequence[mujoco.MjData],
    initial_states: np.ndarray,
    control: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Simulates each model from its initial state with its own controls, one physics
    step per row (``mujoco.rollout``: threads over ``datas``), warnings quiet.

    Args:
        models: n models of the same sizes (perturbed copies of one, say).
        datas: workspaces, one per thread.
        initial_states: (n, size) full-physics states.
        control: (n, nstep, nu) the control of each physics step.

    Returns:
        (states, sensors): (n, nstep, size) full-physics states and (n, nstep, nsensor)
        sensor readings after each step.
    """
    with quiet_warnings():
        return mj_rollout.rollout(
            list(models), list(datas), initial_states, control=control, initial_warmstart=None
        )


def slip_share(
    model: mujoco.MjModel, states: np.ndarray, controls: np.ndarray, slip_speed: float
) -> float:
    """The share of contact force carried by contacts that slide faster than
    ``slip_speed`` (m/s), over the given physics steps.

    Each recorded state is loaded with its control and ``mj_forward`` finds its
    contacts and their forces; a contact's slip is the speed at which its two surfaces
    move past each other in the contact's tangent plane.

    Args:
        model: the model simulated.
        states: (steps, size) full physics states (``mjSTATE_FULLPHYSICS``).
        controls: (steps, nu) the controls applied at those steps.
        slip_speed: the sliding speed above which a contact counts as slipping, m/s.

    Returns:
        Normal force of sliding contacts over all normal force, summed over the steps;
        NaN where no contact carried force.
    """
    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    force = np.zeros(6)
    jac_a, jac_b = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    sliding = total = 0.0
    for state, control in zip(states, controls, strict=True):
        mujoco.mj_setState(model, data, state, spec)
        data.ctrl[:] = control
        mujoco.mj_forward(model, data)
        for i in range(data.ncon):
            contact = data.contact[i]
            mujoco.mj_contactForce(model, data, i, force)
            if force[0] <= 0:
                continue
            bodies = model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2]
            mujoco.mj_jac(model, data, jac_a, None, contact.pos, bodies[0])
            mujoco.mj_jac(model, data, jac_b, None, contact.pos, bodies[1])
            relative = (jac_a - jac_b) @ data.qvel
            normal = contact.frame[:3]
            tangential = relative - np.dot(relative, normal) * normal
            total += force[0]
            if np.linalg.norm(tangential) > slip_speed:
                sliding += force[0]
    return sliding / total if total > 0 else math.nan


class NativeSimulator:
    """Simulates batches with ``mujoco.rollout``.

    Args:
        robot: the loaded robot.
        max_speed: divergence speed limit, m/s.
        nthread: threads of the pool; 0 means one per core.
        chunk: simulations per rollout call; 0 means the whole batch.
    """

    name = "native"
    pure = False
    mesh = None

    def __init__(self, robot: Robot, *, max_speed: float, nthread: int = 0, chunk: int = 0):
        self.robot = robot
        self.max_speed = max_speed  # read by evaluate_gait, which checks it is the config's
        self.nthread = nthread or os.cpu_count() or 1
        self.chunk = chunk
        self._layout = SensorLayout.of(robot)
        self._x0 = initial_state(robot.model)
        self._datas = [mujoco.MjData(robot.model) for _ in range(self.nthread)]
        self._pool = mj_rollout.Rollout(nthread=self.nthread)
        self.decode = sensor_decoder(robot, max_speed)
        self._decode = jax.jit(self.decode)

    def physics(self, targets: np.ndarray) -> np.ndarray:
        """Raw sensor rows (batch, steps, nsensordata), read at the end of every control step.

        Args:
            targets: (batch, steps, joints) joint targets, one row per control step.
        """
        targets = np.asarray(targets, dtype=np.float64)
        batch, steps, nu = targets.shape
        if nu != self.robot.model.nu:
            raise ValueError(f"targets have {nu} joints, the model {self.robot.model.nu}")
        sub = self.robot.substeps
        chunk = min(self.chunk or batch, batch) if batch else 1
        out = np.empty((batch, steps, self._layout.width))
        control = np.empty((chunk, steps, sub, nu))
        record = np.empty((chunk, steps * sub, self._layout.width))
        state0 = np.tile(self._x0, (chunk, 1))
        with quiet_warnings():
            for start in range(0, batch, chunk):
                n = min(chunk, batch - start)
                # Hold each control step's targets for all of its physics substeps.
                control[:n] = targets[start : start + n, :, None, :]
                self._pool.rollout(
                    [self.robot.model] * n,
                    self._datas,
                    initial_state=state0[:n],
                    control=control[:n].reshape(n, steps * sub, nu),
                    control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
                    nstep=steps * sub,
                    state=None,
                    sensordata=record[:n],
                    initial_warmstart=None,
                    chunk_size=None,
                    skip_checks=True,
                )
                out[start : start + n] = record[:n, sub - 1 :: sub]
        return out

    def rollout(self, targets: np.ndarray | jax.Array) -> Rollout:
        """Simulates joint targets (batch, steps, joints); see ``Simulator``."""
        return self._decode(self.physics(np.asarray(targets)))

    def close(self) -> None:
        """Stops the thread pool."""
        # getattr: __del__ also runs on an instance whose __init__ failed (no memory).
        if getattr(self, "_pool", None) is not None:
            self._pool.close()
            self._pool = None

    def __del__(self):
        self.close()
