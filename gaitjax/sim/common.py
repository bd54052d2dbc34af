"""What both simulation backends share: their settings, their result, divergence.

A simulator takes joint targets shaped (batch, steps, joints), one row per control step,
and returns the tracked position after every control step plus a flag per
simulation saying whether it diverged.  The controllers of the paper are open-loop
functions of time, so the targets of a whole population are known before the
physics starts.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
from jax.sharding import Mesh

from gaitjax.checks import at_least, greater_than, one_of
from gaitjax.robot.model import (
    DEFAULT_MODEL,
    ORIENTATION_SENSOR,
    Robot,
    recorded_model_name,
)
from gaitjax.robot.spec import DEFAULT_ROBOT, load_spec, recorded_robot_name
from gaitjax.robot.tasks import yaw_of_quaternion
from gaitjax.robot.terrain import canonical_terrain, ground_height

#: ``simulation.backend`` choices: ``auto`` resolves to one of the other two.
BACKENDS = ("auto", "mjx", "native", "ray")


@dataclasses.dataclass(frozen=True)
class SimulationConfig:
    """Simulation settings.

    Attributes:
        robot: the robot's spec (``gaitjax.robot.spec``): a robot shipped with gaitjax by
            name (``crab``, the paper's; ``hexapod``), or the path of a TOML spec file.
            Setting it also sets the settings its spec gives (``model_file``,
            ``fitness.control_hz``, ``fitness.block_edge``, ``fitness.min_height``),
            unless they are set too.  A relative path is made absolute, as
            ``model_file`` is.
        model_file: the MJCF model of the robot: a path, or the name of a model shipped
            in gaitjax's ``assets/`` (``gaitjax.robot.model.model_path``); by default the
            robot spec's.  A relative path is made absolute as the config is made, so
            that the run's record names the one file wherever it is resumed or
            replayed from.
        backend: ``auto`` (MJX where JAX sees an accelerator, native MuJoCo otherwise),
            ``mjx``, ``native`` or ``ray`` (native simulators on Ray actors, for one
            run over many CPU hosts; needs gaitjax[cluster]).
        max_speed: a tracked speed above this (m/s) marks a simulation as diverged.  The
            servos move the 5 kg robot at well under 1 m/s; only a blown-up integration
            reaches 20 m/s.
        nthread: native backend threads; 0 means one per core.  On ``ray``: each
            actor's threads (and the CPUs it reserves), 0 meaning 1.
        chunk: the most simulations simulated together; 0 means the whole batch at
            once.  Native: per call of MuJoCo's rollout (it bounds the memory of the
            repeated control array; results do not depend on it).  MJX: per compiled
            program, in balanced chunks that the devices share
            (``gaitjax.sim.sharding.chunk_size``): a simulation's arithmetic depends on its
            chunk's size, never on the device count, so one device and many give the
            same run; a batch spreads over at most as many devices as it has chunks.
            256 keeps the paper's batch of 500 in two chunks of 250.
        ray_actors: the ``ray`` backend's actors; each batch is split over them.
        ray_address: the Ray cluster the ``ray`` backend joins: ``auto`` (the one
            ``ray start`` made on this machine), ``local`` (start one here) or the
            head's host:port.
        terrain: the arena (``gaitjax.robot.terrain``): ``flat`` (the paper's), ``slope:DEG``
            (degrees, positive uphill toward the target) or ``stairs:H`` (step height
            in block edges, positive up), built onto the model as it loads.
        mjx_impl: the ``mjx`` backend's implementation: ``jax`` (MJX's own) or ``warp``
            (MuJoCo Warp, for NVIDIA GPUs, also on CPUs; needs gaitjax[warp]).  Read by
            the ``mjx`` backend alone, so another backend refuses ``warp``.
    """

    robot: str = DEFAULT_ROBOT
    model_file: str = DEFAULT_MODEL
    backend: str = "auto"
    max_speed: float = 20.0
    nthread: int = 0
    chunk: int = 256
    ray_actors: int = 2
    ray_address: str = "auto"
    terrain: str = "flat"
    mjx_impl: str = "jax"

    def __post_init__(self):
        one_of(self, "backend", BACKENDS)
        one_of(self, "mjx_impl", MJX_IMPLS)
        for name in ("robot", "model_file"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{name}: {getattr(self, name)!r} is not text")
        object.__setattr__(self, "robot", recorded_robot_name(self.robot))
        load_spec(self.robot)  # raises ValueError naming the file and key
        object.__setattr__(self, "model_file", recorded_model_name(self.model_file))
        # One spelling per terrain; raises ValueError on a bad one.
        object.__setattr__(self, "terrain", canonical_terrain(self.terrain))
        greater_than(self, max_speed=0)
        at_least(self, nthread=0, chunk=0, ray_actors=1)


#: MJX's implementations (``SimulationConfig.mjx_impl``): its own JAX one, and MuJoCo
#: Warp (``pip install 'gaitjax[warp]'``: warp-lang; NVIDIA GPUs, and CPUs).
MJX_IMPLS = ("jax", "warp")

#: Why ``simulation.mjx_impl=warp`` cannot run where warp-lang is missing.
WARP_MISSING = "simulation.mjx_impl=warp needs warp-lang: pip install 'gaitjax[warp]'"


class Rollout(NamedTuple):
    """Result of simulating a batch.

    Attributes:
        position: (batch, steps, 3) position of the tracked site (the centre of the
            central torso block) in metres, read at the last physics substep of every
            control step.  MuJoCo evaluates sensors at the start of a physics step, so
            entry ``k`` is the state one physics step before the end of control step k.
        diverged: (batch,) bool: the simulation produced non-finite values, exceeded
            ``max_speed``, or was reset by MuJoCo's instability guard.
        yaw: (batch, steps) the tracked site's yaw in radians, read as ``position`` is,
            where the robot records its orientation (``load_robot(orientation=True)``);
            else None.
        ground: (batch, steps) the height in metres of the terrain beneath the tracked
            site (``gaitjax.robot.terrain.ground_height``), on terrains other than flat; else
            None (the floor is at 0).
    """

    position: jax.Array
    diverged: jax.Array
    yaw: jax.Array | None = None
    ground: jax.Array | None = None


class Simulator(Protocol):
    """A batch simulator, in two halves that the engine calls around its own work.

    ``physics`` turns joint targets into raw results and ``decode`` turns those into a
    ``Rollout``.  ``decode`` is always pure JAX, so the engine jits it together with
    the fitness and the algorithm's bookkeeping.  Where ``physics`` is pure JAX too
    (``pure``: MJX, the stand-in) the engine jits a whole step into one function;
    otherwise (native MuJoCo) it calls ``physics`` on host arrays between two jitted
    halves.

    Attributes:
        name: the backend's name.
        pure: whether ``physics`` is a pure, jittable JAX function.
        mesh: the devices ``physics`` splits a batch over (``gaitjax.sim.sharding``), or
            None for one device.
    """

    name: str
    pure: bool
    mesh: Mesh | None

    def physics(self, targets: Any) -> Any:
        """Raw results of simulating joint targets (batch, steps, joints), radians."""
        ...

    def decode(self, raw: Any) -> Rollout:
        """Pure JAX: ``physics``' raw results to a ``Rollout``."""
        ...

    def rollout(self, targets: Any) -> Rollout:
        """Both halves: joint targets (batch, steps, joints) to a ``Rollout``."""
        ...


@dataclasses.dataclass(frozen=True)
class SensorLayout:
    """Where the recorded sensors sit in a row of ``sensordata``."""

    position: slice
    velocity: slice
    clock: slice
    width: int
    orientation: slice | None = None

    @classmethod
    def of(cls, robot: Robot) -> SensorLayout:
        slices = [robot.sensor_slice(name) for name in robot.spec.sensors]
        orientation = (
            robot.sensor_slice(ORIENTATION_SENSOR) if robot.has_sensor(ORIENTATION_SENSOR) else None
        )
        return cls(*slices, width=int(robot.model.nsensordata), orientation=orientation)


def decode_sensors(
    sensors: jax.Array, layout: SensorLayout, robot: Robot, max_speed: float
) -> Rollout:
    """Turns sensor rows, one per control step, into a ``Rollout``.

    Args:
        sensors: (batch, steps, nsensordata), read at the last substep of each control step.
        layout: sensor columns.
        robot: the robot (its timestep and substeps give the expected clock).
        max_speed: speed limit in m/s above which a simulation counts as diverged.

    Returns:
        The ``Rollout``; positions of diverged simulations are left as they are.
    """
    sensors = jnp.asarray(sensors)
    position = sensors[..., layout.position]
    speed = jnp.linalg.norm(sensors[..., layout.velocity], axis=-1)
    clock = sensors[..., layout.clock][..., 0]
    steps = sensors.shape[1]
    # Sensors are read before the last substep integrates, so the clock shows the time
    # one physics step before the end of the control step.  MuJoCo restarts the clock
    # when its instability guard resets a simulation.
    expected = (jnp.arange(1, steps + 1) * robot.substeps - 1) * robot.timestep
    clock_ok = jnp.abs(clock - expected) < 0.5 * robot.timestep
    finite = jnp.all(jnp.isfinite(sensors), axis=(1, 2))
    ok = finite & jnp.all(clock_ok, axis=1) & jnp.all(speed <= max_speed, axis=1)
    yaw = ground = None
    if layout.orientation is not None:
        yaw = yaw_of_quaternion(sensors[..., layout.orientation]).astype(jnp.float32)
    position = position.astype(jnp.float32)
    if robot.terrain != "flat":
        edge = jnp.float32(robot.spec.block_edge)
        ground = ground_height(position[..., 1] / edge, robot.terrain) * edge
    return Rollout(position=position, diverged=~ok, yaw=yaw, ground=ground)


def sensor_decoder(robot: Robot, max_speed: float) -> Callable[[jax.Array], Rollout]:
    """``decode_sensors`` for ``robot``'s sensor rows: the ``decode`` of every backend
    whose physics records ``sensordata`` (native, MJX, ray)."""
    return functools.partial(
        decode_sensors, layout=SensorLayout.of(robot), robot=robot, max_speed=max_speed
    )
