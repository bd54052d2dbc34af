"""One code path from one device to many: a run split over two devices (one process),
and over two processes joined by jax.distributed on 127.0.0.1, ends bit for bit as on
one device."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pytest

# Seven individuals in chunks of at most 4: two chunks of 4, the last padded.  One
# device runs both chunks in turn, two devices one each (gaitjax.sim.sharding).
ARGS = ["--algo", "sine", "--scale", "smoke", "--backend", "mjx", "--seed", "4"]
ARGS += ["--set", "evolution.population=7", "--set", "simulation.chunk=4", "--quiet"]


def experiment(out, *extra, env=None):
    return subprocess.Popen(
        [sys.executable, "-m", "gaitjax.experiment", *ARGS, "--out", str(out), *extra],
        env={**os.environ, **(env or {})},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(process):
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err[-2000:]


def result(run):
    """What the run computed, apart from the clock, bit for bit."""
    record = json.loads((run / "result.json").read_text())
    del record["wall_seconds"]
    history = [line.rsplit(",", 1)[0] for line in (run / "history.csv").read_text().splitlines()]
    arrays = [(run / name).read_bytes() for name in ("best_controls.npy", "best_trajectory.npy")]
    return record, history, arrays


@pytest.fixture(scope="module")
def one_device(tmp_path_factory):
    run = tmp_path_factory.mktemp("one") / "run"
    finish(experiment(run, env={"XLA_FLAGS": ""}))
    return result(run)


@pytest.mark.slow
def test_two_devices_give_the_result_of_one(one_device, tmp_path):
    run = tmp_path / "run"
    finish(experiment(run, env={"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}))
    assert result(run) == one_device


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_processes_run_one_experiment_together(one_device, tmp_path):
    run = tmp_path / "run"
    join = ["--coordinator", f"127.0.0.1:{free_port()}", "--num-processes", "2"]
    processes = [
        experiment(run, *join, "--process-id", str(i), env={"XLA_FLAGS": ""}) for i in (0, 1)
    ]
    for process in processes:
        finish(process)
    assert result(run) == one_device
    # Both processes took part in complete checkpoints, the last at the last step (the
    # earlier one is timed, so its step depends on the machine's speed).
    steps = sorted(int(p.name) for p in (run / "checkpoints").iterdir())
    assert steps[-1] == 4 and len(steps) <= 2


#: Every algorithm's smoke schedule on the stand-in physics (chunks of 3), in a process
#: of N devices; prints one digest of each final state.
_EVERY_ALGORITHM = """
import hashlib, jax, numpy as np
from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS
from gaitjax.evolution.engine import Engine
from gaitjax.sim.standin import StandInSimulator
for algo in ALGORITHMS:
    config = cfg.default_config(algo, "smoke", seed=5)
    engine = Engine.from_config(config, StandInSimulator(chunk=3))
    state = engine.init(config.seed)
    for phase in engine.schedule:
        state, _ = engine.step(state, phase)
    leaves = [np.asarray(x) for x in jax.tree.leaves(jax.device_get(state))]
    print(algo, hashlib.sha256(b"".join(x.tobytes() for x in leaves)).hexdigest())
"""


@pytest.mark.slow
def test_every_algorithm_ends_bit_for_bit_alike_on_one_and_on_two_devices():
    digests = []
    for devices in (1, 2):
        flags = f"--xla_force_host_platform_device_count={devices}"
        done = subprocess.run(
            [sys.executable, "-c", _EVERY_ALGORITHM],
            env={**os.environ, "XLA_FLAGS": flags},
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        digests.append(done.stdout.split("\n"))
    assert digests[0] == digests[1] and len(digests[0]) >= 6
