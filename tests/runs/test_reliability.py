"""Reliability: bad input fails cleanly, killed runs resume exactly, damaged checkpoints
fall back, diverged physics never poisons a run, and fuzzed input never crashes."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gaitjax.gp as gp
from gaitjax import config as cfg
from gaitjax.cli.run import build_parser, main, resolve_config
from gaitjax.errors import UsageError
from gaitjax.robot.model import DEFAULT_MODEL_FILE
from gaitjax.runs.checkpoint import Checkpointer
from gaitjax.runs.loop import run_experiment
from gaitjax.runs.rundir import read_history

SMOKE = ["--algo", "gp_coevolution", "--scale", "smoke", "--backend", "native", "--seed", "5"]
#: A checkpoint after every step, so that kills and damage hit many of them.
EVERY_STEP = ["--set", "run.checkpoint_every=1"]


def exit_code(argv: list[str]) -> int:
    """``main``'s exit status; argparse's own errors arrive as SystemExit."""
    try:
        return main(argv)
    except SystemExit as exit_info:
        return int(exit_info.code)


def listing(directory: Path) -> dict[str, float]:
    return {str(p): p.stat().st_mtime_ns for p in sorted(directory.rglob("*"))}


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    """An uninterrupted native smoke run of GP co-evolution, seed 5."""
    run = tmp_path_factory.mktemp("reference") / "run"
    assert main([*SMOKE, "--out", str(run), "--quiet"]) == 0
    return run


def same_result(a: Path, b: Path) -> None:
    ra, rb = (json.loads((r / "result.json").read_text()) for r in (a, b))
    for key in ("fitness", "distance", "penalty", "gait", "simulations", "final_xy"):
        assert ra[key] == rb[key], key
    np.testing.assert_array_equal(
        np.load(a / "best_controls.npy"), np.load(b / "best_controls.npy")
    )


# -- bad input ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--algo", "gp_coevolutoin"], "invalid choice"),
        (["--scale", "huge"], "invalid choice"),
        (["--set", "evolution.populaton=5"], "did you mean evolution.population"),
        (["--set", "evolution.population=-3"], "population must be at least 2"),
        (["--set", "evolution.generations=0"], "generations must be at least 1"),
        (["--set", "evolution.population=ten"], "cannot read 'ten' as a whole number"),
        (["--set", "evolution.coordination_children=60"], "must not exceed"),
        (["--set", "evolution.coordination_candidates=900"], "must not exceed"),
        (["--set", "fitness.walking_seconds=-1"], "walking_seconds must be greater than 0"),
        (["--set", "simulation.model_file=/no/such/model.xml"], "model file not found"),
        (["--set", "population"], "--set takes KEY=VALUE"),
        (["--seed", "x"], "'x' is not a whole number"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(args, message, tmp_path, capsys):
    out = tmp_path / "run"
    assert exit_code([*SMOKE, "--out", str(out), "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_out_holding_a_run_is_refused_and_untouched(reference_run, capsys):
    before = listing(reference_run)
    assert main([*SMOKE, "--out", str(reference_run), "--quiet"]) == 2
    assert "already holds a run; use --resume" in capsys.readouterr().err
    assert listing(reference_run) == before


def test_resume_with_other_settings_names_the_keys(reference_run, capsys):
    before = listing(reference_run)
    args = ["--resume", str(reference_run), "--algo", "gp", "--set", "evolution.population=9"]
    assert main([*args, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "algo" in err and "evolution.population" in err and err.count("\n") == 1
    assert listing(reference_run) == before


def test_resume_of_a_directory_without_a_run(tmp_path, capsys):
    assert main(["--resume", str(tmp_path), "--quiet"]) == 2
    assert "holds no run to resume" in capsys.readouterr().err


# -- crash safety ---------------------------------------------------------------------


def test_killed_five_times_and_resumed_ends_as_an_uninterrupted_run(reference_run, tmp_path):
    run = tmp_path / "run"
    rng = random.Random(0)
    # Without the compilation cache: a warm cache makes a smoke run finish within the
    # sleeps below, before any kill; the kills are timed for a run that compiles.
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "GAITJAX_COMPILE_CACHE": "off"}
    kills = 0
    while kills < 5:
        # Resume whenever the killed process got as far as writing its config.
        args = (
            ["--resume", str(run)]
            if (run / "config.json").exists()
            else [*SMOKE, *EVERY_STEP, "--out", str(run)]
        )
        process = subprocess.Popen(
            [sys.executable, "-m", "gaitjax.experiment", *args, "--quiet"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        # Startup (imports, compiling) takes a few seconds, a smoke run a few more.
        time.sleep(rng.uniform(2.0, 9.0))
        if process.poll() is not None:
            assert process.returncode == 0, process.stderr.read().decode()
            break  # finished before the kill; start over from a fresh directory
        process.send_signal(signal.SIGKILL)
        process.wait()
        kills += 1
        for name in ("history.csv", "config.json"):
            if (run / name).exists():  # never half-written
                assert (run / name).read_text().endswith("\n")
    final = subprocess.run(
        [sys.executable, "-m", "gaitjax.experiment", "--resume", str(run), "--quiet"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert final.returncode == 0, final.stderr
    assert kills == 5
    same_result(reference_run, run)


def run_after_steps(run, steps: int) -> subprocess.Popen:
    """A smoke run started in a child process, returned once its history holds
    ``steps`` steps and it still runs (to be interrupted there)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "gaitjax.experiment", *SMOKE, "--out", str(run), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        # Compiling each phase as it first comes keeps the steps slow enough to catch
        # the run between its steps and its end; a warm cache would not.
        env={**os.environ, "GAITJAX_COMPILE_CACHE": "off"},
    )
    history = run / "history.csv"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and process.poll() is None:
        if history.exists() and len(history.read_text().splitlines()) >= steps + 1:  # + header
            break
        time.sleep(0.05)
    assert process.poll() is None, "the run ended before it could be interrupted"
    return process


def test_sigterm_checkpoints_the_last_step_and_resumes_to_the_same_result(reference_run, tmp_path):
    """With the default (timed) checkpoints a smoke run writes none before its end:
    SIGTERM must checkpoint the step it reached, so that no finished step is lost."""
    run = tmp_path / "run"
    process = run_after_steps(run, 2)
    history = run / "history.csv"
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGTERM, err
    assert f"continue with --resume {run}" in err and "Traceback" not in err
    steps = Checkpointer(run / "checkpoints").steps()
    rows = read_history(history)
    assert steps and steps[-1] == len(rows) >= 2  # the checkpoint is the last row's step
    assert main(["--resume", str(run), "--quiet"]) == 0
    same_result(reference_run, run)


@pytest.mark.slow
def test_a_second_ctrl_c_stops_at_once_in_one_line_and_the_run_resumes(reference_run, tmp_path):
    """The first Ctrl-C asks for a checkpoint at the step's end; the second stops the
    process at once, with one line and no traceback, wherever it lands (it raised, and
    once in six tries landed in a JAX callback that printed a traceback)."""
    run = tmp_path / "run"
    process = run_after_steps(run, 1)
    process.send_signal(signal.SIGINT)
    time.sleep(0.01)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGINT, err
    # Where the first one's stop was done before the second came (or the two came
    # while the process was inside XLA, where Python sees them as one), the run
    # stopped as for one Ctrl-C; either way one line, and no traceback.
    said = ("stopped at once by a second signal", "interrupted; continue with --resume")
    assert any(line in err for line in said) and err.count("\n") == 1, err
    assert main(["--resume", str(run), "--quiet"]) == 0
    same_result(reference_run, run)


def test_an_interrupt_before_the_first_checkpoint_leaves_a_resumable_directory(
    reference_run, tmp_path, monkeypatch, capsys
):
    import gaitjax.runs.loop

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    # Ctrl-C while the checkpoint folder is being made: config.json is already there.
    monkeypatch.setattr(gaitjax.runs.loop, "Checkpointer", interrupt)
    run = tmp_path / "run"
    assert main([*SMOKE, "--out", str(run), "--quiet"]) == 128 + signal.SIGINT
    assert f"continue with --resume {run}" in capsys.readouterr().err
    monkeypatch.undo()
    assert main(["--resume", str(run), "--quiet"]) == 0
    same_result(reference_run, run)


def _damage(step_dir: Path) -> None:
    for path in (step_dir / "state").rglob("*"):
        if path.is_file():
            path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 3])


def test_a_damaged_latest_checkpoint_falls_back_to_the_previous_one(
    reference_run, tmp_path, stop_after
):
    run = tmp_path / "run"
    config = resolve_config(build_parser().parse_args([*SMOKE, *EVERY_STEP]))
    assert not run_experiment(config, run, callback=stop_after(4)).finished
    steps = Checkpointer(run / "checkpoints").steps()
    assert len(steps) == 2
    _damage(run / "checkpoints" / str(steps[-1]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_experiment(config, run, resume=True)
    assert any("unreadable" in str(w.message) for w in caught)
    same_result(reference_run, run)


def test_a_checkpoint_folder_copied_to_another_step_is_set_aside(
    reference_run, tmp_path, stop_after
):
    run = tmp_path / "run"
    config = resolve_config(build_parser().parse_args([*SMOKE, *EVERY_STEP]))
    assert not run_experiment(config, run, callback=stop_after(4)).finished
    latest = Checkpointer(run / "checkpoints").steps()[-1]
    shutil.copytree(run / "checkpoints" / str(latest), run / "checkpoints" / "999")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_experiment(config, run, resume=True)
    assert any(f"holds the state of step {latest}" in str(w.message) for w in caught)
    assert [p.name.split("-")[0] for p in (run / "damaged_checkpoints").iterdir()] == ["999"]
    same_result(reference_run, run)


def test_no_readable_checkpoint_is_a_clear_error(tmp_path, capsys, stop_after):
    run = tmp_path / "run"
    config = resolve_config(build_parser().parse_args([*SMOKE, *EVERY_STEP]))
    run_experiment(config, run, callback=stop_after(3))
    for step in Checkpointer(run / "checkpoints").steps():
        _damage(run / "checkpoints" / str(step))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["--resume", str(run), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no readable checkpoint" in err and err.count("\n") == 1


def test_a_lone_renamed_checkpoint_says_how_to_undo_it(tmp_path, capsys, stop_after):
    run = tmp_path / "run"
    config = resolve_config(build_parser().parse_args([*SMOKE, "--set", "run.keep_checkpoints=2"]))
    run_experiment(config, run, callback=stop_after(2))
    (step,) = Checkpointer(run / "checkpoints").steps()
    (run / "checkpoints" / str(step)).rename(run / "checkpoints" / "7")
    before = listing(run)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["--resume", str(run), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"name {run / 'checkpoints' / '7'} {step} again" in err
    assert listing(run) == before  # a refused resume moves nothing


def test_a_folder_moved_during_a_save_keeps_the_save_s_end_beside_the_run(
    reference_run, tmp_path, monkeypatch
):
    """Orbax writes by path: a save under way when the folder moves writes its end at
    the old path.  The run stops there; that half step is gathered beside the run."""
    run, moved = tmp_path / "run", tmp_path / "moved"
    config = resolve_config(build_parser().parse_args([*SMOKE, *EVERY_STEP]))
    save, saves = Checkpointer.save, []

    def move_during_the_third(self, step, state, settings):
        saves.append(step)
        if len(saves) == 3:
            run.rename(moved)
            (run / "checkpoints" / str(step)).mkdir(parents=True)  # what orbax then makes
        return save(self, step, state, settings)

    monkeypatch.setattr(Checkpointer, "save", move_during_the_third)
    with pytest.raises(UsageError, match=f"moved or removed.*it is now {moved}"):
        run_experiment(config, run)
    assert not run.exists()
    assert [p.name.split("-")[0] for p in (moved / "damaged_checkpoints").iterdir()] == [
        str(saves[2])
    ]
    monkeypatch.setattr(Checkpointer, "save", save)
    run_experiment(config, moved, resume=True)
    same_result(reference_run, moved)


def test_a_run_whose_folder_is_moved_stops_and_resumes_where_it_went(reference_run, tmp_path):
    """A folder renamed mid-run must not split the run: nothing is written at the old
    path, the error names the new one, and a resume there ends as an uninterrupted run."""
    run, moved = tmp_path / "run", tmp_path / "moved"
    config = resolve_config(build_parser().parse_args([*SMOKE, *EVERY_STEP]))

    def move_after_two(progress) -> bool:
        if progress.step == 2:
            # Moved between saves: orbax's background save of step 1 writes to the path
            # it was given, so a folder moved while it runs would get it at the old path.
            deadline, folder = time.monotonic() + 60, run / "checkpoints"
            while time.monotonic() < deadline and (
                not any(p.name.isdigit() for p in folder.iterdir())
                or any("tmp" in p.name for p in folder.iterdir())  # orbax's, still writing
            ):
                time.sleep(0.05)
            time.sleep(0.5)  # its last renames and the commit marker
            run.rename(moved)
        return False

    with pytest.raises(UsageError, match=f"moved or removed.*it is now {moved}") as caught:
        run_experiment(config, run, callback=move_after_two)
    assert not run.exists()
    assert f"--resume {moved}" in caught.value.cli
    run_experiment(config, moved, resume=True)
    same_result(reference_run, moved)


def test_a_folder_moved_before_its_first_checkpoint_is_said_to_start_again(tmp_path):
    run, moved = tmp_path / "run", tmp_path / "moved"
    config = resolve_config(build_parser().parse_args([*SMOKE, *EVERY_STEP]))

    def move_at_once(progress) -> bool:
        if progress.step == 1:
            run.rename(moved)
        return False

    with pytest.raises(UsageError, match="before its first checkpoint: start it again") as caught:
        run_experiment(config, run, callback=move_at_once)
    assert "last checkpoint" not in str(caught.value)
    assert f"--resume {moved}" in caught.value.cli


# -- physics faults -------------------------------------------------------------------


@pytest.fixture(scope="module")
def unstable_model(tmp_path_factory):
    """The robot with servos far too stiff for the timestep: it blows up when it moves."""
    text = DEFAULT_MODEL_FILE.read_text()
    for servo, unstable in [
        ('kp="29.3" kv="0"', 'kp="200000" kv="0"'),
        ('forcerange="-6 6"', 'forcerange="-1e9 1e9"'),
        ('damping="0.909" armature="0.012"', 'damping="0" armature="0"'),
    ]:
        assert servo in text, f"the model's servo no longer reads {servo}"
        text = text.replace(servo, unstable)
    path = tmp_path_factory.mktemp("unstable") / "unstable.xml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("backend", ["native", "mjx"])
def test_diverged_simulations_get_the_worst_fitness_and_are_counted(
    backend, unstable_model, tmp_path
):
    run = tmp_path / "run"
    args = ["--algo", "sine", "--scale", "smoke", "--backend", backend, "--out", str(run)]
    args += ["--set", f"simulation.model_file={unstable_model}", "--quiet"]
    assert main(args) == 0
    history = read_history(run / "history.csv")
    assert sum(int(row["diverged"]) for row in history) > 0
    for row in history:
        assert np.isfinite(float(row["best"])) and np.isfinite(float(row["mean"]))
    result = json.loads((run / "result.json").read_text())
    assert result["diverged"] == sum(int(row["diverged"]) for row in history)
    assert np.isfinite(result["fitness"])
    config = resolve_config(build_parser().parse_args(["--resume", str(run)]))
    worst = config.fitness.worst_fitness
    assert max(float(row["mean"]) for row in history) <= worst
    # No NaN anywhere in the saved evolution state.
    from gaitjax.evolution.engine import Engine
    from gaitjax.sim.standin import StandInSimulator

    engine = Engine.from_config(config, StandInSimulator())
    template = jax.eval_shape(lambda: engine.init(config.seed))
    _, state = Checkpointer(run / "checkpoints").restore(template)
    for leaf in jax.tree.leaves(state):
        leaf = np.asarray(leaf)
        if np.issubdtype(leaf.dtype, np.floating):
            assert np.isfinite(leaf).all()
    assert np.isfinite(np.asarray(state.algo.fitness)).all()
    assert (np.asarray(state.algo.fitness) <= worst).all()


# -- fuzzing --------------------------------------------------------------------------


# No deadline: the first example compiles the validity check, seconds on a loaded machine.
@settings(max_examples=300, deadline=None)
@given(st.text(max_size=60))
def test_parse_of_arbitrary_text_only_raises_value_error(text):
    try:
        program = gp.parse(text, max_len=32)
    except ValueError:
        return
    assert bool(gp.is_valid(program))


OPTIONS = ["--algo", "--seed", "--scale", "--backend", "--set", "--quiet", "--help"]
VALUES = st.one_of(
    st.sampled_from(
        [
            "gp",
            "sine_composite",
            "smoke",
            "mjx",
            "-1",
            "0",
            "3.5",
            "evolution.population=0",
            "evolution.population=12",
            "fitness.target=1",
            "gait.period=nan",
            "sine.directions=maybe",
            "=",
            "",
        ]
    ),
    st.text(max_size=12),
)


@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(argv=st.lists(st.one_of(st.sampled_from(OPTIONS), VALUES), max_size=8), resume=st.booleans())
def test_fuzzed_options_resolve_or_fail_cleanly(argv, resume, tmp_path):
    """Option parsing and config resolution: a config, or one of the user errors."""
    from gaitjax.errors import UsageError

    if resume:  # a directory without a run
        argv = [*argv, "--resume", str(tmp_path)]
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_info:
        assert exit_info.code in (0, 2)
        return
    try:
        config = resolve_config(args)
    except (cfg.ConfigError, UsageError):
        return
    assert isinstance(config, cfg.Config)
