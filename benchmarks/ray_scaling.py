"""The ray backend's scaling: one batch on 1 and on 2 actors, and the cost per call.

    python benchmarks/ray_scaling.py [--batch 64] [--steps 1500] [--repeats 3] [--tiny]

Starts a local Ray instance with as many CPUs as the machine has, then times the
physics of one batch of random joint targets (best of ``--repeats``) on the native
backend with one thread, and on the ray backend with 1 and 2 one-thread actors.
Prints one JSON object: the seconds of each, the 2-against-1-actor speed-up, and the
overhead of a call (a batch of one simulation per actor, minus its physics), which
predicts the speed-up on N hosts: time(N) = physics / N + overhead.  Every figure
comes from this one run.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from timing import best_time  # noqa: E402

from gaitjax.cli.args import OneLineParser, positive_int
from gaitjax.robot.model import load_robot  # noqa: E402
from gaitjax.sim.native import NativeSimulator  # noqa: E402
from gaitjax.sim.ray_actors import RaySimulator  # noqa: E402


def main() -> None:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=positive_int, default=64)
    parser.add_argument("--steps", type=positive_int, default=1500)
    parser.add_argument("--repeats", type=positive_int, default=3)
    parser.add_argument("--tiny", action="store_true", help="2 simulations of 20 steps")
    args = parser.parse_args()
    if args.tiny:
        args.batch, args.steps, args.repeats = 2, 20, 1
    print(json.dumps(measure(args.batch, args.steps, args.repeats)))


def measure(batch: int, steps: int, repeats: int) -> dict:
    """The figures of the module docstring, on a local Ray instance started and stopped
    here (``benchmarks/throughput.py`` reports them too)."""
    import ray

    ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    robot = load_robot()
    rng = np.random.default_rng(0)
    targets = rng.uniform(-0.5, 0.5, (batch, steps, 12)).astype(np.float32)
    native = NativeSimulator(robot, max_speed=20.0, nthread=1, chunk=0)
    out = {"batch": batch, "steps": steps, "cpus": os.cpu_count()}
    out["native_1_thread_s"] = best_time(repeats=repeats, fn=lambda: native.physics(targets))
    for actors in (1, 2):
        sim = RaySimulator(robot, max_speed=20.0, actors=actors, nthread=1)
        sim.physics(targets[:actors])  # the actors start
        out[f"ray_{actors}_actors_s"] = best_time(
            repeats=repeats, fn=lambda s=sim: s.physics(targets)
        )
        one = best_time(repeats=repeats, fn=lambda s=sim, n=actors: s.physics(targets[:n]))
        # A call of one simulation per actor, less the physics of one simulation.
        out[f"ray_{actors}_overhead_s"] = one - out["native_1_thread_s"] / batch
        sim.close()
    out["speedup_2_vs_1_actor"] = out["ray_1_actors_s"] / out["ray_2_actors_s"]
    ray.shutdown()
    return {k: round(v, 4) if isinstance(v, float) else v for k, v in out.items()}


if __name__ == "__main__":
    main()
