"""Hostile input at the edges: one run per directory, no stuck directories, settings
checked before any file is written, run-file edits refused, OS errors in one line."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitjax import config as cfg
from gaitjax.cli.run import main
from gaitjax.config import keys as config_keys
from gaitjax.errors import UsageError, cli_line
from gaitjax.robot.model import load_robot
from gaitjax.runs import rundir
from gaitjax.runs.loop import run_experiment
from gaitjax.runs.memory import check_fits, estimate_bytes
from tests.shared import ROOT

#: The cheapest real run: sine, no decomposition, smoke scale, native physics.
SINE = ["--algo", "sine", "--scale", "smoke", "--backend", "native", "--seed", "3", "--quiet"]


def fails_cleanly(argv: list[str], capsys, *needles: str) -> str:
    """Runs the CLI; asserts exit status 2 and one line of error naming ``needles``."""
    try:
        code = main(argv)
    except SystemExit as exit_info:
        code = exit_info.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def listing(directory: Path) -> dict[str, float]:
    return {str(p): p.stat().st_mtime_ns for p in sorted(directory.rglob("*"))}


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory, stop_after):
    """A sine smoke run stopped after 2 of its 4 steps, checkpointed at both: resumable."""
    run = tmp_path_factory.mktemp("stopped") / "run"
    config = cfg.override(cfg.default_config("sine", "smoke", seed=3), {"run.checkpoint_every": 1})
    assert not run_experiment(config, run, callback=stop_after(2)).finished
    return run


def copy_of(run: Path, tmp_path: Path) -> Path:
    target = tmp_path / "copy"
    subprocess.run(["cp", "-r", str(run), str(target)], check=True)
    return target


# -- one run per directory -------------------------------------------------------------


def test_a_locked_directory_is_refused_for_a_start_and_a_resume(stopped_run, tmp_path, capsys):
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    with rundir.RunLock(fresh):
        fails_cleanly([*SINE, "--out", str(fresh)], capsys, "in use by another gaitjax process")
    assert not rundir.holds_run(fresh)
    run = copy_of(stopped_run, tmp_path)
    before = listing(run)
    with rundir.RunLock(run):
        fails_cleanly(["--resume", str(run), "--quiet"], capsys, "in use")
    assert listing(run) == before


def test_a_lock_dies_with_its_process(tmp_path):
    """A killed run leaves its lock file, but not the lock."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from gaitjax.runs.rundir import RunLock;"
            " lock = RunLock(sys.argv[1]).__enter__(); print('locked', flush=True);"
            " time.sleep(60)",
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert holder.stdout.readline().strip() == "locked"
    with pytest.raises(UsageError, match="in use"), rundir.RunLock(tmp_path):
        pass
    holder.kill()
    holder.wait()
    with rundir.RunLock(tmp_path):
        pass


def test_two_starts_at_once_on_one_directory_give_one_run(tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "gaitjax.experiment", *SINE, "--out", str(out)]
    procs = [
        subprocess.Popen(
            command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    outcomes = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(code for code, _, _ in outcomes)
    assert codes == [0, 2], outcomes
    refused = next(err for code, _, err in outcomes if code == 2)
    assert "in use" in refused or "already holds a run" in refused, refused
    assert refused.count("\n") == 1
    result = json.loads((out / "result.json").read_text())
    assert len(rundir.read_history(out / "history.csv")) == 4
    assert result["simulations"] == 32


# -- no stuck directories ---------------------------------------------------------------


def test_a_start_cut_short_before_config_json_can_be_started_again(tmp_path, capsys):
    out = tmp_path / "run"
    (out / "checkpoints" / "1").mkdir(parents=True)
    (out / "history.csv").write_text("step\n1\n")
    fails_cleanly(["--resume", str(out), "--quiet"], capsys, "holds no run to resume")
    assert main([*SINE, "--out", str(out)]) == 0
    assert "warning: " in (err := capsys.readouterr().err) and "moved them to orphaned-" in err
    (aside,) = out.glob("orphaned-*")
    assert (aside / "checkpoints" / "1").is_dir() and (aside / "history.csv").is_file()
    assert (out / "result.json").is_file()


@pytest.mark.parametrize("name", ["best_genome.npz", "best_controls.npy"])
def test_a_best_file_that_is_no_file_is_refused_before_the_resume_simulates(
    stopped_run, tmp_path, capsys, name
):
    run = copy_of(stopped_run, tmp_path)
    os.mkfifo(run / name)
    before = listing(run)
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, f"{run / name} is a fifo")
    assert listing(run) == before  # no step simulated, nothing written


def test_a_link_to_nothing_as_the_run_directory_is_named_so(tmp_path, capsys):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere" / "x")
    fails_cleanly([*SINE, "--out", str(link)], capsys, "is a link to", "which does not exist")
    assert not (tmp_path / "nowhere").exists()


def test_temporaries_of_killed_writes_are_removed_on_resume(stopped_run, tmp_path):
    run = copy_of(stopped_run, tmp_path)
    stray = [run / ".config.json.x1y2_z3w.gaitjax-tmp", run / ".result.json.abcdefgh.gaitjax-tmp"]
    for path in stray:
        path.write_text("half")
    orbax_tmp = run / "checkpoints" / "7.orbax-checkpoint-tmp-123"
    orbax_tmp.mkdir()
    # A user's files that merely look like temporaries are theirs.
    keep = [run / n for n in (".my_notes.txt", ".history.csv.bak", ".config.json.swp")]
    keep += [run / ".config.json.backup01", run / ".result.json.x.gaitjax-tmp"]
    for path in keep:
        path.write_text("mine")
    assert main(["--resume", str(run), "--quiet"]) == 0
    assert not any(p.exists() for p in stray) and not orbax_tmp.exists()
    assert all(path.read_text() == "mine" for path in keep)


@pytest.mark.parametrize("name", [".history.csv.bak", ".config.json.swp", "orphaned_notes.txt"])
def test_a_folder_of_a_users_files_that_look_like_ours_is_not_empty(name, tmp_path, capsys):
    (tmp_path / name).write_text("mine")
    fails_cleanly([*SINE, "--out", str(tmp_path)], capsys, f"holds other files ({name})")
    assert [p.name for p in tmp_path.iterdir()] == [name] and (
        tmp_path / name
    ).read_text() == "mine"


def test_a_run_another_grid_holds_is_reported_as_elsewhere_not_failed(tmp_path, capsys):
    from gaitjax.runs.grid import main as grid

    run = tmp_path / "smoke" / "sine" / "seed0"
    run.mkdir(parents=True)
    assert not rundir.in_use(run) and not (run / rundir.LOCK).exists()
    argv = ["--scale", "smoke", "--seeds", "1", "--algos", "sine", "--results", str(tmp_path)]
    with rundir.RunLock(run):  # the other grid's run
        assert rundir.in_use(run)
        assert grid([*argv, "--set", "simulation.backend=native"]) == 0
    out = capsys.readouterr().out
    assert "smoke/sine/seed0: running elsewhere" in out and "FAILED" not in out, out
    assert not rundir.in_use(run) and not rundir.holds_run(run)


# -- run-file edits between a kill and a resume -------------------------------------------


@pytest.mark.parametrize(
    ("key", "edit"),
    [
        ("fitness.target", lambda c: c["fitness"].update(target=[5.0, 30.0])),
        ("evolution.population", lambda c: c["evolution"].update(population=12)),
    ],
)
def test_an_edited_config_json_is_refused_naming_the_key(stopped_run, tmp_path, capsys, key, edit):
    run = copy_of(stopped_run, tmp_path)
    record = json.loads((run / "config.json").read_text())
    edit(record["config"])
    (run / "config.json").write_text(json.dumps(record))
    before = listing(run)
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "differs from the settings", key)
    assert listing(run) == before


def test_resume_from_python_with_other_settings_names_the_keys(stopped_run, tmp_path):
    run = copy_of(stopped_run, tmp_path)
    other = cfg.override(cfg.default_config("sine", "smoke", seed=3), {"sine.sigma": 0.2})
    with pytest.raises(UsageError, match="other settings for .*sine.sigma") as refused:
        run_experiment(other, run, resume=True)
    assert "--" not in str(refused.value)  # the library speaks Python, the CLI flags
    assert "--resume" in cli_line(refused.value)


def test_the_library_names_its_arguments_and_resumes_when_asked_to(stopped_run, tmp_path):
    run = copy_of(stopped_run, tmp_path)
    config = cfg.override(cfg.default_config("sine", "smoke", seed=3), {"run.checkpoint_every": 1})
    with pytest.raises(UsageError, match="resume=True") as refused:
        run_experiment(config, run)
    assert "--" not in str(refused.value) and "--resume" in cli_line(refused.value)
    with pytest.raises(UsageError, match="resume must be"):
        run_experiment(config, run, resume="yes")
    assert run_experiment(config, run, resume="auto").finished  # it held a run: resumed
    fresh = tmp_path / "fresh"
    assert not run_experiment(config, fresh, resume="auto", callback=lambda p: True).finished


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("{not json", "not JSON"),
        ('{"config": {"algo": "sine", "fitness": {"penalty": NaN}}}', "penalty"),
        ('{"config": {"algo": "nope"}}', "unknown algo"),
        ("[1, 2]", "unreadable"),
        ('{"config": {"algo": "sine", "evolution": {"population": 8.0}}}', "not a whole number"),
        (b"\xff\xfe", "not UTF-8"),
    ],
)
def test_a_damaged_config_json_is_one_line(stopped_run, tmp_path, capsys, content, needle):
    run = copy_of(stopped_run, tmp_path)
    path = run / "config.json"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, needle)


def _set(row: list[str], column: str, value: str) -> list[str]:
    at = rundir.HISTORY_COLUMNS.index(column)
    return [*row[:at], value, *row[at + 1 :]]


@pytest.mark.parametrize(
    ("line", "edit"),
    [
        (3, lambda row: row[:4] + ["nan"] + row[5:]),  # a NaN best
        (3, lambda row: row[:4] + ["1.0"] + row[5:]),  # a best the next row rises from
        (3, lambda row: row[:-1] + ["inf"]),  # an infinite clock
        (1, lambda row: ["a", "b", "c"]),  # another header
        (2, lambda row: _set(row, "diverged", "3")),  # diverged simulations the state lacks
        (2, lambda row: row[:1] + ["foo"] + row[2:]),  # a phase the schedule lacks
        (2, lambda row: _set(row, "walkers_mean", "")),  # no walkers' mean, but walkers
        (2, lambda row: _set(row, "walkers", "-1")),
        (2, lambda row: _set(row, "walkers", "99999")),  # more walkers than simulations
        (1, lambda row: [c for c in row if c not in rundir.ADDED_HISTORY_COLUMNS]),  # older
    ],
)
def test_an_edited_history_is_refused_on_resume(stopped_run, tmp_path, capsys, line, edit):
    run = copy_of(stopped_run, tmp_path)
    lines = (run / "history.csv").read_text().splitlines()
    lines[line - 1] = ",".join(edit(lines[line - 1].split(",")))
    (run / "history.csv").write_text("\n".join(lines) + "\n")
    before = listing(run)
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "cannot resume", "history.csv")
    assert listing(run) == before


def test_a_resume_without_checkpoints_is_refused_when_finished_and_said_when_not(
    stopped_run, tmp_path, capsys
):
    killed = copy_of(stopped_run, tmp_path)
    subprocess.run(["rm", "-rf", str(killed / "checkpoints")], check=True)
    assert main(["--resume", str(killed), "--quiet"]) == 0
    err = capsys.readouterr().err.splitlines()  # one line, named by the command
    assert [line for line in err if "warning:" in line] == [
        f"python -m gaitjax.experiment: warning: {killed} has no checkpoint: the run starts "
        "again from its first step (the 2 steps in its history.csv are redone)"
    ]
    # Now finished: without its checkpoints there is nothing to resume, and it stays.
    subprocess.run(["rm", "-rf", str(killed / "checkpoints")], check=True)
    before = listing(killed)
    fails_cleanly(["--resume", str(killed), "--quiet"], capsys, "finished run whose checkpoints")
    assert listing(killed) == before


def test_resuming_a_finished_run_changes_nothing(stopped_run, tmp_path, capsys):
    run = copy_of(stopped_run, tmp_path)
    assert main(["--resume", str(run), "--quiet"]) == 0
    capsys.readouterr()
    before = listing(run)
    assert main(["--resume", str(run), "--quiet"]) == 0
    assert capsys.readouterr().out.startswith("already finished: Sine")
    assert listing(run) == before


@pytest.mark.parametrize("fitness", ['"abc"', "null", "NaN"])
def test_a_finished_runs_damaged_result_is_written_again_on_resume(
    stopped_run, tmp_path, capsys, fitness
):
    run = copy_of(stopped_run, tmp_path)
    assert main(["--resume", str(run), "--quiet"]) == 0
    good = json.loads((run / "result.json").read_text())
    capsys.readouterr()
    text = (run / "result.json").read_text()
    damaged = text.replace(f'"fitness": {good["fitness"]}', f'"fitness": {fitness}')
    assert damaged != text
    (run / "result.json").write_text(damaged)
    assert main(["--resume", str(run), "--quiet"]) == 0
    assert f"best fitness {good['fitness']:.3f}" in capsys.readouterr().out
    assert json.loads((run / "result.json").read_text())["fitness"] == good["fitness"]


def test_a_result_dropped_into_an_unfinished_run_is_set_aside_and_the_run_ends_itself(
    stopped_run, tmp_path, capsys
):
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    finished = copy_of(stopped_run, tmp_path / "a")
    assert main(["--resume", str(finished), "--quiet"]) == 0
    capsys.readouterr()
    run = copy_of(stopped_run, tmp_path / "b")
    foreign = (finished / "result.json").read_text().replace('"fitness": ', '"fitness": 1')
    (run / "result.json").write_text(foreign)
    assert main(["--resume", str(run), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "is no result of this run" in err and "step 2 of 4" in err, err
    (aside,) = run.glob("orphaned-*")
    assert (aside / "result.json").read_text() == foreign  # nothing is lost
    ours, theirs = (json.loads((r / "result.json").read_text()) for r in (run, finished))
    assert ours.pop("wall_seconds") and theirs.pop("wall_seconds") and ours == theirs


@pytest.mark.parametrize(
    "edit",
    [
        lambda r: r.pop("code"),
        lambda r: r.pop("versions"),
        lambda r: r.update(code={"dirty": False}),
        lambda r: r.update(resumed_code="abc"),
    ],
)
def test_a_config_json_without_where_the_run_comes_from_is_refused(
    stopped_run, tmp_path, capsys, edit
):
    run = copy_of(stopped_run, tmp_path)
    record = json.loads((run / "config.json").read_text())
    edit(record)
    (run / "config.json").write_text(json.dumps(record))
    before = listing(run)
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "config.json: its", "restore it")
    assert listing(run) == before


def test_a_history_that_is_a_device_is_refused_not_read_without_end(stopped_run, tmp_path, capsys):
    run = copy_of(stopped_run, tmp_path)
    (run / "history.csv").unlink()
    (run / "history.csv").symlink_to("/dev/zero")
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "history.csv is a link to /dev/zero")


@pytest.mark.parametrize("name", ["best_trajectory.npy", "history.csv", "config.json"])
def test_a_run_file_that_is_a_link_is_refused_so_nothing_is_written_elsewhere(
    stopped_run, tmp_path, capsys, name
):
    run = copy_of(stopped_run, tmp_path)
    outside = tmp_path / "outside"
    if (run / name).exists():
        os.replace(run / name, outside)
    (run / name).symlink_to(outside)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "is a link to", "must be its own")
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before


def test_an_out_below_a_link_to_nothing_names_the_link(tmp_path, capsys):
    (tmp_path / "dangling").symlink_to(tmp_path / "gone")
    out = tmp_path / "dangling" / "sub"
    fails_cleanly([*SINE, "--out", str(out)], capsys, f"{tmp_path / 'dangling'} is a link to")
    assert not (tmp_path / "gone").exists()


def test_an_out_holding_a_newline_is_refused_before_any_file(tmp_path, capsys):
    fails_cleanly([*SINE, "--out", str(tmp_path / "a\nb")], capsys, "control character")
    assert list(tmp_path.iterdir()) == []


def test_a_huge_history_is_refused_on_resume_before_it_is_read(stopped_run, tmp_path, capsys):
    run = copy_of(stopped_run, tmp_path)
    with open(run / "history.csv", "a") as f:
        f.write("x" * 200_000 + "\n")  # one field beyond csv's 128 KiB, too
    before = listing(run)
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "cannot resume", "history.csv: longer")
    assert listing(run) == before


def test_a_half_deleted_checkpoint_is_set_aside(stopped_run, tmp_path, capsys):
    run = copy_of(stopped_run, tmp_path)
    (latest,) = [p for p in (run / "checkpoints").iterdir() if p.name == "2"]
    (latest / "_CHECKPOINT_METADATA").unlink()
    # A refused resume leaves even the half-deleted folder where it was.
    record = json.loads((run / "config.json").read_text())
    saved = json.dumps(record)
    record["config"]["sine"]["sigma"] = 0.3
    (run / "config.json").write_text(json.dumps(record))
    before = listing(run)
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "differs from the settings")
    assert listing(run) == before
    (run / "config.json").write_text(saved)
    assert main(["--resume", str(run), "--quiet"]) == 0
    err = capsys.readouterr().err  # one line of its own, no orbax (absl) warnings
    assert err.count("\n") == 1 and "checkpoint 2 in" in err and "is incomplete" in err, err
    assert [p.name.split("-")[0] for p in (run / "damaged_checkpoints").iterdir()] == ["2"]


def test_a_run_inside_another_runs_directory_is_refused(stopped_run, capsys):
    fails_cleanly([*SINE, "--out", str(stopped_run / "checkpoints" / "x")], capsys, "lies inside")


def test_a_new_run_is_refused_in_a_folder_of_other_files(tmp_path, capsys, monkeypatch):
    (tmp_path / "thesis.tex").write_text("mine")
    monkeypatch.chdir(tmp_path)
    for out in (".", str(tmp_path)):
        fails_cleanly([*SINE, "--out", out], capsys, "holds other files (thesis.tex)")
    fails_cleanly([*SINE, "--out", ""], capsys, "an empty path")  # Path("") is "."
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis.tex"]  # nothing written


# -- the operating system says no ---------------------------------------------------------


def test_os_refusals_are_one_line(stopped_run, tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    fails_cleanly([*SINE, "--out", str(a_file)], capsys, "is not a folder")
    # With a progress bar too: a refused run draws none.
    fails_cleanly([a for a in SINE if a != "--quiet"] + ["--out", str(a_file)], capsys, "folder")
    fails_cleanly([*SINE, "--out", "/dev/null"], capsys, "is not a folder")
    fails_cleanly([*SINE, "--out", str(a_file / "run")], capsys, "cannot write the run directory")
    fails_cleanly([*SINE, "--out", str(tmp_path / ("x" * 300))], capsys, "File name too long")
    fails_cleanly([*SINE, "--out", "/proc/gaitjax-run"], capsys, "cannot write the run directory")
    run = copy_of(stopped_run, tmp_path)
    subprocess.run(["rm", "-rf", str(run / "checkpoints")], check=True)
    (run / "checkpoints").write_text("not a folder")
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "is not a folder")


def test_paths_no_run_can_finish_in_are_refused_before_any_file(stopped_run, tmp_path, capsys):
    # os.fsdecode(b"\xff") is "\udcff": what Python makes of a name of other bytes.
    fails_cleanly([*SINE, "--out", str(tmp_path / "x\udcff")], capsys, "b'", "not UTF-8 text")
    (tmp_path / "self").symlink_to(tmp_path / "self")
    fails_cleanly([*SINE, "--out", str(tmp_path / "self")], capsys, "a symbolic link that loops")
    (tmp_path / "loop").mkdir()
    (tmp_path / "loop" / "checkpoints").symlink_to(tmp_path / "loop" / "checkpoints")
    fails_cleanly([*SINE, "--out", str(tmp_path / "loop")], capsys, "checkpoints: a symbolic")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["checkpoints", "loop", "self"]
    run = copy_of(stopped_run, tmp_path)
    subprocess.run(["rm", "-rf", str(run / "checkpoints")], check=True)
    (run / "checkpoints").symlink_to(run / "checkpoints")
    files = {p: p.read_bytes() for p in run.iterdir() if p.is_file()}
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "checkpoints: a symbolic")
    assert {p: p.read_bytes() for p in run.iterdir() if p.is_file()} == files


def test_a_grid_on_a_results_folder_of_other_bytes_is_refused(tmp_path, capsys):
    from gaitjax.runs.grid import main as grid

    results = tmp_path / "r\udcff"
    with pytest.raises(SystemExit) as exit_info:  # the parser's one-line error
        grid(["--scale", "smoke", "--seeds", "1", "--algos", "sine", "--results", str(results)])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1, err
    assert "not UTF-8 text" in err and not results.exists(), err


@pytest.mark.parametrize(
    "refusal",
    [
        OSError(28, "No space left on device"),  # orbax's own files
        # TensorStore's array writes say it so (a full disk met by the arrays).
        ValueError(
            "RESOURCE_EXHAUSTED: Failed writing: No space left on device [os_error_code='28']"
        ),
    ],
)
# The failed save's orbax manager is left unclosed (closing it after a failure prints
# "Event loop is closed" from orbax's threads); its garbage collection here says so.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_disk_full_at_a_checkpoint_is_one_line_and_the_resume_exact(
    refusal, tmp_path, capsys, monkeypatch
):
    from orbax.checkpoint._src.path import async_path

    every = ["--set", "run.checkpoint_every=1"]
    whole = tmp_path / "whole"
    assert main([*SINE, *every, "--out", str(whole)]) == 0
    write_text = async_path.write_text

    async def full_at_step_2(path, text):  # orbax's commit marker, in a background thread
        if "checkpoints/2" in str(path):
            raise refusal
        return await write_text(path, text)

    monkeypatch.setattr(async_path, "write_text", full_at_step_2)
    run = tmp_path / "run"
    fails_cleanly([*SINE, *every, "--out", str(run)], capsys, f"No space left on device ({run}")
    monkeypatch.undo()
    assert main(["--resume", str(run), "--quiet"]) == 0
    for name in ("best_controls.npy", "best_genome.npz"):
        assert (run / name).read_bytes() == (whole / name).read_bytes()


def test_a_compile_cache_entry_holding_another_program_is_discarded_and_compiled_again(
    tmp_path,
):
    env = {**os.environ, "GAITJAX_COMPILE_CACHE": str(tmp_path / "cache")}
    env["TF_CPP_MIN_LOG_LEVEL"] = "3"  # XLA's notes on each program loaded from a cache

    def run(name: str) -> subprocess.CompletedProcess:
        argv = [sys.executable, "-m", "gaitjax.experiment", *SINE, "--out", str(tmp_path / name)]
        return subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)

    assert run("first").returncode == 0
    (folder,) = (tmp_path / "cache").iterdir()  # the machine's subfolder
    (uniform,) = folder.glob("jit__uniform-*-cache")
    damaged = list(folder.glob("jit__tell-*-cache"))
    assert damaged
    for entry in damaged:  # a sound executable of another program: JAX's AssertionError
        entry.write_bytes(uniform.read_bytes())
    second = run("second")
    assert second.returncode == 0, second.stderr
    assert second.stderr.count("\n") == 1, second.stderr
    assert "from the compilation cache failed (AssertionError); discarded the" in second.stderr
    for name in ("best_genome.npz", "best_controls.npy"):
        assert (tmp_path / "second" / name).read_bytes() == (tmp_path / "first" / name).read_bytes()
    assert all(e.read_bytes() != uniform.read_bytes() for e in folder.glob("jit__tell-*-cache"))


# -- settings checked before any file is written -------------------------------------------


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--set", "fitness.penalty=1e39"], "worst fitness"),
        (["--set", "fitness.distance_cap=1e30"], "worst fitness"),
        (["--set", "fitness.target=0,5000"], "every gait would score the cap"),
        (["--set", "fitness.distance_cap=1"], "every gait would score the cap"),
        (
            ["--set", "fitness.task=turn_left", "--set", "fitness.distance_cap=1"],
            "scores 20 standing still",
        ),
        (["--set", "gait.period=1e39"], "finite float32"),
        (["--set", "fitness.block_edge=1e-45"], "must be 0 or at least 1.18e-38"),
        (["--set", "fitness.walking_seconds=0.001"], "at least one control step"),
        (["--set", "evolution.population=50000000"], "GiB of memory"),
        (["--set", "fitness.penalty=0", "--set", "fitness.walking_seconds=3600"], "GiB of memory"),
        (["--set", "fitness.walking_seconds=1e308"], "walking_seconds must be at most 3600"),
        (["--set", "evolution.population=\u0663"], "cannot read"),  # an Arabic-Indic 3
        (["--set", "evolution.population=1_0"], "cannot read"),  # Python's int reads 10
        (["--set", "sine.eta=5", "--set", "sine.eta=6"], "given twice"),
        (["--coordinator", "notahost", "--num-processes", "1", "--process-id", "0"], "HOST:PORT"),
        (["--coordinator", ":99999", "--num-processes", "1", "--process-id", "0"], "HOST:PORT"),
        (["--coordinator", "h:0", "--num-processes", "1", "--process-id", "0"], "1 to 65535"),
        (
            ["--coordinator", "local host:1234", "--num-processes", "1", "--process-id", "0"],
            "HOST:PORT",
        ),
        (
            ["--coordinator", "::1:1234", "--num-processes", "1", "--process-id", "0"],
            "[::1]:8476 for an IPv6",
        ),
        (
            ["--coordinator", "http://h:1234", "--num-processes", "1", "--process-id", "0"],
            "HOST:PORT",
        ),
        (["--coordinator", "h:+1234", "--num-processes", "1", "--process-id", "0"], "HOST:PORT"),
        (["--set", "evolution.population= 8"], "cannot read ' 8' as a whole number"),
        (["--set", "fitness.target=0,40 "], "cannot read '0,40 '"),
        (["--set", "fitness.target= 0,40"], "cannot read ' 0,40'"),
        (["--set", "fitness.target=(0,40"], "cannot read '(0,40'"),
        (["--set", "fitness.target=((0,40))"], "cannot read '((0,40))'"),
        (["--set", "gp.cadence= true"], "cannot read ' true'"),
        (["--set", "gp.cadence=yes"], "cannot read 'yes'"),
        (["--set", " evolution.population=8"], "unknown config key ' evolution.population'"),
        (["--set", "evolution.population=" + "9" * 5000 + "x"], "(5,001 characters)"),
        (["--seed", "\u0663"], "is not a whole number"),
        (["--set", "simulation.terrain=slope:5", "--set", "fitness.target=40,0"], "elsewhere"),
        (["--set", f"fitness.control_hz={10**400}"], "control_hz must be at most"),
        (["--set", f"simulation.model_file={__file__}"], "cannot load model"),
        (["--set", "evolution.tournament_size=3000000000"], "at most 2147483647"),
        (["--seed", "4294967296"], "seed must be a whole number from 0 to 4294967295"),
        (["--seed", str(2**64)], "seed must be"),
        (["--seed", "-1"], "seed must be"),
        (["--set", "simulation.nthread=100000"], "goes with simulation.nthread: lower it"),
        (["--set", "evolution.tournament_size=300000000"], "goes with evolution.tournament_size"),
        (["--set", "simulation.backend=mjx"], "give the backend once"),
        (["--set", "seed=4"], "give the seed once"),
        (["--set", "scale=paper"], "selects a preset"),
        (["--set", "algo=gp"], "selects a preset"),
        (["--set", "simulation.mjx_impl=cuda"], "mjx_impl must be one of jax, warp"),
        (["--set", "simulation.mjx_impl=warp"], "an implementation of the mjx backend"),
        # A primitive's source path of non-UTF-8 bytes: orbax writes the config as UTF-8.
        (["--set", "primitive.source=runs/x\udcff"], "primitive.source: b'runs/x\\xff' is not"),
    ],
)
def test_hostile_settings_are_refused_before_any_file(args, needle, tmp_path, capsys):
    out = tmp_path / "run"
    fails_cleanly([*SINE, "--out", str(out), *args], capsys, needle)
    assert not out.exists()


def test_the_ga_population_counts_in_the_memory_estimate():
    config = cfg.default_config("sine_coevolution", "smoke")
    robot = load_robot(config.simulation.model_file, config.fitness.control_hz)
    big = cfg.override(config, {"evolution.coordination_population": 10**9})
    with pytest.raises(cfg.ConfigError, match="GiB of memory"):
        check_fits(big, robot, available=24 * 2**30)
    # The one-population algorithms have no GA: the setting costs them nothing.
    single = cfg.override(
        cfg.default_config("sine", "smoke"), {"evolution.coordination_population": 10**9}
    )
    check_fits(single, robot, available=2**30)


def test_cross_field_checks_name_both_fields():
    coevolution = cfg.default_config("gp_coevolution", "smoke")
    with pytest.raises(cfg.ConfigError, match="or the GA never runs"):
        cfg.override(coevolution, {"evolution.startup_generations": 4})
    # The GA's settings bind co-evolution only: population 2 suits the others.
    for algo in ("gp", "sine_composite"):
        assert cfg.override(cfg.default_config(algo, "smoke"), {"evolution.population": 2})


def test_the_memory_estimate_is_a_lower_bound_that_grows_with_the_batch():
    # Measured without the simulation cache, which fills as the run goes; once full it
    # holds each kept simulation's float64 sensor rows.
    cached = cfg.default_config("gp", "paper")
    config = cfg.override(cached, {"run.cache_simulations": 0})
    robot = load_robot(config.simulation.model_file, config.fitness.control_hz)
    small = estimate_bytes(config, robot)
    rows = config.fitness.total_steps * robot.model.nsensordata * 8
    assert estimate_bytes(cached, robot) - small == cached.run.cache_simulations * rows
    # Measured (README, Performance): 814 MB resident at population 500, 1.9 GB at 4,096.
    assert 100e6 < small < 814e6
    big = cfg.override(config, {"evolution.population": 4096})
    assert estimate_bytes(big, robot) > 4 * small and estimate_bytes(big, robot) < 1.9e9
    with pytest.raises(cfg.ConfigError, match="GiB of memory"):
        check_fits(config, robot, available=small - 1)
    check_fits(config, robot, available=small)


#: Values a hostile user types, for any key.
HOSTILE = [
    "0",
    "-1",
    "1",
    "2",
    "0.5",
    "-0.0",
    "1e-45",
    "1e38",
    "1e39",
    "nan",
    "inf",
    "-inf",
    "3000000000",
    "true",
    "",
    "x",
    "1,2",
    "1e9",
]
#: Keys the fuzz leaves out: the model file (tested above) and the backend (MJX compiles
#: for a minute at these shapes).
NOT_FUZZED = ("simulation.model_file", "simulation.backend", "algo", "scale")


@settings(
    max_examples=10,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    algo=st.sampled_from(["sine", "gp_coevolution"]),
    changes=st.dictionaries(
        st.sampled_from([k for k in config_keys() if k not in NOT_FUZZED]),
        st.sampled_from(HOSTILE),
        min_size=1,
        max_size=2,
    ),
)
def test_fuzzed_settings_give_a_clean_error_or_a_finite_run(algo, changes, tmp_path_factory):
    """One of three outcomes: refused naming the key, or a finished run with finite results."""
    try:
        config = cfg.override(cfg.default_config(algo, "smoke"), changes)
        robot = load_robot(config.simulation.model_file, config.fitness.control_hz)
        check_fits(config, robot)
    except cfg.ConfigError as error:
        message = str(error)
        assert "\n" not in message
        assert any(k.split(".")[-1] in message or k.split(".")[0] in message for k in changes)
        return
    out = tmp_path_factory.mktemp("fuzz") / "run"
    result = run_experiment(config, out).result
    assert math.isfinite(result["fitness"]) and math.isfinite(result["distance"])
    assert all(math.isfinite(v) for v in result["final_xy"])
    assert np.isfinite(np.load(out / "best_controls.npy")).all()
    assert os.path.getsize(out / "history.csv") > 0


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "unreadable (No such file or directory)"),
        (b"", "unreadable"),  # an empty file: numpy raises EOFError
        (b"garbage", "unreadable"),
        ("npz", "not one array"),
        (np.zeros((5, 2)), "expected floats shaped (steps, 3), got float64[5, 2]"),
        (np.zeros((0, 3)), "got float64[0, 3]"),
        (np.zeros((5, 3), np.float16), "got float16[5, 3]"),
        (np.zeros((5, 3), np.int64), "got int64[5, 3]"),
    ],
)
def test_a_runs_per_step_array_is_read_or_refused_in_one_line(tmp_path, content, message):
    path = tmp_path / "best_trajectory.npy"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif isinstance(content, np.ndarray):
        np.save(path, content)
    elif content == "npz":
        with open(path, "wb") as file:
            np.savez(file, a=np.zeros((5, 3)))
    with pytest.raises(ValueError) as refused:
        rundir.read_steps(path, 3)
    assert message in str(refused.value) and str(path) in str(refused.value)
    assert "\n" not in str(refused.value)
    good = np.zeros((5, 3), np.float32)
    np.save(path, good)
    np.testing.assert_array_equal(rundir.read_steps(path, 3), good)


def parsers_of_every_command(monkeypatch) -> dict[str, object]:
    """Each command's parser, caught as it parses (before the command does anything)."""
    import importlib

    from gaitjax.__main__ import COMMANDS
    from gaitjax.cli import args as cli

    class ParsedError(Exception):
        pass

    seen = []

    def parse(self, args=None, namespace=None):
        seen.append(self)
        raise ParsedError

    monkeypatch.setattr(cli.OneLineParser, "parse_args", parse)
    caught = {}
    for name, (module, _) in {
        **COMMANDS,
        "reality_gap": ("gaitjax.analysis.reality_gap", ""),
    }.items():
        with pytest.raises(ParsedError):
            importlib.import_module(module).main(["x"])
        caught[name] = seen[-1]
    return caught


def test_every_number_option_of_every_command_is_read_by_the_shared_readers(monkeypatch):
    from gaitjax.cli.args import NUMBER_READERS

    checked = []
    for name, parser in parsers_of_every_command(monkeypatch).items():
        for action in parser._actions:
            default = action.default
            numbers = default if isinstance(default, list | tuple) else [default]
            numeric = any(isinstance(v, int | float) and not isinstance(v, bool) for v in numbers)
            if action.type in NUMBER_READERS:
                checked.append(f"{name} {action.dest}")
            else:
                # A number option read otherwise would take "٣" or "nan" (int, float).
                assert action.type not in (int, float) and not numeric, (name, action.dest)
    assert {"demo fps", "replay tolerance", "navigate seconds", "run seed", "grid jobs"} <= set(
        checked
    )


@pytest.mark.parametrize(
    "text", ["\u0663", "\uff11", "nan", "inf", "-inf", "", "1.5x", "1e999", "1_0", " 3", "3 "]
)
def test_the_number_readers_refuse_non_ascii_digits_and_non_finite_numbers(text):
    import argparse

    from gaitjax.cli.args import NUMBER_READERS

    for read in NUMBER_READERS:
        with pytest.raises(argparse.ArgumentTypeError, match=repr(text)):
            read(text)


@pytest.mark.parametrize(
    "argv",
    [
        ["demo", "--fps", "\u0663"],
        ["demo", "--size", "\u0663\u0662x\u0663\u0662"],
        ["replay", "x", "--tolerance", "nan"],
        ["navigate", "x", "--waypoints", "0,1", "--radius", "inf"],
        ["grid", "--jobs", "0"],
        ["grid", "--jobs", str((os.cpu_count() or 1) + 1)],
        ["run", "--num-processes", "\u0662"],
    ],
)
def test_number_options_refuse_in_one_line(argv, capsys):
    from gaitjax.__main__ import main as gaitjax_main

    with pytest.raises(SystemExit) as refused:
        gaitjax_main(argv)
    err = capsys.readouterr().err
    assert refused.value.code == 2 and err.count("\n") == 1, err
    assert f"argument {argv[-2]}: " in err and "Traceback" not in err, err


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
@pytest.mark.parametrize(
    "argv",
    [
        ["gaitjax", "--help"],
        ["gaitjax", "report", "--help"],
        ["gaitjax.analysis.navigate", "--help"],
        ["gaitjax.experiment", "--print-config", "--algo", "sine", "--scale", "smoke"],
    ],
)
def test_standard_output_on_a_full_disk_is_one_line_and_status_2(argv):
    with open("/dev/full", "w") as full:
        done = subprocess.run(
            [sys.executable, "-m", *argv], stdout=full, stderr=subprocess.PIPE, text=True, cwd=ROOT
        )
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "No space left on device" in done.stderr, done.stderr


def test_negative_waypoints_are_values_not_options(tmp_path, capsys):
    from gaitjax.analysis.navigate import build_parser
    from gaitjax.analysis.navigate import main as navigate

    parser = build_parser()
    for argv in (["r", "--waypoints", "-5,5"], ["r", "--waypoints=-5,5"]):
        assert parser.parse_args(argv).waypoints == "-5,5"
    assert parser.parse_args(["--waypoints", "1,2", "--", "--waypoints"]).run == Path("--waypoints")
    # Past the parser: the run is looked for, not "expected one argument".
    assert navigate([str(tmp_path / "none"), "--waypoints", "-5,5;-5.5,-2"]) == 2
    assert "no such run directory" in capsys.readouterr().err


def test_a_navigation_on_a_full_disk_keeps_the_earlier_one(tmp_path, monkeypatch):
    from gaitjax.analysis.navigate import write_results

    record = {"waypoints": [[0.0, 10.0]], "waypoint_errors": [1.5], "mean_error": 1.5}
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 9.0, 0.1]])
    write_results(tmp_path, record, poses)
    assert json.loads((tmp_path / "navigate.json").read_text()) == record
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(before) == {"navigate.json", "path.png"}

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(rundir.os, "fsync", full)
    with pytest.raises(OSError, match="No space"):
        write_results(tmp_path, {**record, "mean_error": 9.0}, poses)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_a_folder_inside_a_run_is_no_folder_for_a_report_nor_a_run_for_a_grid(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(ROOT / "experiments/results/near_target/quick/sine/seed0", run)
    before = sorted(p.name for p in run.iterdir())
    grid = ["grid", "--scale", "smoke", "--seeds", "1", "--algos", "sine", "--results"]
    # A run directory is a folder of one run for a report (that is allowed), but a
    # grid's results there, or a report of a folder inside it, would sit among its files.
    for argv in (["report", "--no-render", str(run / "inner")], [*grid, str(run)]):
        done = subprocess.run(
            [sys.executable, "-m", "gaitjax", *argv], capture_output=True, text=True, timeout=300
        )
        assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
        assert "run directory" in done.stderr and "Traceback" not in done.stderr
    assert sorted(p.name for p in run.iterdir()) == before  # nothing written there


def test_the_grid_gives_each_run_one_thread_setting():
    from gaitjax.runs.grid import command

    mine = command(Path("r"), "sine", "smoke", 0, 2, ["--set=simulation.nthread=1"])
    chosen = command(Path("r"), "sine", "smoke", 0, 2, ["--set=sine.eta=7"])
    assert sum("simulation.nthread" in arg for arg in mine) == 1  # the user's, once
    assert "simulation.nthread=2" in chosen


@pytest.mark.parametrize(
    ("call", "error", "needle"),
    [
        (lambda c: cfg.from_dict(None), cfg.ConfigError, "mapping of sections"),
        (lambda c: cfg.override(c, [("seed", 1)]), cfg.ConfigError, "map dotted keys"),
        (lambda c: cfg.default_config(algo=5), cfg.ConfigError, "algo is a name"),
        (lambda c: cfg.default_config("sine", seed=True), cfg.ConfigError, "got True"),
        (lambda c: run_experiment(c, Path("x"), callback=5), TypeError, "callback must be"),
        (lambda c: run_experiment(c, 5), TypeError, "out must be a path"),
        (lambda c: run_experiment(cfg.as_dict(c), Path("x")), TypeError, "from_dict"),
        (
            lambda c: cfg.from_dict(cfg.as_dict(c) | {"seed": "3"}),
            cfg.ConfigError,
            "'3' is not a whole number",  # a recorded number is a number, not its text
        ),
    ],
)
def test_the_library_refuses_wrong_types_by_name(call, error, needle):
    with pytest.raises(error, match=needle):
        call(cfg.default_config("sine", "smoke"))


def test_evaluate_gait_refuses_a_simulator_that_is_no_simulator():
    import gaitjax

    config = cfg.default_config("sine", "smoke")
    gait = {"leg": [], "coordination": {}}
    with pytest.raises(ValueError, match="gaitjax Simulator"):
        gaitjax.evaluate_gait(gait, config, simulator="native")


@pytest.mark.parametrize("setting", ["simulation.max_speed=0.0001", "simulation.terrain=slope:5"])
def test_evaluate_gait_refuses_a_simulator_made_for_other_settings(setting):
    """It would score the gait as another run would, silently."""
    import gaitjax

    config = cfg.override(cfg.default_config("sine", "smoke"), {"simulation.backend": "native"})
    other = cfg.override(config, dict([setting.split("=")]))
    simulator = gaitjax.make_simulator(cfg.robot_of(other), other.simulation)
    gait = {"leg": [], "coordination": {}}
    with pytest.raises(ValueError, match=f"other settings than config's .{setting.split('=')[0]}"):
        gaitjax.evaluate_gait(gait, config, simulator=simulator)


@pytest.mark.parametrize(
    "batch, needle",
    [(10**7, r"batch=10,000,000 needs at least .* GiB"), (2.0, "whole number"), (0, "at least 1")],
)
def test_evaluate_gait_refuses_a_batch_it_cannot_hold_before_it_simulates(batch, needle):
    import gaitjax

    run = ROOT / "experiments" / "results" / "quick" / "sine" / "seed0"
    gait = json.loads((run / "result.json").read_text())["gait"]
    with pytest.raises(ValueError, match=needle):
        gaitjax.evaluate_gait(gait, cfg.default_config("sine", "smoke"), batch=batch)


def test_a_grid_on_a_file_is_refused_before_it_plans(capsys):
    from gaitjax.runs.grid import main as grid_main

    try:
        code = grid_main(
            ["--scale", "smoke", "--seeds", "1", "--algos", "sine", "--results", "/dev/null"]
        )
    except SystemExit as exit_info:
        code = exit_info.code
    captured = capsys.readouterr()
    assert code == 2 and "is no folder" in captured.err and not captured.out


def grid_status(argv: list[str], capsys) -> tuple[int, str]:
    from gaitjax.runs.grid import main as grid_main

    try:
        code = grid_main(argv)
    except SystemExit as exit_info:
        code = exit_info.code
    return code, capsys.readouterr().err


def test_a_grid_refuses_a_damaged_finished_run_and_settings_beyond_memory(tmp_path, capsys):
    """A finished run that does not read whole is neither counted done nor left to the
    report to refuse; settings no run could fit are refused before any file."""
    results = tmp_path / "results"
    run = results / "quick" / "sine" / "seed0"
    shutil.copytree(COMMITTED, run)
    argv = ["--scale", "quick", "--seeds", "1", "--algos", "sine", "--results", str(results)]
    result = (run / "result.json").read_text()
    for damage, named in (
        ('{"algo": "sine"', "result.json"),  # cut short
        ("{}", "result.json"),  # no fields
        ("", "best_genome.npz"),  # a file of the run missing
    ):
        if damage:
            (run / "result.json").write_text(damage)
        else:
            (run / "result.json").write_text(result)
            (run / "best_genome.npz").unlink()
        code, err = grid_status(argv, capsys)
        assert code == 2 and err.count("\n") == 1 and named in err, err
    (run / "config.json").unlink()
    code, err = grid_status(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and str(run) in err, err
    fresh = tmp_path / "fresh"
    code, err = grid_status(
        [*argv[:-1], str(fresh), "--set", "evolution.population=2000000000"], capsys
    )
    assert code == 2 and "GiB of memory" in err and not fresh.exists(), err


#: A finished run committed with the code (sine, quick scale): damaged copies of it
#: test the readers of a run's files without a new run.
COMMITTED = ROOT / "experiments" / "results" / "near_target" / "quick" / "sine" / "seed0"


@pytest.fixture
def no_hang():
    """Fails a test that blocks for 30 s (a fifo opened for reading, say) instead of
    hanging the suite: the alarm's exception interrupts a blocking system call."""
    import signal

    def hung(*_):
        raise TimeoutError("blocked for 30 s")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(30)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def _fifo(path: Path) -> None:
    path.unlink(missing_ok=True)
    os.mkfifo(path)


def _zero(path: Path) -> None:
    path.unlink(missing_ok=True)
    path.symlink_to("/dev/zero")


def _huge_array(file) -> None:
    """An .npy of 64 bytes of data whose header claims 10**12 floats (3.6 TiB)."""
    header = {"descr": "<f4", "fortran_order": False, "shape": (10**12,)}
    np.lib.format.write_array_header_1_0(file, header)
    file.write(bytes(64))


def _huge_header(path: Path) -> None:
    with open(path, "wb") as file:
        _huge_array(file)


def _nan(path: Path) -> None:
    array = np.load(path)
    array[3, 2] = np.nan
    np.save(path, array)


def _deep(path: Path) -> None:
    path.write_text("[" * 100_000 + "]" * 100_000)


def _sparse_17_mib(path: Path) -> None:
    with open(path, "r+b") as file:
        file.truncate(17 * 2**20)  # a hole: no disk, no time


def _member(name: str, write):
    """A damage that replaces ``best_genome.npz`` by an archive of one member."""

    def damage(path: Path) -> None:
        import io
        import zipfile

        buffer = io.BytesIO()
        write(buffer)
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(name, buffer.getvalue())

    return damage


def _extra_member(path: Path) -> None:
    import zipfile

    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("extra.npy", b"")


#: (file, damage, what the one-line refusal says)
DAMAGED_FILES = [
    ("best_controls.npy", _fifo, "is not a regular file (a fifo)"),
    ("best_controls.npy", _zero, "is not a regular file (a device)"),
    ("best_controls.npy", _huge_header, "float32[1000000000000], which its 64 bytes"),
    ("best_controls.npy", _nan, "holds non-finite values"),
    ("best_trajectory.npy", _fifo, "is not a regular file (a fifo)"),
    ("best_trajectory.npy", _huge_header, "which its 64 bytes of data do not hold"),
    ("best_genome.npz", _fifo, "is not a regular file (a fifo)"),
    ("best_genome.npz", _member(".npy", _huge_array), "which its 64 bytes of data do not"),
    # 64 MiB of zeros deflate to 64 KiB: refused by its listed size, never inflated.
    ("best_genome.npz", _member(".npy", lambda f: f.write(bytes(2**26))), "takes 67,108,864"),
    ("best_genome.npz", _extra_member, "holds ['', 'extra']"),
    ("config.json", _fifo, "is not a regular file (a fifo)"),
    ("config.json", _deep, "nested too deeply"),
    ("config.json", _sparse_17_mib, "longer than the 16,777,216 bytes"),
    ("result.json", _deep, "nested too deeply"),
    ("result.json", _zero, "is not a regular file (a device)"),
    ("history.csv", _fifo, "is not a regular file (a fifo)"),
]


@pytest.mark.parametrize(("name", "damage", "needle"), DAMAGED_FILES)
def test_a_damaged_run_file_is_refused_in_one_line_by_read_run(
    tmp_path, no_hang, name, damage, needle
):
    import gaitjax

    run = copy_of(COMMITTED, tmp_path)
    damage(run / name)
    with pytest.raises(ValueError) as refused:
        gaitjax.read_run(run)
    message = str(refused.value)
    assert needle in message and name in message and "\n" not in message, message


@pytest.mark.parametrize(
    ("argv", "name", "damage", "needle"),
    [
        (["-m", "gaitjax", "replay", "{run}"], "best_controls.npy", _fifo, "(a fifo)"),
        (["-m", "gaitjax", "replay", "{run}"], "best_controls.npy", _nan, "non-finite"),
        (
            ["-m", "gaitjax", "replay", "{run}"],
            "best_genome.npz",
            _member(".npy", _huge_array),
            "64 bytes",
        ),
        (["-m", "gaitjax", "replay", "{run}"], "result.json", _deep, "nested too deeply"),
        (
            ["-m", "gaitjax", "report", "--no-render", "{folder}"],
            "best_trajectory.npy",
            _fifo,
            "(a fifo)",
        ),
        (
            ["-m", "gaitjax.experiment", "--resume", "{run}", "--quiet"],
            ".lock",
            _fifo,
            ".lock is not a regular file (a fifo)",
        ),
        (
            ["-m", "gaitjax.experiment", "--resume", "{run}", "--quiet"],
            "config.json",
            _deep,
            "nested too deeply",
        ),
    ],
)
def test_damaged_run_files_end_the_commands_in_one_line_never_a_hang(
    tmp_path, argv, name, damage, needle
):
    folder = tmp_path / "results"
    run = folder / "sine" / "seed0"  # as the report expects its runs
    run.parent.mkdir(parents=True)
    subprocess.run(["cp", "-r", str(COMMITTED), str(run)], check=True)
    damage(run / name)
    argv = [a.format(run=run, folder=folder) for a in argv]
    done = subprocess.run(
        [sys.executable, *argv], capture_output=True, text=True, timeout=60, cwd=ROOT
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and needle in done.stderr, done.stderr


def test_a_lock_file_that_is_a_fifo_is_refused_not_waited_on(tmp_path, no_hang):
    _fifo(tmp_path / rundir.LOCK)
    assert not rundir.in_use(tmp_path)
    with pytest.raises(UsageError, match=r"\.lock is not a regular file \(a fifo\)"):
        rundir.RunLock(tmp_path).__enter__()


@pytest.mark.parametrize("target", ["/dev/full", "folder"])
def test_an_atomic_write_never_replaces_a_device_or_a_folder(target, tmp_path):
    path = Path(target) if target.startswith("/") else tmp_path
    with pytest.raises(OSError, match="not a file to write"):
        rundir.write_json(path, {"a": 1})
    assert Path("/dev/full").is_char_device() and tmp_path.is_dir()


def test_an_atomic_write_writes_through_a_link(tmp_path):
    (tmp_path / "real.json").write_text("old")
    (tmp_path / "link.json").symlink_to("real.json")
    rundir.write_json(tmp_path / "link.json", {"a": 1})
    assert (tmp_path / "link.json").is_symlink()
    assert json.loads((tmp_path / "real.json").read_text()) == {"a": 1}


# -- folders that refuse writes ---------------------------------------------------------


@pytest.fixture
def read_only(tmp_path):
    """``read_only(fill)``: a folder that ``fill(folder)`` fills, then made read-only: by
    its mode for a user, by a read-only bind mount for root (whom modes do not stop)."""
    folders = []

    def make(fill):
        folder = tmp_path / "read-only"
        folder.mkdir()
        fill(folder)
        if os.geteuid() != 0:
            folder.chmod(0o555)
        else:
            mounts = [["mount", "--bind", str(folder), str(folder)]]
            mounts.append(["mount", "-o", "remount,bind,ro", str(folder)])
            for cmd in mounts:
                if subprocess.run(cmd, capture_output=True).returncode != 0:
                    subprocess.run(["umount", str(folder)], capture_output=True)
                    pytest.skip("root, and no read-only bind mount here")
        folders.append(folder)
        assert rundir.cannot_write_in(folder) is not None
        return folder

    yield make
    for folder in folders:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(folder)], check=True)
        else:
            folder.chmod(0o755)


def test_a_read_only_run_is_refused_in_one_line_by_every_command(read_only, stopped_run, capsys):
    from gaitjax.analysis.navigate import main as navigate
    from gaitjax.analysis.reality_gap import main as reality_gap
    from gaitjax.analysis.replay import main as replay
    from gaitjax.report.__main__ import main as report

    committed = ROOT / "experiments" / "results" / "quick" / "gp_coevolution" / "seed0"

    def fill(folder):
        subprocess.run(["cp", "-r", str(stopped_run), str(folder / "stopped")], check=True)
        for name in ("config.json", "history.csv", "result.json", *rundir.RUN_FILES):
            if (committed / name).is_file():
                (folder / "done").mkdir(exist_ok=True)
                shutil.copy(committed / name, folder / "done" / name)

    folder = read_only(fill)
    before = listing(folder)
    fails_cleanly(["--resume", str(folder / "stopped"), "--quiet"], capsys, "stopped")
    fails_cleanly(["--algo", "sine", "--out", str(folder / "new"), "--quiet"], capsys, "new")
    for command, argv, needle in [
        (report, [str(folder), "--no-render"], "cannot write the report in"),
        (replay, [str(folder / "done"), "--video", str(folder / "v.mp4")], "cannot write in"),
        (reality_gap, [str(folder / "done"), "--json", str(folder / "g.json")], "cannot write in"),
        (
            navigate,
            [str(folder / "done"), "--waypoints", "0,5", "--out", str(folder / "n")],
            "cannot write in",
        ),
    ]:
        try:  # refused before any simulation: nothing printed but the error
            code = command(argv)
        except SystemExit as exit_info:
            code = exit_info.code
        out, err = capsys.readouterr()
        assert code == 2 and out == "" and err.count("\n") == 1, (argv, out, err)
        assert needle in err and "Traceback" not in err
    assert listing(folder) == before


def test_a_run_whose_progress_cannot_be_shown_still_finishes(tmp_path, monkeypatch, capsys):
    """Stderr on a full disk (``2>/dev/full``) or closed: the progress display falls
    silent, and the run finishes, no cache entry discarded."""
    import errno

    class Full:
        def write(self, text):
            raise OSError(errno.ENOSPC, "No space left on device")

        def flush(self):
            raise OSError(errno.ENOSPC, "No space left on device")

        def isatty(self):
            return False

    monkeypatch.setattr(sys, "stderr", Full())
    out = tmp_path / "run"
    assert main([a for a in SINE if a != "--quiet"] + ["--out", str(out)]) == 0
    assert (out / "result.json").is_file()
    assert "best fitness" in capsys.readouterr().out


@pytest.mark.parametrize(
    "env, needle",
    [
        ({"JAX_ENABLE_X64": "1"}, "JAX_ENABLE_X64='1' changes what gaitjax computes"),
        ({"JAX_DISABLE_JIT": "1"}, "JAX_DISABLE_JIT='1'"),
        ({"JAX_THREEFRY_PARTITIONABLE": "0"}, "JAX_THREEFRY_PARTITIONABLE='0'"),
        ({"JAX_DEFAULT_PRNG_IMPL": "rbg"}, "JAX_DEFAULT_PRNG_IMPL='rbg'"),
        ({"JAX_DEFAULT_MATMUL_PRECISION": "bogus"}, "JAX_DEFAULT_MATMUL_PRECISION='bogus'"),
        ({"JAX_NUMPY_RANK_PROMOTION": "raise"}, "unset it or give one of (allow)"),
        ({"JAX_PLATFORM_NAME": "gpu"}, "JAX's old name for JAX_PLATFORMS"),
        ({"JAX_RANDOM_SEED_OFFSET": "5"}, "JAX_RANDOM_SEED_OFFSET='5'"),
        ({"JAX_ENABLE_X64": " 0"}, "JAX_ENABLE_X64=' 0'"),  # JAX itself refuses the space
        ({"JAX_LOG_COMPILES": "bogus"}, "JAX cannot start with this environment"),
        ({"JAX_PLATFORMS": "gpu"}, "JAX_PLATFORMS='gpu'"),
    ],
)
@pytest.mark.parametrize("module", ["gaitjax", "gaitjax.experiment"])
def test_jax_settings_that_change_a_run_are_refused_before_any_file(env, needle, module, tmp_path):
    out = tmp_path / "run"
    command = ["run"] if module == "gaitjax" else []
    done = subprocess.run(
        [sys.executable, "-m", module, *command, "--algo", "sine", "--scale", "smoke",
         "--out", str(out)],
        capture_output=True, text=True, env={**os.environ, **env}, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2 and needle in done.stderr, done.stderr
    assert done.stderr.count("\n") == 1 and not out.exists()


@pytest.mark.parametrize(
    ("setting", "needle"),
    [("'jax_enable_x64', True", "jax_enable_x64 is on"), ("'jax_random_seed_offset', 3", "is 3")],
)
def test_jax_settings_set_in_a_script_are_refused_by_the_api(setting, needle, tmp_path):
    script = (
        f"import jax; jax.config.update({setting}); import gaitjax\n"
        "try:\n"
        "    gaitjax.run_experiment(gaitjax.default_config('sine', 'smoke'), 'run')\n"
        "except gaitjax.UsageError as error:\n"
        "    print(error)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert needle in done.stdout, done.stdout + done.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("command", "flags", "needle"),
    [
        ("run", "--xla_no_such_flag", "'--xla_no_such_flag'"),
        ("replay", "--xla_no_such_flag", "'--xla_no_such_flag'"),
        ("run", "--xla_force_host_platform_device_count=abc", "Couldn't interpret value abc"),
        ("run", "garbage", "Could not open file"),
    ],
)
def test_an_xla_flag_that_xla_lacks_is_one_line_before_anything(command, flags, needle, tmp_path):
    """XLA ends a process on an unknown flag in XLA_FLAGS (or one it cannot read),
    with a fatal log line that no except catches; the commands try the flags in a
    child process first."""
    out = tmp_path / "run"
    committed = ROOT / "experiments" / "results" / "near_target" / "quick" / "sine" / "seed0"
    argv = [*SINE[:-1], "--out", str(out)] if command == "run" else [str(committed)]
    done = subprocess.run(
        [sys.executable, "-m", "gaitjax", command, *argv],
        env={**os.environ, "XLA_FLAGS": flags},
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and needle in done.stderr, done.stderr
    assert not out.exists()


def test_closed_standard_streams_are_no_traceback(tmp_path):
    print_config = [sys.executable, "-m", "gaitjax", "run", "--algo", "sine", "--print-config"]
    done = subprocess.run(print_config, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert done.returncode == 0
    closed = subprocess.run(print_config, stdout=None, stderr=subprocess.PIPE, close_fds=True,
                            pass_fds=(), preexec_fn=lambda: os.close(1))  # fmt: skip
    assert closed.returncode == 0 and b"Traceback" not in closed.stderr, closed.stderr
    bad = subprocess.run(
        [*print_config[:-1], "--seed", "x"], stdout=subprocess.PIPE, preexec_fn=lambda: os.close(2)
    )
    assert bad.returncode == 2


def test_runs_without_out_get_folders_of_their_own_even_in_one_second(tmp_path, capsys):
    from gaitjax.runs.rundir import new_folder

    made = [new_folder(tmp_path / "runs", "sine-smoke-seed0") for _ in range(3)]
    assert len(set(made)) == 3 and all(p.is_dir() for p in made)
    # Several processes share one folder, which each must be given.
    argv = ["--coordinator", "localhost:1234", "--num-processes", "2", "--process-id", "0"]
    fails_cleanly([*SINE, *argv], capsys, "needs --out")


def test_a_lock_that_is_a_link_is_refused_and_nothing_is_made_where_it_points(
    stopped_run, tmp_path, capsys
):
    run = copy_of(stopped_run, tmp_path)
    (run / ".lock").unlink(missing_ok=True)
    (run / ".lock").symlink_to(tmp_path / "elsewhere")
    fails_cleanly(["--resume", str(run), "--quiet"], capsys, "lock must be its own file")
    assert not (tmp_path / "elsewhere").exists()


def test_an_out_holding_a_line_separator_is_refused(tmp_path, capsys):
    fails_cleanly([*SINE, "--out", str(tmp_path / "a\u2028b")], capsys, "control character")


def test_a_grid_log_that_is_a_fifo_is_refused_before_any_run(tmp_path, capsys):
    from gaitjax.runs.grid import main as grid

    logs = tmp_path / "smoke" / "logs"
    logs.mkdir(parents=True)
    os.mkfifo(logs / "sine-seed0.log")
    with pytest.raises(SystemExit) as exit_info:
        grid(["--scale", "smoke", "--seeds", "1", "--algos", "sine", "--results", str(tmp_path)])
    err = capsys.readouterr().err.splitlines()[-1]  # after a dirty checkout's warning
    assert exit_info.value.code == 2 and err.startswith("python -m gaitjax.runs.grid: error:")
    assert "sine-seed0.log is a fifo" in err and not (tmp_path / "smoke" / "sine").exists()
