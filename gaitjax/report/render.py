"""Figure 3: a run's best gait as a filmstrip and a GIF, rendered by ``gaitjax.sim.render``.

Rendering needs an OpenGL that MuJoCo can open without a window; see
``gaitjax.sim.render`` (``python -m gaitjax.report`` chooses OSMesa itself where it is
installed and there is no display).
"""

from __future__ import annotations

import io
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from gaitjax import config as cfg
from gaitjax.report.runs import Run
from gaitjax.robot.model import model_path
from gaitjax.runs.rundir import write_atomic
from gaitjax.sim import render


def render_frames(run: Run, every: int, size: tuple[int, int] = (240, 320)) -> list[np.ndarray]:
    """Replays a run's best controls in MuJoCo and renders every ``every``-th control step.

    Args:
        run: the run whose ``best_controls.npy`` is replayed, on the model and with the
            physics steps per control step that its ``config.json`` records.
        every: render after every ``every``-th control step, the first included.
        size: height and width of a frame, in pixels.

    Returns:
        The frames, RGB arrays of shape ``size + (3,)``: the camera tracks the torso
        (the gait's postures), with the time and the distance to the target written on.
    """
    replay = run.record["replay"]
    model = mujoco.MjModel.from_xml_path(str(model_path(replay["model_file"])))
    controls = run.controls
    config = cfg.from_record(run.record["config"])
    spec = cfg.robot_spec(config)
    at = range(1, len(controls) + 1, every)  # after control step 0, every, 2 every, ...
    camera = render.tracking_camera(model, spec)
    steps = replay["substeps"]
    return list(render.frames(model, controls, steps, at, config.fitness, camera, size, spec=spec))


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
    render.write_video(animation, frames, fps=10)
