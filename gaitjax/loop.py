"""The run loop as a library function: ``run_experiment(config, out)`` evolves a gait
and fills a run directory (``gaitjax.rundir``), resumable from its checkpoints.

Per step the loop dispatches the engine's step and reads one ``StepStats`` back,
appends a history row and calls the callback.  It checkpoints every
``run.checkpoint_seconds`` (and every ``run.checkpoint_every`` steps where set), at the
end, and when interrupted, so a resumed run ends exactly as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax

from gaitjax import config as cfg
from gaitjax import rundir
from gaitjax.checkpoint import Checkpointer
from gaitjax.engine import Engine, RunState, StepStats
from gaitjax.errors import UsageError
from gaitjax.genome import GENOME_FILE, save_genome
from gaitjax.grid import PAPER_NAMES
from gaitjax.provenance import resumed_record, run_record
from gaitjax.robot import load_robot
from gaitjax.sim import make_simulator, resolve_backend


@dataclasses.dataclass(frozen=True)
class Progress:
    """What the callback receives after every step."""

    step: int
    total_steps: int
    phase: str
    generation: int
    simulations: int
    best: float
    elapsed_s: float


#: Called after every step; a truthy return stops the run there (checkpointed, so
#: ``resume=True`` continues it).
Callback = Callable[[Progress], bool | None]


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What ``run_experiment`` did.

    Attributes:
        directory: the run directory.
        finished: whether the schedule ran to its end (else the callback stopped it).
        steps: steps of the schedule done, in all calls.
        result: the ``result.json`` record when finished, else None.
    """

    directory: Path
    finished: bool
    steps: int
    result: dict[str, Any] | None


def history_row(stats: StepStats, phase: str, elapsed: float) -> list:
    """A ``history.csv`` row from one step's stats, read back from the device."""
    return [
        int(stats.step),
        phase,
        int(stats.generation),
        int(stats.simulations),
        float(stats.best),
        float(stats.batch_best),
        float(stats.mean),
        int(stats.diverged),
        round(elapsed, 3),
    ]


def result_record(config: cfg.Config, engine: Engine, state: RunState, wall_s: float) -> dict:
    """The ``result.json`` record of a finished run."""
    best = jax.device_get(state.best)
    final_xy = best.trajectory[-1, :2] / config.fitness.block_edge
    return {
        "algo": config.algo,
        "paper_name": PAPER_NAMES[config.algo],
        "scale": config.scale,
        "seed": config.seed,
        "fitness": float(best.fitness),
        "distance": float(best.distance),
        "penalty": float(best.penalty),
        "final_xy": [float(v) for v in final_xy],
        "gait": engine.builder.describe(best.gait),
        "simulations": int(state.simulations),
        "diverged": int(state.diverged),
        "generations": int(state.generation),
        "wall_seconds": round(wall_s, 3),
    }


class _Checkpoints:
    """When to checkpoint: every ``seconds`` of wall time, every ``every`` steps (0: off)."""

    def __init__(self, run: cfg.RunConfig):
        self.seconds, self.every = run.checkpoint_seconds, run.checkpoint_every
        self.last = time.monotonic()

    def due(self, step: int) -> bool:
        by_steps = self.every > 0 and step % self.every == 0
        return by_steps or time.monotonic() - self.last >= self.seconds

    def saved(self) -> None:
        self.last = time.monotonic()


def run_experiment(
    config: cfg.Config,
    out: Path,
    *,
    resume: bool = False,
    callback: Callback | None = None,
) -> RunResult:
    """Runs (or resumes) an experiment in the run directory ``out``.

    Args:
        config: the resolved config.
        out: the run directory; it must not hold a run unless ``resume``.
        resume: continue from the latest checkpoint in ``out``.
        callback: called with a ``Progress`` after every step; a truthy return stops
            the run after that step, checkpointed.

    Returns:
        The ``RunResult``; when finished, ``result.json`` and the best gait's files are
        written.

    Raises:
        UsageError: bad model file, or ``out`` already holds a run and ``resume`` is False.
        KeyboardInterrupt: interrupted; the last finished step is checkpointed first.
    """
    out = Path(out)
    # In a multi-process run every process computes the same replicated state; process
    # 0 writes the run's files, all take part in checkpoints (orbax coordinates them).
    primary = jax.process_index() == 0
    if primary and not resume and rundir.holds_run(out):
        raise UsageError(f"{out} already holds a run; use --resume {out} to continue it")
    try:
        robot = load_robot(config.simulation.model_file, config.fitness.control_hz)
    except (FileNotFoundError, ValueError) as error:
        raise UsageError(str(error)) from None
    backend = resolve_backend(config.simulation.backend)
    record = run_record(config, robot, backend)
    if resume and (out / "config.json").is_file():
        record = resumed_record(out / "config.json", record)
    simulator = make_simulator(robot, dataclasses.replace(config.simulation, backend=backend))
    engine = Engine.from_config(config, simulator)

    try:
        out.mkdir(parents=True, exist_ok=True)
        # config.json first: a directory with it can always be resumed.
        if primary:
            rundir.write_json(out / "config.json", record)
    except OSError as error:
        raise UsageError(f"cannot write the run directory {out}: {error}") from None
    checkpointer = Checkpointer(out / "checkpoints", keep=config.run.keep_checkpoints)
    try:
        state = engine.init(config.seed)
        done = 0
        if resume and checkpointer.steps():
            done, state = checkpointer.restore(jax.eval_shape(lambda: engine.init(config.seed)))
            state = engine.place(state)
        history = None
        if primary:
            try:
                history = rundir.History(out / "history.csv", upto=done if done else None)
            except (OSError, ValueError) as error:
                raise UsageError(f"cannot resume {out}: {error}") from None
        elapsed0 = history.elapsed if history is not None else 0.0
        start = time.perf_counter()
        schedule = _Checkpoints(config.run)

        saved = done

        def checkpoint(step: int) -> None:
            nonlocal saved
            if history is not None:
                history.sync()
            # Marked first: an interrupt during the save must not save the step again.
            saved = step
            checkpointer.save(step, state, record["config"])
            schedule.saved()

        try:
            while done < engine.total_steps:
                phase = engine.schedule[done]
                state, stats = engine.step(state, phase)
                stats = jax.device_get(stats)  # the step's one read-back
                elapsed = elapsed0 + time.perf_counter() - start
                if history is not None:
                    history.append(history_row(stats, phase, elapsed))
                done = int(stats.step)
                last = done == engine.total_steps
                stop = callback is not None and bool(
                    callback(
                        Progress(
                            step=done,
                            total_steps=engine.total_steps,
                            phase=phase,
                            generation=int(stats.generation),
                            simulations=int(stats.simulations),
                            best=float(stats.best),
                            elapsed_s=elapsed,
                        )
                    )
                )
                if last or stop or schedule.due(done):
                    checkpoint(done)
                if stop and not last:
                    return RunResult(out, finished=False, steps=done, result=None)
        except BaseException:
            # Keep the work done so far: the last finished step becomes the resume point,
            # if its history row is written (else the one before, from the checkpoint).
            step = int(state.step)
            if step > saved and (history is None or history.last_step == step):
                checkpoint(step)
            raise
        finally:
            if history is not None:
                history.close()
    finally:
        checkpointer.close()
    wall = elapsed0 + time.perf_counter() - start
    result = result_record(config, engine, state, wall)
    if primary:
        best = jax.device_get(state.best)
        rundir.write_npy(out / "best_controls.npy", best.controls)
        rundir.write_npy(out / "best_trajectory.npy", best.trajectory)
        save_genome(out / GENOME_FILE, best.gait)
        rundir.write_json(out / "result.json", result)
    return RunResult(out, finished=True, steps=done, result=result)
