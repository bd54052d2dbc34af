"""The grid on a local Ray cluster of 2 CPUs: the same results as the local runner, and a
run whose worker dies is retried and resumes to the same end."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="the cluster extra (pip install 'gaitjax[cluster]')")

from gaitjax.runs.grid import main  # noqa: E402

GRID = ["--scale", "smoke", "--seeds", "1", "--algos", "sine", "sine_composite"]


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def outcome(run):
    result = json.loads((run / "result.json").read_text())
    return result["fitness"], result["gait"], np.load(run / "best_controls.npy").tobytes()


def test_the_grid_on_ray_gives_the_local_runner_s_results(cluster, tmp_path):
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert main([*GRID, "--jobs", "2", "--results", str(local)]) == 0
    assert main([*GRID, "--ray", "auto", "--results", str(remote)]) == 0
    for algo in ("sine", "sine_composite"):
        a, b = (folder / "smoke" / algo / "seed0" for folder in (local, remote))
        assert outcome(a) == outcome(b), algo
    # Started again, the grid finds everything done.
    assert main([*GRID, "--ray", "auto", "--results", str(remote)]) == 0


@pytest.mark.skipif(
    not (shutil.which("pgrep") and shutil.which("ps")), reason="needs pgrep and ps (procps)"
)
def test_a_run_whose_worker_dies_is_retried_and_resumes_to_the_same_end(cluster, tmp_path):
    grid = ["--scale", "smoke", "--seeds", "1", "--algos", "sine"]
    grid += ["--set", "evolution.generations=12", "--set", "run.checkpoint_every=1"]
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert main([*grid, "--jobs", "1", "--results", str(local)]) == 0
    run = remote / "smoke" / "sine" / "seed0"
    killed = []

    def kill_the_worker_midway():
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not killed:
            history = run / "history.csv"
            if history.exists() and len(history.read_text().splitlines()) >= 4:
                found = subprocess.run(["pgrep", "-f", str(run)], capture_output=True, text=True)
                experiment = int(found.stdout.split()[0])
                worker = int(
                    subprocess.run(
                        ["ps", "-o", "ppid=", "-p", str(experiment)], capture_output=True, text=True
                    ).stdout
                )
                os.kill(worker, signal.SIGKILL)
                killed.append((worker, experiment))
            time.sleep(0.2)

    killer = threading.Thread(target=kill_the_worker_midway)
    killer.start()
    assert main([*grid, "--ray", "auto", "--results", str(remote)]) == 0
    killer.join()
    assert killed, "the run ended before its worker could be killed"
    log = (remote / "smoke" / "logs" / "sine-seed0.log").read_text()
    assert "--resume" in log  # the retry resumed the run the first task began
    assert outcome(local / "smoke" / "sine" / "seed0") == outcome(run)


def test_the_ray_backend_simulates_as_the_native_one_on_two_actors(
    cluster, robot, simulators, reference_targets, tmp_path
):
    from gaitjax.sim.ray_actors import RaySimulator

    sim = RaySimulator(robot, max_speed=20.0, actors=2, nthread=1)
    try:
        raw = sim.physics(reference_targets.astype(np.float32))
        native = simulators["native"].physics(reference_targets.astype(np.float32))
        np.testing.assert_array_equal(raw, native)
    finally:
        sim.close()
    # A whole run on the ray backend ends as on the native one, and says which it used.
    from gaitjax.cli.run import main as experiment

    argv = ["--algo", "sine_composite", "--scale", "smoke", "--seed", "2", "--quiet"]
    for backend in ("native", "ray"):
        assert experiment([*argv, "--backend", backend, "--out", str(tmp_path / backend)]) == 0
    assert outcome(tmp_path / "native") == outcome(tmp_path / "ray")
    assert json.loads((tmp_path / "ray" / "config.json").read_text())["backend"] == "ray"
