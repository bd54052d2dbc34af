"""How far each physics step size drifts from the converged motion, and what it costs.

For the sanity gait and evolved gaits (best gaits of committed runs, or any run
directories given), each candidate (physics step, substeps per 8 ms control step) is
compared with a fine reference step.  Contact walking is chaotic at the 1 % level: a
1e-7 rad change of the targets moves the sanity gait's end point by about 1 % of its
walk.  So each gait is simulated as an ensemble of copies whose targets carry 1e-6 rad
of noise, and the drift is the distance between the ensembles' mean end points, as a
percentage of the distance walked; the ensemble's own spread is printed beside it.

    python benchmarks/timestep_convergence.py [RUN ...] [--copies 8] [--reference-ms 0.5]

Prints a markdown table and one JSON line.  Timings are wall seconds for the ensemble
on all cores, measured in this one run.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from gaitjax.cli.args import OneLineParser, positive_float, positive_int
from gaitjax.robot.fitness import FitnessConfig
from gaitjax.robot.model import CONTROL_HZ, DEFAULT_MODEL_FILE, SENSORS, initial_state
from gaitjax.robot.sanity import sanity_gait
from gaitjax.runs.rundir import read_steps

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results" / "near_target" / "quick"
CANDIDATES_MS = (8.0, 4.0, 2.0, 1.0)
FITNESS = FitnessConfig()


def model_with_timestep(timestep: float) -> mujoco.MjModel:
    text = DEFAULT_MODEL_FILE.read_text()
    if 'timestep="0.004"' not in text:
        raise SystemExit("the model no longer has timestep 0.004; update this benchmark")
    text = text.replace('timestep="0.004"', f'timestep="{timestep}"')
    return mujoco.MjModel.from_xml_string(text)


def ensemble(pool, controls: np.ndarray, noise: np.ndarray, timestep: float):
    """End points (copies, 2) and start point in block edges, and the wall time."""
    model = model_with_timestep(timestep)
    substeps = round(1.0 / (CONTROL_HZ * timestep))
    copies = noise.shape[0]
    datas = [mujoco.MjData(model) for _ in range(os.cpu_count() or 1)]
    control = np.repeat(controls[None] + noise, substeps, axis=1)
    start = time.perf_counter()
    _, sensors = pool.rollout(
        [model] * copies, datas, np.tile(initial_state(model), (copies, 1)), control=control
    )
    seconds = time.perf_counter() - start
    adr = model.sensor(SENSORS[0]).adr[0]
    edge = FITNESS.block_edge
    return sensors[:, -1, adr : adr + 2] / edge, sensors[0, 0, adr : adr + 2] / edge, seconds


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path, help="run directories (default: seed0 runs)")
    parser.add_argument("--copies", type=positive_int, default=8)
    parser.add_argument("--reference-ms", type=positive_float, default=0.5)
    parser.add_argument(
        "--tiny", action="store_true", help="one run, 2 copies, 50 steps, for the tests"
    )
    args = parser.parse_args()
    runs = args.runs or sorted(RESULTS.glob("*/seed0"))[:4]
    steps = FITNESS.total_steps
    if args.tiny:
        runs, steps, args.copies, args.reference_ms = runs[:1], 50, 2, 2.0
    gaits = {"sanity": sanity_gait(np.arange(steps) / CONTROL_HZ)}
    for run in runs:
        try:
            controls = read_steps(run / "best_controls.npy", 12)
        except ValueError as error:
            parser.error(str(error))
        gaits[f"{run.parent.name}/{run.name}"] = controls[:steps]
    noise = np.random.default_rng(0).normal(0.0, 1e-6, (args.copies, steps, 12))
    rows, out = [], {}
    with rollout.Rollout(nthread=os.cpu_count() or 1) as pool:
        for name, controls in gaits.items():
            reference, origin, ref_s = ensemble(pool, controls, noise, args.reference_ms / 1000)
            mean = reference.mean(axis=0)
            walked = float(np.linalg.norm(mean - origin))
            spread = float(100 * reference.std(axis=0).max() / walked)
            drift = {}
            for ms in CANDIDATES_MS:
                ends, _, seconds = ensemble(pool, controls, noise, ms / 1000)
                moved = float(np.linalg.norm(ends.mean(axis=0) - mean))
                drift[ms] = (100 * moved / walked, seconds)
            out[name] = {"walked": walked, "spread_pct": spread, "drift_pct": drift}
            cells = " | ".join(f"{d:.1f} % ({s:.2f} s)" for d, s in drift.values())
            rows.append(f"| {name} | {walked:.1f} | {spread:.1f} % | {cells} |")
    header = " | ".join(f"{ms:g} ms x {round(1000 / CONTROL_HZ / ms)}" for ms in CANDIDATES_MS)
    print(f"Drift of the mean end point from {args.reference_ms:g} ms steps, % of the walk:\n")
    print(f"| gait | walked (block edges) | ensemble spread | {header} |")
    print("|---|---|---|" + "---|" * len(CANDIDATES_MS))
    print("\n".join(rows))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
