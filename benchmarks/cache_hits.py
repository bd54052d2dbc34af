"""How many simulations the simulation cache saves, per algorithm, in whole runs.

    python benchmarks/cache_hits.py [--scale quick] [--seed 0] [--algos gp,sine]
        [--markdown benchmarks/results/cache_hits.md] [--tiny]

Runs each algorithm once at the scale on the native backend with the cache on
(``run.cache_simulations``, its default size) and prints, per algorithm, the
simulations the run asked for, those the physics ran, the hit rate and the wall
time.  The results are those of a run without the cache, bit for bit (the tests
check it), so the hit rate is the physics saved.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gaitjax import config as cfg  # noqa: E402
from gaitjax.algorithms import ALGORITHMS, PAPER_NAMES  # noqa: E402
from gaitjax.cli.args import OneLineParser, ascii_int, output_file
from gaitjax.runs.loop import run_experiment  # noqa: E402


def measure(algo: str, scale: str, seed: int) -> dict:
    """One run of ``algo`` with the cache: its simulations, those simulated, the time."""
    config = cfg.override(cfg.default_config(algo, scale, seed), {"simulation.backend": "native"})
    with tempfile.TemporaryDirectory() as work:
        start = time.perf_counter()
        run = run_experiment(config, Path(work) / "run")
        wall = time.perf_counter() - start
    stats = run.cache
    return {
        "algorithm": PAPER_NAMES[algo],
        "simulations": stats.simulations,
        "simulated": stats.simulated,
        "hit_rate": round(stats.hit_rate, 4),
        "wall_s": round(wall, 1),
    }


def markdown(rows: list[dict], scale: str, seed: int, size: int) -> str:
    lines = [
        f"Simulation cache at scale `{scale}`, seed {seed}, native backend, "
        f"{size:,} simulations kept:",
        "",
        "| algorithm | simulations | simulated | from the cache | wall s |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['algorithm']} | {row['simulations']:,} | {row['simulated']:,} "
            f"| {100 * row['hit_rate']:.1f} % | {row['wall_s']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scale", default="quick", choices=list(cfg.SCALES))
    parser.add_argument("--seed", type=ascii_int, default=0)  # any int: a key
    parser.add_argument("--algos", default=",".join(ALGORITHMS))
    parser.add_argument("--markdown", type=output_file, default=None)
    parser.add_argument("--tiny", action="store_true", help="one sine run at smoke scale")
    args = parser.parse_args()
    if args.tiny:
        args.scale, args.algos = "smoke", "sine"
    algos = args.algos.split(",")
    unknown = [a for a in algos if a not in ALGORITHMS]
    if unknown:
        parser.error(f"unknown algorithm {unknown[0]!r}; choose from {', '.join(ALGORITHMS)}")
    rows = []
    for algo in algos:
        rows.append(measure(algo, args.scale, args.seed))
        print(json.dumps(rows[-1]), flush=True)
    if args.markdown is not None:
        size = cfg.RunConfig().cache_simulations
        args.markdown.write_text(markdown(rows, args.scale, args.seed, size))


if __name__ == "__main__":
    main()
