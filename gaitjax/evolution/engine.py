"""The evolution engine: runs any algorithm's schedule on any simulator.

Per step of the schedule, one phase of the algorithm: ask for a batch of gaits,
assemble their joint targets, simulate, score, tell.  On a simulator with pure JAX
physics (MJX, or the stand-in) the whole step is one jitted function.  On the native
backend the physics runs in MuJoCo's threads between two jitted halves: ask and
assembly before; decoding, fitness and bookkeeping after.  Either way the Python
loop per step only dispatches, and reads one small ``StepStats`` back.

The whole evolution state is one pytree (``RunState``), so a checkpoint of it resumes
a run exactly.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaitjax.algorithms import Algorithm, Phase, make_algorithm, make_builder
from gaitjax.config import Config
from gaitjax.evolution.pytree import select_tree, take
from gaitjax.robot import staging
from gaitjax.robot.fitness import Fitness, FitnessConfig, check_extra_terms, score_rollout
from gaitjax.robot.gait import GaitBuilder
from gaitjax.sim.cache import SimulationCache
from gaitjax.sim.common import Simulator
from gaitjax.sim.sharding import replicated

#: Coordinates of the tracked position (x, y, z).
POSITION_DIMS = 3


class Best(NamedTuple):
    """The best gait found so far and its one simulation.

    Attributes:
        gait: one complete gait (no batch axis).
        fitness, distance, penalty, extra: its fitness and its parts (scalars): the
            paper's two and the extra terms (``FitnessConfig.extra_terms``).
        controls: (steps, joints) the joint targets it was simulated with.
        trajectory: (steps, 3) the tracked position, metres.
    """

    gait: Any
    fitness: jax.Array
    distance: jax.Array
    penalty: jax.Array
    extra: jax.Array
    controls: jax.Array
    trajectory: jax.Array


class Staged(NamedTuple):
    """Staged evaluation's counts so far (``gaitjax.robot.staging``), int32 scalars.

    Attributes:
        candidates: candidates simulated short.
        whole: of those, simulated whole.
    """

    candidates: jax.Array
    whole: jax.Array


class RunState(NamedTuple):
    """Everything a run needs to go on: one pytree, checkpointed whole.

    Attributes:
        key: uint32[2] PRNG key.
        step: phases of the schedule done.
        generation: generations of the main population done.
        simulations: simulations run so far.
        diverged: simulations that diverged so far.
        staged: staged evaluation's counts so far (zeros without it).
        best: the best gait so far.
        algo: the algorithm's own state (populations, links, fitness).
    """

    key: jax.Array
    step: jax.Array
    generation: jax.Array
    simulations: jax.Array
    diverged: jax.Array
    staged: Staged
    best: Best
    algo: Any


class StepStats(NamedTuple):
    """What one step did, and the counters after it: the one read-back per step (scalars).

    Attributes:
        step, generation, simulations: ``RunState``'s counters after the step.
        best: best fitness so far.
        batch_best, mean, median: best, mean and median fitness of the step's batch.
        diverged: simulations of the step's batch that diverged.
        walkers: simulations of the step's batch that kept their posture (no penalty)
            and did not diverge.
        walkers_mean: their mean fitness, NaN where there were none.  The batch mean
            is mostly the penalty of the crawlers; this one shows how the walkers do.
    """

    step: jax.Array
    generation: jax.Array
    simulations: jax.Array
    best: jax.Array
    batch_best: jax.Array
    mean: jax.Array
    median: jax.Array
    diverged: jax.Array
    walkers: jax.Array
    walkers_mean: jax.Array


def gait_template(algorithm: Algorithm) -> Any:
    """The structure of one complete gait of ``algorithm`` (``jax.ShapeDtypeStruct`` leaves)."""
    first = algorithm.phases[algorithm.schedule()[0]]

    def one_gait():
        key = jax.random.PRNGKey(0)
        batch = first.ask(key, algorithm.init(key), algorithm.params(), jnp.int32(0))
        return take(batch.gaits, 0)

    return jax.eval_shape(one_gait)


def update_best(best: Best, gaits: Any, fitness: Fitness, targets, position) -> Best:
    """Keeps the better of ``best`` and the best of a simulated batch."""
    i = jnp.argmin(fitness.total)
    candidate = Best(
        gait=take(gaits, i),
        fitness=fitness.total[i],
        distance=fitness.distance[i],
        penalty=fitness.penalty[i],
        extra=fitness.extra[i],
        controls=targets[i].astype(jnp.float32),
        # A diverged simulation is only ever the best when all diverged; keep no NaN.
        trajectory=jnp.nan_to_num(position[i].astype(jnp.float32)),
    )
    return select_tree(candidate.fitness < best.fitness, candidate, best)


@dataclasses.dataclass(frozen=True)
class StagingStats:
    """What staged evaluation simulated in the run (``gaitjax.robot.staging``), on the host.

    Attributes:
        candidates: candidates simulated short.
        whole: of those, simulated whole.
        control_steps: control steps simulated, short runs and whole ones.
        unstaged_control_steps: what simulating every candidate whole would have cost.
    """

    candidates: int
    whole: int
    control_steps: int
    unstaged_control_steps: int

    @classmethod
    def of(cls, staged: Staged, short_steps: int, steps: int) -> StagingStats:
        """The account of a state's counts, whose runs were ``short_steps`` and ``steps``
        control steps long (Python ints: no int32 overflow)."""
        candidates, whole = int(staged.candidates), int(staged.whole)
        return cls(candidates, whole, candidates * short_steps + whole * steps, candidates * steps)

    @property
    def physics_saved(self) -> float:
        """The share of control steps not simulated."""
        return 1 - self.control_steps / max(self.unstaged_control_steps, 1)


def _host(x: jax.Array) -> np.ndarray:
    """A replicated array on the host: this process's copy where others hold it too."""
    return np.asarray(x if x.is_fully_addressable else x.addressable_data(0))


class Engine:
    """Runs ``algorithm``'s schedule on ``simulator``.

    Args:
        algorithm: what evolves (``gaitjax.algorithms.make_algorithm``).
        builder: how its gaits become joint targets (``gaitjax.algorithms.make_builder``).
        simulator: the physics; with pure ``physics`` each step is one jitted function.
        fitness: how a simulation is scored.
        cache_simulations: distinct gaits whose simulation host-side physics keeps
            (``gaitjax.sim.cache``); 0 for no cache.  Results are the same either way.

    Raises:
        ValueError: an extra fitness term cannot be used (``check_extra_terms``).
    """

    def __init__(
        self,
        algorithm: Algorithm,
        builder: GaitBuilder,
        simulator: Simulator,
        fitness: FitnessConfig,
        cache_simulations: int = 0,
    ):
        check_extra_terms(fitness)  # a user's term fails here, not in the first step
        # Whether a simulation's bits are its own, whatever batch it is in (not MJX's).
        batch_free = getattr(simulator, "batch_free", True)
        if fitness.staged_seconds and (simulator.pure or not batch_free):
            raise ValueError(
                "fitness.staged_seconds: staged evaluation needs host-side physics (the "
                f"native or ray backend), not {simulator.name}, which simulates whole batches"
            )
        self.algorithm = algorithm
        self.builder = builder
        self.simulator = simulator
        self.fitness = fitness
        self.params = algorithm.params()
        #: the host-side physics, through the simulation cache where there is one.
        self.cache = (
            SimulationCache(simulator.physics, cache_simulations)
            if cache_simulations and not simulator.pure and batch_free
            else None
        )
        #: staged evaluation (``gaitjax.robot.staging``), and its jitted judge of short runs;
        #: what it simulated is counted in the state (``RunState.staged``).
        self.staged = bool(fitness.staged_seconds)
        self._judge = jax.jit(self._short_run) if self.staged else None
        self.schedule: list[str] = algorithm.schedule()
        # With several devices the simulator splits the physics over them; the state
        # stays whole on every device (see gaitjax.sim.sharding).
        mesh = simulator.mesh
        self._replicated = replicated(mesh) if mesh is not None and mesh.devices.size > 1 else None
        # Each phase's jitted step: one function, or the (ask, tell) pair around host physics.
        self.steps: dict[str, Any] = {}
        for name, phase in algorithm.phases.items():
            if simulator.pure:
                self.steps[name] = jax.jit(
                    functools.partial(self._fused_step, phase), out_shardings=self._replicated
                )
            else:
                self.steps[name] = (
                    jax.jit(functools.partial(self._ask, phase)),
                    jax.jit(functools.partial(self._tell, phase)),
                )

    @classmethod
    def from_config(cls, config: Config, simulator: Simulator) -> Engine:
        """The engine of ``config``'s algorithm, gaits and fitness on ``simulator``."""
        return cls(
            make_algorithm(config),
            make_builder(config),
            simulator,
            config.fitness,
            config.run.cache_simulations,
        )

    @property
    def total_steps(self) -> int:
        return len(self.schedule)

    @property
    def total_generations(self) -> int:
        """Generations of the main population over the whole schedule."""
        return sum(int(self.algorithm.phases[p].counts_generation) for p in self.schedule)

    @property
    def planned_simulations(self) -> int:
        """Simulations over the whole schedule."""
        return sum(self.algorithm.phases[p].batch for p in self.schedule)

    def init(self, seed: int) -> RunState:
        """The state before the first step: random populations, nothing simulated."""
        key, init_key = jax.random.split(jax.random.PRNGKey(seed))
        algo = self.algorithm.init(init_key)
        # The best gait starts as a placeholder of the right structure, worse than all.
        gait = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), gait_template(self.algorithm))
        steps = self.builder.steps
        best = Best(
            gait=gait,
            fitness=jnp.float32(jnp.inf),
            distance=jnp.float32(jnp.inf),
            penalty=jnp.float32(0),
            extra=jnp.float32(0),
            controls=jnp.zeros((steps, self.builder.layout.joints), jnp.float32),
            trajectory=jnp.zeros((steps, POSITION_DIMS), jnp.float32),
        )
        zero = jnp.int32(0)
        return self.place(RunState(key, zero, zero, zero, zero, Staged(zero, zero), best, algo))

    def staging_stats(self, state: RunState) -> StagingStats | None:
        """Staged evaluation's account of a run so far; None where it is off."""
        if not self.staged:
            return None
        short = staging.short_steps(self.fitness)
        return StagingStats.of(jax.device_get(state.staged), short, self.builder.steps)

    def place(self, state: RunState) -> RunState:
        """Puts a state (fresh or restored) where the steps expect it."""
        if self._replicated is None:
            return state
        return jax.device_put(state, self._replicated)

    def step(self, state: RunState, phase: str) -> tuple[RunState, StepStats]:
        """Runs one step of the schedule, of phase ``phase`` (``schedule[state.step]``).

        The caller names the phase, so that running a schedule reads nothing back from
        the device but the returned ``StepStats``.
        """
        if self.simulator.pure:
            return self.steps[phase](state, self.params)
        ask, tell = self.steps[phase]
        key, batch, targets = ask(state, self.params)
        physics = self.simulator.physics if self.cache is None else self.cache
        if not self.staged:
            return tell(state, key, batch, targets, physics(_host(targets)))
        return tell(state, key, batch, targets, *self._staged_physics(physics, targets))

    def _short_run(self, raw) -> staging.ShortRun:
        rollout = self.simulator.decode(raw)
        return staging.short_run(rollout.position, rollout.diverged, self.fitness, rollout.ground)

    def _staged_physics(self, physics, targets) -> tuple[np.ndarray, staging.ShortRun]:
        """Short simulations of a batch, then whole ones of those that stood: the whole
        runs' raw rows (zeros for the culled) and the short runs' verdicts."""
        targets = np.asarray(targets)
        short_steps = staging.short_steps(self.fitness)
        short = self._judge(physics(targets[:, :short_steps]))
        stood = np.asarray(short.stood)
        whole = physics(targets[stood])
        raw = np.zeros((targets.shape[0], *whole.shape[1:]), whole.dtype)
        raw[stood] = whole
        return raw, short

    # -- the halves of a step ----------------------------------------------------

    def _ask(self, phase: Phase, state: RunState, params: Any):
        key, ask_key = jax.random.split(state.key)
        batch = phase.ask(ask_key, state.algo, params, state.generation)
        return key, batch, self.builder.targets(batch.gaits)

    def _tell(self, phase: Phase, state: RunState, key, batch, targets, raw: Any, short=None):
        rollout = self.simulator.decode(raw)
        fitness = score_rollout(rollout, self.fitness)
        simulated = fitness
        if short is not None:  # staged: the culled score from their short runs
            fitness = staging.merge(
                fitness, staging.culled_fitness(short, self.fitness), short.stood
            )
            # The run's best is a gait simulated whole, which replays to its fitness.
            simulated = fitness._replace(total=jnp.where(short.stood, fitness.total, jnp.inf))
        algo = phase.tell(state.algo, batch, fitness, state.generation)
        best = update_best(state.best, batch.gaits, simulated, targets, rollout.position)
        diverged = jnp.sum(fitness.diverged).astype(jnp.int32)
        walking = ~fitness.diverged & (fitness.penalty == 0)
        walkers = jnp.sum(walking).astype(jnp.int32)
        new_state = RunState(
            key=key,
            step=state.step + 1,
            generation=state.generation + int(phase.counts_generation),
            simulations=state.simulations + phase.batch,
            diverged=state.diverged + diverged,
            staged=state.staged
            if short is None
            else Staged(
                state.staged.candidates + phase.batch,
                state.staged.whole + jnp.sum(short.stood).astype(jnp.int32),
            ),
            best=best,
            algo=algo,
        )
        stats = StepStats(
            step=new_state.step,
            generation=new_state.generation,
            simulations=new_state.simulations,
            best=best.fitness,
            batch_best=jnp.min(fitness.total),
            mean=jnp.mean(fitness.total),
            median=jnp.median(fitness.total),
            diverged=diverged,
            walkers=walkers,
            walkers_mean=jnp.sum(jnp.where(walking, fitness.total, 0.0)) / walkers,
        )
        return new_state, stats

    def _fused_step(self, phase: Phase, state: RunState, params: Any):
        key, batch, targets = self._ask(phase, state, params)
        raw = self.simulator.physics(targets)
        return self._tell(phase, state, key, batch, targets, raw)
