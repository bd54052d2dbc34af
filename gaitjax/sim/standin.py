"""A stand-in simulator for fast tests: no physics, a cheap pure function of the targets.

It has the interface of a real simulator and, like MJX, pure ``physics``, so the
engine fuses whole steps with it.  The "robot" stands while the mean lift target is
positive and drifts north by the mean change of its targets, so better genomes exist
and evolution has something to find; none of it is physics.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh

from gaitjax.sim.common import Rollout
from gaitjax.sim.sharding import batch_mesh, over_batch


class StandInSimulator:
    """Kinematic toy: targets (batch, steps, 12) to a ``Rollout`` in microseconds."""

    name = "standin"
    pure = True

    def __init__(
        self, diverge_above: float | None = None, mesh: Mesh | None = None, chunk: int = 0
    ):
        """Args:
        diverge_above: if set, a simulation whose largest target exceeds this diverges
            (its positions become NaN), to test how diverged simulations are handled.
        mesh: devices to split every batch over (default: all).
        chunk: the most simulations per chunk (``gaitjax.sim.sharding.over_batch``).
        """
        self.diverge_above = diverge_above
        self.chunk = chunk
        self.mesh = mesh if mesh is not None else batch_mesh()
        self._rollout = jax.jit(self.physics)

    def physics(self, targets: jax.Array) -> Rollout:
        """Pure: targets (batch, steps, 12) to a ``Rollout`` (no raw form to decode)."""
        return over_batch(self._kinematics, self.mesh, self.chunk)(targets)

    def decode(self, raw: Rollout) -> Rollout:
        return raw

    def _kinematics(self, targets: jax.Array) -> Rollout:
        targets = jnp.asarray(targets, jnp.float32)
        lift = targets[..., 0::3].mean(axis=-1)
        height = 0.05 + 0.1 * jax.nn.sigmoid(8.0 * lift)
        change = jnp.diff(targets, axis=1, prepend=targets[:, :1]).mean(axis=-1)
        north = 0.05 * jnp.cumsum(change * jnp.sign(lift), axis=1)
        east = 0.01 * jnp.cumsum(targets[..., 2::3].mean(axis=-1), axis=1) / targets.shape[1]
        position = jnp.stack([east, north, height], axis=-1)
        # It turns by the mean of its middle joints' targets, so turning tasks have
        # something to find too; wrapped into (-pi, pi] as a sensor's yaw is.
        turned = jnp.cumsum(targets[..., 1::3].mean(axis=-1), axis=1) / targets.shape[1]
        yaw = jnp.angle(jnp.exp(1j * 4.0 * turned)).astype(jnp.float32)
        diverged = jnp.zeros(targets.shape[0], bool)
        if self.diverge_above is not None:
            diverged = jnp.max(targets, axis=(1, 2)) > self.diverge_above
            position = jnp.where(diverged[:, None, None], jnp.nan, position)
        return Rollout(position=position, diverged=diverged, yaw=yaw)

    def rollout(self, targets: np.ndarray | jax.Array) -> Rollout:
        return self._rollout(targets)
