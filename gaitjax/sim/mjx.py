"""MJX backend: ``jax.jit`` of ``jax.vmap`` over the batch of a ``lax.scan`` of ``mjx.step``.

The physics is a pure JAX function (``MjxSimulator.physics``), so the engine fuses
assembly, physics, fitness and variation into one jitted step.  It compiles once per
batch shape and is reused across calls.
"""

from __future__ import annotations

import contextlib
import io

import jax
import jax.numpy as jnp
from jax.sharding import Mesh

from gaitjax.robot import Robot
from gaitjax.sharding import batch_mesh, over_batch
from gaitjax.sim.common import Rollout, sensor_decoder

# mujoco.mjx prints a notice when its optional Warp backend is missing; gaitjax never
# uses Warp, and importing gaitjax must print nothing.
with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx


class MjxSimulator:
    """Simulates batches in MJX, split over all devices.

    Args:
        robot: the loaded robot.
        max_speed: divergence speed limit, m/s.
        mesh: devices to split every batch over (default: all, see ``gaitjax.sharding``).
        chunk: the most simulations of one compiled program (``gaitjax.sharding``); the
            devices share the chunks, and a simulation's arithmetic depends on the chunk
            size alone, so any number of devices gives the same results.  0: the
            whole batch in one chunk.
    """

    name = "mjx"
    pure = True

    def __init__(self, robot: Robot, *, max_speed: float, mesh: Mesh | None = None, chunk: int = 0):
        self.robot = robot
        self.mesh = mesh if mesh is not None else batch_mesh()
        # On this process's own device: in a multi-process run MJX's default device can
        # belong to another process, and the jitted step closes over the model.
        self._model = mjx.put_model(robot.model, device=jax.local_devices()[0])
        self.decode = sensor_decoder(robot, max_speed)
        self._physics = over_batch(self._simulate, self.mesh, chunk)
        self._rollout = jax.jit(lambda targets: self.decode(self.physics(targets)))

    def physics(self, targets: jax.Array) -> jax.Array:
        """Pure: targets (batch, steps, 12) to sensor rows (batch, steps, nsensordata),
        split over the mesh."""
        return self._physics(jnp.asarray(targets, jnp.float32))

    def _simulate(self, targets: jax.Array) -> jax.Array:
        model, sub = self._model, self.robot.substeps

        def control_step(data, target):
            data = data.replace(ctrl=target)
            data = jax.lax.fori_loop(0, sub - 1, lambda _, d: mjx.step(model, d), data)
            # Read the sensors as the native backend does: computed at the start of the
            # last substep.
            data = mjx.step(model, data)
            return data, data.sensordata

        def simulate(episode_targets):
            data = mjx.make_data(model)
            _, sensors = jax.lax.scan(control_step, data, episode_targets)
            return sensors

        return jax.vmap(simulate)(jnp.asarray(targets, jnp.float32))

    def rollout(self, targets: jax.Array) -> Rollout:
        """Simulates joint targets (batch, steps, 12); see ``Simulator``."""
        return self._rollout(jnp.asarray(targets, jnp.float32))
