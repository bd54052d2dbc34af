"""Choosing MuJoCo's OpenGL platform, and videos that read back before they are kept."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from gaitjax.cli import display
from gaitjax.sim import render


@pytest.fixture
def platforms(monkeypatch):
    """``platforms(*working)``: only these platforms render; no display."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("MUJOCO_GL", raising=False)

    def make(*working):
        tried = []

        def renders(gl):
            tried.append(gl)
            return gl in working

        monkeypatch.setattr(display, "renders", renders)
        return tried

    return make


def test_egl_is_tried_before_osmesa_and_the_first_that_works_is_set(platforms, monkeypatch):
    tried = platforms("egl", "osmesa")
    assert display.choose_gl(render=True) == "egl" and tried == ["egl"]
    tried = platforms("osmesa")
    monkeypatch.delenv("MUJOCO_GL")
    assert display.choose_gl(render=True) == "osmesa" and tried == ["egl", "osmesa"]
    assert display.os.environ["MUJOCO_GL"] == "osmesa"


def test_the_platform_mujoco_gl_names_comes_first_and_a_broken_one_falls_back(
    platforms, monkeypatch
):
    tried = platforms("osmesa", "glx")
    monkeypatch.setenv("MUJOCO_GL", "glx")
    assert display.choose_gl(render=True) == "glx" and tried == ["glx"]
    tried = platforms("osmesa")
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert display.choose_gl(render=True) == "osmesa" and tried == ["egl", "osmesa"]


def test_no_platform_is_one_message_naming_the_packages(platforms):
    platforms()
    with pytest.raises(display.NoOffscreenGLError) as error:
        display.choose_gl(render=True)
    assert "libegl1" in str(error.value) and "libosmesa6" in str(error.value)
    assert "\n" not in str(error.value)


def test_commands_that_render_nothing_probe_nothing(platforms, monkeypatch):
    tried = platforms()
    assert display.choose_gl(render=False) is None and tried == []
    monkeypatch.delenv("MUJOCO_GL", raising=False)  # (set to OSMesa where it is installed)
    monkeypatch.setenv("DISPLAY", ":0")  # a display: MuJoCo's own default (GLFW) renders
    tried = platforms("glfw")
    assert display.choose_gl(render=True) is None and tried == ["glfw"]
    assert "MUJOCO_GL" not in display.os.environ


def test_demo_and_replay_say_so_in_one_line_and_exit_2_where_nothing_renders(
    platforms, tmp_path, capsys
):
    from gaitjax.cli.demo import main as demo

    platforms()
    assert demo(["--video", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "libosmesa6" in err[0]
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize(
    "command, argv",
    [
        ("demo", ["--video", "x.avi"]),
        ("demo", ["--fps", "0", "--video", "x.mp4"]),
        ("report", ["/no/such/folder"]),
        ("report", [".", "--variant", "a=/no/such/folder"]),
    ],
)
def test_bad_arguments_are_refused_before_any_platform_is_probed(platforms, command, argv, capsys):
    from gaitjax.cli.demo import main as demo
    from gaitjax.report.__main__ import main as report

    tried = platforms("egl")
    with pytest.raises(SystemExit) as exit:
        {"demo": demo, "report": report}[command](argv)
    assert exit.value.code == 2 and tried == []
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_a_video_that_does_not_read_back_whole_replaces_nothing(tmp_path, suffix):
    frames = [np.full((16, 16, 3), 20 * i, np.uint8) for i in range(6)]
    good = tmp_path / f"good{suffix}"
    assert render.write_video(good, frames, fps=10) == 6
    render._check_video(good, good, 6)  # a whole video reads back
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 3])
    with pytest.raises(OSError, match="disk full"):
        render._check_video(cut, good, 6)


def test_a_platform_that_does_not_render_is_named_in_the_note_of_the_one_used(
    platforms, monkeypatch, capsys
):
    platforms("egl")
    monkeypatch.setenv("MUJOCO_GL", "disable")
    assert display.choose_gl_for("demo", render=True)
    assert capsys.readouterr().out == (
        "MUJOCO_GL=disable does not render here; rendering offscreen with MUJOCO_GL=egl\n"
    )
    # A display named but out of reach (DISPLAY=:99): its GLFW first, then offscreen.
    tried = platforms("osmesa")
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setenv("DISPLAY", ":99")
    assert display.choose_gl_for("demo", render=True) and tried == ["glfw", "egl", "osmesa"]
    assert capsys.readouterr().out.startswith("the display does not render here; ")


def test_navigate_without_opengl_refuses_its_video_before_it_walks(platforms, tmp_path, capsys):
    from gaitjax.analysis.navigate import main as navigate

    platforms()
    out = tmp_path / "out"
    argv = [str(tmp_path / "run"), "--waypoints", "0,10", "--out", str(out)]
    assert navigate([*argv, "--video", str(tmp_path / "walk.gif")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "libosmesa6" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("fps", [1, 7, 25, 30, 50])
def test_a_gif_plays_at_true_speed(tmp_path, fps):
    from PIL import Image

    frames = [np.full((16, 16, 3), 9 * i % 256, np.uint8) for i in range(2 * fps + 1)]
    gif = tmp_path / "x.gif"
    assert render.write_video(gif, frames, fps=fps) == len(frames)
    delays = []
    with Image.open(gif) as image:
        for i in range(image.n_frames):
            image.seek(i)
            delays.append(image.info["duration"])  # milliseconds, as read from the file
    # Each frame lasts its own 1/fps to the hundredth, and none is under the 20 ms
    # that browsers would stretch to 100 ms.
    assert sum(delays) == pytest.approx(1000 * len(frames) / fps, abs=5) and min(delays) >= 20


def test_a_gif_above_50_fps_is_made_at_50_and_says_so():
    assert render.shown_fps(render.Path("x.gif"), 125) == 50
    assert render.shown_fps(render.Path("x.mp4"), 125) == 125
    with pytest.raises(ValueError, match="a GIF shows 1 to 50 frames per second"):
        render.write_video(render.Path("/nonexistent/x.gif"), [], fps=125)


def test_a_gif_that_does_not_fit_on_the_disk_is_one_error_and_replaces_nothing(tmp_path):
    # The file size limit makes the GIF's write fail as a full disk does, in a child:
    # imageio's writer used to fail again in its finaliser, "Exception ignored ...".
    old = tmp_path / "x.gif"
    old.write_bytes(b"the earlier video")
    script = (
        "import resource, signal, sys, numpy as np; from gaitjax.sim import render\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
        "frames = [np.random.default_rng(i).integers(0, 255, (64, 64, 3), np.uint8)"
        " for i in range(20)]\n"
        "try:\n"
        f"    render.write_video(render.Path({str(old)!r}), frames, fps=10)\n"
        "except OSError as error:\n"
        "    sys.exit(f'refused: {error.strerror}')\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 1 and done.stderr.startswith("refused: File too large"), done.stderr
    assert done.stderr.count("\n") == 1, done.stderr
    assert old.read_bytes() == b"the earlier video"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.gif"]  # no temporary left
