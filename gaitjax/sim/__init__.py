"""Batched rollouts of the quadruped on two backends, MJX and native MuJoCo.

``make_simulator(robot, config)`` picks one; both take joint targets shaped
(batch, steps, 12) and return a ``Rollout``.
"""

from __future__ import annotations

import importlib.util

import jax

from gaitjax.robot.model import Robot
from gaitjax.sim.common import BACKENDS, WARP_MISSING, Rollout, SimulationConfig, Simulator

__all__ = [
    "BACKENDS",
    "Rollout",
    "SimulationConfig",
    "Simulator",
    "check_simulation",
    "make_simulator",
    "resolve_backend",
]


def resolve_backend(backend: str) -> str:
    """``auto`` becomes ``mjx`` where JAX sees an accelerator and ``native`` otherwise."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "auto":
        return "native" if jax.default_backend() == "cpu" else "mjx"
    return backend


def check_simulation(config: SimulationConfig) -> str:
    """Checks that ``config`` can simulate here, without building anything; returns the
    backend it resolves to (``resolve_backend``).

    Raises:
        ConfigError: ``mjx_impl=warp`` on another backend than mjx, or without
            warp-lang; or JAX set to float64 or to no jit.
    """
    from gaitjax.config import ConfigError

    # A run is a function of its config: these JAX settings change its arithmetic
    # (float64 arrays, eager ops rounded otherwise) or every random draw, or stop it,
    # and no config.json records them; a script sets them as much as the environment.
    for flag, default in (
        ("jax_enable_x64", False),
        ("jax_disable_jit", False),
        ("jax_threefry_partitionable", True),
        ("jax_default_prng_impl", "threefry2x32"),
        ("jax_random_seed_offset", 0),
        ("jax_numpy_rank_promotion", "allow"),
        ("jax_default_matmul_precision", None),
        ("jax_debug_nans", False),
        ("jax_debug_infs", False),
    ):
        value = getattr(jax.config, flag, default)
        if value != default:
            shown = "on" if value is True else repr(value)
            raise ConfigError(
                f"JAX's {flag} is {shown} ({flag.upper()}, or jax.config), where gaitjax "
                f"computes with {default!r}: runs would not be what their config says; "
                "unset it"
            )
    backend = resolve_backend(config.backend)
    if config.mjx_impl != "jax" and backend != "mjx":
        raise ConfigError(
            f"simulation.mjx_impl={config.mjx_impl} is an implementation of the mjx "
            f"backend, and this run simulates on {backend}; add --backend mjx"
        )
    if config.mjx_impl == "warp" and importlib.util.find_spec("warp") is None:
        raise ConfigError(WARP_MISSING)
    return backend


def make_simulator(robot: Robot, config: SimulationConfig) -> Simulator:
    """Builds the simulator that ``config.backend`` names (``auto`` resolved).

    Raises:
        ConfigError: the backend cannot run here (no Ray, no cluster, no warp-lang for
            ``simulation.mjx_impl=warp``), or ``mjx_impl=warp`` on another backend.
    """
    backend = check_simulation(config)
    # Each backend is imported only when used: importing MJX alone takes seconds.
    if backend == "mjx":
        from gaitjax.sim.mjx import MjxSimulator

        return MjxSimulator(
            robot, max_speed=config.max_speed, chunk=config.chunk, impl=config.mjx_impl
        )
    if backend == "ray":
        from gaitjax.sim.ray_actors import RaySimulator

        return RaySimulator(
            robot,
            max_speed=config.max_speed,
            actors=config.ray_actors,
            nthread=max(1, config.nthread),
            chunk=config.chunk,
            address=config.ray_address,
        )
    from gaitjax.sim.native import NativeSimulator

    return NativeSimulator(
        robot, max_speed=config.max_speed, nthread=config.nthread, chunk=config.chunk
    )
