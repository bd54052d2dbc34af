"""Offscreen MuJoCo rendering of a run's best gait: Figure 3's filmstrip and GIF.

Rendering needs an OpenGL that MuJoCo can open without a window.  MuJoCo picks its GL
backend from the environment variable ``MUJOCO_GL`` once, when ``mujoco`` is first
imported, and this module, like most of gaitjax, imports it.  On a machine without a
display, set ``MUJOCO_GL=osmesa`` (Debian's ``libosmesa6``) or ``MUJOCO_GL=egl`` before
that first import: in the shell, or in ``os.environ`` at the top of a script, before any
gaitjax import.  ``python -m gaitjax.report`` does so itself where OSMesa is installed.
"""

from __future__ import annotations

import io
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from gaitjax.report.runs import Run
from gaitjax.robot import model_path
from gaitjax.rundir import write_atomic


def render_frames(run: Run, every: int, size: tuple[int, int] = (240, 320)) -> list[np.ndarray]:
    """Replays a run's best controls in MuJoCo and renders every ``every``-th control step.

    Args:
        run: the run whose ``best_controls.npy`` is replayed, on the model and with the
            physics steps per control step that its ``config.json`` records.
        every: render after every ``every``-th control step, the first included.
        size: height and width of a frame, in pixels.

    Returns:
        The frames, RGB arrays of shape ``size + (3,)``, the camera tracking the torso.
    """
    replay = run.record["replay"]
    model = mujoco.MjModel.from_xml_path(str(model_path(replay["model_file"])))
    data = mujoco.MjData(model)
    torso = model.body("torso").id
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = torso
    camera.distance, camera.azimuth, camera.elevation = 1.6, 135.0, -25.0
    frames = []
    with mujoco.Renderer(model, *size) as renderer:
        for k, row in enumerate(run.controls):
            data.ctrl[:] = row
            for _ in range(replay["substeps"]):
                mujoco.mj_step(model, data)
            if k % every == 0:
                renderer.update_scene(data, camera=camera)
                frames.append(renderer.render().copy())
    return frames


def figure3(run: Run, filmstrip: Path, animation: Path) -> None:
    """A filmstrip (8 frames over the run) and an animated GIF (10 frames a second).

    Args:
        run: the run to render.
        filmstrip: where the PNG of 8 frames side by side goes.
        animation: where the GIF goes.
    """
    hz = run.record["replay"]["control_hz"]
    frames = render_frames(run, every=hz // 10)
    strip = [frames[i] for i in np.linspace(0, len(frames) - 1, 8).round().astype(int)]
    buffer = io.BytesIO()
    Image.fromarray(np.concatenate(strip, axis=1)).save(buffer, format="PNG")
    write_atomic(filmstrip, buffer.getvalue())
    buffer = io.BytesIO()
    images = [Image.fromarray(f).quantize(colors=64) for f in frames]
    images[0].save(
        buffer, format="GIF", save_all=True, append_images=images[1:], duration=100, loop=0
    )
    write_atomic(animation, buffer.getvalue())
