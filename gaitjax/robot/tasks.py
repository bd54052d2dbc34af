"""Tasks: what the fitness asks a gait to do (Černý & Kubalík, sections 5.1 and 6).

The paper scores one task, walking to a point 40 block edges to the north (section
5.1).  Its section 6 names the next: motion primitives, "left and right turn and
forward and backward walking", to be strung together to follow a path.  Each task
here is one term that takes the place of the paper's distance term; the posture
penalty and any extra terms (``gaitjax.robot.fitness``) are added to every task alike.

- ``reach``: the distance of the final xy from ``FitnessConfig.target`` (the paper's
  task, and the default).
- ``backward``, ``sideways_left``, ``sideways_right``: the same, to the target turned
  about the start by 180, +90 and -90 degrees (counter-clockwise seen from above, so
  left of the robot, which faces the target).
- ``turn_left``, ``turn_right``: turn in place by ``FitnessConfig.turn_degrees``
  counter-clockwise or clockwise.  The term is ``yaw_scale`` times the error of the
  angle turned over the walking period (in radians, counted through whole turns) plus
  the drift of the torso over that period (block edges).

Every task's term is clipped to ``[0, distance_cap]``, so the worst fitness bounds it.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp

#: Heading tasks: (cos, sin) of the turn of the target about the start; exact, so that
#: ``reach`` is the paper's arithmetic and the others lose nothing to rounding.
ROTATIONS = {
    "reach": (1.0, 0.0),
    "backward": (-1.0, 0.0),
    "sideways_left": (0.0, 1.0),
    "sideways_right": (0.0, -1.0),
}
#: Turning tasks: the sign of the turn (counter-clockwise is positive).
TURNS = {"turn_left": 1.0, "turn_right": -1.0}
#: Every task's name; ``reach`` is the paper's.
TASKS = (*ROTATIONS, *TURNS)


def needs_yaw(task: str) -> bool:
    """Whether ``task`` is scored on the torso's yaw (the robot must record it)."""
    return task in TURNS


def task_target(task: str, target: tuple[float, float]) -> tuple[float, float]:
    """The point a heading task walks to: ``target`` turned about the start."""
    c, s = ROTATIONS[task]
    x, y = target
    return (c * x - s * y, s * x + c * y)


def yaw_of_quaternion(quaternion: jax.Array) -> jax.Array:
    """Yaw (rotation about the vertical, radians in (-pi, pi]) of unit quaternions
    ``(..., 4)`` in MuJoCo's order (w, x, y, z)."""
    w, x, y, z = (quaternion[..., i] for i in range(4))
    return jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def reach_term(position: jax.Array, config: Any) -> jax.Array:
    """Distance of the final xy from the task's target, block edges, (batch,)."""
    final_xy = position[:, -1, :2] / config.block_edge
    target = jnp.asarray(task_target(config.task, config.target), final_xy.dtype)
    distance = jnp.linalg.norm(final_xy - target, axis=-1)
    return jnp.minimum(distance, config.distance_cap)


def turn_term(position: jax.Array, yaw: jax.Array, config: Any) -> jax.Array:
    """``yaw_scale`` x |angle turned - the task's angle| + drift, (batch,).

    Args:
        position: tracked positions in metres, (batch, steps, 3).
        yaw: the torso's yaw in radians, (batch, steps).
        config: fitness settings (``FitnessConfig``).

    Returns:
        (batch,) values clipped to ``[0, distance_cap]``.
    """
    walk = slice(-config.walking_steps, None)
    # Unwrapped step by step, so that one and a half turns count as such: a control
    # step turns the body far less than half a turn.
    turned = jnp.unwrap(yaw[:, walk], axis=-1)
    turned = turned[:, -1] - turned[:, 0]
    wanted = TURNS[config.task] * math.radians(config.turn_degrees)
    xy = position[:, walk, :2] / config.block_edge
    drift = jnp.linalg.norm(xy[:, -1] - xy[:, 0], axis=-1)
    value = config.yaw_scale * jnp.abs(turned - wanted) + drift
    return jnp.minimum(value, config.distance_cap)


def task_term(position: jax.Array, yaw: jax.Array | None, config: Any) -> jax.Array:
    """The term of ``config.task``, (batch,), in block edges.

    Raises:
        ValueError: the task is scored on yaw and ``yaw`` is None.
    """
    if not needs_yaw(config.task):
        return reach_term(position, config)
    if yaw is None:
        raise ValueError(
            f"task {config.task} is scored on the torso's yaw, which this simulation did "
            "not record (load the robot with orientation=True)"
        )
    return turn_term(position, yaw, config)
