"""Choosing MuJoCo's OpenGL platform, and videos that read back before they are kept."""

from __future__ import annotations

import numpy as np
import pytest

from gaitjax import display, render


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
    monkeypatch.setenv("DISPLAY", ":0")  # a display: MuJoCo's own default renders
    assert display.choose_gl(render=True) is None and tried == []


def test_demo_and_replay_say_so_in_one_line_and_exit_2_where_nothing_renders(
    platforms, tmp_path, capsys
):
    from gaitjax.demo import main as demo

    platforms()
    assert demo(["--video", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "libosmesa6" in err[0]
    assert not (tmp_path / "x.mp4").exists()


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
