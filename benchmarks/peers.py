"""gaitjax against what a user would write instead, side by side in one run.

    python benchmarks/peers.py [--trees 1500] [--sims 32] [--steps 500] [--tiny]

Two comparisons, each on the same inputs:

- GP evaluation: the same random trees (gaitjax's ramped half-and-half, depths 2 to 6)
  over the same 1,500 time samples (12 s at 125 Hz), by gaitjax's jitted stack machine
  (``gaitjax.gp.evaluate``, one call for all trees), by DEAP the usual way (each tree
  ``gp.compile``-d to a Python function of numpy arrays, then called on the times), and
  by a plain recursive numpy evaluator.  The three agree (checked) up to float32
  against float64 rounding.
- Simulation of a population: gaitjax's native rollout (``mujoco.rollout`` on all
  cores) against the loop that a DEAP or EvoTorch user writes, one ``MjData`` per
  individual and ``mujoco.mj_step`` called from Python for every physics step.

Prints one JSON object: the seconds of each (best of 3; gaitjax's after its
compilation) and the ratios.  DEAP must be installed (``pip install deap``); without
it the DEAP figure is left out and said so.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import jax
import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from timing import best_time  # noqa: E402

from gaitjax import gp  # noqa: E402
from gaitjax.cli.args import OneLineParser, positive_int
from gaitjax.gp import program as prog  # noqa: E402
from gaitjax.robot.model import initial_state, load_robot  # noqa: E402
from gaitjax.sim.native import NativeSimulator  # noqa: E402

# -- trees as nested tuples, from gaitjax's postfix arrays ---------------------------


def to_tree(ops: np.ndarray, consts: np.ndarray):
    """A postfix program as nested tuples ``(op, children...)`` or ``(CONST, value)``."""
    stack: list = []
    for op, const in zip(ops.tolist(), consts.tolist(), strict=True):
        if op == prog.PAD:
            break
        if op == prog.CONST:
            stack.append((op, float(const)))
        elif prog.ARITY[op] == 0:
            stack.append((op,))
        else:
            args = stack[-prog.ARITY[op] :]
            del stack[-prog.ARITY[op] :]
            stack.append((op, *args))
    return stack[0]


def protected_div(x, y):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(y) < 1e-6, 1.0, np.divide(x, np.where(np.abs(y) < 1e-6, 1.0, y)))


NUMPY_OPS = {
    prog.NEG: np.negative,
    prog.SIN: np.sin,
    prog.COS: np.cos,
    prog.ADD: np.add,
    prog.SUB: np.subtract,
    prog.MUL: np.multiply,
    prog.DIV: protected_div,
    prog.MAX: np.maximum,
    prog.MIN: np.minimum,
}


def numpy_eval(tree, t: np.ndarray) -> np.ndarray:
    """The plain recursive evaluator a user writes first."""
    op = tree[0]
    if op == prog.T:
        return t
    if op == prog.PI:
        return np.full_like(t, math.pi)
    if op == prog.CONST:
        return np.full_like(t, tree[1])
    return NUMPY_OPS[op](*(numpy_eval(child, t) for child in tree[1:]))


def deap_setup():
    """DEAP's primitive set of the same functions, or None without DEAP."""
    try:
        from deap import gp as dgp
    except ImportError:
        return None
    pset = dgp.PrimitiveSet("MAIN", 1)
    pset.renameArguments(ARG0="t")
    names = {
        prog.NEG: "neg",
        prog.SIN: "sin",
        prog.COS: "cos",
        prog.ADD: "add",
        prog.SUB: "sub",
        prog.MUL: "mul",
        prog.DIV: "pdiv",
        prog.MAX: "max",
        prog.MIN: "min",
    }
    for op, name in names.items():
        pset.addPrimitive(NUMPY_OPS[op], int(prog.ARITY[op]), name=name)
    return dgp, pset, names


def deap_tree(tree, dgp, pset, names):
    """The same tree as DEAP's prefix ``PrimitiveTree``."""
    primitives = {p.name: p for arity in pset.primitives.values() for p in arity}
    nodes = []

    def walk(node):
        op = node[0]
        if op == prog.T:
            nodes.append(pset.mapping["t"])
        elif op in (prog.PI, prog.CONST):
            value = math.pi if op == prog.PI else node[1]
            nodes.append(dgp.Terminal(value, False, object))
        else:
            nodes.append(primitives[names[op]])
            for child in node[1:]:
                walk(child)

    walk(tree)
    return dgp.PrimitiveTree(nodes)


# -- the comparisons ------------------------------------------------------------------


def gp_evaluation(trees: int, repeats: int) -> dict:
    config = gp.GPConfig()
    programs = gp.ramped_half_and_half(
        jax.random.PRNGKey(0),
        (trees,),
        max_len=config.max_len,
        min_depth=config.init_min_depth,
        max_depth=config.init_max_depth,
    )
    times = (np.arange(1500) / 125).astype(np.float32)
    evaluate = jax.jit(gp.evaluate)
    jax.block_until_ready(evaluate(programs, times))  # compiled once
    out = {"trees": trees, "time_samples": len(times)}
    out["gaitjax_s"] = best_time(
        repeats=repeats, fn=lambda: jax.block_until_ready(evaluate(programs, times))
    )
    ops, consts = np.asarray(programs.ops), np.asarray(programs.consts)
    nested = [to_tree(o, c) for o, c in zip(ops, consts, strict=True)]
    t64 = times.astype(np.float64)
    out["numpy_recursive_s"] = best_time(
        repeats=repeats, fn=lambda: [numpy_eval(n, t64) for n in nested]
    )
    reference = np.asarray(evaluate(programs, times), np.float64)
    mine = np.stack([np.broadcast_to(numpy_eval(n, t64), t64.shape) for n in nested])
    out["agree_numpy"] = _agree(reference, mine)
    deap = deap_setup()
    if deap is None:
        out["deap"] = "not installed (pip install deap)"
        return out
    dgp, pset, names = deap
    dtrees = [deap_tree(n, dgp, pset, names) for n in nested]

    def deap_run():
        # DEAP's way: compile each tree to a function, then call it on the times.
        return [dgp.compile(tree, pset)(t64) for tree in dtrees]

    out["deap_compile_and_call_s"] = best_time(repeats=repeats, fn=deap_run)
    values = np.stack([np.broadcast_to(v, t64.shape) for v in deap_run()])
    out["agree_deap"] = _agree(reference, values)
    out["deap_over_gaitjax"] = out["deap_compile_and_call_s"] / out["gaitjax_s"]
    out["numpy_over_gaitjax"] = out["numpy_recursive_s"] / out["gaitjax_s"]
    return out


def _agree(float32: np.ndarray, float64: np.ndarray) -> float:
    """The share of finite values that agree to float32 rounding (chaotic trees may
    amplify it; most agree)."""
    finite = np.isfinite(float32) & np.isfinite(float64)
    close = np.isclose(float32, float64, rtol=1e-3, atol=1e-3) & finite
    return round(float(close.sum() / max(finite.sum(), 1)), 4)


def simulation(sims: int, steps: int, repeats: int) -> dict:
    robot = load_robot()
    rng = np.random.default_rng(0)
    targets = rng.uniform(-0.5, 0.5, (sims, steps, 12)).astype(np.float32)
    threads = os.cpu_count() or 1
    native = NativeSimulator(robot, max_speed=20.0, nthread=threads, chunk=0)
    out = {"simulations": sims, "control_steps": steps, "threads": threads}
    out["gaitjax_native_s"] = best_time(repeats=repeats, fn=lambda: native.physics(targets))
    native.close()
    model, x0, sub = robot.model, initial_state(robot.model), robot.substeps

    def python_loop():
        for individual in range(sims):
            data = mujoco.MjData(model)
            mujoco.mj_setState(model, data, x0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            for k in range(steps):
                data.ctrl[:] = targets[individual, k]
                for _ in range(sub):
                    mujoco.mj_step(model, data)

    out["python_mj_step_loop_s"] = best_time(repeats=repeats, fn=python_loop)
    out["loop_over_gaitjax"] = out["python_mj_step_loop_s"] / out["gaitjax_native_s"]
    out["loop_over_gaitjax_per_core"] = out["loop_over_gaitjax"] / threads
    return out


def main() -> None:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trees", type=positive_int, default=1500, help="GP trees (default 1,500)")
    parser.add_argument("--sims", type=positive_int, default=32, help="simulations (default 32)")
    parser.add_argument(
        "--steps", type=positive_int, default=500, help="control steps (default 500)"
    )
    parser.add_argument("--repeats", type=positive_int, default=3)
    parser.add_argument("--tiny", action="store_true", help="20 trees, 2 simulations of 20 steps")
    args = parser.parse_args()
    if args.tiny:
        args.trees, args.sims, args.steps, args.repeats = 20, 2, 20, 1
    result = {
        "gp_evaluation": gp_evaluation(args.trees, args.repeats),
        "simulation": simulation(args.sims, args.steps, args.repeats),
    }
    print(json.dumps(result, indent=2, default=lambda v: round(float(v), 4)))


if __name__ == "__main__":
    main()
