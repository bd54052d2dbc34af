"""End-to-end throughput of gaitjax against the physics bound, measured side by side.

    python benchmarks/throughput.py [--quick] [--markdown benchmarks/results/throughput.md]

Prints one JSON object and writes the same figures as a markdown table:

- bound: bare ``mujoco.rollout`` on all cores with precomputed targets, and a bare
  jitted ``lax.scan`` of vmapped ``mjx.step``, at the paper's batch of 500;
- end to end: gaitjax's evaluation (GP gait assembly + rollout + fitness) on each
  backend, in control steps per second and as a ratio to that backend's bound;
- one generation at paper population sizes (GP co-evolution's 500 legs, GP's 600
  12-tree genomes) on the native backend, split into variation, assembly, physics and
  fitness + bookkeeping;
- compilations over 5 generations (and their seconds);
- peak memory (max RSS of a fresh process) of one generation at populations 64, 500
  and 4,096.

The native figures use whole 12 s simulations (1,500 control steps).  MJX on a CPU runs
about 10x slower, so its figures use 50-step simulations (the rate per step does not
depend on the length).  Every ratio compares figures of this one run.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from timing import best_time

from gaitjax import config as cfg
from gaitjax.cli.args import OneLineParser, output_file, positive_int
from gaitjax.evolution.engine import Engine
from gaitjax.robot.fitness import evaluate_fitness
from gaitjax.robot.model import load_robot
from gaitjax.sim.mjx import MjxSimulator
from gaitjax.sim.native import NativeSimulator
from gaitjax.sim.standin import StandInSimulator

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

HERE = Path(__file__).resolve().parent


def block(tree):
    return jax.block_until_ready(tree)


#: Population overrides of ``--tiny`` (every code path, in seconds, for the tests).
TINY = {
    "evolution.population": 8,
    "evolution.coordination_population": 4,
    "evolution.coordination_children": 2,
}


def paper_config(algo: str, steps: int | None = None, **overrides) -> cfg.Config:
    """The paper-scale config of ``algo``; with ``steps``, simulations that long."""
    config = cfg.default_config(algo, "paper")
    if steps is not None:  # short simulations: 20 % start-up, 80 % walking
        hz = config.fitness.control_hz
        overrides = {
            "fitness.startup_seconds": steps * 0.2 / hz,
            "fitness.walking_seconds": steps * 0.8 / hz,
            **overrides,
        }
    return cfg.override(config, {**SIZES, **overrides})


#: Population overrides for this invocation: none, or ``TINY`` with ``--tiny``.
SIZES: dict = {}


def first_generation(config: cfg.Config) -> tuple[Engine, object]:
    """An engine for ``config`` and its state after the random first generation.

    That generation only provides fitness values to breed from, so the stand-in
    simulator scores it (no physics, no MJX compilation).
    """
    engine = Engine.from_config(config, StandInSimulator())
    state, _ = engine.step(engine.init(config.seed), engine.schedule[0])
    return engine, state


# -- the bound --------------------------------------------------------------------------


def native_bound(sim: NativeSimulator, targets: np.ndarray, repeats: int) -> float:
    """Env-steps/s of the native physics alone (``mujoco.rollout`` on all cores), on
    targets computed beforehand: what gaitjax would reach if nothing else cost time."""
    sim.physics(targets)
    seconds = best_time(lambda: sim.physics(targets), repeats)
    batch, steps = targets.shape[:2]
    return batch * steps * sim.robot.substeps / seconds


def mjx_bound(robot, targets: jax.Array, repeats: int) -> tuple[float, float]:
    """Env-steps/s of a bare jitted lax.scan of vmapped mjx.step, and its compile time."""
    model = mjx.put_model(robot.model)
    sub = robot.substeps
    control = jnp.repeat(targets, sub, axis=1)  # (batch, steps * sub, 12)

    @jax.jit
    def run(control):
        data = jax.vmap(lambda _: mjx.make_data(model))(jnp.arange(control.shape[0]))

        def step(data, u):
            data = jax.vmap(lambda d, c: mjx.step(model, d.replace(ctrl=c)))(data, u)
            return data, data.sensordata

        _, sensors = jax.lax.scan(step, data, jnp.swapaxes(control, 0, 1))
        return sensors

    start = time.perf_counter()
    block(run(control))
    compile_s = time.perf_counter() - start
    seconds = best_time(lambda: block(run(control)), repeats)
    batch, steps = targets.shape[:2]
    return batch * steps * sub / seconds, compile_s


# -- end to end -------------------------------------------------------------------------


def next_phase(engine: Engine, state):
    return engine.algorithm.phases[engine.schedule[int(state.step)]]


def evaluation(engine: Engine, state):
    """The jitted pieces of one evaluation of the next batch: assembly and fitness."""
    phase = next_phase(engine, state)
    batch = jax.jit(
        lambda s: phase.ask(jax.random.PRNGKey(0), s.algo, engine.params, s.generation)
    )(state)
    assemble = jax.jit(engine.builder.targets)
    fitness = jax.jit(lambda r: evaluate_fitness(r.position, r.diverged, engine.fitness))
    return batch, assemble, fitness


def native_simulator(robot, config: cfg.Config) -> NativeSimulator:
    s = config.simulation
    return NativeSimulator(robot, max_speed=s.max_speed, nthread=s.nthread, chunk=s.chunk)


def end_to_end_native(robot, repeats: int, steps: int | None) -> dict:
    config = paper_config("gp_coevolution", steps, **{"simulation.backend": "native"})
    sim = native_simulator(robot, config)
    engine, state = first_generation(config)
    batch, assemble, fitness = evaluation(engine, state)
    targets = np.asarray(block(assemble(batch.gaits)))

    def run():
        block(fitness(sim.rollout(np.asarray(assemble(batch.gaits)))))

    run()
    seconds = best_time(run, repeats)
    n, steps = targets.shape[:2]
    return {
        "batch": n,
        "control_steps": steps,
        "end_to_end_control_steps_per_s": n * steps / seconds,
        "bound_env_steps_per_s": native_bound(sim, targets, repeats),
    }


def end_to_end_mjx(robot, steps: int, repeats: int) -> dict:
    config = paper_config("gp_coevolution", steps, **{"simulation.backend": "mjx"})
    sim = MjxSimulator(robot, max_speed=config.simulation.max_speed)
    engine, state = first_generation(config)
    batch, assemble, _ = evaluation(engine, state)

    @jax.jit
    def evaluate(gaits):
        rollout = sim.decode(sim.physics(engine.builder.targets(gaits)))
        return evaluate_fitness(rollout.position, rollout.diverged, config.fitness)

    start = time.perf_counter()
    block(evaluate(batch.gaits))
    compile_s = time.perf_counter() - start
    seconds = best_time(lambda: block(evaluate(batch.gaits)), repeats)
    targets = block(assemble(batch.gaits))
    bound, bound_compile_s = mjx_bound(robot, targets, repeats)
    n = targets.shape[0]
    return {
        "batch": n,
        "control_steps": steps,
        "end_to_end_control_steps_per_s": n * steps / seconds,
        "bound_env_steps_per_s": bound,
        "compile_s": {"end_to_end": compile_s, "bound": bound_compile_s},
    }


# -- one generation, broken down ----------------------------------------------------


def generation_breakdown(robot, algo: str, steps: int | None, **overrides) -> dict:
    config = paper_config(algo, steps, **{"simulation.backend": "native", **overrides})
    sim = native_simulator(robot, config)
    engine, state = first_generation(config)
    phase = next_phase(engine, state)
    ask = jax.jit(lambda s, k: phase.ask(k, s.algo, engine.params, s.generation))
    assemble = jax.jit(engine.builder.targets)
    tell = jax.jit(
        lambda s, b, r: phase.tell(
            s.algo, b, evaluate_fitness(r.position, r.diverged, config.fitness), s.generation
        )
    )
    key = jax.random.PRNGKey(1)
    batch = block(ask(state, key))  # compile everything once
    targets = block(assemble(batch.gaits))
    rollout = sim.rollout(np.asarray(targets))
    block(tell(state, batch, rollout))
    times = {
        "variation_s": best_time(lambda: block(ask(state, key)), 3),
        "assembly_s": best_time(lambda: block(assemble(batch.gaits)), 3),
        "physics_s": best_time(lambda: block(sim.rollout(np.asarray(targets)).position), 1),
        "fitness_and_bookkeeping_s": best_time(lambda: block(tell(state, batch, rollout)), 3),
    }
    total = sum(times.values())
    return {
        "population": phase.batch,
        **times,
        "generation_s": total,
        "assembly_fraction": times["assembly_s"] / total,
        "physics_fraction": times["physics_s"] / total,
    }


# -- compilations -----------------------------------------------------------------------


def compilations(robot) -> dict:
    events: list[float] = []

    def listen(event: str, seconds: float, **kwargs) -> None:
        if event == "/jax/core/compile/backend_compile_duration":
            events.append(seconds)

    jax.monitoring.register_event_duration_secs_listener(listen)
    # Paper population sizes with the GA starting early, so that 5 generations include
    # GA phases, and short simulations: compiling does not depend on their length.
    config = paper_config(
        "gp_coevolution",
        50,
        **{"simulation.backend": "native", "evolution.startup_generations": 2},
    )
    engine = Engine.from_config(config, native_simulator(robot, config))
    state = engine.init(config.seed)
    per_step = []
    for phase in engine.schedule:
        if int(state.generation) >= 5 and phase == "legs":
            break
        before = len(events)
        state, stats = engine.step(state, phase)
        block(stats)
        per_step.append({"phase": phase, "compilations": len(events) - before})
    return {
        "steps": per_step,
        "compilations_total": len(events),
        "compile_s_total": sum(events),
        "later_generations_compile_nothing": all(
            s["compilations"] == 0
            for i, s in enumerate(per_step)
            if s["phase"] in {p["phase"] for p in per_step[:i]}
        ),
    }


# -- memory -----------------------------------------------------------------------------

MEMORY_SNIPPET = """
import json, sys
import jax

from gaitjax import config as cfg
from gaitjax.evolution.engine import Engine
from gaitjax.robot.model import load_robot
from gaitjax.sim import make_simulator
population, backend, steps = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
config = cfg.default_config("gp_coevolution", "paper")
overrides = {"evolution.population": population, "simulation.backend": backend}
if steps:
    hz = config.fitness.control_hz
    overrides.update({"fitness.startup_seconds": steps * 0.2 / hz,
                      "fitness.walking_seconds": steps * 0.8 / hz})
config = cfg.override(config, overrides)
engine = Engine.from_config(config, make_simulator(load_robot(), config.simulation))
state, stats = engine.step(engine.init(config.seed), engine.schedule[0])
jax.block_until_ready(stats)
# VmHWM: this process's resident high-water mark (ru_maxrss would include the parent's).
status = open("/proc/self/status").read().split("VmHWM:")[1].split()
print(json.dumps({"max_rss_mb": int(status[0]) / 1024}))
"""


def peak_memory(population: int, backend: str, steps: int = 0) -> float:
    out = subprocess.run(
        [sys.executable, "-c", MEMORY_SNIPPET, str(population), backend, str(steps)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])["max_rss_mb"]


# -- how the cost grows -----------------------------------------------------------------

SCALING_SNIPPET = """
import json, sys
sys.path.insert(0, sys.argv[1])
import throughput
from gaitjax.robot.model import load_robot
population, steps, max_len = (int(a) for a in sys.argv[2:5])
figures = throughput.generation_breakdown(
    load_robot(), "gp_coevolution", steps, **throughput.scaling_overrides(population, max_len)
)
status = open("/proc/self/status").read().split("VmHWM:")[1].split()
print(json.dumps({**figures, "max_rss_mb": int(status[0]) / 1024}))
"""


def scaling_overrides(population: int, max_len: int) -> dict:
    """GP co-evolution's leg population of ``population`` with trees ``max_len`` long.

    Initial trees are at most depth 4 (31 nodes) at every length, so that every
    length holds the same trees and only the programs' fixed length changes."""
    return {"evolution.population": population, "gp.max_len": max_len, "gp.init_max_depth": 4}


def scaling_point(population: int, steps: int, max_len: int) -> dict:
    """One generation of GP co-evolution, broken down, and the peak memory of the fresh
    process that ran it."""
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            SCALING_SNIPPET,
            str(HERE),
            str(population),
            str(steps),
            str(max_len),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    figures = json.loads(out.stdout.strip().splitlines()[-1])
    return {"population": population, "steps": steps, "max_len": max_len, **figures}


#: Where the cost per unit may stray from the smallest point's and still count as linear.
LINEAR_TOLERANCE = 0.15


def sweep(name: str, points: list[dict], units, cost_key: str) -> dict:
    """A sweep over one size with its cost per unit relative to the smallest point.

    Args:
        name: the size swept (``population``, ``steps`` or ``max_len``).
        points: ``scaling_point`` figures, smallest size first.
        units: the work of a point (for example simulations x control steps).
        cost_key: the seconds that should grow linearly in the size.

    Returns:
        The points with ``cost_per_unit_relative`` added, and ``linear_up_to``: the
        largest size up to which every point's cost per unit is within
        ``LINEAR_TOLERANCE`` of the smallest point's (cost grows linearly up to there).
    """
    first = points[0][cost_key] / units(points[0])
    linear_up_to = points[0][name]
    for p in points:
        p["cost_per_unit_relative"] = p[cost_key] / units(p) / first
    for p in points:
        if abs(p["cost_per_unit_relative"] - 1) > LINEAR_TOLERANCE:
            break
        linear_up_to = p[name]
    return {"size": name, "cost": cost_key, "points": points, "linear_up_to": linear_up_to}


def scaling(tiny: bool, quick: bool) -> dict:
    """Throughput and peak memory as population, simulated time and tree length grow."""
    hz = paper_config("gp_coevolution").fitness.control_hz
    if tiny:
        # One point, in one fresh process: every code path, at a test's cost.
        populations, durations, lengths = [8], [10], [64]
        base = {"population": 8, "steps": 10, "max_len": 64}
    else:
        populations = [64, 256, 1024, 4096]
        durations = [round(seconds * hz) for seconds in (2, 6, 12, 24)]
        lengths = [32, 64, 128, 256]
        base = {"population": 256, "steps": round(2 * hz), "max_len": 128}
        if quick:
            populations, durations, lengths = populations[:-1], durations[:-1], lengths[:-1]
    cache: dict[tuple, dict] = {}

    def point(**change) -> dict:
        args = {**base, **change}
        key = (args["population"], args["steps"], args["max_len"])
        if key not in cache:
            cache[key] = scaling_point(*key)
        return dict(cache[key])

    simulation_steps = lambda p: p["population"] * p["steps"]  # noqa: E731
    # The interpreter runs every slot of a program at every time sample.
    program_slots = lambda p: p["population"] * p["steps"] * p["max_len"]  # noqa: E731
    return {
        "control_hz": hz,
        "sweeps": [
            sweep(
                "population",
                [point(population=n) for n in populations],
                simulation_steps,
                "generation_s",
            ),
            sweep("steps", [point(steps=n) for n in durations], simulation_steps, "generation_s"),
            sweep(
                "max_len",
                [point(max_len=n, steps=round(12 * hz) if not tiny else 10) for n in lengths],
                program_slots,
                "assembly_s",
            ),
        ],
    }


# -- report -----------------------------------------------------------------------------


def markdown(result: dict) -> str:
    n, m = result["native"], result["mjx"]
    lines = [
        "# Throughput",
        "",
        f"Machine: {result['machine']['cpus']} CPU cores ({result['machine']['processor']}), "
        f"JAX backend {result['machine']['jax_backend']}; {result['date']}.",
        "",
        "| backend | batch | steps | bound (control steps/s) | end to end (control steps/s) "
        "| ratio |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in (("native", n), ("mjx", m)):
        lines.append(
            f"| {name} | {r['batch']} | {r['control_steps']} | "
            f"{r['bound_control_steps_per_s']:,.0f} | {r['end_to_end_control_steps_per_s']:,.0f} | "
            f"{r['ratio_to_bound']:.3f} |"
        )
    lines += [
        "",
        "One generation at paper population sizes, native backend (seconds):",
        "",
        "| algorithm | population | variation | assembly | physics | fitness + bookkeeping | "
        "assembly share |",
        "|---|---|---|---|---|---|---|",
    ]
    for algo, g in result["generation"].items():
        lines.append(
            f"| {algo} | {g['population']} | {g['variation_s']:.3f} | {g['assembly_s']:.3f} | "
            f"{g['physics_s']:.2f} | {g['fitness_and_bookkeeping_s']:.3f} | "
            f"{100 * g['assembly_fraction']:.2f} % |"
        )
    c = result["compilations"]
    lines += [
        "",
        f"Compilations over 5 generations of GP co-evolution at paper shapes: "
        f"{c['compilations_total']} ({c['compile_s_total']:.1f} s), per step "
        + ", ".join(f"{s['phase']} {s['compilations']}" for s in c["steps"])
        + f"; later generations compile nothing: {c['later_generations_compile_nothing']}.",
        "",
        "Peak memory (resident high-water mark of a process evaluating one generation):",
        "",
        "| backend | steps | population | MB |",
        "|---|---|---|---|",
    ]
    for row in result["memory"]:
        cells = (row["backend"], row["steps"], row["population"], f"{row['max_rss_mb']:,.0f}")
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    lines += scaling_markdown(result["scaling"])
    r = result["ray"]
    if r is None:
        lines += ["", "Ray: not measured (the `[cluster]` extra is not installed)."]
    else:
        lines += [
            "",
            f"Ray backend, one batch of {r['batch']} simulations x {r['steps']} control steps "
            f"on {r['cpus']} CPUs: native with 1 thread {r['native_1_thread_s']:.2f} s, 1 actor "
            f"{r['ray_1_actors_s']:.2f} s, 2 actors {r['ray_2_actors_s']:.2f} s: 2 against 1 "
            f"actor **{r['speedup_2_vs_1_actor']:.2f}x**; overhead per call "
            f"{1000 * r['ray_2_overhead_s']:.0f} ms with 2 actors, so that N hosts take "
            "about physics / N + overhead.",
        ]
    lines += ["", "Goals:", ""]
    lines += [f"- {name}: {'met' if ok else 'missed'}" for name, ok in result["goals"].items()]
    return "\n".join(lines) + "\n"


SWEEP_TITLES = {
    "population": ("population (simulations)", "generation"),
    "steps": ("simulated seconds", "generation"),
    "max_len": ("tree length (program slots)", "GP assembly"),
}


def scaling_markdown(scaling: dict) -> list[str]:
    hz = scaling["control_hz"]
    lines = [
        "",
        "How the cost grows: one generation of GP co-evolution on the native backend, each "
        "point in a fresh process.  Cost per unit is the seconds per simulated control step "
        "(per program slot and sample for tree length), relative to the sweep's smallest "
        f"point; linear means within {100 * LINEAR_TOLERANCE:.0f} % of it.",
    ]
    for s in scaling["sweeps"]:
        title, cost = SWEEP_TITLES[s["size"]]
        lines += [
            "",
            f"| {title} | population | simulated s | tree length | {cost} s | "
            "control steps/s | cost per unit | peak MB |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for p in s["points"]:
            size = p["steps"] / hz if s["size"] == "steps" else p[s["size"]]
            rate = p["population"] * p["steps"] / p["generation_s"]
            lines.append(
                f"| {size:g} | {p['population']} | {p['steps'] / hz:g} | {p['max_len']} | "
                f"{p[s['cost']]:.3f} | {rate:,.0f} | {p['cost_per_unit_relative']:.2f} | "
                f"{p['max_rss_mb']:,.0f} |"
            )
        last = s["points"][-1][s["size"]]

        def shown(size, name=s["size"]):
            return size / hz if name == "steps" else size

        upto = shown(s["linear_up_to"])
        whole = s["linear_up_to"] == last
        beyond = s["points"][-1]["cost_per_unit_relative"]
        lines += [
            "",
            f"The {cost} time grows linearly in {title} "
            + (
                "over the whole range."
                if whole
                else f"up to {upto:g}; beyond, "
                + ("slower" if beyond < 1 else "faster")
                + f" than linearly (cost per unit {beyond:.2f} at {shown(last):g})."
            ),
        ]
    return lines


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mjx-steps", type=positive_int, default=50)
    parser.add_argument("--repeats", type=positive_int, default=1)
    parser.add_argument("--quick", action="store_true", help="skip the 4,096 memory point")
    parser.add_argument(
        "--tiny",
        action="store_true",
        help="every code path at tiny sizes, in seconds (for the tests; figures meaningless)",
    )
    parser.add_argument(
        "--markdown",
        type=output_file,
        default=None,
        help="where the markdown table goes (default benchmarks/results/throughput.md; "
        "with --tiny, none unless given: a tiny run's figures mean nothing)",
    )
    args = parser.parse_args()
    steps = None
    if args.tiny:
        SIZES.update(TINY)
        steps, args.mjx_steps, args.quick = 10, 5, True

    robot = load_robot()
    result = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": {
            "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "jax_backend": jax.default_backend(),
            "devices": len(jax.devices()),
        },
        "substeps": robot.substeps,
    }
    native = end_to_end_native(robot, args.repeats, steps)
    mjx_figures = end_to_end_mjx(robot, args.mjx_steps, args.repeats)
    for figures in (native, mjx_figures):
        figures["bound_control_steps_per_s"] = figures["bound_env_steps_per_s"] / robot.substeps
        figures["ratio_to_bound"] = (
            figures["end_to_end_control_steps_per_s"] / figures["bound_control_steps_per_s"]
        )
    result["native"], result["mjx"] = native, mjx_figures
    result["generation"] = {
        a: generation_breakdown(robot, a, steps) for a in ("gp_coevolution", "gp")
    }
    result["compilations"] = compilations(robot)
    sizes = [8] if args.tiny else [64, 500] if args.quick else [64, 500, 4096]
    native_steps = steps or paper_config("gp_coevolution").fitness.total_steps
    result["memory"] = [
        {
            "backend": "native",
            "steps": native_steps,
            "population": p,
            "max_rss_mb": peak_memory(p, "native", steps or 0),
        }
        for p in sizes
    ] + [
        {
            "backend": "mjx",
            "steps": args.mjx_steps,
            "population": p,
            "max_rss_mb": peak_memory(p, "mjx", args.mjx_steps),
        }
        for p in ([] if args.tiny else sizes[:2])
    ]
    # The largest population measured (500, or 8 with --tiny).
    memory_500 = max(r["max_rss_mb"] for r in result["memory"] if r["population"] == sizes[-1])
    result["scaling"] = scaling(args.tiny, args.quick)
    if importlib.util.find_spec("ray") is None:
        result["ray"] = None  # the [cluster] extra is not installed
    else:
        import ray_scaling

        result["ray"] = (
            ray_scaling.measure(2, 20, 1) if args.tiny else ray_scaling.measure(64, 1500, 3)
        )
    result["goals"] = {
        "end to end >= 0.9 of the bound, native": native["ratio_to_bound"] >= 0.9,
        "end to end >= 0.9 of the bound, mjx": mjx_figures["ratio_to_bound"] >= 0.9,
        "GP assembly < 5 % of a generation, native": all(
            g["assembly_fraction"] < 0.05 for g in result["generation"].values()
        ),
        "later generations compile nothing": result["compilations"][
            "later_generations_compile_nothing"
        ],
        "peak memory at population 500 < 4 GB": memory_500 < 4096,
    }
    if result["ray"] is not None:
        result["goals"]["2 ray actors >= 1.8x 1 actor"] = (
            result["ray"]["speedup_2_vs_1_actor"] >= 1.8
        )
    print(json.dumps(result, indent=2))
    if args.markdown is None and not args.tiny:
        args.markdown = HERE / "results" / "throughput.md"
    if args.markdown is not None:
        args.markdown.write_text(markdown(result))


if __name__ == "__main__":
    main()
