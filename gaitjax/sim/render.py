"""Offscreen MuJoCo rendering of a gait: frames with the start and target marked, videos.

``frames`` steps the model through a gait's joint targets and renders the state at the
control steps asked for, with the start and the fitness target marked on the floor and
the time and the distance to the target written on each frame.  ``write_video`` encodes
frames as an MP4 (H.264, yuv420p: it plays everywhere) or a GIF, by the file's suffix.
``replay --video``, ``demo --video`` and the report's Figure 3 all render through here.

Rendering needs an OpenGL that MuJoCo can open without a window.  MuJoCo picks its GL
backend from the environment variable ``MUJOCO_GL`` once, when ``mujoco`` is first
imported, and this module, like most of gaitjax, imports it.  On a machine without a
display, set ``MUJOCO_GL=osmesa`` (Debian's ``libosmesa6``) or ``MUJOCO_GL=egl`` before
that first import: in the shell, or with ``gaitjax.cli.display.choose_gl()`` before any
other gaitjax import, as the commands do.
"""

from __future__ import annotations

import contextlib
import copy
import os
import signal
import tempfile
import threading
import time
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from gaitjax.cli.args import VIDEO_SUFFIXES
from gaitjax.robot.fitness import FitnessConfig
from gaitjax.robot.model import CRAB
from gaitjax.robot.spec import RobotSpec
from gaitjax.robot.tasks import needs_yaw, task_target
from gaitjax.runs.rundir import remove_killed_staging
from gaitjax.sim.native import hold, quiet_warnings

#: Colours of the start and target marks (RGBA), named in every frame's legend.
START_RGBA = (0.1, 0.8, 0.2, 1.0)
TARGET_RGBA = (0.9, 0.1, 0.1, 1.0)

#: Radius of the marks' discs and height of the target's pole, metres.
MARK_RADIUS = 0.12
POLE_HEIGHT = 0.6

#: Floor kept around the start, the target and the path in an overview, metres: the
#: robot's reach from its tracked centre, so that it never leaves the picture.
MARGIN = 0.4

#: An overview frames the target only where it lies within this many times the path's
#: own reach from the start: a target 40 m away would show a walk of 3 m as a speck.
TARGET_FRAMING = 3.0


def _position_columns(model: mujoco.MjModel, spec: RobotSpec) -> slice:
    """Where the tracked site's position sensor sits in ``sensordata``."""
    sensor = model.sensor(spec.position_sensor)
    return slice(int(sensor.adr[0]), int(sensor.adr[0]) + int(sensor.dim[0]))


def start_metres(model: mujoco.MjModel, spec: RobotSpec = CRAB) -> np.ndarray:
    """Where the tracked site starts, (x, y) in metres: the robot at rest."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data.sensordata[_position_columns(model, spec)][:2].copy()


def target_block_edges(fitness: FitnessConfig) -> np.ndarray:
    """Where the task's gait is to walk, (x, y) in block edges: the target, turned for a
    heading task (``gaitjax.robot.tasks``); a turning task turns in place, at the start."""
    if needs_yaw(fitness.task):
        return np.zeros(2)
    return np.asarray(task_target(fitness.task, fitness.target), dtype=float)


def target_metres(fitness: FitnessConfig) -> np.ndarray:
    """``target_block_edges`` in metres."""
    return target_block_edges(fitness) * fitness.block_edge


def frame_steps(total_steps: int, control_hz: int, fps: int) -> list[int]:
    """The control steps to show at ``fps`` frames a second, from 0 to ``total_steps``.

    Frame ``i`` shows the state after ``round(i * control_hz / fps)`` control steps, so a
    video plays at the simulation's own speed at any frame rate.

    Args:
        total_steps: control steps of the simulation.
        control_hz: control steps per second.
        fps: frames per second of the video.

    Returns:
        Increasing step counts, the first 0 (the robot at rest before any step).

    Raises:
        ValueError: ``fps`` is above ``control_hz`` (frames would repeat).
    """
    if not 1 <= fps <= control_hz:
        raise ValueError(
            f"frames per second must be 1 to {control_hz} (the control rate), got {fps}"
        )
    count = total_steps * fps // control_hz + 1
    # Integer rounding: float rounding would put some frames one step off at 30 fps.
    return [(2 * i * control_hz + fps) // (2 * fps) for i in range(count)]


def overview_camera(model: mujoco.MjModel, points: np.ndarray, aspect: float) -> mujoco.MjvCamera:
    """A fixed camera that keeps every point on the floor in view, seen from the south-east.

    A fixed camera shows the walk as progress over the floor grid; a camera tracking
    the robot would make it seem to walk on the spot.

    Args:
        model: the model (its vertical field of view).
        points: (n, 2) floor points in metres: the start, the target, the path.
        aspect: width over height of the frames.

    Returns:
        A free camera looking down at 40 degrees.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    low, high = points.min(axis=0), points.max(axis=0)
    radius = 0.5 * float(np.linalg.norm(high - low)) + MARGIN
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = (*(0.5 * (low + high)), 0.0)
    camera.azimuth, camera.elevation = 135.0, -40.0
    # The floor disc around the points, seen from above at an angle, spans its radius
    # across and radius x sin(elevation) up; 20 % more for the perspective's near side.
    half = np.tan(np.radians(model.vis.global_.fovy) / 2)
    tilt = np.sin(np.radians(-camera.elevation))
    camera.distance = 1.2 * radius * max(tilt / half, 1 / (half * aspect))
    return camera


def tracking_camera(model: mujoco.MjModel, spec: RobotSpec = CRAB) -> mujoco.MjvCamera:
    """A close camera that follows the torso: the gait's postures, not its progress.

    It stands off 1.6 m from the crab, whose legs span about 0.7 m; a robot of another
    size is framed alike, at 1.6 / 0.7 of its extent (``mujoco.MjModel.stat.extent``).
    """
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = model.body(spec.torso).id
    distance = 1.6 if spec is CRAB else 1.6 / 0.7 * float(model.stat.extent)
    camera.distance, camera.azimuth, camera.elevation = distance, 135.0, -25.0
    return camera


def _add_geom(scene: mujoco.MjvScene, kind: int, size, pos, rgba) -> None:
    if scene.ngeom >= scene.maxgeom:
        return  # a full scene: the marks are decoration, the robot is drawn
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        kind,
        np.asarray(size, dtype=float),
        np.asarray(pos, dtype=float),
        np.eye(3).ravel(),
        np.asarray(rgba, dtype=np.float32),
    )
    scene.ngeom += 1


def add_marks(scene: mujoco.MjvScene, start: np.ndarray, target: np.ndarray) -> None:
    """Marks the start (a green disc) and the target (a red disc and pole) on the floor.

    Args:
        scene: the renderer's scene, after ``update_scene`` (which clears added geoms).
        start, target: floor points (x, y) in metres.
    """
    cylinder = mujoco.mjtGeom.mjGEOM_CYLINDER
    # Raised a millimetre: a disc level with the floor flickers against it.
    _add_geom(scene, cylinder, (MARK_RADIUS, 0.001, 0), (*start, 0.001), START_RGBA)
    _add_geom(scene, cylinder, (MARK_RADIUS, 0.001, 0), (*target, 0.001), TARGET_RGBA)
    pole = (0.015, POLE_HEIGHT / 2, 0)
    _add_geom(scene, cylinder, pole, (*target, POLE_HEIGHT / 2), TARGET_RGBA)


def overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """Writes lines of text on a dark band in a frame's upper left corner.

    Args:
        frame: (height, width, 3) uint8 RGB.
        lines: the text, one entry a line.

    Returns:
        A new frame of the same shape.
    """
    image = Image.fromarray(frame).convert("RGBA")
    layer = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    pad = max(3, image.height // 80)
    text = "\n".join(lines)
    # A thirtieth of the height reads well; in a narrow frame (--size 160x120) the
    # size shrinks until the longest line fits, down to a legible 6 pixels.
    for size in range(max(9, image.height // 30), 5, -1):
        font = ImageFont.load_default(size=size)
        left, top, right, bottom = draw.multiline_textbbox((pad, pad), text, font=font)
        if right + pad <= image.width:
            break
    draw.rectangle((0, 0, right + pad, bottom + pad), fill=(0, 0, 0, 150))
    draw.multiline_text((pad, pad), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(image, layer).convert("RGB"))


def caption(
    steps: int, position: np.ndarray, fitness: FitnessConfig, target_in_view: bool = True
) -> list[str]:
    """The text of a frame: time, period, distance to the target, the marks' colours.

    Args:
        steps: control steps done.
        position: the tracked site's position in metres.
        fitness: the fitness settings (target, units, start-up period).
        target_in_view: whether the picture shows the target.
    """
    period = "start-up" if steps <= fitness.startup_steps else "walking"
    xy = np.asarray(position[:2], dtype=float) / fitness.block_edge
    goal = target_block_edges(fitness)
    distance = float(np.linalg.norm(xy - goal))
    if needs_yaw(fitness.task):
        return [
            f"t = {steps / fitness.control_hz:5.2f} s  {period}",
            f"task {fitness.task} by {fitness.turn_degrees:g} deg; "
            f"{distance:6.2f} block edges from the start",
            "green: start",
        ]
    target = ", ".join(f"{v:g}" for v in goal)
    return [
        f"t = {steps / fitness.control_hz:5.2f} s  {period}",
        f"distance to target: {distance:6.2f} block edges",
        f"green: start, red: target ({target})"
        if target_in_view
        else f"green: start; the target ({target}) lies beyond the picture",
    ]


def frames(
    model: mujoco.MjModel,
    controls: np.ndarray,
    substeps: int,
    at: Iterable[int],
    fitness: FitnessConfig,
    camera: mujoco.MjvCamera,
    size: tuple[int, int] = (480, 640),
    target_in_view: bool = True,
    spec: RobotSpec = CRAB,
) -> Iterator[np.ndarray]:
    """Simulates a gait from rest and renders it after the control steps ``at``.

    The simulation is the one every backend runs: reset, then for each row of
    ``controls`` that row held for ``substeps`` physics steps.

    Args:
        model: the robot's model; it is copied to enlarge its offscreen buffer.
        controls: (steps, joints) joint targets.
        substeps: physics steps per control step.
        at: increasing numbers of control steps done, 0 to ``steps``, to render after.
        fitness: where the target is, the units and times of the caption.
        camera: the view (``overview_camera``, ``tracking_camera``).
        size: height and width of a frame, pixels.
        target_in_view: whether the camera shows the target, for the caption.
        spec: the robot's spec (its position sensor).

    Yields:
        (height, width, 3) uint8 RGB frames, one per entry of ``at``.
    """
    model = copy.copy(model)  # the buffer size below is the caller's model's business
    height, width = size
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # the sensors of the state at rest, for frame 0
    position = _position_columns(model, spec)
    start, target = data.sensordata[position][:2].copy(), target_metres(fitness)
    done = 0
    with mujoco.Renderer(model, height, width) as renderer:
        for steps in at:
            with quiet_warnings():
                for row in controls[done:steps]:
                    hold(model, data, row, substeps)
            done = max(done, steps)
            renderer.update_scene(data, camera=camera)
            add_marks(renderer.scene, start, target)
            image = renderer.render()
            lines = caption(done, data.sensordata[position], fitness, target_in_view)
            yield overlay(image, lines)


def write_video(path: Path, images: Iterable[np.ndarray], fps: int) -> int:
    """Encodes frames as an MP4 or a GIF, by ``path``'s suffix, written atomically.

    Args:
        path: ``.mp4`` (H.264 in yuv420p, which needs an even width and height) or
            ``.gif`` (each frame reduced to 64 colours).
        images: (height, width, 3) uint8 RGB frames, all of one size.
        fps: frames per second; a GIF's at most ``GIF_MAX_FPS``.

    Returns:
        The number of frames written.

    Raises:
        ValueError: another suffix, no frames, or a GIF above ``GIF_MAX_FPS``.
        OSError: the video could not be written whole (a full disk); ``path`` is as
            it was.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"{path}: a video must end in {' or '.join(VIDEO_SUFFIXES)}")
    if suffix == ".gif" and not 1 <= fps <= GIF_MAX_FPS:
        raise ValueError(f"a GIF shows 1 to {GIF_MAX_FPS} frames per second, got {fps}")
    # Encoded in a folder beside the target and renamed: an interrupted encode leaves
    # no half video under the name (a folder, as the GIF writer appends to a file).
    # Those a killed encode left (SIGKILL, a power cut) are removed first.
    remove_killed_staging(path.parent, f".{path.name}.", lambda n: n == f"video{suffix}")
    folder = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    temporary = folder / f"video{suffix}"
    with _stopped_by_signals(), contextlib.ExitStack() as cleanup:
        cleanup.callback(folder.rmdir)
        cleanup.callback(temporary.unlink, missing_ok=True)
        count = _encode(images, temporary, path, fps)
    return count


@contextlib.contextmanager
def _stopped_by_signals() -> Iterator[None]:
    """SIGTERM and SIGHUP (``kill``, a closed terminal) during an encode end it as
    Ctrl-C does, through the clean-up (``SystemExit``, status 128 + the signal), not at
    once with the temporary folder left behind.  In the main thread only (Python's)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    previous = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _encode(images: Iterable[np.ndarray], temporary: Path, path: Path, fps: int) -> int:
    """Writes ``images`` to ``temporary``, checks it, and renames it to ``path``."""
    import imageio.v2 as iio  # imported here: only videos need it

    suffix, count = path.suffix.lower(), 0
    if suffix == ".mp4":
        # yuv420p needs even sizes; with the default block of 16 imageio resizes.
        options = dict(codec="libx264", pixelformat="yuv420p", macro_block_size=2)
        writer = iio.get_writer(temporary, format="FFMPEG", mode="I", fps=fps, **options)
        with writer, warnings.catch_warnings():
            # imageio-ffmpeg starts ffmpeg (at the first frame) with subprocess, whose
            # fork is followed at once by exec: JAX's warning about forking a
            # threaded process does not apply.
            warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
            for image in images:
                writer.append_data(image)
                count += 1
    else:
        count = _write_gif(temporary, images, fps)
    if not count:
        raise ValueError(f"{path}: no frames to write")
    _check_video(temporary, path, count)
    os.replace(temporary, path)
    return count


#: The highest frame rate a GIF plays at: its frame delays are whole hundredths of a
#: second, and browsers show a delay under two hundredths as a tenth of a second.
GIF_MAX_FPS = 50


def shown_fps(path: Path, fps: int) -> int:
    """The frame rate a video at ``path`` is made at for ``fps`` asked: a GIF's is at
    most ``GIF_MAX_FPS`` (the frames between are dropped; it plays at true speed)."""
    return min(fps, GIF_MAX_FPS) if Path(path).suffix.lower() == ".gif" else fps


def gif_delays(count: int, fps: int) -> list[int]:
    """The delays of ``count`` GIF frames at ``fps`` (1 to ``GIF_MAX_FPS``), in
    hundredths of a second: each the next whole hundredth of frame time, so that they
    add up to the true duration (1000 / 30 ms cut to 3 hundredths would play 10 % fast)."""
    ends = [(200 * i + fps) // (2 * fps) for i in range(count + 1)]  # rounded, in integers
    return [b - a for a, b in zip(ends, ends[1:], strict=False)]


def _write_gif(path: Path, images: Iterable[np.ndarray], fps: int) -> int:
    """Writes frames as a looping GIF of 64 colours; returns their number.

    Written by Pillow itself in one call: imageio's writer saves at its close, and a
    failure there (a full disk) is raised again from its finaliser, a traceback.
    """
    frames = [Image.fromarray(image).quantize(colors=64) for image in images]
    if frames:
        delays = gif_delays(len(frames), fps)
        frames[0].save(
            path,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=[10 * d for d in delays],  # Pillow takes milliseconds
            loop=0,
        )
    return len(frames)


def _check_video(encoded: Path, path: Path, count: int) -> None:
    """Reads an encoded video back before it takes ``path``'s name: an encoder that ran
    out of disk may stop early without an error, and a truncated video must not
    replace a good one.

    Raises:
        OSError: the video does not read back with all ``count`` frames.
    """
    import imageio.v2 as iio
    import imageio.v3 as iio3

    try:
        if encoded.suffix == ".mp4":
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)  # as in writing
                with iio.get_reader(encoded, format="FFMPEG") as reader:
                    frames_read = reader.count_frames()
        else:
            frames_read = iio3.improps(encoded, plugin="pillow").shape[0]
    except Exception as error:  # noqa: BLE001 - any failure to read it back is damage
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        message = f"{path}: the encoded video does not read back ({first}); is the disk full?"
        raise OSError(message) from None
    if frames_read != count:
        raise OSError(
            f"{path}: the encoded video holds {frames_read} of its {count} frames; is the "
            "disk full?"
        )


def frames_target(
    model: mujoco.MjModel, fitness: FitnessConfig, trajectory: np.ndarray, spec: RobotSpec = CRAB
) -> bool:
    """Whether an overview of this simulation frames its target (``TARGET_FRAMING``)."""
    start = start_metres(model, spec)
    path = np.asarray(trajectory, dtype=float)[:, :2]
    reach = max(float(np.linalg.norm(path - start, axis=1).max(initial=0.0)), MARGIN)
    return float(np.linalg.norm(target_metres(fitness) - start)) <= TARGET_FRAMING * reach


def overview_of(
    model: mujoco.MjModel,
    fitness: FitnessConfig,
    trajectory: np.ndarray,
    aspect: float,
    with_target: bool,
    spec: RobotSpec = CRAB,
) -> mujoco.MjvCamera:
    """The ``overview_camera`` of a simulation: its start, its path and, ``with_target``
    (where it is near enough to be seen with them: ``frames_target``), its target."""
    ends = [start_metres(model, spec)]
    if with_target:
        ends.append(target_metres(fitness))
    points = np.concatenate([np.stack(ends), np.asarray(trajectory)[:, :2]])
    return overview_camera(model, points, aspect)


def save_video(
    path: Path,
    model: mujoco.MjModel,
    controls: np.ndarray,
    substeps: int,
    fitness: FitnessConfig,
    trajectory: np.ndarray,
    size: tuple[int, int] = (480, 640),
    fps: int = 25,
    spec: RobotSpec = CRAB,
) -> int:
    """Renders a whole simulation to a video, seen by an overview camera.

    Args:
        path: ``.mp4`` or ``.gif``.
        model: the robot's model.
        controls: (steps, joints) joint targets.
        substeps: physics steps per control step.
        fitness: the fitness settings (target, units, control rate).
        trajectory: (steps, 3) tracked positions in metres, from a simulation of the
            same controls: the camera frames them with the start and the target.
        size: height and width of a frame, pixels.
        fps: frames per second (a GIF's at most ``GIF_MAX_FPS``: ``shown_fps``); the
            video plays at the simulation's speed.
        spec: the robot's spec (its position sensor).

    Returns:
        The number of frames written.
    """
    shown = frames_target(model, fitness, trajectory, spec)
    camera = overview_of(model, fitness, trajectory, size[1] / size[0], shown, spec)
    fps = shown_fps(path, fps)
    at = frame_steps(len(controls), fitness.control_hz, fps)
    images = frames(
        model, controls, substeps, at, fitness, camera, size, target_in_view=shown, spec=spec
    )
    return write_video(path, images, fps)


def show(
    model: mujoco.MjModel,
    controls: np.ndarray,
    substeps: int,
    fitness: FitnessConfig,
    trajectory: np.ndarray,
    spec: RobotSpec = CRAB,
) -> None:
    """Plays a simulation in MuJoCo's viewer at its own speed; returns when it is closed.

    Needs a display (``gaitjax.cli.display.has_display``).  The view starts as the videos'
    overview (the mouse moves it); the last pose stays until the window is closed.

    Args:
        model: the robot's model.
        controls: (steps, joints) joint targets.
        substeps: physics steps per control step.
        fitness: the fitness settings (target, units, control rate).
        trajectory: (steps, 3) tracked positions of a simulation of ``controls``, metres.
        spec: the robot's spec (its position sensor).
    """
    import mujoco.viewer  # imported here: it loads GLFW, which only a window needs

    data = mujoco.MjData(model)
    position = _position_columns(model, spec)
    start, target = start_metres(model, spec), target_metres(fitness)
    in_view = frames_target(model, fitness, trajectory, spec)
    # The side panels hidden (Tab and Shift+Tab show them): the walk gets the window.
    with mujoco.viewer.launch_passive(
        model, data, show_left_ui=False, show_right_ui=False
    ) as viewer:
        with viewer.lock():
            add_marks(viewer.user_scn, start, target)
            overview = overview_of(model, fitness, trajectory, 4 / 3, in_view, spec)
            viewer.cam.lookat[:] = overview.lookat
            viewer.cam.distance = overview.distance
            viewer.cam.azimuth, viewer.cam.elevation = overview.azimuth, overview.elevation
        start = time.monotonic()
        for k, row in enumerate(controls):
            if not viewer.is_running():
                return
            with quiet_warnings():
                hold(model, data, row, substeps)
            text = "\n".join(caption(k + 1, data.sensordata[position], fitness, in_view))
            viewer.set_texts((None, mujoco.mjtGridPos.mjGRID_TOPLEFT, text, None))
            viewer.sync()
            time.sleep(max(0.0, start + (k + 1) / fitness.control_hz - time.monotonic()))
        while viewer.is_running():
            time.sleep(0.05)
