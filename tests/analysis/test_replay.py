"""``replay``: a finished run's best gait re-simulated from its genome reproduces its
fitness; tampered or damaged runs are told apart; videos and the viewer option."""

from __future__ import annotations

import ctypes.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.algorithms import make_algorithm, make_builder
from gaitjax.analysis.replay import main, replay_run
from gaitjax.cli import demo
from gaitjax.evolution.engine import gait_template
from gaitjax.runs.genome import GENOME_FILE, load_genome
from gaitjax.runs.loop import run_experiment
from tests.shared import ROOT

COMMITTED = ROOT / "experiments" / "results" / "near_target" / "quick" / "sine" / "seed0"

#: Offscreen rendering needs OSMesa (chosen by the commands) or a GL the user chose.
CAN_RENDER = bool(
    ctypes.util.find_library("OSMesa") or os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY")
)


def status_and_output(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exit_info:  # argparse's errors
        code = exit_info.code
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(argv: list[str], capsys, *needles: str) -> None:
    code, _, err = status_and_output(argv, capsys)
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


def command(*args: str) -> subprocess.CompletedProcess:
    """A command in a fresh process, as a user runs it: it chooses its GL itself."""
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """A sine smoke run made here and now, on the native backend."""
    run = tmp_path_factory.mktemp("replay") / "run"
    config = cfg.default_config("sine", "smoke", seed=5)
    config = cfg.override(config, {"simulation.backend": "native", "simulation.nthread": 1})
    assert run_experiment(config, run).finished
    return run


def copy_of(run: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(run, tmp_path / "copy"))


def test_a_committed_run_reproduces_bit_for_bit(capsys):
    code, out, err = status_and_output([str(COMMITTED)], capsys)
    assert code == 0, err
    assert out.count("\n") == 1 and "reproduces bit for bit" in out
    assert "identical to best_controls.npy" in out


def test_a_run_made_in_this_session_reproduces_bit_for_bit(smoke_run):
    result = replay_run(smoke_run, backend="recorded")
    recorded = json.loads((smoke_run / "result.json").read_text())
    assert result.backend == "native" and result.bit_for_bit and result.reproduces()
    assert result.fitness == recorded["fitness"] and result.distance == recorded["distance"]
    np.testing.assert_array_equal(result.trajectory, np.load(smoke_run / "best_trajectory.npy"))


def test_a_tampered_genome_or_result_does_not_reproduce(smoke_run, tmp_path, capsys):
    run = copy_of(smoke_run, tmp_path)
    result = json.loads((run / "result.json").read_text())
    (run / "result.json").write_text(json.dumps({**result, "fitness": result["fitness"] + 0.5}))
    code, out, _ = status_and_output([str(run)], capsys)
    assert code == 1 and "does NOT reproduce" in out and "(difference -0.5)" in out
    # Within a tolerance the same difference reproduces (the targets are the run's).
    assert status_and_output([str(run), "--tolerance", "0.6"], capsys)[0] == 0

    with np.load(run / GENOME_FILE) as data:
        genome = {name: data[name] for name in data.files}
    genome[""] = genome[""] + np.float32(0.05)  # a sine genome is one array
    np.savez(run / GENOME_FILE, **genome)
    # result.json describes the gait of the genome the run wrote: they contradict.
    one_line_error([str(run)], capsys, "its gait is not best_genome.npz's gait")
    # Both edited alike: the genome rebuilds other joint targets than the run's.
    config = cfg.from_dict(json.loads((run / "config.json").read_text())["config"])
    gait = load_genome(run / GENOME_FILE, gait_template(make_algorithm(config)))
    described = json.loads(json.dumps(make_builder(config).describe(gait)))
    result = json.loads((run / "result.json").read_text())
    (run / "result.json").write_text(json.dumps({**result, "gait": described}))
    code, out, _ = status_and_output([str(run)], capsys)
    assert code == 1 and "joint targets differ from best_controls.npy by up to" in out


def test_a_tampered_path_does_not_reproduce(smoke_run, tmp_path, capsys):
    """best_trajectory.npy is checked too: a path shifted everywhere but at its end (where
    the report checks it against result.json) does not reproduce."""
    run = copy_of(smoke_run, tmp_path)
    assert "path identical to best_trajectory.npy" in status_and_output([str(run)], capsys)[1]
    path = np.load(run / "best_trajectory.npy")
    path[:-1, 0] += np.float32(0.05)  # half a block edge
    np.save(run / "best_trajectory.npy", path)
    code, out, _ = status_and_output([str(run)], capsys)
    assert code == 1 and "does NOT reproduce: fitness" in out and "as in result.json" in out
    assert "path differs from best_trajectory.npy by up to 0.5 block edges" in out
    assert not replay_run(run).reproduces(tolerance=0.4)
    np.save(run / "best_trajectory.npy", path[1:])  # a row short, its end kept
    one_line_error([str(run)], capsys, "best_trajectory.npy: holds float32[")


def test_an_edited_recipe_or_a_deleted_section_is_refused(smoke_run, tmp_path, capsys):
    """config.json's replay section tells a reader of plain MuJoCo how to re-simulate
    the run; an edit there, or a deleted settings section, is refused, not obeyed."""
    run = copy_of(smoke_run, tmp_path)
    record = json.loads((run / "config.json").read_text())
    for key, value in (("timestep", 0.002), ("tracked_site", "torso"), ("substeps", True)):
        edited = {**record, "replay": {**record["replay"], key: value}}
        (run / "config.json").write_text(json.dumps(edited))
        one_line_error([str(run)], capsys, f"replay.{key} is", "it was edited")
    del record["config"]["gp"]
    (run / "config.json").write_text(json.dumps(record))
    one_line_error([str(run)], capsys, "config: gp missing (deleted)")


def test_a_result_json_that_contradicts_the_runs_other_files_is_refused(
    smoke_run, tmp_path, capsys
):
    """result.json's readable gait must be best_genome.npz's, and its final_xy where
    best_trajectory.npy ends: files that contradict each other are damaged (exit 2)."""
    run = copy_of(smoke_run, tmp_path)
    result = json.loads((run / "result.json").read_text())
    edited = json.loads(json.dumps(result))
    edited["gait"]["joints"][0]["frequency"] = 1.5  # a sine gait's description
    (run / "result.json").write_text(json.dumps(edited))
    one_line_error([str(run)], capsys, "its gait is not best_genome.npz's gait")
    (run / "result.json").write_text(json.dumps({**result, "final_xy": [0.0, 50.0]}))
    one_line_error([str(run)], capsys, "final_xy [0.0, 50.0] is not where best_trajectory")
    nudged = [result["final_xy"][0], result["final_xy"][1] + 0.001]  # exactly, not nearly
    (run / "result.json").write_text(json.dumps({**result, "final_xy": nudged}))
    one_line_error([str(run)], capsys, "is not where best_trajectory.npy ends")
    (run / "result.json").write_text(json.dumps(result))
    assert status_and_output([str(run)], capsys)[0] == 0


def test_a_run_path_with_a_control_character_is_refused(capsys):
    one_line_error(["runs/a\nb"], capsys, "holds a control character")


def test_damaged_runs_and_bad_arguments_give_one_line_and_status_2(smoke_run, tmp_path, capsys):
    one_line_error([str(tmp_path / "none")], capsys, "no such run directory")
    one_line_error([str(tmp_path)], capsys, "holds no run (no config.json)")
    one_line_error([str(smoke_run), "--video", str(tmp_path / "x.avi")], capsys, ".mp4 or .gif")
    one_line_error([str(smoke_run), "--size", "641x480"], capsys, "even")
    (tmp_path / "a.mp4").mkdir()
    one_line_error([str(smoke_run), "--video", str(tmp_path / "a.mp4")], capsys, "is a folder")
    one_line_error([str(smoke_run), "--backend", "gpu"], capsys, "invalid choice")
    video = str(tmp_path / "v.gif")
    one_line_error(
        [str(smoke_run), "--video", video, "--fps", "126"], capsys, "--fps must be 1 to 125"
    )
    run = copy_of(smoke_run, tmp_path)
    (run / GENOME_FILE).write_bytes(b"not a zip file")
    one_line_error([str(run)], capsys, "unreadable genome")
    (run / GENOME_FILE).unlink()
    one_line_error([str(run)], capsys, "best_genome.npz")
    shutil.copy(smoke_run / GENOME_FILE, run / GENOME_FILE)
    record = json.loads((run / "config.json").read_text())
    record["replay"]["model_sha256"] = "0" * 64
    (run / "config.json").write_text(json.dumps(record))
    one_line_error([str(run)], capsys, "model file", "changed since the run")


def test_viewer_without_a_display_is_one_line_and_status_2(smoke_run, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    one_line_error([str(smoke_run), "--viewer"], capsys, "--viewer needs a display")
    with pytest.raises(SystemExit) as exit_info:
        demo.main(["--viewer"])
    assert exit_info.value.code == 2
    assert "--viewer needs a display" in capsys.readouterr().err


def test_viewer_on_an_unreachable_display_is_one_line_and_status_2(smoke_run, monkeypatch, capsys):
    # MuJoCo's viewer fails in its own thread there and ends the process with status
    # 1, replay's "does not reproduce": GLFW is tried first, before any simulation.
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    one_line_error([str(smoke_run), "--viewer"], capsys, "cannot open a window on the display")
    with pytest.raises(SystemExit) as exit_info:
        demo.main(["--viewer"])
    assert exit_info.value.code == 2
    assert "cannot open a window on the display ':99'" in capsys.readouterr().err


def frames_of(path: Path) -> list[np.ndarray]:
    with imageio.get_reader(path) as reader:
        return [np.asarray(frame) for frame in reader]


def assert_moving_picture(frames: list[np.ndarray], count: int, size: tuple[int, int]) -> None:
    assert len(frames) == count
    assert all(frame.shape == (*size, 3) for frame in frames)
    assert all(frame.std() > 10 for frame in frames)  # not blank
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1  # it moves


@pytest.mark.skipif(not CAN_RENDER, reason="no OpenGL for offscreen rendering")
@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_a_replay_renders_to_a_short_video(smoke_run, tmp_path, suffix):
    video = tmp_path / f"replay{suffix}"
    done = command(
        "gaitjax.analysis.replay",
        str(smoke_run),
        "--video",
        str(video),
        "--size",
        "160x120",
        "--fps",
        "10",
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    steps = len(np.load(smoke_run / "best_controls.npy"))  # 200 at smoke scale: 1.6 s
    count = steps * 10 // 125 + 1  # t = 0, 0.1, ..., 1.6 s
    assert f"wrote {video}: {count} frames, 160x120 at 10 fps" in done.stdout
    assert_moving_picture(frames_of(video), count, (120, 160))
    if suffix == ".mp4":
        with imageio.get_reader(video) as reader:
            meta = reader.get_meta_data()
        assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
        assert meta["fps"] == 10


@pytest.mark.skipif(not CAN_RENDER, reason="no OpenGL for offscreen rendering")
def test_the_demo_renders_to_a_video(tmp_path):
    video = tmp_path / "demo.gif"
    done = command(
        "gaitjax.cli.demo",
        "--backend",
        "native",
        "--video",
        str(video),
        "--size",
        "96x64",
        "--fps",
        "2",
    )
    assert done.returncode == 0, done.stderr
    assert "the sanity gait ends at" in done.stdout
    assert_moving_picture(frames_of(video), 25, (64, 96))  # 12 s at 2 frames a second


@pytest.mark.parametrize(
    "args", [["--fps", "100000"], ["--backend", "gpu"]], ids=["fps", "backend"]
)
def test_an_argument_read_after_the_gl_choice_is_still_the_only_line(tmp_path, args):
    """--fps (against the control rate) and --backend (the backends' names) are read once
    MuJoCo may be imported, after the platform is chosen: a refusal of theirs is the
    command's one line, the platform's line not printed before it."""
    done = command("gaitjax.cli.demo", "--video", str(tmp_path / "d.mp4"), *args)
    assert done.returncode == 2 and done.stdout == "", done.stdout
    assert done.stderr.count("\n") == 1 and args[0] in done.stderr, done.stderr


@pytest.mark.skipif(not CAN_RENDER, reason="no OpenGL for offscreen rendering")
def test_a_video_stopped_by_sigterm_leaves_no_temporary_folder(tmp_path):
    """A SIGTERM (``kill``) during an encode goes through its clean-up, as Ctrl-C does;
    the folder a SIGKILLed one left is removed by the next encode of that video."""
    import signal
    import time

    killed = tmp_path / ".demo.mp4.abcd1234"  # as a SIGKILLed encode leaves it
    killed.mkdir()
    (killed / "video.mp4").write_bytes(b"half")
    video = tmp_path / "demo.mp4"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gaitjax.cli.demo", "--backend", "native", "--video", str(video)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not any(
        p != killed for p in tmp_path.glob(".demo.mp4.*")
    ):
        time.sleep(0.05)
    assert not killed.exists()  # removed before the encode began
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_several_runs_are_checked_one_line_each(smoke_run, tmp_path, capsys):
    code, out, err = status_and_output(
        [str(COMMITTED), str(tmp_path / "none"), str(smoke_run)], capsys
    )
    assert code == 2  # one could not be read; the others were still checked
    assert out.count("reproduces bit for bit") == 2 and err.count("\n") == 1
    one_line_error(
        [str(smoke_run), str(smoke_run), "--video", str(tmp_path / "x.mp4")], capsys, "give one RUN"
    )


def test_files_of_the_wrong_kind_are_one_line_each(smoke_run, tmp_path, capsys):
    run = copy_of(smoke_run, tmp_path)
    np.save(run / "controls.npy", np.zeros(3))
    shutil.copy(run / "controls.npy", run / GENOME_FILE)  # an .npy where an .npz belongs
    one_line_error([str(run)], capsys, "not an .npz archive")
    shutil.copy(smoke_run / GENOME_FILE, run / GENOME_FILE)
    shutil.copy(smoke_run / GENOME_FILE, run / "best_controls.npy")  # and the other way
    one_line_error([str(run)], capsys, "not one array")
    (run / "best_controls.npy").write_bytes(b"")  # numpy says EOFError, no OSError
    one_line_error([str(run)], capsys, "best_controls.npy: unreadable")
    shutil.copy(smoke_run / "best_controls.npy", run / "best_controls.npy")
    result = json.loads((run / "result.json").read_text())
    (run / "result.json").write_text(json.dumps({**result, "fitness": 10**400}))
    one_line_error([str(run)], capsys, "holds no fitness")


def test_the_caption_fits_a_narrow_frame():
    from gaitjax.sim.render import overlay

    frame = np.zeros((120, 160, 3), np.uint8)
    lines = ["t = 12.00 s  walking", "distance to target: 138.44 block edges"]
    band = overlay(frame, lines).any(axis=2)  # the dark band is not black: alpha 150
    columns = np.flatnonzero(band.any(axis=0))
    assert columns.max() < frame.shape[1] - 1  # the band, and so the text, ends inside
    wide = overlay(np.zeros((480, 640, 3), np.uint8), lines).any(axis=2)
    assert np.flatnonzero(wide.any(axis=0)).max() < 400  # large frames keep their size


@pytest.mark.parametrize(
    "algo, leaf, value, needle",
    [
        ("gp_coevolution", ".leg.ops", 127, ".leg.ops holds no valid program"),
        ("gp_coevolution", ".coordination.direction", 7, "directions other than 0 and 1"),
        ("gp_coevolution", ".coordination.phase", 1e30, "phases outside 0..1"),
        ("sine", "", 1e30, "the genome holds sine parameters"),
    ],
)
def test_a_genome_outside_its_encoding_is_damaged_not_unreproduced(
    algo, leaf, value, needle, tmp_path, capsys
):
    run = tmp_path / "run"
    shutil.copytree(COMMITTED.parent.parent / algo / "seed0", run)
    with np.load(run / GENOME_FILE) as data:
        genome = {name: data[name] for name in data.files}
    genome[leaf].flat[0] = value
    np.savez(run / GENOME_FILE, **genome)
    one_line_error([str(run)], capsys, str(run / GENOME_FILE), needle, "damaged")
