"""What every algorithm is made of: phases with ask/tell, and the schedule that runs them.

An algorithm (the ``Algorithm`` protocol) runs as a schedule of phases.  A phase asks
for a batch of complete gaits to simulate and is told their fitness (the ask/tell
pattern of evosax)::

    batch = phase.ask(key, state, params, generation)      # variation
    ...assembly (gaitjax.robot.gait.GaitBuilder), physics...
    state = phase.tell(state, batch, fitness, generation)  # bookkeeping

All of it is pure; the engine (``gaitjax.evolution.engine``) decides where to jit: it fuses a
step into one jitted function on MJX and splits it around the physics on the native
backend.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import jax

from gaitjax.evolution import coordination as co
from gaitjax.robot.fitness import Fitness


class Batch(NamedTuple):
    """What a phase asks to be simulated.

    Attributes:
        gaits: complete gaits, leading axis (batch,): ``gaitjax.robot.gait.DecomposedGait``
            or genomes of a joint function per joint of the robot.
        pending: whatever ``tell`` needs besides the fitness (a pytree).
    """

    gaits: Any
    pending: Any


@dataclasses.dataclass(frozen=True)
class Phase:
    """One kind of step of an algorithm.

    Attributes:
        name: shown in the history.
        batch: simulations per step (static).
        ask: ``(key, state, params, generation) -> Batch``.
        tell: ``(state, batch, fitness, generation) -> state``.
        counts_generation: whether the phase makes a new generation of the main population.
    """

    name: str
    batch: int
    ask: Callable[[jax.Array, Any, Any, jax.Array], Batch]
    tell: Callable[[Any, Batch, Fitness, jax.Array], Any]
    counts_generation: bool = True


class Params(NamedTuple):
    """Traced variation parameters: changing them recompiles nothing."""

    family: Any
    coordination: co.CoordinationRates


class Algorithm(Protocol):
    """A decomposition of the gait problem over a representation family.

    ``init`` makes the state pytree, ``schedule`` names the phase of every step, and
    each of ``phases`` asks and tells (see the module docstring).  ``main_fitness``
    is the fitness of the main population, for tests and reports.
    """

    @property
    def phases(self) -> dict[str, Phase]: ...

    def params(self) -> Params: ...

    def init(self, key: jax.Array) -> Any: ...

    def schedule(self) -> list[str]: ...

    def main_fitness(self, state: Any) -> jax.Array: ...
