"""MJX on MuJoCo Warp against native MuJoCo, and MJX's JAX implementation likewise.

    python benchmarks/warp_agreement.py [--gaits 12]     # needs gaitjax[warp]
    python benchmarks/warp_agreement.py --tiny            # for the tests

Simulates the committed best gaits of Table 1 (``experiments/results/near_target/quick``: the first
``--gaits`` of them, an even share of each algorithm, whole 12 s walks) on the native
backend, on MJX's JAX implementation and on MuJoCo Warp (``simulation.mjx_impl=warp``),
each as one batch, and prints one JSON object: per implementation, how far each
gait's final position is from the native one (block edges) and how far its fitness
is, and the wall time per control step of one robot after compiling.  Without
warp-lang, ``warp`` is null and says why.  With ``--tiny``: 2 random gaits of 10
control steps.
"""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gaitjax import config as cfg  # noqa: E402
from gaitjax.cli.args import OneLineParser, positive_int  # noqa: E402
from gaitjax.robot.fitness import score_rollout  # noqa: E402
from gaitjax.robot.model import load_robot  # noqa: E402
from gaitjax.sim.common import SimulationConfig  # noqa: E402
from gaitjax.sim.native import NativeSimulator  # noqa: E402

RUNS = ROOT / "experiments" / "results" / "near_target" / "quick"


def fail(message: str) -> None:
    """Bad input: one line and status 2."""
    print(f"warp_agreement.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def committed_gaits(count: int) -> tuple[np.ndarray, cfg.FitnessConfig, list[str]]:
    """The best controls of ``count`` Table 1 runs, seeds in turn over the algorithms."""
    runs = sorted(RUNS.glob("*/seed*/best_controls.npy"), key=lambda p: (p.parent.name, str(p)))
    if not 1 <= count <= len(runs):
        fail(f"--gaits must be from 1 to {len(runs)} (the runs under {RUNS}), got {count}")
    runs = [p.parent for p in runs][:count]
    record = json.loads((runs[0] / "config.json").read_text())["config"]
    fitness = cfg.from_dict(record).fitness
    controls = np.stack([np.load(r / "best_controls.npy") for r in runs]).astype(np.float32)
    return controls, fitness, [str(r.relative_to(ROOT)) for r in runs]


def tiny_gaits() -> tuple[np.ndarray, cfg.FitnessConfig, list[str]]:
    """Two sines of 10 control steps, scored without a start-up."""
    settings = {"fitness.startup_seconds": 0.0, "fitness.walking_seconds": 0.08}
    fitness = cfg.override(cfg.default_config("sine", "smoke"), settings).fitness
    t = np.arange(fitness.total_steps)[None, :, None] / fitness.control_hz
    phase = np.arange(12)[None, None, :] + np.array([0.0, 1.0])[:, None, None]
    return (0.4 * np.sin(2 * np.pi * t + phase)).astype(np.float32), fitness, ["sine 0", "sine 1"]


def simulate(simulator, controls: np.ndarray, pure: bool) -> tuple[object, float, float]:
    """The rollout, the first call's seconds (compiling) and the second call's."""
    physics = jax.jit(simulator.physics) if pure else simulator.physics
    times = []
    for _ in range(2):
        start = time.perf_counter()
        raw = jax.block_until_ready(physics(controls))
        times.append(time.perf_counter() - start)
    return jax.jit(simulator.decode)(raw), times[0], times[1]


def compare(rollout, reference, fitness: cfg.FitnessConfig, edge: float) -> dict:
    score = jax.jit(score_rollout, static_argnums=1)
    apart = np.linalg.norm(
        np.asarray(rollout.position)[:, -1, :2] - np.asarray(reference.position)[:, -1, :2], axis=1
    )
    fit = np.abs(
        np.asarray(score(rollout, fitness).total) - np.asarray(score(reference, fitness).total)
    )
    return {
        "final_position_apart_block_edges": {
            "median": float(np.median(apart) / edge),
            "max": float(apart.max() / edge),
        },
        "fitness_apart": {"median": float(np.median(fit)), "max": float(fit.max())},
        "per_gait_fitness_apart": [round(float(f), 6) for f in fit],
    }


def main() -> None:
    parser = OneLineParser(prog="warp_agreement.py", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--gaits", type=positive_int, default=12, help="committed gaits to simulate"
    )
    parser.add_argument("--tiny", action="store_true", help="2 random gaits, 10 steps")
    args = parser.parse_args()
    controls, fitness, names = tiny_gaits() if args.tiny else committed_gaits(args.gaits)
    robot = load_robot()
    max_speed = SimulationConfig().max_speed
    batch, steps = controls.shape[:2]
    native = NativeSimulator(robot, max_speed=max_speed, nthread=0)
    try:
        reference, _, native_s = simulate(native, controls, pure=False)
    finally:
        native.close()
    result = {
        "gaits": names,
        "control_steps": steps,
        "native": {"seconds_per_control_step": native_s / (batch * steps)},
    }
    from gaitjax.sim.mjx import MjxSimulator

    for impl in ("jax", "warp"):
        if impl == "warp" and importlib.util.find_spec("warp") is None:
            result[impl] = {"skipped": "warp-lang is not installed: pip install 'gaitjax[warp]'"}
            continue
        simulator = MjxSimulator(robot, max_speed=max_speed, chunk=0, impl=impl)
        rollout, compile_s, run_s = simulate(simulator, controls, pure=True)
        result[impl] = {
            **compare(rollout, reference, fitness, fitness.block_edge),
            "diverged": int(np.asarray(rollout.diverged).sum()),
            "first_call_seconds": compile_s,
            "seconds_per_control_step": run_s / (batch * steps),
        }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
