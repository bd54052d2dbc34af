"""MJX on MuJoCo Warp (``simulation.mjx_impl=warp``): where warp-lang is installed, it
simulates what native MuJoCo does; where it is not, asking for it is one clear line."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from gaitjax.cli.run import main
from gaitjax.sim.common import SimulationConfig
from gaitjax.sim.native import NativeSimulator

HAS_WARP = importlib.util.find_spec("warp") is not None


@pytest.mark.skipif(HAS_WARP, reason="warp-lang is installed")
def test_warp_without_warp_lang_is_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--algo", "sine", "--scale", "smoke", "--backend", "mjx", "--out", str(out)]
    code = main([*argv, "--set", "simulation.mjx_impl=warp", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "pip install 'gaitjax[warp]'" in err and "Traceback" not in err
    assert not (out / "config.json").exists()


@pytest.mark.skipif(not HAS_WARP, reason="needs warp-lang (gaitjax[warp])")
def test_warp_simulates_what_native_mujoco_does(robot, reference_targets):
    from gaitjax.sim.mjx import MjxSimulator

    targets = np.asarray(reference_targets[1:, :40])  # standing, and the sanity gait
    max_speed = SimulationConfig().max_speed
    native = NativeSimulator(robot, max_speed=max_speed, nthread=1)
    try:
        expected = native.rollout(targets)
    finally:
        native.close()
    warp = MjxSimulator(robot, max_speed=max_speed, impl="warp").rollout(targets)
    # Float32 against float64 over 40 control steps of contact: micrometres apart.
    np.testing.assert_allclose(warp.position, expected.position, atol=1e-5)
    assert not np.asarray(warp.diverged).any()
