"""Rollout throughput on the real model: native MuJoCo (1 thread, all cores) and MJX.

Prints one JSON object.  An env-step is one physics step of one robot; a control step
is ``substeps`` physics steps (the controllers run at 125 Hz).  Targets are a random
smooth gait per robot, so contacts come and go as in evolution.  Every figure is
measured in this one run, so ratios between them hold on a noisy machine.

    python benchmarks/rollout_throughput.py [--steps 250] [--mjx-steps 50]
"""

from __future__ import annotations

import json
import os
import platform
import time

import jax
import numpy as np
from timing import best_time

from gaitjax.cli.args import OneLineParser, positive_int
from gaitjax.robot.model import CONTROL_HZ, load_robot
from gaitjax.sim.common import SimulationConfig
from gaitjax.sim.mjx import MjxSimulator
from gaitjax.sim.native import NativeSimulator

MAX_SPEED = SimulationConfig().max_speed


def random_gaits(batch: int, steps: int, seed: int = 0) -> np.ndarray:
    """Per-joint random sines: (batch, steps, 12) targets within the joint range."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps) / CONTROL_HZ
    amp, centre = rng.uniform(0, 0.8, (2, batch, 1, 12))
    freq = rng.uniform(0.2, 2.0, (batch, 1, 12))
    phase = rng.uniform(0, 2 * np.pi, (batch, 1, 12))
    return np.clip(centre + amp * np.sin(2 * np.pi * freq * t[None, :, None] + phase), -1.5, 1.5)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=250, help="control steps per rollout")
    parser.add_argument("--native-batch", type=positive_int, default=256)
    # MJX's throughput does not depend on the episode length, only its run time does.
    parser.add_argument(
        "--mjx-steps", type=positive_int, default=50, help="control steps per MJX rollout"
    )
    parser.add_argument("--mjx-batches", type=positive_int, nargs="+", default=[64, 256, 1024])
    parser.add_argument("--repeats", type=positive_int, default=2)
    parser.add_argument("--tiny", action="store_true", help="tiny sizes, for the tests")
    args = parser.parse_args()
    if args.tiny:
        args.steps, args.native_batch, args.mjx_steps, args.mjx_batches = 10, 4, 5, [4]
        args.repeats = 1

    robot = load_robot()
    sub = robot.substeps
    result = {
        "machine": {
            "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "jax_backend": jax.default_backend(),
        },
        "substeps": sub,
        "control_steps_per_rollout": {"native": args.steps, "mjx": args.mjx_steps},
        "native": {},
        "mjx": {},
    }
    targets = random_gaits(args.native_batch, args.steps)
    for nthread in sorted({1, os.cpu_count() or 1}):
        sim = NativeSimulator(robot, max_speed=MAX_SPEED, nthread=nthread, chunk=0)
        sim.physics(targets[:2])  # warm the pool
        seconds = best_time(lambda sim=sim: sim.physics(targets), args.repeats)
        env_steps = args.native_batch * args.steps * sub
        result["native"][f"threads_{nthread}"] = {
            "batch": args.native_batch,
            "env_steps_per_s": env_steps / seconds,
            "control_steps_per_s": env_steps / sub / seconds,
        }
        sim.close()

    mjx_sim = MjxSimulator(robot, max_speed=MAX_SPEED)
    for batch in args.mjx_batches:
        batch_targets = jax.numpy.asarray(random_gaits(batch, args.mjx_steps), jax.numpy.float32)
        start = time.perf_counter()
        mjx_sim.rollout(batch_targets).position.block_until_ready()
        compile_s = time.perf_counter() - start
        seconds = best_time(
            lambda t=batch_targets: mjx_sim.rollout(t).position.block_until_ready(), args.repeats
        )
        env_steps = batch * args.mjx_steps * sub
        result["mjx"][f"batch_{batch}"] = {
            "env_steps_per_s": env_steps / seconds,
            "control_steps_per_s": env_steps / sub / seconds,
            "first_call_s": compile_s,
        }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
