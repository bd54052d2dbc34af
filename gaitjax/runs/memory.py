"""The memory a run needs, estimated from its settings before anything is allocated.

A population or a walk too large for the machine would otherwise end in an XLA abort
or a failed allocation of many gigabytes, after the run directory is written.  The
estimate counts the arrays whose size grows with the settings, a lower bound of what
the run holds at once: one step's batch of joint targets and sensor records on the
host and the device, the native backend's rollout buffers, the tournaments and the
populations.  A run that needs more than the machine's physical memory is refused,
with the figure.
"""

from __future__ import annotations

import os

from gaitjax import config as cfg
from gaitjax.robot.model import Robot

#: Bytes of a float32 and a float64 (the native backend simulates in float64).
F32, F64 = 4, 8


def simulations_per_step(config: cfg.Config) -> int:
    """The largest batch of simulations a step of the schedule asks for."""
    e = config.evolution
    if config.decomposition == "coevolution":
        return max(e.population, e.coordination_children * e.coordination_candidates)
    return e.population


def batch_bytes(config: cfg.Config, robot: Robot, batch: int) -> int:
    """A lower bound on the bytes of ``batch`` simulations' joint targets and records.

    Args:
        config: the run's config (its walk's control steps).
        robot: its robot (the sensor record's width).
        batch: simulations at once.

    Returns:
        The estimate in bytes.
    """
    steps = config.fitness.total_steps
    width = robot.model.nsensordata
    targets = batch * steps * robot.model.nu * (2 * F32 + F64)  # leg outputs, targets, host copy
    records = batch * steps * (width * F64 + 3 * F32)  # sensor rows, tracked positions
    return targets + records


def estimate_bytes(config: cfg.Config, robot: Robot) -> int:
    """A lower bound on the bytes a run holds at once.

    Args:
        config: the run's config.
        robot: its robot (sensor record width and physics substeps).

    Returns:
        The estimate in bytes.
    """
    return sum(memory_parts(config, robot).values())


def memory_parts(config: cfg.Config, robot: Robot) -> dict[str, int]:
    """``estimate_bytes`` by its parts: the settings that would shrink each, to bytes."""
    batch = simulations_per_step(config)
    steps = config.fitness.total_steps
    width = robot.model.nsensordata
    chunk = min(config.simulation.chunk or batch, batch)
    joints = robot.model.nu
    rollout = chunk * steps * robot.substeps * (joints + width) * F64  # per rollout call
    e = config.evolution
    layout = robot.spec.layout
    trees = joints if config.decomposition == "none" else layout.leg_joints
    # Parents, children and the breeding temporaries of every program: opcode and value.
    population = 3 * e.population * trees * config.gp.max_len * (4 + F32)
    # A tournament draws (n, size) contestants and gathers their fitness: measured 16
    # bytes per contestant (issue 14's attack: 38.4 GB for 8 x 300,000,000).
    tournaments = 16 * e.population * e.tournament_size
    if config.decomposition == "coevolution":
        # Direction and phase per leg, parents and children; the GA's own tournaments.
        population += 2 * e.coordination_population * layout.legs * (4 + F32)
        tournaments += 16 * e.coordination_population * config.coordination.tournament_size
    # One MjData (its arena and buffers) per MuJoCo thread of the native backend.
    threads = config.simulation.nthread or os.cpu_count() or 1
    datas = threads * (robot.model.narena + robot.model.nbuffer)
    # The native backend's simulation cache, once full (gaitjax.sim.cache).
    cache = 0 if config.simulation.backend == "mjx" else config.run.cache_simulations
    cache *= steps * width * F64
    return {
        "evolution.population or fitness.walking_seconds": batch_bytes(config, robot, batch),
        "simulation.chunk": rollout,
        "evolution.population or gp.max_len": population,
        "evolution.tournament_size or coordination.tournament_size": tournaments,
        "simulation.nthread": datas,
        "run.cache_simulations": cache,
    }


def physical_memory() -> int | None:
    """The machine's physical memory in bytes, or None where the OS does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def check_fits(config: cfg.Config, robot: Robot, available: int | None = None) -> None:
    """Refuses settings that cannot fit in memory.

    Args:
        config: the run's config.
        robot: its robot.
        available: bytes to fit in; default the machine's physical memory.

    Raises:
        ConfigError: the estimate exceeds ``available``.
    """
    available = physical_memory() if available is None else available
    parts = memory_parts(config, robot)
    need = sum(parts.values())
    if available is not None and need > available:
        most = max(parts, key=parts.get)
        raise cfg.ConfigError(
            f"these settings need at least {need / 2**30:,.1f} GiB of memory and this "
            f"machine has {available / 2**30:,.1f} GiB ({simulations_per_step(config):,} "
            f"simulations of {config.fitness.total_steps:,} control steps per step); "
            f"most of it ({parts[most] / 2**30:,.1f} GiB) goes with {most}: lower it"
        )
