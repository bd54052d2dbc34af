"""Native backend: MuJoCo's C engine through ``mujoco.rollout`` on a persistent thread pool.

On a CPU this is the fast backend: each thread owns an ``MjData`` and steps whole
simulations, so the only Python work per call is a loop over chunks of the batch.
"""

from __future__ import annotations

import logging
import os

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
            targets: (batch, steps, 12) joint targets, one row per control step.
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
        # MuJoCo's warning handler is process-wide: ours only while our rollouts run.
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(_quiet_warning)
        try:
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
        finally:
            mujoco.set_mju_user_warning(previous)
        return out

    def rollout(self, targets: np.ndarray | jax.Array) -> Rollout:
        """Simulates joint targets (batch, steps, 12); see ``Simulator``."""
        return self._decode(self.physics(np.asarray(targets)))

    def close(self) -> None:
        """Stops the thread pool."""
        # getattr: __del__ also runs on an instance whose __init__ failed (no memory).
        if getattr(self, "_pool", None) is not None:
            self._pool.close()
            self._pool = None

    def __del__(self):
        self.close()
