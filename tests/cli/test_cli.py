"""The ``gaitjax`` command, ``--help``, ``--print-config``, the compilation cache, the
Python API of ``gaitjax/__init__.py`` and the package as a wheel installs it."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import gaitjax
from gaitjax import config as cfg
from gaitjax.__main__ import COMMANDS
from gaitjax.__main__ import main as gaitjax_main
from gaitjax.cli.run import main as experiment_main
from gaitjax.runs import compile_cache as jit_cache
from tests.shared import ROOT


def test_every_config_key_has_a_type_a_default_and_a_meaning():
    helps = cfg.key_help(cfg.default_config())
    assert [h.key for h in helps] == cfg.keys()
    for h in helps:
        assert h.kind in ("int", "float", "bool", "text", "float,float"), h
        assert len(h.meaning) > 10 and h.meaning.endswith("."), h


def test_help_lists_every_settable_key_with_its_meaning(capsys):
    with pytest.raises(SystemExit) as done:
        experiment_main(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    for h in cfg.key_help(cfg.default_config()):
        if h.key not in cfg.PRESET_KEYS:
            assert f"  {h.key} ({h.kind}, " in text
    assert "the main population: single-leg patterns" in text  # a docstring's words
    assert "{smoke,quick,medium,paper}" in text  # sizes in order
    assert "``" not in text  # docstrings' literal marks are not printed


def test_print_config_shows_the_resolved_config_and_runs_nothing(capsys, tmp_path):
    argv = ["--algo", "sine", "--scale", "smoke", "--set", "sine.eta=7", "--print-config"]
    assert experiment_main([*argv, "--out", str(tmp_path / "r")]) == 0
    shown = json.loads(capsys.readouterr().out)
    expected = cfg.override(cfg.default_config("sine", "smoke"), {"sine.eta": 7.0})
    assert shown == json.loads(json.dumps(cfg.as_dict(expected)))
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("algo", ["sine", "gp_coevolution"])
def test_print_config_names_the_settings_its_algorithm_does_not_read(algo, capsys):
    assert experiment_main(["--algo", algo, "--print-config"]) == 0
    err = capsys.readouterr().err.strip()
    unread = err.split(" does not read ")[1].split(" (")[0].split(", ")
    config = cfg.default_config(algo)
    for key in cfg.keys(config):
        named = key in unread or f"{key.split('.')[0]}.*" in unread
        assert named == (not cfg.run_reads(config, key)), key
    assert len(err.splitlines()) == 1


def test_a_set_setting_the_run_does_not_read_is_said_in_a_warning(capsys):
    argv = ["--algo", "sine", "--print-config", "--set", "gait.period=7"]
    assert experiment_main([*argv, "--set", "primitive.generations=3"]) == 0
    err = capsys.readouterr().err
    for key in ("gait.period", "primitive.generations"):
        assert f"warning: sine does not read {key}: --set {key}= has no effect" in err, err
    assert experiment_main(["--algo", "gp", "--print-config", "--set", "gait.period=7"]) == 0
    assert "warning" not in capsys.readouterr().err  # GP's cyclic time reads it


@pytest.mark.parametrize("algo", ["sine", "gp_coevolution"])
def test_the_progress_display_names_the_compile_and_draws_each_state_once(algo, tmp_path, capsys):
    argv = ["--algo", algo, "--scale", "smoke", "--backend", "native", "--seed", "3"]
    assert experiment_main([*argv, "--out", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err
    assert len(re.findall(r"compiled and ran the first step in \d+\.\d s", err)) == 1
    frames = [f for f in re.split(r"[\r\n]+", err) if "step" in f and "|" in f]
    assert frames and all("block edges" in f for f in frames), frames  # no bare frame
    # The bar counts steps (a co-evolution GA phase is a step without a generation of
    # its own): 100 % is drawn once, at the end.
    assert sum("100%" in f for f in frames) == 1 and "100%" in frames[-1], frames


def test_a_reader_that_goes_away_ends_the_command_quietly():
    # ``gaitjax run --print-config | head``: the pipe is closed before the command
    # writes, so the write fails every time, not only when the output outgrows the pipe.
    command = [sys.executable, "-m", "gaitjax", "run", "--algo", "gp", "--print-config"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "rror" not in err, err


def test_the_gaitjax_command_lists_and_dispatches_its_subcommands(capsys):
    assert gaitjax_main(["--help"]) == 0
    listing = capsys.readouterr().out
    assert all(f"  {name}" in listing for name in COMMANDS)
    assert gaitjax_main(["rum"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "unknown command 'rum'" in error
    assert gaitjax_main([]) == 2
    assert "usage: gaitjax COMMAND" in capsys.readouterr().err
    assert gaitjax_main(["run", "--algo", "gp", "--scale", "smoke", "--print-config"]) == 0
    assert json.loads(capsys.readouterr().out)["algo"] == "gp"
    with pytest.raises(SystemExit) as done:
        gaitjax_main(["grid", "--seeds", "x"])
    assert done.value.code == 2
    assert capsys.readouterr().err.startswith("gaitjax grid: error: ")


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(jit_cache.VARIABLE, "off")
    assert jit_cache.directory() is None
    monkeypatch.setenv(jit_cache.VARIABLE, str(tmp_path / "c"))
    assert jit_cache.directory() == tmp_path / "c"
    monkeypatch.delenv(jit_cache.VARIABLE)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert jit_cache.directory() == tmp_path / "xdg" / "gaitjax" / "jax"
    assert jit_cache.machine_tag() == jit_cache.machine_tag()  # one name per machine


def test_an_unusable_cache_folder_is_a_warning_not_a_failure(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert jit_cache.enable(blocker / "cache", "gaitjax run") is None
    warning = capsys.readouterr().err
    assert (
        warning.startswith("gaitjax run: warning: compilation cache off")
        and warning.count("\n") == 1
    )


def test_the_api_exports_what_it_lists_and_imports_no_jax():
    assert gaitjax.__all__ == sorted(gaitjax._EXPORTS)
    for name in gaitjax.__all__:
        assert getattr(gaitjax, name) is not None
    code = "import sys, gaitjax; print('jax' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
    with pytest.raises(AttributeError):
        gaitjax.no_such_thing  # noqa: B018


def _readme_python_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Python API\n", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_python_example_runs_and_runs_again(tmp_path):
    runs = [
        subprocess.run(
            [sys.executable, "-c", _readme_python_example()],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        for _ in range(2)
    ]
    for done in runs:
        assert done.returncode == 0, done.stderr[-3000:]
    # The second finds the run done: the same printed result, no generation redone.
    assert runs[0].stdout.splitlines()[-2:] == runs[1].stdout.splitlines()[-2:]
    assert len(runs[1].stdout.splitlines()) == 2, runs[1].stdout
    done = runs[0]
    run = tmp_path / "runs" / "mine"
    assert (run / "result.json").is_file()
    assert "True" in done.stdout
    # No file gaitjax writes names the machine's folders: a moved run reads the same.
    # (Orbax's commit markers note where orbax wrote them; only their presence counts.)
    for path in run.rglob("*"):
        if path.is_file() and path.name != "commit_success.txt":
            assert str(tmp_path).encode() not in path.read_bytes(), path


def test_a_readable_gait_evaluates_as_its_genome():
    config = cfg.default_config("gp_composite", "smoke")
    builder = gaitjax.make_builder(config)
    description = {
        "leg": ["sin(pi * t) * 0.6", "0.8", "cos(pi * t) * 0.4"],
        "coordination": {"direction": [0, 1, 0, 1], "phase": [0, 0.5, 0.5, 0]},
    }
    gait = builder.from_description(description)
    assert builder.describe(gait)["leg"] == description["leg"]
    for bad, needle in [
        ({"leg": ["t", "t"], "coordination": description["coordination"]}, "3 joint"),
        (
            {
                "leg": description["leg"],
                "coordination": {"direction": [2, 0, 0, 0], "phase": [0] * 4},
            },
            "0 or 1",
        ),
        ({"legs": []}, "a gait is"),
        ({"joints": ["t +"] * 12}, "position"),
    ]:
        with pytest.raises(ValueError, match=needle):
            builder.from_description(bad)


def test_the_wheel_ships_the_model_and_runs_outside_the_checkout(tmp_path):
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "-q",
            "-w",
            str(tmp_path / "dist"),
            str(ROOT),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = (tmp_path / "dist").glob("gaitjax-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "gaitjax/assets/crab_quadruped.xml" in names and "gaitjax/py.typed" in names
    entry = (
        zipfile.ZipFile(wheel)
        .read(next(n for n in names if n.endswith("entry_points.txt")))
        .decode()
    )
    assert "gaitjax = gaitjax.__main__:main" in entry
    site = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "-q",
            "--target",
            str(site),
            str(wheel),
        ],
        check=True,
        capture_output=True,
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run(
        [sys.executable, "-c", "import gaitjax.robot.model as r; print(r.DEFAULT_MODEL_FILE)"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert Path(where).is_relative_to(site) and Path(where).is_file()
    demo = subprocess.run(
        [sys.executable, "-m", "gaitjax", "demo", "--backend", "native"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert demo.returncode == 0, demo.stderr[-2000:]
    assert "the sanity gait ends at" in demo.stdout


def test_a_cache_folder_that_is_no_text_is_a_warning(tmp_path, capsys):
    odd = Path(os.fsdecode(os.fsencode(str(tmp_path)) + b"/bad\xffbyte"))
    assert jit_cache.enable(odd, "gaitjax run") is None
    assert "compilation cache off" in capsys.readouterr().err


def test_a_bad_mujoco_gl_is_one_line_before_mujoco_starts(monkeypatch, capsys):
    monkeypatch.setenv("MUJOCO_GL", "bogus")
    assert gaitjax_main(["demo"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "MUJOCO_GL='bogus' is not one of" in error


def test_the_grid_chooses_seeds_and_algorithms_itself(tmp_path, capsys):
    for item in ("seed=5", "algo=sine", "scale=paper"):
        with pytest.raises(SystemExit) as done:
            gaitjax_main(["grid", "--results", str(tmp_path), "--set", item])
        assert done.value.code == 2
        assert "is the grid's to choose" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_the_grid_refuses_a_backend_that_cannot_run_before_any_run(tmp_path, capsys):
    argv = ["grid", "--results", str(tmp_path), "--scale", "smoke", "--seeds", "1"]
    with pytest.raises(SystemExit) as done:
        gaitjax_main([*argv, "--algos", "sine", "--set", "simulation.mjx_impl=warp"])
    assert done.value.code == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "an implementation of the mjx backend" in error
    assert not any(tmp_path.iterdir())


def test_the_grid_refuses_a_setting_given_twice_before_any_run(tmp_path, capsys):
    argv = ["grid", "--results", str(tmp_path), "--scale", "smoke", "--seeds", "1"]
    twice = ["--set", "evolution.generations=3", "--set", "evolution.generations=4"]
    with pytest.raises(SystemExit) as done:
        gaitjax_main([*argv, "--algos", "sine", *twice])
    assert done.value.code == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "is given twice" in error
    assert not any(tmp_path.iterdir())


def test_readable_gaits_that_are_not_of_the_algorithm_are_refused():
    gp_config = cfg.default_config("gp_composite", "smoke")
    coordination = {"direction": [0, 1, 0, 1], "phase": [0, 0.5, 0.5, 0]}
    leg = ["t", "0.8", "t"]
    for bad, needle in [
        ({"leg": leg, "joints": leg * 4, "coordination": coordination}, "not both"),
        ({"leg": leg, "coordination": {**coordination, "direction": [0.7, 1, 1, 1]}}, "0 or 1"),
        ({"leg": leg, "coordination": {**coordination, "direction": ["1", 0, 0, 0]}}, "0 or 1"),
        ({"leg": [5, None, "t"], "coordination": coordination}, "formulas"),
        ({"joints": leg * 4}, "not a gait of gp_composite"),
        ({"leg": leg, "coordination": coordination, "junk": 1}, "nothing else"),
        ({"leg": leg, "coordination": {**coordination, "x": 1}}, "nothing else"),
        ({"leg": leg, "coordination": {**coordination, "phase": ["0", "0.5", 0, 0]}}, "phases"),
        ({"leg": leg, "coordination": {**coordination, "phase": [True, 0, 0, 0]}}, "phases"),
        ({"leg": [], "coordination": coordination}, "non-empty list"),
        ({"leg": None, "coordination": coordination}, "non-empty list"),
        ({"leg": ["\u0663", "t", "t"], "coordination": coordination}, "unexpected character"),
    ]:
        with pytest.raises(ValueError, match=needle):
            gaitjax.evaluate_gait(bad, gp_config)
    sine_config = cfg.default_config("sine", "smoke")
    joint = {"amplitude": 0.1, "centre": 0.2, "frequency": 1.0, "phase": 0.0}
    with pytest.raises(ValueError, match="finite"):
        gaitjax.evaluate_gait({"joints": [{**joint, "centre": float("nan")}] * 12}, sine_config)
    with pytest.raises(ValueError, match="Config"):
        gaitjax.evaluate_gait({"joints": [joint] * 12}, {"algo": "sine"})
    for bad, needle in [
        ({**joint, "amplitude": "0.3"}, "as numbers"),
        ({**joint, "amplitude": True}, "as numbers"),
        ({**joint, "foo": 1}, "nothing else"),
        ({**joint, "amplitude": 100}, "outside their bounds"),
        ({**joint, "frequency": -1}, "outside their bounds"),
        ({**joint, "phase": 1e30}, "outside their bounds"),
        ({**joint, "amplitude": 10**400}, "finite float32"),
    ]:
        with pytest.raises(ValueError, match=needle):
            gaitjax.evaluate_gait({"joints": [bad] * 12}, sine_config)


def test_the_grid_on_ray_without_ray_is_one_line(monkeypatch, tmp_path, capsys):
    import sys

    from gaitjax.runs.grid import main as grid

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(SystemExit) as exit_:
        grid(["--scale", "smoke", "--seeds", "1", "--ray", "auto", "--results", str(tmp_path)])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "pip install 'gaitjax[cluster]'" in err and "Traceback" not in err
    assert err.count("\n") == 1


def test_a_ctrl_c_during_the_commands_import_is_held_then_ends_it(monkeypatch, capsys):
    import importlib
    import signal

    import gaitjax.__main__ as entry
    from gaitjax.cli import args

    real = importlib.import_module

    def import_pressed(name):  # the key pressed while JAX is being imported
        os.kill(os.getpid(), signal.SIGINT)
        return real(name)

    monkeypatch.setattr(args.importlib, "import_module", import_pressed)
    # As at a terminal, whatever the process that runs the tests was started with.
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert entry.main(["run", "--algo", "gp", "--print-config"]) == 130
        assert capsys.readouterr().err == "gaitjax run: interrupted\n"
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back
    finally:
        signal.signal(signal.SIGINT, before)


def test_a_ctrl_c_while_the_experiment_module_starts_ends_it_in_one_line(tmp_path):
    """``python -m gaitjax.experiment``, as the grid starts its runs: a Ctrl-C while it
    imports JAX once landed in a callback of JAX's that swallowed it, and the run went
    on to its end."""
    import signal
    import subprocess
    import time

    command = [sys.executable, "-m", "gaitjax.experiment", "--algo", "sine", "--scale", "smoke"]
    command += ["--out", str(tmp_path / "run"), "--quiet"]
    child = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(0.6)  # importing: measured swallowed at 0.3 to 1.0 s
    child.send_signal(signal.SIGINT)
    err = child.communicate(timeout=120)[1]
    assert child.returncode == 130, err
    assert err.count("\n") == 1 and "interrupted" in err, err


def test_a_compile_cache_entry_that_is_a_fifo_is_removed_not_waited_on(tmp_path):
    """JAX opens an entry and would wait for ever on a fifo in its place."""
    (tmp_path / "jit_step-abc-cache").write_bytes(b"program")
    os.mkfifo(tmp_path / "jit_ask-def-cache")
    (tmp_path / "jit_ask-def-atime").symlink_to("/dev/zero")
    os.mkfifo(tmp_path / "not-ours")
    (tmp_path / "jit_tell-ghi-cache").symlink_to(tmp_path / "elsewhere")  # JAX writes there
    assert jit_cache._remove_unreadable_entries(tmp_path) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["jit_step-abc-cache", "not-ours"]
