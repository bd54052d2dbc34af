"""How the committed best gaits transfer to slopes and stairs (issue 17, item 4).

    python experiments/terrain_transfer.py experiments/results/near_target/quick [--out DIR]

Every finished run's best gait of the paper's task on the flat arena (others are
skipped, with a note) (its exact joint targets, ``best_controls.npy``) is
simulated once on the flat arena and on each terrain of ``TERRAINS`` (native
backend), and scored with the run's own fitness settings, heights taken above the
ground beneath the torso (``gaitjax.robot.terrain``).  Writes ``transfer.csv`` (one row per
run and terrain) and ``transfer.md`` (per algorithm and terrain: the median fitness over
the runs, and how many still walk, i.e. score no posture penalty) to ``DIR``
(``experiments/results/terrain`` by default).  The flat column re-simulates each gait
as its run did, so it must equal the recorded fitness: the table says how closely.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

import jax
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gaitjax.errors import RunError  # noqa: E402
from gaitjax.evolution.registry import PAPER_NAMES  # noqa: E402
from gaitjax.robot.fitness import score_rollout  # noqa: E402
from gaitjax.robot.model import load_robot  # noqa: E402
from gaitjax.runs.reader import RunDir  # noqa: E402
from gaitjax.sim.native import NativeSimulator  # noqa: E402

TERRAINS = ("flat", "slope:5", "slope:10", "slope:-5", "slope:-10",
            "stairs:0.2", "stairs:0.5", "stairs:-0.2", "stairs:-0.5")  # fmt: skip
FIELDS = ("run", "algo", "seed", "terrain", "fitness", "distance", "penalty", "walks",
          "diverged", "recorded")  # fmt: skip


def fail(message: str) -> None:
    """Bad input: one line and status 2."""
    print(f"terrain_transfer.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def finished(folder: Path) -> tuple[list[Path], list[Path]]:
    """The finished runs under ``folder`` of the paper's task on the flat arena, and the
    others (turning tasks, primitives, runs evolved on a terrain, damaged runs), which
    are skipped."""
    paper, other = [], []
    for result in sorted(folder.rglob("result.json")):
        run = result.parent
        if any(part.startswith(".") for part in run.relative_to(folder).parts):
            continue
        try:
            opened = RunDir(run, needs=("best_controls.npy",))
            config = opened.config
            opened.number("fitness")
            readable = True
        except RunError:
            readable = False
        own = readable and (
            config.fitness.task == "reach"
            and config.simulation.terrain == "flat"
            and not config.primitive.legs
        )
        (paper if own else other).append(run)
    return paper, other


def transfer(runs: list[Path]) -> list[dict]:
    """One row per run and terrain (``FIELDS``)."""
    opened = [RunDir(r) for r in runs]
    configs = [r.config for r in opened]
    lengths = {c.fitness.total_steps for c in configs}
    if len(lengths) > 1:
        fail(f"the runs simulate {sorted(lengths)} control steps; give runs of one scale")
    controls = np.stack([r.controls for r in opened])
    rows = []
    for terrain in TERRAINS:
        robot = load_robot(terrain=terrain)
        sim = NativeSimulator(robot, max_speed=configs[0].simulation.max_speed, nthread=0)
        try:
            raw = sim.physics(controls)
        finally:
            sim.close()
        rollout = jax.jit(sim.decode)(raw)
        for i, (run, config) in enumerate(zip(runs, configs, strict=True)):
            one = jax.tree.map(lambda x, i=i: x[i : i + 1], rollout)
            # Scored as in a run: jitted, on a batch (of two: see gaitjax.api).
            two = jax.tree.map(lambda x: np.repeat(np.asarray(x), 2, axis=0), one)
            fitness = jax.jit(score_rollout, static_argnums=1)(two, config.fitness)
            recorded = opened[i].number("fitness")
            rows.append(
                {
                    "run": str(run.relative_to(ROOT) if run.is_relative_to(ROOT) else run),
                    "algo": config.algo,
                    "seed": config.seed,
                    "terrain": terrain,
                    "fitness": float(fitness.total[0]),
                    "distance": float(fitness.distance[0]),
                    "penalty": float(fitness.penalty[0]),
                    "walks": bool(fitness.penalty[0] == 0 and not fitness.diverged[0]),
                    "diverged": bool(fitness.diverged[0]),
                    "recorded": recorded,
                }
            )
    return rows


def markdown(rows: list[dict]) -> str:
    algos = sorted({r["algo"] for r in rows}, key=list(PAPER_NAMES).index)
    flat = [r for r in rows if r["terrain"] == "flat"]
    worst = max(abs(r["fitness"] - r["recorded"]) for r in flat)
    lines = [
        "# How the best gaits transfer to slopes and stairs",
        "",
        "Median fitness over each algorithm's runs (lower is better; a run that falls "
        "pays the posture penalty, 100 a step) and, in brackets, how many of them still "
        "walk (no posture penalty).  Slopes in degrees (negative: "
        "down), steps in block edges.  The flat column re-simulates each gait as its run "
        f"did: it differs from the recorded fitness by at most {worst:.2g}.",
        "",
        "| algorithm | " + " | ".join(TERRAINS) + " |",
        "|---" * (len(TERRAINS) + 1) + "|",
    ]
    for algo in algos:
        cells = []
        for terrain in TERRAINS:
            mine = [r for r in rows if r["algo"] == algo and r["terrain"] == terrain]
            walks = sum(r["walks"] for r in mine)
            cells.append(
                f"{statistics.median(r['fitness'] for r in mine):.1f} ({walks}/{len(mine)})"
            )
        lines.append(f"| {PAPER_NAMES[algo]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="a folder of finished runs")
    parser.add_argument(
        "--out",
        type=Path,
        default=ROOT / "experiments/results/terrain",
        help="folder of transfer.csv and transfer.md (the committed table's by default)",
    )
    args = parser.parse_args()
    runs, skipped = finished(args.results) if args.results.is_dir() else ([], [])
    if skipped:
        print(
            f"skipped {len(skipped)} runs of other tasks, terrains or primitives, or damaged",
            file=sys.stderr,
        )
    if not runs:
        fail(f"no finished runs of the paper's task on the flat arena under {args.results}")
    rows = transfer(runs)
    write(rows, args.out)
    print(markdown(rows))


def write(rows: list[dict], folder: Path) -> None:
    """``transfer.csv`` and ``transfer.md`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "transfer.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    (folder / "transfer.md").write_text(markdown(rows))


def typed(rows: list[dict]) -> list[dict]:
    """Rows read back from ``transfer.csv`` (all text) as ``transfer`` makes them."""

    def truth(text: str) -> bool:
        return text == "True"

    kinds = {"seed": int, "fitness": float, "distance": float, "penalty": float,
             "recorded": float, "walks": truth, "diverged": truth}  # fmt: skip
    return [{k: kinds.get(k, str)(v) for k, v in row.items()} for row in rows]


if __name__ == "__main__":
    main()
