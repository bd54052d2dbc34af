"""The Python API's own functions: score one gait, read one run directory.

Everything else a user needs is a function of its own module, exported by
``gaitjax/__init__.py``: ``load_robot``, ``make_simulator``, ``default_config`` and
``override``, ``run_experiment``, ``make_algorithm``.
"""

from __future__ import annotations

import dataclasses
import numbers
from pathlib import Path
from typing import Any

import numpy as np

from gaitjax import config as cfg
from gaitjax.algorithms import make_algorithm, make_builder
from gaitjax.evolution.engine import gait_template
from gaitjax.robot.fitness import check_extra_terms, score_rollout
from gaitjax.runs import memory
from gaitjax.runs.genome import controls_of
from gaitjax.runs.reader import RunDir
from gaitjax.sim import Simulator, make_simulator


@dataclasses.dataclass(frozen=True)
class Score:
    """One gait's simulation, scored as a run scores it.

    Attributes:
        fitness: the fitness, minimised (distance + penalty + extra).
        distance: distance of the final position from the target, block edges.
        penalty: the posture penalty.
        extra: the weighted extra terms (``FitnessConfig.extra_terms``), 0 without.
        diverged: whether the simulation diverged (its fitness is then the worst).
        controls: the joint targets simulated, (steps, 12) radians.
        trajectory: the tracked site's position per control step, (steps, 3) metres.
    """

    fitness: float
    distance: float
    penalty: float
    extra: float
    diverged: bool
    controls: np.ndarray
    trajectory: np.ndarray


def _check_simulator(simulator: Simulator, config: cfg.Config) -> None:
    """A simulator given to ``evaluate_gait`` must simulate what ``config`` says: its
    robot (spec, terrain, control rate) and its divergence limit.  Another would score
    the gait silently as another run would."""
    from gaitjax.robot.model import model_sha256

    robot, spec = simulator.robot, cfg.robot_spec(config)
    given = getattr(simulator, "max_speed", config.simulation.max_speed)
    differ = [
        name
        for name, same in (
            ("simulation.robot", robot.spec.sha256 == spec.sha256),
            (
                "simulation.model_file",
                model_sha256(robot.model_file) == model_sha256(cfg.robot_of(config).model_file),
            ),
            ("simulation.terrain", robot.terrain == config.simulation.terrain),
            ("fitness.control_hz", abs(robot.control_dt * config.fitness.control_hz - 1) < 1e-9),
            ("simulation.max_speed", given == config.simulation.max_speed),
        )
        if not same
    ]
    if differ:
        raise ValueError(
            f"simulator was made for other settings than config's ({', '.join(differ)}); "
            "make it with gaitjax.make_simulator(gaitjax.config.robot_of(config), "
            "config.simulation)"
        )


def evaluate_gait(
    gait: Any,
    config: cfg.Config | None = None,
    simulator: Simulator | None = None,
    *,
    batch: int | None = None,
) -> Score:
    """Simulates one gait and scores it, bit for bit as a run of ``config`` would.

    Args:
        gait: a gait pytree of ``config``'s algorithm, or its readable form as
            ``result.json`` holds it: ``{"joints": [12 formulas or sine parameter
            dicts]}``, or ``{"leg": [3 ...], "coordination": {"direction": [4 bits],
            "phase": [4 numbers in [0, 1]]}}``.  A formula is text such as
            ``"sin(t * pi) * 0.5"``; a sine joint is ``{"amplitude", "centre",
            "frequency", "phase"}``.  ``result.json`` writes every number as the
            shortest decimal that reads back as the same float32, so its readable gait
            scores exactly as the genome (``read_run(dir).gait``); runs made before
            that wrote 6 decimals, which score near, not at, the run's fitness.
        config: the settings (algorithm family, time base, fitness, model); default
            ``default_config()``.  A sine gait needs a sine algorithm's config.
        simulator: the physics to use; default the config's backend on its model,
            with one thread.
        batch: the size of the run's batch that simulated the gait (default: its first
            batch's).  The gait is scored repeated to that many rows, and on MJX also
            simulated so, since MJX's arithmetic depends on its chunk's size
            (``gaitjax.sim.sharding``): then the score is the run's bit for bit.

    Returns:
        The ``Score``.

    Raises:
        ValueError: the gait is not of the config's algorithm or not readable, or an
            extra fitness term cannot be used.
    """
    import jax
    import jax.numpy as jnp

    config = cfg.default_config() if config is None else config
    if not isinstance(config, cfg.Config):
        raise ValueError(f"config must be a gaitjax Config, got {type(config).__name__}")
    if simulator is not None and not all(
        hasattr(simulator, a) for a in ("pure", "physics", "decode", "robot")
    ):
        raise ValueError(
            f"simulator must be a gaitjax Simulator (gaitjax.make_simulator), got "
            f"{type(simulator).__name__}"
        )
    if simulator is not None:
        _check_simulator(simulator, config)
    check_extra_terms(config.fitness)
    builder = make_builder(config)
    algorithm = make_algorithm(config)
    if isinstance(gait, dict):
        gait = builder.from_description(gait)
    _check_gait(gait, gait_template(algorithm), config.algo)
    controls = controls_of(builder, gait)
    # A batch of one compiles to another program than a run's batches, whose distance
    # can differ in the last bit (see CHANGELOG.md), while a batch of two or more scores
    # as the run did.  So the one simulation is scored repeated to the size of a run's
    # batch, decoded and scored in one jitted function as in the run's step.
    own = simulator is None
    robot = cfg.robot_of(config) if own else simulator.robot
    first = algorithm.phases[algorithm.schedule()[0]].batch
    batch = first if batch is None else batch
    if isinstance(batch, bool) or not isinstance(batch, numbers.Integral) or batch < 1:
        raise ValueError(f"batch must be a whole number of at least 1, got {batch!r}")
    # The gait is repeated to the batch's rows: more than the machine holds would end in
    # an allocation failure deep in XLA.
    need, available = memory.batch_bytes(config, robot, batch), memory.physical_memory()
    if available is not None and need > available:
        raise ValueError(
            f"batch={batch:,} needs at least {need / 2**30:,.1f} GiB of memory and this "
            f"machine has {available / 2**30:,.1f} GiB; give a smaller batch (this "
            f"config's runs simulate their first step in batches of {first:,})"
        )
    if own:
        simulator = make_simulator(robot, dataclasses.replace(config.simulation, nthread=1))
    try:
        if simulator.pure:  # MJX: simulated in the run's chunks, as the run did
            raw = jax.jit(simulator.physics)(jnp.repeat(controls[None], batch, axis=0))
        else:  # native physics is the same whatever the batch around a simulation
            raw = jax.tree.map(
                lambda x: jnp.repeat(x, batch, axis=0), simulator.physics(controls[None])
            )
    finally:
        if own and hasattr(simulator, "close"):
            simulator.close()

    @jax.jit
    def score(raw):
        rollout = simulator.decode(raw)
        return rollout, score_rollout(rollout, config.fitness)

    rollout, fitness = score(raw)
    return Score(
        fitness=float(fitness.total[0]),
        distance=float(fitness.distance[0]),
        penalty=float(fitness.penalty[0]),
        extra=float(fitness.extra[0]),
        diverged=bool(fitness.diverged[0]),
        controls=controls,
        trajectory=np.asarray(rollout.position[0]),
    )


def _check_gait(gait: Any, template: Any, algo: str) -> None:
    """Refuses a gait that is not of ``algo``'s structure, shapes and dtypes, or not finite."""
    import jax

    try:
        leaves = jax.tree.leaves(jax.tree.map(lambda _, x: np.asarray(x), template, gait))
    except (ValueError, TypeError):
        raise ValueError(f"the gait is not a gait of {algo} (another structure)") from None
    for got, want in zip(leaves, jax.tree.leaves(template), strict=True):
        if got.shape != want.shape or got.dtype != want.dtype:
            raise ValueError(
                f"the gait is not a gait of {algo}: {got.dtype}{list(got.shape)} where it "
                f"needs {want.dtype}{list(want.shape)}"
            )
        if got.dtype.kind == "f" and not np.all(np.isfinite(got)):
            raise ValueError("the gait holds non-finite numbers")


def read_run(path: str | Path) -> RunDir:
    """Reads a run directory (finished or not) made by ``gaitjax run``.

    Returns:
        The ``RunDir``, every file it holds read: ``config``, ``record`` (``config.json``
        as a whole), ``history`` (one dict of text per step), ``result`` (None until the
        run finishes), ``gait`` (the best gait at full precision), ``controls`` and
        ``trajectory`` (the best gait's joint targets and tracked positions, metres),
        each None where the run has not written it yet.

    Raises:
        RunError: ``path`` holds no run, or a file of it is unreadable (a ``ValueError``).
    """
    return RunDir(path).read_all()
