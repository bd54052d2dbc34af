"""GP interpreter throughput in GPops/s on the paper-scale workloads.

Prints one JSON object.  A GPop is one tree node evaluated at one time sample, counting
only real nodes (not padding): GPops/s = nodes x samples / seconds.  Workloads, with
trees from ramped half-and-half (depths 2..5) and 1,500 time samples (12 s at 125 Hz):

* ``legs_500x3``: the GP module's population, 500 individuals x 3 joint trees;
* ``composite_600x12``: non-decomposed GP, 600 individuals x 12 trees.

Each is evaluated by the fast design, ``gp.evaluate`` (shared times) and
``gp.evaluate_at`` (each tree at its own, phase-shifted times, as the gait assembly
does), and by the plain design, ``gp.evaluate_scan`` (a scan over nodes vmapped over
programs and times), all in this one run so that the ratios hold on a noisy machine.
The plain design gets the arrays trimmed to the longest program of the batch, so it is
not charged for the engine's padding room.  Times are the best of ``--repeats`` calls
after one compiling call.

    python benchmarks/gp_throughput.py [--samples 1500] [--repeats 5] [--plain-repeats 1]
"""

from __future__ import annotations

import json
import os
import platform

import jax
import jax.numpy as jnp
import numpy as np
from timing import best_time

import gaitjax.gp as gp
from gaitjax.cli.args import OneLineParser, positive_int
from gaitjax.robot.model import CONTROL_HZ

TARGET = 500e6


def timed(fn, repeats: int) -> tuple[float, float, jax.Array]:
    """(compile-and-run seconds, best of ``repeats`` seconds, result) of ``fn()``."""
    first = best_time(fn)
    return first, best_time(fn, repeats), fn()


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def workload(name, shape, samples, repeats, plain_repeats, seed):
    c = gp.GPConfig()
    programs = gp.ramped_half_and_half(
        jax.random.key(seed),
        shape,
        max_len=c.max_len,
        min_depth=c.init_min_depth,
        max_depth=c.init_max_depth,
    )
    size = np.asarray(gp.sizes(programs))
    nodes = int(size.sum())
    t = jnp.arange(samples, dtype=jnp.float32) / CONTROL_HZ
    # Per-tree times: a phase shift per individual and tree, as legs are deployed.
    shift = jax.random.uniform(jax.random.key(seed + 1), shape + (1,))
    times = t + shift
    work = nodes * samples

    def report(seconds, first):
        return {"seconds": seconds, "first_call_seconds": first, "gpops_per_s": work / seconds}

    first, best, fast = timed(lambda: gp.evaluate(programs, t), repeats)
    result = {
        "programs": int(size.size),
        "nodes": nodes,
        "mean_nodes": float(size.mean()),
        "max_nodes": int(size.max()),
        "samples": samples,
        "evaluate": report(best, first),
    }
    first, best, _ = timed(lambda: gp.evaluate_at(programs, times), repeats)
    result["evaluate_at"] = report(best, first)
    longest = int(size.max())
    trimmed = jax.tree.map(lambda x: x[..., :longest], programs)
    first, best, plain = timed(lambda: gp.evaluate_scan(trimmed, t), plain_repeats)
    result["plain_scan"] = report(best, first) | {
        "scanned_positions": longest,
        # The plain design runs every position up to the longest program; this counts
        # those position evaluations too, padding included.
        "positions_per_s": int(size.size) * longest * samples / best,
    }
    result["same_results"] = same(fast, plain)
    result["ratio_evaluate_to_plain"] = (
        result["evaluate"]["gpops_per_s"] / (result["plain_scan"]["gpops_per_s"])
    )
    result["ratio_evaluate_at_to_plain"] = (
        result["evaluate_at"]["gpops_per_s"] / (result["plain_scan"]["gpops_per_s"])
    )
    return name, result


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=positive_int, default=1500)
    parser.add_argument("--repeats", type=positive_int, default=5)
    parser.add_argument("--plain-repeats", type=positive_int, default=1)
    parser.add_argument("--tiny", action="store_true", help="tiny sizes, for the tests")
    args = parser.parse_args()
    if args.tiny:
        args.samples, args.repeats, args.plain_repeats = 10, 1, 1

    results = dict(
        workload(name, shape, args.samples, args.repeats, args.plain_repeats, seed)
        for name, shape, seed in (("legs_500x3", (500, 3), 0), ("composite_600x12", (600, 12), 10))
    )
    slowest_fast = min(
        min(r["evaluate"]["gpops_per_s"], r["evaluate_at"]["gpops_per_s"]) for r in results.values()
    )
    print(
        json.dumps(
            {
                "benchmark": "gp_throughput",
                "unit": "GPops/s = real nodes x time samples / second",
                "machine": {
                    "processor": platform.processor() or platform.machine(),
                    "cpu_count": os.cpu_count(),
                    "jax": jax.__version__,
                    "backend": jax.default_backend(),
                },
                "target_gpops_per_s": TARGET,
                "meets_target": bool(slowest_fast >= TARGET),
                "workloads": results,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
