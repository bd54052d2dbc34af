"""The run loop as a library function: ``run_experiment(config, out)`` evolves a gait
and fills a run directory (``gaitjax.runs.rundir``), resumable from its checkpoints.

Per step the loop dispatches the engine's step and reads one ``StepStats`` back,
appends a history row and calls the callback.  It checkpoints every
``run.checkpoint_seconds`` (and every ``run.checkpoint_every`` steps where set), at the
end, and when interrupted, so a resumed run ends exactly as an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import jax
import numpy as np

from gaitjax import config as cfg
from gaitjax.errors import RunError, UsageError, shell_path
from gaitjax.evolution.engine import Engine, RunState, StepStats
from gaitjax.evolution.registry import PAPER_NAMES
from gaitjax.robot.rules import evaluation_rules
from gaitjax.runs import rundir
from gaitjax.runs.checkpoint import Checkpointer, CheckpointError, finished_steps
from gaitjax.runs.genome import GENOME_FILE, save_genome
from gaitjax.runs.memory import check_fits
from gaitjax.runs.provenance import resumed_record, run_record
from gaitjax.runs.reader import RunDir
from gaitjax.sim import make_simulator, resolve_backend
from gaitjax.sim.cache import CacheStats


@dataclasses.dataclass(frozen=True)
class Progress:
    """What the callback receives after every step."""

    step: int
    total_steps: int
    phase: str
    generation: int
    total_generations: int
    simulations: int
    best: float
    elapsed_s: float


#: Called after every step; a truthy return stops the run there (checkpointed, so
#: ``resume=True`` continues it).
Callback = Callable[[Progress], bool | None]


@dataclasses.dataclass(frozen=True)
class Start:
    """What ``on_start`` receives once the run is set up, before its first step compiles.

    Attributes:
        directory: the run directory.
        backend: the physics backend the run uses (``auto`` resolved).
        steps_done: steps already done (a resumed run), else 0.
        total_steps: steps of the schedule.
        total_generations: generations of the main population in the schedule.
        planned_simulations: simulations in the schedule.
    """

    directory: Path
    backend: str
    steps_done: int
    total_steps: int
    total_generations: int
    planned_simulations: int


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What ``run_experiment`` did.

    Attributes:
        directory: the run directory.
        finished: whether the schedule ran to its end (else the callback stopped it).
        steps: steps of the schedule done, in all calls.
        result: the ``result.json`` record when finished, else None.
        cache: what the simulation cache saved in this call (``gaitjax.sim.cache``), or
            None without one (MJX, ``run.cache_simulations=0``, a finished run).
    """

    directory: Path
    finished: bool
    steps: int
    result: dict[str, Any] | None
    cache: CacheStats | None = None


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
        float(stats.median),
        int(stats.walkers),
        float(stats.walkers_mean) if int(stats.walkers) else "",  # no walker, no mean
        int(stats.diverged),
        round(elapsed, 3),
    ]


def result_record(config: cfg.Config, engine: Engine, state: RunState, wall_s: float) -> dict:
    """The ``result.json`` record of a finished run."""
    best = jax.device_get(state.best)
    final_xy = best.trajectory[-1, :2] / config.fitness.block_edge
    return {
        "algo": config.algo,
        "paper_name": PAPER_NAMES[config.algo]
        + (f" primitive ({config.fitness.task})" if config.primitive.legs else ""),
        "scale": config.scale,
        "seed": config.seed,
        "fitness": float(best.fitness),
        "distance": float(best.distance),
        "penalty": float(best.penalty),
        "extra": float(best.extra),
        # null where the best simulation diverged (all of them did): JSON has no NaN.
        "final_xy": [float(v) if np.isfinite(v) else None for v in final_xy],
        "gait": engine.builder.describe(best.gait),
        # What the gait's formulas or parameters mean: the exact gait is best_genome.npz.
        "evaluation": evaluation_rules(config),
        "simulations": int(state.simulations),
        "diverged": int(state.diverged),
        "generations": int(state.generation),
        "wall_seconds": round(wall_s, 3),
    } | ({"staging": staging_record(stats)} if (stats := engine.staging_stats(state)) else {})


def staging_record(stats) -> dict:
    """``result.json``'s account of staged evaluation over the whole run."""
    return {
        "candidates": stats.candidates,
        "simulated_whole": stats.whole,
        "control_steps": stats.control_steps,
        "unstaged_control_steps": stats.unstaged_control_steps,
        "physics_saved": round(stats.physics_saved, 6),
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


#: The best gait's files, written when a run ends.
BEST_FILES = ("best_controls.npy", "best_trajectory.npy", GENOME_FILE)


def _check_directory(out: Path, resume: bool) -> None:
    """Refuses a start in a run's directory, a resume where there is none, a non-folder,
    or a path no run can finish in (``rundir.check_path``)."""
    rundir.check_path(out)
    rundir.check_path(out / "checkpoints")
    if os.path.islink(out) and not out.exists():
        raise UsageError(
            f"{out} is a link to {os.readlink(out)}, which does not exist; make that folder "
            "or give another"
        )
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} is not a folder")
    if not resume and rundir.holds_run(out):
        raise UsageError(
            f"{out} already holds a run; pass resume=True to continue it",
            cli=f"{out} already holds a run; use --resume {shell_path(out)} to continue it",
        )
    if not resume and (foreign := rundir.foreign_entries(out)):
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise UsageError(
            f"{out.absolute()} holds other files ({shown}); a new run needs a new or empty folder"
        )
    inside = rundir.enclosing_run(out)
    if inside is not None:
        raise UsageError(f"{out} lies inside the run directory {inside}; choose another")
    if resume and not rundir.holds_run(out):
        raise UsageError(f"{out} holds no run to resume (no {rundir.CONFIG})")
    for name in (rundir.CONFIG, *rundir.RUN_FILES):
        # A run writes its files in place: through a link it would write elsewhere
        # (``best_trajectory.npy -> /etc/x``), and its directory would not replay alone.
        # ``checkpoints`` may be a link to a folder on a bigger disk: orbax writes inside.
        if name != "checkpoints" and os.path.islink(out / name):
            raise UsageError(
                f"{out / name} is a link to {os.readlink(out / name)}; a run's files must "
                "be its own: replace the link with a copy, or remove it"
            )
    for name in BEST_FILES:  # written at the end: refused now, not after the physics
        why = rundir.not_a_file(out / name) if os.path.lexists(out / name) else None
        if why is not None:
            raise UsageError(f"{out / name} is {why}, where the run writes a file; remove it")


@contextlib.contextmanager
def _claim(out: Path, resume: bool):
    """Holds the run directory's lock; tidies what killed processes left behind."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"cannot write the run directory {out}: {error.strerror}") from None
    with rundir.RunLock(out) as lock:
        # Checked again under the lock: another start may have got there first.
        _check_directory(out, resume)
        rundir.remove_temporaries(out)
        if not resume:
            aside = rundir.set_aside_orphans(out)
            if aside is not None:
                warnings.warn(
                    f"{out} held files of a run without {rundir.CONFIG} (a start that was "
                    f"cut short); moved them to {aside.name}/",
                    stacklevel=3,
                )
        yield lock


def _restart_warning(out: Path) -> None:
    """A resume without any checkpoint: refused for a finished run, else said aloud."""
    if (out / "result.json").exists():
        raise UsageError(
            f"{out} holds a finished run whose checkpoints are gone; there is nothing to "
            f"resume (its result.json stands)"
        )
    try:
        rows = len(RunDir(out).history)
    except RunError:
        rows = 0
    if rows:
        warnings.warn(
            f"{out} has no checkpoint: the run starts again from its first step "
            f"(the {rows} steps in its history.csv are redone)",
            stacklevel=4,
        )


def _set_aside_result(out: Path, done: int, steps: int) -> None:
    """Moves a ``result.json`` that a run resuming at step ``done`` holds into
    ``orphaned-<time>/``, with a warning.

    The last checkpoint is saved before ``result.json`` is written, so such a file is a
    copy dropped in, or the result of a run whose last checkpoint was damaged and set
    aside; either way the run writes its own when it ends, and a report must not take
    the run for finished before then.  Nothing is deleted.
    """
    if not os.path.lexists(out / "result.json"):
        return
    aside = rundir.unused_path(out, "orphaned")
    try:
        aside.mkdir()
        os.replace(out / "result.json", aside / "result.json")
    except OSError as error:
        raise UsageError(f"cannot move {out / 'result.json'} aside: {error.strerror}") from None
    warnings.warn(
        f"{out / 'result.json'} is no result of this run, whose checkpoints end at step "
        f"{done} of {steps}: moved to {aside}; the run writes its own when it ends",
        stacklevel=5,
    )


def _finished_result(out: Path) -> dict | None:
    """A finished run's ``result.json``; None if it has none that reads (it is rewritten)."""
    try:
        result = RunDir(out).result
    except RunError:
        return None
    if not isinstance(result, dict) or not isinstance(result.get("paper_name"), str):
        return None
    numbers = [result.get(k) for k in ("fitness", "distance", "penalty", "wall_seconds")]
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in numbers):
        return None  # edited or damaged: the final checkpoint writes it again
    if not isinstance(result.get("simulations"), int):
        return None
    return result


def _write(write: Callable, path: Path, value: Any) -> None:
    try:
        write(path, value)
    except OSError as error:
        raise UsageError(f"cannot write {path}: {error.strerror}") from None


def _refuse_other_settings(config: cfg.Config, saved: dict, out: Path, where: str) -> None:
    """Refuses to resume ``out`` with ``config`` unless it equals the ``saved`` settings.

    Args:
        where: "" for the run's ``config.json``, "checkpoint" for the config saved with
            a checkpoint (which ``config.json`` must then match: it was edited).
    """
    try:
        theirs = cfg.from_record(saved)
    except cfg.ConfigError as error:
        what = f"the config of a checkpoint in {out}" if where else f"{out / rundir.CONFIG}"
        raise UsageError(f"{what}: {error}") from None
    changed = cfg.differing_keys(cfg.as_dict(theirs), cfg.as_dict(config))
    if not changed:
        return
    keys = ", ".join(changed)
    if where:
        raise UsageError(
            f"{out / rundir.CONFIG} differs from the settings its checkpoints were made "
            f"with, in {keys}; undo the edit to resume"
        )
    problem = f"the run was made with other settings for {keys}"
    raise UsageError(
        f"resuming {out}: {problem}; resume it with the config it was made with "
        f"(gaitjax.read_run(out).config)",
        cli=f"--resume {out}: {problem}; resume it without changing them",
    )


def run_experiment(
    config: cfg.Config,
    out: Path,
    *,
    resume: bool | Literal["auto"] = False,
    callback: Callback | None = None,
    on_start: Callable[[Start], None] | None = None,
) -> RunResult:
    """Runs (or resumes) an experiment in the run directory ``out``.

    Args:
        config: the resolved config.
        out: the run directory; it must not hold a run unless ``resume``.
        resume: True continues the run in ``out`` from its latest checkpoint (a
            finished run is returned as it stands); ``"auto"`` continues it where
            ``out`` holds one and starts it where not, so a script runs again without
            redoing its run.
        callback: called with a ``Progress`` after every step; a truthy return stops
            the run after that step, checkpointed.
        on_start: called with a ``Start`` once, before the first step (which compiles).

    Returns:
        The ``RunResult``; when finished, ``result.json`` and the best gait's files are
        written.

    Raises:
        UsageError: bad model file; ``out`` already holds a run and ``resume`` is False,
            or holds none, or another run's settings, and ``resume`` is True; ``out``
            is in use by another process, or cannot be written.
        ConfigError: the settings cannot fit in this machine's memory.
        KeyboardInterrupt: interrupted; the last finished step is checkpointed first.
    """
    if not isinstance(config, cfg.Config):
        raise TypeError(
            f"config must be a gaitjax Config (gaitjax.default_config, or config.from_dict "
            f"for a dict), got {type(config).__name__}"
        )
    if not isinstance(out, str | os.PathLike):
        raise TypeError(f"out must be a path (str or pathlib.Path), got {type(out).__name__}")
    for name, function in (("callback", callback), ("on_start", on_start)):
        if function is not None and not callable(function):
            raise TypeError(f"{name} must be a function or None, got {type(function).__name__}")
    out = Path(out)
    if resume not in (True, False, "auto"):
        raise UsageError(f"resume must be True, False or 'auto', got {resume!r}")
    if resume == "auto":
        resume = rundir.holds_run(out)
    # In a multi-process run every process computes the same replicated state; process
    # 0 writes the run's files, all take part in checkpoints (orbax coordinates them).
    primary = jax.process_index() == 0
    if primary:
        _check_directory(out, resume)
    rundir.check_text(cfg.as_dict(config))
    try:
        robot = cfg.robot_of(config)
    except (FileNotFoundError, ValueError) as error:
        raise UsageError(str(error)) from None
    check_fits(config, robot)
    backend = resolve_backend(config.simulation.backend)
    record = run_record(config, robot, backend)
    try:
        simulator = make_simulator(robot, dataclasses.replace(config.simulation, backend=backend))
    except cfg.ConfigError as error:  # the ray backend: no Ray, or no cluster to join
        raise UsageError(str(error)) from None
    try:
        engine = Engine.from_config(config, simulator)
    except ValueError as error:  # an extra fitness term that cannot be used
        raise UsageError(str(error)) from None

    with contextlib.ExitStack() as claimed:
        lock = claimed.enter_context(_claim(out, resume)) if primary else None
        if resume:
            _refuse_other_settings(config, RunDir(out).record["config"], out, "")
            record = resumed_record(out / rundir.CONFIG, record)
        elif primary:
            _write(rundir.write_json, out / rundir.CONFIG, record)
        return _run(config, out, resume, callback, on_start, engine, record, lock)


def _run(
    config: cfg.Config,
    out: Path,
    resume: bool,
    callback: Callback | None,
    on_start: Callable[[Start], None] | None,
    engine: Engine,
    record: dict,
    lock: rundir.RunLock | None,
) -> RunResult:
    """The run itself, in a claimed directory whose ``config.json`` is written (fresh).

    ``lock`` is the directory's lock where this process writes the run's files (the
    primary process), else None.  Before every save it checks that the directory is
    still where the run started (``RunLock.check_in_place``): a run whose folder was
    moved stops rather than write its checkpoints and result beside the moved half.
    """
    primary = lock is not None
    folder = out / "checkpoints"
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"cannot use {out}: {folder} is not a folder")
    if resume and primary and not finished_steps(folder):
        _restart_warning(out)
    try:
        checkpointer = Checkpointer(folder, keep=config.run.keep_checkpoints)
    except CheckpointError as error:
        raise UsageError(f"cannot use {out}: {error}") from None
    stopping = False
    try:
        done = 0
        if resume and checkpointer.steps():
            done, state = checkpointer.restore(
                jax.eval_shape(lambda: engine.init(config.seed)),
                check=lambda saved: _refuse_other_settings(config, saved, out, "checkpoint"),
            )
            state = engine.place(state)
            finished = _finished_result(out) if done == engine.total_steps else None
            if finished is not None:  # its files stand as they are
                return RunResult(out, finished=True, steps=done, result=finished)
            if primary and done < engine.total_steps:
                _set_aside_result(out, done, engine.total_steps)
        else:
            state = engine.init(config.seed)
        history = None
        if primary:
            try:
                last = (
                    (float(state.best.fitness), int(state.simulations), int(state.diverged))
                    if done
                    else None
                )
                history = rundir.History(
                    out / "history.csv",
                    upto=done if done else None,
                    last=last,
                    phases=list(engine.schedule),
                )
            except OSError as error:
                raise UsageError(f"cannot write {out / 'history.csv'}: {error.strerror}") from None
            except ValueError as error:
                raise UsageError(f"cannot resume {out}: {error}") from None
        if resume and primary:
            # The resumed record (first start, resumes) once checkpoint and history agree.
            _write(rundir.write_json, out / rundir.CONFIG, record)
        elapsed0 = history.elapsed if history is not None else 0.0
        if on_start is not None and done < engine.total_steps:
            on_start(
                Start(
                    directory=out,
                    backend=record["backend"],
                    steps_done=done,
                    total_steps=engine.total_steps,
                    total_generations=engine.total_generations,
                    planned_simulations=engine.planned_simulations,
                )
            )
        start = time.perf_counter()
        schedule = _Checkpoints(config.run)

        saved = done

        def checkpoint(step: int) -> None:
            nonlocal saved
            before = saved
            if lock is not None:
                lock.check_in_place(checkpointed=before > 0)
            if history is not None:
                history.sync()
            # Marked first: an interrupt during the save must not save the step again.
            saved = step
            try:
                checkpointer.save(step, state, record["config"])
            finally:
                # A folder moved during the save: said as such, not as the save's
                # failure, and the step it left at the old path gathered to the new.
                if lock is not None:
                    lock.check_in_place(checkpointed=before > 0)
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
                            total_generations=engine.total_generations,
                            simulations=int(stats.simulations),
                            best=float(stats.best),
                            elapsed_s=elapsed,
                        )
                    )
                )
                if last or stop or schedule.due(done):
                    checkpoint(done)
                if stop and not last:
                    return RunResult(out, False, done, None, _stats(engine))
        except BaseException:
            # Keep the work done so far: the last finished step becomes the resume point,
            # if its history row is written (else the one before, from the checkpoint).
            step = int(state.step)
            if step > saved and (history is None or history.last_step == step):
                with contextlib.suppress(UsageError):  # moved: nowhere to save it
                    checkpoint(step)
            raise
        finally:
            if history is not None:
                history.close()
    except BaseException:
        stopping = True
        raise
    finally:
        try:
            checkpointer.close()
        except (OSError, ValueError):
            # A background save that fails as the run stops anyway (its folder moved,
            # the disk full: orbax says so as OSError or ValueError) must not hide why it
            # stopped; the resume point is earlier.
            if not stopping:
                raise
    wall = elapsed0 + time.perf_counter() - start
    result = result_record(config, engine, state, wall)
    if primary:
        lock.check_in_place()
        best = jax.device_get(state.best)
        controls, trajectory, genome = BEST_FILES
        _write(rundir.write_npy, out / controls, best.controls)
        _write(rundir.write_npy, out / trajectory, best.trajectory)
        _write(save_genome, out / genome, best.gait)
        _write(rundir.write_json, out / "result.json", result)
    return RunResult(out, True, done, result, _stats(engine))


def _stats(engine: Engine) -> CacheStats | None:
    return None if engine.cache is None else dataclasses.replace(engine.cache.stats)
