"""Ray backend: each batch split over Ray actors, each a native simulator of its own.

For one run over many CPU hosts.  Every actor holds a ``NativeSimulator`` (its own
MuJoCo threads, ``nthread`` CPUs reserved) built from the robot's compiled model,
which travels pickled, so the workers need no model file.  A batch's joint targets go
out as float32 (the native backend reads them as such), split into one contiguous
block per actor, and each actor sends back only the raw sensor rows that the fitness
reads, which the engine decodes and scores as it does the native backend's.  Each
simulation is a function of its own targets alone, so a run is bit for bit the one
the native backend makes, on any number of actors (the tests check it).
"""

from __future__ import annotations

import jax
import numpy as np

from gaitjax.config import ConfigError
from gaitjax.robot.model import Robot
from gaitjax.sim.common import sensor_decoder
from gaitjax.sim.native import NativeSimulator


class _NativeActor:
    """A native simulator inside a Ray actor."""

    def __init__(self, robot: Robot, max_speed: float, nthread: int, chunk: int):
        self._simulator = NativeSimulator(robot, max_speed=max_speed, nthread=nthread, chunk=chunk)

    def physics(self, targets: np.ndarray) -> np.ndarray:
        return self._simulator.physics(targets)


class RaySimulator:
    """Simulates batches on Ray actors of native simulators.

    Args:
        robot: the loaded robot.
        max_speed: divergence speed limit, m/s.
        actors: native simulators to split each batch over.
        nthread: MuJoCo threads (and CPUs reserved) of each actor.
        chunk: simulations per rollout call inside an actor (``NativeSimulator``).
        address: the Ray cluster to join (``gaitjax.runs.ray_grid.connect``); a process that
            has joined one already stays in it.

    Raises:
        ConfigError: Ray is not installed, or no cluster answers at ``address``.
    """

    name = "ray"
    pure = False
    mesh = None

    def __init__(
        self,
        robot: Robot,
        *,
        max_speed: float,
        actors: int,
        nthread: int = 1,
        chunk: int = 0,
        address: str = "auto",
    ):
        from gaitjax.runs.ray_grid import connect

        connect(address, what="simulation.ray_address")
        import ray

        cpus = ray.cluster_resources().get("CPU", 0)
        if actors * nthread > cpus:
            # Ray would wait forever for CPUs that no node has.
            raise ConfigError(
                f"simulation.ray_actors x simulation.nthread = {actors} x {nthread} CPUs, "
                f"but the Ray cluster has {cpus:g}"
            )

        self._ray = ray
        self.robot = robot
        self.max_speed = max_speed  # read by evaluate_gait, which checks it is the config's
        # The decoding half is the native backend's own, so a raw row means the same.
        self.decode = sensor_decoder(robot, max_speed)
        self._decode = jax.jit(self.decode)
        actor = ray.remote(num_cpus=nthread)(_NativeActor)
        self._actors = [
            actor.remote(robot, max_speed, nthread, chunk) for _ in range(max(1, actors))
        ]

    def physics(self, targets: np.ndarray) -> np.ndarray:
        """Raw sensor rows (batch, steps, nsensordata), the native backend's, simulated
        on the actors: one contiguous block of the batch each."""
        targets = np.ascontiguousarray(targets, dtype=np.float32)
        blocks = np.array_split(targets, len(self._actors))
        refs = [a.physics.remote(b) for a, b in zip(self._actors, blocks, strict=True) if len(b)]
        return np.concatenate(self._ray.get(refs))

    def rollout(self, targets):
        """Simulates joint targets (batch, steps, 12); see ``Simulator``."""
        return self._decode(self.physics(np.asarray(targets)))

    def close(self) -> None:
        """Ends the actors."""
        for handle in getattr(self, "_actors", []):
            self._ray.kill(handle)
        self._actors = []
