"""What gaitjax's commands share: an argument parser whose errors are one line, and
the video options (``--video``, ``--size``, ``--fps``, ``--viewer``) of replay and demo.

Bad input gets one line on stderr naming the problem and exit status 2, never a
usage block or a traceback.  This module imports no MuJoCo: a command parses its
arguments and chooses its GL backend (``gaitjax.display``) before MuJoCo is imported.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

from gaitjax.display import has_display
from gaitjax.errors import UsageError


class OneLineParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` that reports an error in one line, exit status 2.

    A description or epilog taken from docstrings loses its reStructuredText literal
    marks, which ``--help`` would otherwise print as they stand.
    """

    def __init__(
        self, *args: Any, description: str | None = None, epilog: str | None = None, **kwargs: Any
    ):
        plain = [None if text is None else text.replace("``", "") for text in (description, epilog)]
        super().__init__(*args, description=plain[0], epilog=plain[1], **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


#: The exit status of a command whose reader went away, as of one killed by SIGPIPE.
PIPE_CLOSED = 128 + 13


def reader_gone() -> int:
    """Ends quietly after a write to a closed pipe (``gaitjax run --print-config | head``).

    What was asked for was read as far as the reader wanted; an error line would be
    noise.  Standard output is pointed at the null device so that Python's own flush
    at exit does not fail again.

    Returns:
        ``PIPE_CLOSED``, the status Unix tools end with there.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return PIPE_CLOSED


def os_error_line(error: OSError) -> str:
    """What the system refused, in a few words with its path: for a one-line error."""
    where = f" ({error.filename})" if error.filename else ""
    return f"{error.strerror or error}{where}"


def _ascii_number(convert: type, text: str) -> Any:
    """``convert(text)`` where ``text`` is ASCII and reads; None otherwise (``int`` and
    ``float`` also read "٣" as 3)."""
    if not text.isascii():
        return None
    try:
        return convert(text)
    except ValueError:
        return None


def ascii_int(text: str) -> int:
    """A whole number written in ASCII; ranges are checked where the value is used."""
    value = _ascii_number(int, text)
    if value is None:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
    return value


def ascii_float(text: str) -> float:
    """A number written in ASCII; ranges are checked where the value is used."""
    value = _ascii_number(float, text)
    if value is None:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number")
    return value


def positive_int(text: str) -> int:
    """A count argument (``--repeats``, ``--batch``): a whole number of at least 1."""
    if not (text.isascii() and text.isdigit()) or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of at least 1")
    return int(text)


def positive_float(text: str) -> float:
    """A size argument (milliseconds, seconds): a finite number above 0."""
    value = _ascii_number(float, text)
    if value is None or not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number above 0")
    return value


def given_path(text: str) -> Path:
    """A path argument: any path but the empty one, which ``Path`` would read as ``.``,
    the working folder (``--out ''`` is a slip, not a choice)."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path; give a folder or file name")
    return Path(text)


def output_file(text: str) -> Path:
    """A file argument to write at the end (``--markdown``): checked at the start, so
    that a long measurement is not lost to a missing folder."""
    path = given_path(text)
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: no folder {str(path.parent)!r} to write in")
    if path.exists() and not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder or a device, not a file to write")
    return path


#: Video formats by file suffix, which ``--video`` and ``gaitjax.render`` accept.
VIDEO_SUFFIXES = (".mp4", ".gif")


def video_path(text: str) -> Path:
    """``--video``'s argument: a path ending in .mp4 or .gif, in an existing folder."""
    path = Path(text)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise argparse.ArgumentTypeError(
            f"{text!r} must end in {' or '.join(VIDEO_SUFFIXES)} (the suffix picks the format)"
        )
    return output_file(text)


def frame_size(text: str) -> tuple[int, int]:
    """``--size WxH`` as (height, width): even (H.264's yuv420p needs it), 16 to 4096."""
    width, sep, height = text.lower().partition("x")
    if not (sep and width.isdigit() and height.isdigit()):
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT, e.g. 640x480")
    size = (int(height), int(width))
    if any(v % 2 or not 16 <= v <= 4096 for v in size):
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be even, 16 to 4096")
    return size


def frame_rate(text: str) -> int:
    """``--fps``: a whole number of frames per second, at least 1."""
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of at least 1")
    return int(text)


def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """``--video PATH``, ``--size``, ``--fps`` and ``--viewer``, shared by replay and demo."""
    parser.add_argument(
        "--video",
        type=video_path,
        metavar="PATH",
        help="render the simulation offscreen to PATH: .mp4 (H.264) or .gif",
    )
    parser.add_argument(
        "--size",
        type=frame_size,
        default=(480, 640),
        metavar="WxH",
        help="video frame size in pixels (default 640x480)",
    )
    parser.add_argument(
        "--fps",
        type=frame_rate,
        default=25,
        help="video frames per second (default 25); it plays at the simulation's speed",
    )
    parser.add_argument(
        "--viewer",
        action="store_true",
        help="play the simulation in MuJoCo's viewer (needs a display)",
    )


def check_viewer(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuses ``--viewer`` in one line, exit status 2, where no display exists."""
    if args.viewer and not has_display():
        parser.error(
            "--viewer needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; "
            "use --video PATH to render offscreen"
        )


def present(
    args: argparse.Namespace, robot: Any, controls: Any, fitness: Any, trajectory: Any
) -> None:
    """Writes ``--video`` and opens ``--viewer``, as the arguments ask.

    Args:
        args: parsed arguments of a parser with ``add_video_arguments``.
        robot: the ``gaitjax.robot.Robot`` simulated.
        controls: (steps, 12) joint targets.
        fitness: the ``gaitjax.fitness.FitnessConfig`` (target, units, control rate).
        trajectory: (steps, 3) tracked positions of a simulation of ``controls``, metres.

    Raises:
        UsageError: the video cannot be rendered (no OpenGL) or its frame rate is
            above the control rate; the viewer cannot open.
    """
    if args.video is None and not args.viewer:
        return
    # Imported here: MuJoCo must be imported after the command chose its GL backend.
    import mujoco

    from gaitjax import render

    if args.video is not None:
        try:
            count = render.save_video(
                args.video,
                robot.model,
                controls,
                robot.substeps,
                fitness,
                trajectory,
                args.size,
                args.fps,
            )
        except ValueError as error:
            raise UsageError(str(error)) from None
        except (mujoco.FatalError, RuntimeError) as error:
            raise UsageError(
                f"cannot render offscreen ({error}); rendering without a display needs "
                "OSMesa (Debian's libosmesa6) or EGL, chosen by MUJOCO_GL=osmesa or egl"
            ) from None
        height, width = args.size
        print(f"wrote {args.video}: {count} frames, {width}x{height} at {args.fps} fps")
    if args.viewer:
        try:
            render.show(robot.model, controls, robot.substeps, fitness, trajectory)
        except (mujoco.FatalError, RuntimeError) as error:  # e.g. a display that refuses
            raise UsageError(f"cannot open MuJoCo's viewer ({error})") from None


def quiet_xla_logs() -> None:
    """Keeps XLA's C++ warnings about cached programs off a command's stderr.

    XLA logs a line or two for every program loaded from the compilation cache
    ("Assume version compatibility", and "Target machine feature +prefer-no-gather is
    not supported", an LLVM tuning hint rather than a CPU feature: openxla/xla#44565),
    and the programs run.  Its log level is read when jaxlib loads, so a command calls
    this before jax's import; a level the user set stands, and errors
    still reach Python as exceptions.
    """
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
