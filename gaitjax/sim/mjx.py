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
import numpy as np
from jax.sharding import Mesh

from gaitjax.robot.model import Robot
from gaitjax.sim.common import MJX_IMPLS, WARP_MISSING, Rollout, sensor_decoder
from gaitjax.sim.sharding import batch_mesh, over_batch, spread_chunks

# mujoco.mjx prints a notice when its optional Warp backend is missing, and importing
# gaitjax must print nothing.
with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

#: Warp holds every contact and constraint row in buffers of a size fixed before the
#: run; a contact beyond them is dropped (Warp prints an "overflow" warning) and the
#: physics goes wrong.  Each world gets this many times what MJX's JAX implementation
#: allocates for the model (its contacts and constraint rows for every colliding pair
#: at once), because MuJoCo's box-box collider, which Warp follows, can give a pair
#: more contacts than JAX's.  Measured on the robot: 2 overflows on none of 12
#: committed gaits on the flat, nor on a GP_co-evolution smoke run on stairs:-0.5;
#: Warp's own defaults overflowed at once.
WARP_HEADROOM = 2


def warp_bounds(model) -> tuple[int, int]:
    """Contacts and constraint rows per simulated world for Warp (``WARP_HEADROOM``)."""
    data = mjx.make_data(mjx.put_model(model, impl="jax"))
    return (
        WARP_HEADROOM * data._impl.contact.dist.shape[0],
        WARP_HEADROOM * data._impl.efc_J.shape[0],
    )


def quiet_iteration_caps(model):
    """A Warp model that does not print when the solver stops at the model's iteration
    caps (``opt.iterations``, ``opt.ls_iterations``), which the native engine applies
    silently too; Warp would print at every such step.  Buffer overflows still print."""
    from mujoco.mjx.third_party.mujoco_warp import OverflowType

    caps = OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS
    impl = model.opt._impl
    impl = impl.replace(warn_overflow=int(impl.warn_overflow & ~caps))
    return model.replace(opt=model.opt.replace(_impl=impl))


def check_impl(impl: str) -> None:
    """Raises ``RuntimeError`` with the fix where ``impl`` cannot run here."""
    if impl == "warp":
        try:
            import warp
        except ImportError:
            raise RuntimeError(WARP_MISSING) from None
        # Warp reports every kernel it loads on stdout; its warnings (overflows) stay.
        warp.config.log_level = warp.LOG_WARNING


class MjxSimulator:
    """Simulates batches in MJX, split over all devices.

    Args:
        robot: the loaded robot.
        max_speed: divergence speed limit, m/s.
        mesh: devices to split every batch over (default: all, see ``gaitjax.sim.sharding``).
        chunk: the most simulations of one compiled program (``gaitjax.sim.sharding``); the
            devices share the chunks, and a simulation's arithmetic depends on the chunk
            size alone, so any number of devices gives the same results.  0: the
            whole batch in one chunk.
        impl: MJX's implementation, ``MJX_IMPLS``: ``jax`` or ``warp`` (MuJoCo Warp, which
            follows the C engine's colliders and solver: it agrees with the native
            backend far more closely than ``jax``, see docs/guides/backends.md).

    Raises:
        RuntimeError: ``impl`` is ``warp`` and warp-lang is not installed.
    """

    name = "mjx"
    #: Fused into the jitted step on one device; on several, host-side: one executable
    #: per chunk handed to every device (``gaitjax.sim.sharding.spread_chunks``).
    pure = True
    #: A simulation's bits depend on its batch's size (the chunk program's shape), so
    #: the simulation cache, which shrinks batches, must not serve it.
    batch_free = False

    def __init__(
        self,
        robot: Robot,
        *,
        max_speed: float,
        mesh: Mesh | None = None,
        chunk: int = 0,
        impl: str = "jax",
    ):
        if impl not in MJX_IMPLS:
            raise ValueError(f"unknown MJX implementation {impl!r}; choose one of {MJX_IMPLS}")
        check_impl(impl)
        self.robot = robot
        self.max_speed = max_speed  # read by evaluate_gait, which checks it is the config's
        self.impl = impl
        self.mesh = mesh if mesh is not None else batch_mesh()
        # On this process's own device: in a multi-process run MJX's default device can
        # belong to another process, and the jitted step closes over the model.
        device = jax.local_devices()[0]
        if impl == "jax":
            self._model = mjx.put_model(robot.model, device=device)
        else:
            self._bounds = warp_bounds(robot.model)
            with contextlib.redirect_stdout(io.StringIO()):  # Warp's banner
                self._model = quiet_iteration_caps(
                    mjx.put_model(robot.model, device=device, impl="warp")
                )
        self.decode = sensor_decoder(robot, max_speed)
        if self.mesh.devices.size > 1:
            self.pure = False
            self._spread = spread_chunks(self._simulate, self.mesh, chunk)
            decode = jax.jit(self.decode)
            self._rollout = lambda targets: decode(self.physics(targets))
        else:
            self._physics = over_batch(self._simulate, self.mesh, chunk)
            self._rollout = jax.jit(lambda targets: self.decode(self.physics(targets)))

    def physics(self, targets: jax.Array) -> jax.Array:
        """Targets (batch, steps, joints) to sensor rows (batch, steps, nsensordata), split
        over the mesh: pure on one device, host arrays in and out on several."""
        if not self.pure:
            return self._spread(np.asarray(targets, np.float32))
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

        if self.impl == "jax":
            make_data = lambda: mjx.make_data(model)  # noqa: E731
        else:
            # Warp's contact buffer is shared by the worlds of a call: one chunk's worth.
            contacts, rows = self._bounds
            make_data = lambda: mjx.make_data(  # noqa: E731
                self.robot.model, impl="warp", naconmax=contacts * targets.shape[0], njmax=rows
            )

        def simulate(episode_targets):
            _, sensors = jax.lax.scan(control_step, make_data(), episode_targets)
            return sensors

        return jax.vmap(simulate)(jnp.asarray(targets, jnp.float32))

    def rollout(self, targets: jax.Array) -> Rollout:
        """Simulates joint targets (batch, steps, joints); see ``Simulator``."""
        return self._rollout(targets if not self.pure else jnp.asarray(targets, jnp.float32))
