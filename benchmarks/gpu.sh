#!/usr/bin/env bash
# The GPU check, for a machine with one accelerator, in under 10 minutes.
#
#   bash benchmarks/gpu.sh            # from the repository root, with gaitjax installed
#   bash benchmarks/gpu.sh --tiny     # the same code paths at toy sizes (any machine)
#
# 1. MJX rollout throughput at batches 500, 4,096 and 16,384 (100 control steps each,
#    the rate per step does not depend on the length), beside native MuJoCo on the
#    host's cores, from benchmarks/rollout_throughput.py;
# 2. one paper-scale generation of GP co-evolution's leg phase on MJX, end to end
#    (500 legs x 12 s, assembly + physics + fitness + variation), timed after its
#    compilation (the first step);
# 3. where warp-lang is installed (gaitjax[warp]), MJX on MuJoCo Warp against native
#    MuJoCo and MJX's JAX implementation on 24 committed gaits
#    (benchmarks/warp_agreement.py).
# Prints the accelerator's name first; every figure comes from this one run.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
$PY -c "import jax; print('devices:', jax.devices())"
if [ "${1:-}" = "--tiny" ]; then
  $PY benchmarks/rollout_throughput.py --tiny
  export GPU_CHECK_SCALE=smoke
else
  timeout 300 $PY benchmarks/rollout_throughput.py --steps 100 --native-batch 256 \
      --mjx-steps 100 --mjx-batches 500 4096 16384 --repeats 2
fi
timeout 240 $PY - <<'PY'
import json, os, time
import jax
from gaitjax import config as cfg
from gaitjax.engine import Engine
from gaitjax.robot import load_robot
from gaitjax.sim import make_simulator

scale = os.environ.get("GPU_CHECK_SCALE", "paper")
config = cfg.override(cfg.default_config("gp_coevolution", scale), {"simulation.backend": "mjx"})
robot = load_robot(config.simulation.model_file, config.fitness.control_hz)
engine = Engine.from_config(config, make_simulator(robot, config.simulation))
state = engine.init(0)
phase = engine.schedule[0]
start = time.perf_counter()
state, stats = engine.step(state, phase)
jax.block_until_ready(stats)
compile_and_first = time.perf_counter() - start
start = time.perf_counter()
state, stats = engine.step(state, phase)
jax.block_until_ready(stats)
generation = time.perf_counter() - start
batch = config.evolution.population
print(json.dumps({f"{scale}_generation": {"population": batch,
      "control_steps": config.fitness.total_steps,
      "first_step_s": round(compile_and_first, 2), "generation_s": round(generation, 3),
      "simulations_per_s": round(batch / generation, 1)}}))
PY
if [ "${1:-}" = "--tiny" ]; then
  $PY benchmarks/warp_agreement.py --tiny
elif $PY -c "import warp" 2>/dev/null; then
  timeout 150 $PY benchmarks/warp_agreement.py --gaits 24
else
  echo "warp-lang is not installed: the Warp agreement is skipped"
fi
