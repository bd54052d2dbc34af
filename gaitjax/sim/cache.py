"""Never simulate the same gait twice: physics results kept by the exact joint targets.

Evolution re-evaluates identical gaits all the time: GP reproduction copies a tenth of
each generation, crossover of identical parents gives a parent back, converged
populations repeat themselves, and the GA re-pairs known legs.  The simulation is a
deterministic function of its joint targets, so a gait met before needs no physics:
``SimulationCache`` keys the raw results of each simulation on a 128-bit BLAKE2 digest
of its targets' bytes and simulates only the targets it has not seen, the repeats
within one batch included.  A result from the cache is the very array the physics
gave, so a run is bit for bit the same with the cache on or off, at any size (the
tests check this for every algorithm).

Only the host-side physics (the native backend) goes through it: a cached batch has
another shape than the whole batch, and MJX compiles each shape to its own program.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
from collections.abc import Callable

import numpy as np


@dataclasses.dataclass
class CacheStats:
    """What the cache saved.

    Attributes:
        simulations: simulations asked for.
        simulated: of those, the ones the physics ran (the rest came from the cache).
    """

    simulations: int = 0
    simulated: int = 0

    @property
    def hits(self) -> int:
        return self.simulations - self.simulated

    @property
    def hit_rate(self) -> float:
        """The share of simulations that came from the cache (0 before any)."""
        return self.hits / self.simulations if self.simulations else 0.0


class SimulationCache:
    """``physics`` with a memory: the results of the last ``size`` distinct targets.

    Args:
        physics: joint targets (batch, steps, joints) to raw results (batch, ...), one
            row per simulation and each row a function of its targets alone.
        size: distinct simulations kept, the least recently used dropped first; 0
            keeps none and only merges the repeats within a batch.
    """

    def __init__(self, physics: Callable[[np.ndarray], np.ndarray], size: int):
        if size < 0:
            raise ValueError(f"size must be at least 0, got {size}")
        self.physics = physics
        self.size = size
        self.stats = CacheStats()
        self._kept: collections.OrderedDict[bytes, np.ndarray] = collections.OrderedDict()

    def __len__(self) -> int:
        return len(self._kept)

    def __call__(self, targets: np.ndarray) -> np.ndarray:
        """The raw results of ``targets``, simulating only those not seen before."""
        targets = np.ascontiguousarray(targets)
        if not len(targets):
            return self.physics(targets)
        keys = [hashlib.blake2b(row.tobytes(), digest_size=16).digest() for row in targets]
        unseen: dict[bytes, int] = {}  # first row of each key the cache lacks
        for row, key in enumerate(keys):
            if key in self._kept:
                self._kept.move_to_end(key)
            else:
                unseen.setdefault(key, row)
        fresh = self.physics(targets[list(unseen.values())]) if unseen else None
        found = dict(zip(unseen, fresh, strict=True)) if unseen else {}
        example = fresh[0] if unseen else self._kept[keys[0]]
        out = np.empty((len(keys), *example.shape), example.dtype)
        for row, key in enumerate(keys):
            out[row] = found[key] if key in found else self._kept[key]
        for key, result in found.items():
            self._remember(key, result)
        self.stats.simulations += len(keys)
        self.stats.simulated += len(unseen)
        return out

    def _remember(self, key: bytes, result: np.ndarray) -> None:
        if self.size == 0:
            return
        # A copy: the physics may hand out views of one buffer that it reuses.
        self._kept[key] = np.array(result)
        while len(self._kept) > self.size:
            self._kept.popitem(last=False)
