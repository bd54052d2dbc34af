"""The paper's fitness (sections 3.3.1 and 5.1), minimised.

The robot starts lying in the centre of a flat arena, gets a start-up period to
stand up, then walks.  Its fitness is the distance of the central torso block's
final xy from a target straight to the north, plus a posture penalty: a fixed
amount for every control step of the walking period in which the central block is
lower than a minimum height.  Distances are measured in block edges, so the target
(0, 40) of the paper reads on its scale (Table 1: 33 to 40).

The fitness is a weighted sum of small named terms; ``FitnessConfig.scales`` holds
the weights.  A diverged simulation gets ``worst_fitness``: finite, and worse than
anything a simulation that did not diverge can score.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from gaitjax.checks import at_least, greater_than
from gaitjax.robot import BLOCK_EDGE, CONTROL_HZ

#: The largest worst fitness: float32 holds every whole number up to 2**24 exactly.
WORST_FITNESS_MAX = 2**24


@dataclasses.dataclass(frozen=True)
class FitnessConfig:
    """Fitness settings; every length is in block edges.

    Attributes:
        target: the target point, 40 block edges straight to the north (section 5.1).
        min_height: the central block's minimum height.  The paper gives no value
            (section 3.3.1).  Lying flat the block's centre is at 0.5; a relaxed stance
            of the model puts it at about 1.5.  1.0 means the torso's underside is at
            least half a block above the floor, which dragging the body never reaches.
        penalty: added for every walking step spent below ``min_height``.  The paper
            only says "very high" (section 3.3.1) and that every crawling gait must lose
            to every gait with an elevated body (section 5.3).  A 12 s walk of this robot
            covers well under 80 block edges, the spread of the distance term, so one
            low step (100) costs more than any difference in distance.
        startup_seconds: time given to stand up before walking is scored (section 5.1
            gives "a fixed amount of simulation steps"; 2 s is ample for the model).
        walking_seconds: length of the scored walk (section 5.1: 10 s).
        block_edge: the block edge in metres, the unit of all lengths here.
        control_hz: control steps per second (section 3.3.1, footnote 3).
        distance_cap: the distance term is clipped here so the worst fitness is finite
            and a diverged simulation can be scored below everything else.
    """

    target: tuple[float, float] = (0.0, 40.0)
    min_height: float = 1.0
    penalty: float = 100.0
    startup_seconds: float = 2.0
    walking_seconds: float = 10.0
    block_edge: float = BLOCK_EDGE
    control_hz: int = CONTROL_HZ
    distance_cap: float = 1000.0

    def __post_init__(self):
        greater_than(self, min_height=0, walking_seconds=0, block_edge=0, distance_cap=0)
        at_least(self, penalty=0, startup_seconds=0, control_hz=1)
        if len(self.target) != 2:
            raise ValueError(f"target must be two numbers (x, y), got {self.target}")
        if self.walking_steps < 1:
            raise ValueError(
                f"walking_seconds x control_hz must give at least one control step, got "
                f"{self.walking_seconds} x {self.control_hz}"
            )
        if not self.worst_fitness <= WORST_FITNESS_MAX:
            # Fitness is float32: beyond 2**24 adding 1 may change nothing, and a diverged
            # simulation would tie with the worst that did not diverge.
            raise ValueError(
                f"distance_cap + penalty x walking steps + 1 (the worst fitness) must be at "
                f"most {WORST_FITNESS_MAX}, got {self.worst_fitness:.6g}"
            )

    @property
    def startup_steps(self) -> int:
        return round(self.startup_seconds * self.control_hz)

    @property
    def walking_steps(self) -> int:
        return round(self.walking_seconds * self.control_hz)

    @property
    def total_steps(self) -> int:
        """Control steps of one simulation, start-up included."""
        return self.startup_steps + self.walking_steps

    @property
    def scales(self) -> dict[str, float]:
        """Weights of the fitness terms."""
        return {"distance": 1.0, "posture": self.penalty}

    @property
    def worst_fitness(self) -> float:
        """Worse than any simulation that did not diverge; given to those that did."""
        return self.distance_cap + self.penalty * self.walking_steps + 1.0


class Fitness(NamedTuple):
    """Fitness of a batch of simulations, each entry shaped (batch,).

    Attributes:
        total: the fitness, minimised.
        distance: distance of the final position from the target, block edges.
        penalty: the posture penalty.
        diverged: whether the simulation diverged (its total is the worst fitness).
    """

    total: jax.Array
    distance: jax.Array
    penalty: jax.Array
    diverged: jax.Array


def distance_term(position: jax.Array, config: FitnessConfig) -> jax.Array:
    """Distance of the final xy from the target, in block edges.

    Args:
        position: tracked positions in metres, (batch, steps, 3).
        config: fitness settings.

    Returns:
        (batch,) distances, clipped at ``config.distance_cap``.
    """
    final_xy = position[:, -1, :2] / config.block_edge
    distance = jnp.linalg.norm(final_xy - jnp.asarray(config.target, final_xy.dtype), axis=-1)
    return jnp.minimum(distance, config.distance_cap)


def posture_term(position: jax.Array, config: FitnessConfig) -> jax.Array:
    """Number of walking-period steps in which the central block is below the minimum height.

    Args:
        position: tracked positions in metres, (batch, steps, 3); the walking period is
            the last ``config.walking_steps`` steps.
        config: fitness settings.

    Returns:
        (batch,) counts, as floats.
    """
    height = position[:, -config.walking_steps :, 2] / config.block_edge
    return jnp.sum(height < config.min_height, axis=-1).astype(position.dtype)


#: The fitness terms by name; ``FitnessConfig.scales`` weighs them.
TERMS: dict[str, Callable[[jax.Array, FitnessConfig], jax.Array]] = {
    "distance": distance_term,
    "posture": posture_term,
}


def evaluate_fitness(position: jax.Array, diverged: jax.Array, config: FitnessConfig) -> Fitness:
    """Scores a batch of simulated trajectories.

    Args:
        position: tracked positions in metres, (batch, steps, 3) with
            ``steps == config.total_steps``; entries of diverged simulations may be NaN.
        diverged: (batch,) bool, true where the simulation diverged.
        config: fitness settings.

    Returns:
        The ``Fitness``, every field (batch,); finite everywhere.
    """
    if position.shape[1] != config.total_steps:
        raise ValueError(
            f"trajectories have {position.shape[1]} steps, the fitness needs "
            f"{config.total_steps} (start-up {config.startup_steps} + walk {config.walking_steps})"
        )
    diverged = diverged | ~jnp.all(jnp.isfinite(position), axis=(1, 2))
    # NaN must not reach the terms (NaN < h is False, and norms of NaN are NaN).
    position = jnp.where(diverged[:, None, None], 0.0, position)
    terms = {name: term(position, config) for name, term in TERMS.items()}
    scales = config.scales
    total = sum(scales[name] * value for name, value in terms.items())
    worst = jnp.asarray(config.worst_fitness, total.dtype)
    return Fitness(
        total=jnp.where(diverged, worst, total),
        distance=jnp.where(diverged, config.distance_cap, terms["distance"]),
        penalty=jnp.where(diverged, 0.0, scales["posture"] * terms["posture"]),
        diverged=diverged,
    )
