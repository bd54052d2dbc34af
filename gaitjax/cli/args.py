"""What gaitjax's commands share: an argument parser whose errors are one line, and
the video options (``--video``, ``--size``, ``--fps``, ``--viewer``) of replay and demo.

Bad input gets one line on stderr naming the problem and exit status 2, never a
usage block or a traceback.  This module imports no MuJoCo: a command parses its
arguments and chooses its GL backend (``gaitjax.cli.display``) before MuJoCo is imported.
"""

from __future__ import annotations

import argparse
import atexit
import functools
import importlib
import importlib.metadata
import math
import os
import re
import signal
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from gaitjax.checks import read_number
from gaitjax.cli.display import has_display, opens_window
from gaitjax.errors import UsageError
from gaitjax.runs import rundir


class OneLineParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` that reports an error in one line, exit status 2.

    A description or epilog taken from docstrings loses its reStructuredText literal
    marks, which ``--help`` would otherwise print as they stand.  The options named in
    ``dashed_values`` take a value that may start with "-" (``--waypoints -5,5``), which
    argparse would take for an option.
    """

    def __init__(
        self,
        *args: Any,
        description: str | None = None,
        epilog: str | None = None,
        dashed_values: Sequence[str] = (),
        **kwargs: Any,
    ):
        plain = [None if text is None else text.replace("``", "") for text in (description, epilog)]
        super().__init__(*args, description=plain[0], epilog=plain[1], **kwargs)
        self.dashed_values = tuple(dashed_values)

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        args = list(sys.argv[1:] if args is None else args)
        joined: list[str] = []
        while args:
            item = args.pop(0)
            if item == "--":  # what follows is positional as it stands
                joined += [item, *args]
                break
            if item in self.dashed_values and args:
                item = f"{item}={args.pop(0)}"  # argparse reads "--x=-5" as a value
            joined.append(item)
        return super().parse_known_args(joined, namespace)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")

    def _print_message(self, message: str, file: Any = None) -> None:
        # argparse's own swallows an OSError: --help on a full disk would print
        # nothing, exit 0.  Here it reaches run_command, one line and exit status 2.
        if message:
            (file or sys.stderr).write(message)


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
    _stdout_to_null()
    return PIPE_CLOSED


def _stdout_to_null() -> None:
    """Points standard output at the null device: what is left in its buffer goes
    nowhere at exit, instead of failing again in Python's own flush, a traceback."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


#: JAX's variables that change what a run computes, or stop it, with the values that
#: leave it as gaitjax computes it (JAX's defaults, as it spells them).  No config.json
#: records them: a run made, resumed or replayed under another value would not be what
#: its config says (another random stream, other rounding), and a value JAX cannot read
#: ends its import in a traceback.  An empty set: the variable must not be set at all.
JAX_VARIABLES = {
    "JAX_ENABLE_X64": {"0", "false"},
    "JAX_DISABLE_JIT": {"0", "false"},
    "JAX_THREEFRY_PARTITIONABLE": {"1", "true"},
    "JAX_DEFAULT_PRNG_IMPL": {"threefry2x32"},
    "JAX_NUMPY_RANK_PROMOTION": {"allow"},
    "JAX_NUMPY_DTYPE_PROMOTION": {"standard"},
    "JAX_DEFAULT_MATMUL_PRECISION": set(),
    "JAX_TRANSFER_GUARD": {"allow"},
    "JAX_TRANSFER_GUARD_HOST_TO_DEVICE": {"allow"},
    "JAX_TRANSFER_GUARD_DEVICE_TO_DEVICE": {"allow"},
    "JAX_TRANSFER_GUARD_DEVICE_TO_HOST": {"allow"},
    "JAX_DEFAULT_DEVICE": set(),
    "JAX_CPU_COLLECTIVES_IMPLEMENTATION": {"none", "gloo", "mpi"},
    "JAX_RANDOM_SEED_OFFSET": {"0"},
    "JAX_LEGACY_PRNG_KEY": {"allow"},
    "JAX_NO_EXECUTION": {"0", "false"},
    "JAX_NO_TRACING": {"0", "false"},
    # A diverged simulation's NaN is a worst fitness, not an error to raise.
    "JAX_DEBUG_NANS": {"0", "false"},
    "JAX_DEBUG_INFS": {"0", "false"},
}


def jax_import_error(error: ValueError) -> str | None:
    """One line for a ``ValueError`` that JAX's import raised over an environment
    variable of its own (``JAX_LOG_COMPILES=maybe``), or None for another error."""
    said = " ".join(str(error).split())
    if "JAX" not in said and "jax_" not in said:
        return None
    return f"JAX cannot start with this environment: {said[:200]}; fix or unset the variable"


def jax_setting_error() -> str | None:
    """What is wrong with JAX's environment variables (``JAX_VARIABLES``), in one line,
    or None; read before JAX is imported, which would fail on a value it cannot read."""
    if "JAX_PLATFORM_NAME" in os.environ:
        return (
            "JAX_PLATFORM_NAME is JAX's old name for JAX_PLATFORMS; unset it "
            "(JAX_PLATFORMS=cpu chooses the CPU)"
        )
    for variable, allowed in JAX_VARIABLES.items():
        value = os.environ.get(variable)
        if value is not None and value not in allowed:  # as written: JAX strips nothing
            kept = f" ({', '.join(sorted(allowed))})" if allowed else ""
            return (
                f"{variable}={value[:60]!r} changes what gaitjax computes, or stops it, and "
                f"no run records it; unset it{kept and ' or give one of'}{kept}"
            )
    return None


#: Set to the ``XLA_FLAGS`` that ``unknown_xla_flag`` found good, for this process and
#: the processes it starts (a grid's runs), which then need not try them again.
XLA_FLAGS_CHECKED = "GAITJAX_XLA_FLAGS_CHECKED"


def unknown_xla_flag() -> str | None:
    """What is wrong with ``XLA_FLAGS``, in one line, or None where nothing is.

    XLA reads the variable when JAX first starts a backend, and ends the process on a
    flag it does not know (a fatal log line, exit 1), which no ``except`` catches.  So
    where the variable is set, a child process starts a backend with it first (a
    second or two), before the command does anything.
    """
    flags = os.environ.get("XLA_FLAGS", "").strip()
    if not flags or os.environ.get(XLA_FLAGS_CHECKED) == flags:
        return None
    probe = subprocess.run(
        [sys.executable, "-c", "import jax; jax.devices()"],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "TF_CPP_MIN_LOG_LEVEL": "0"},  # XLA's errors say why
    )
    unknown = re.search(r"Unknown flags? in XLA_FLAGS: *(.*)", probe.stderr)
    if probe.returncode != 0 and unknown:
        return (
            f"XLA_FLAGS holds {unknown.group(1).strip()!r}, which this XLA (jaxlib "
            f"{importlib.metadata.version('jaxlib')}) does not know and would end the "
            "process on; remove it"
        )
    if probe.returncode != 0:  # a flag's value XLA cannot read, or no flag at all
        # XLA's first error or fatal line says why (a usage listing follows it).
        said = [line for line in probe.stderr.splitlines() if re.match(r"[EF]\d{4} ", line)]
        said = [re.sub(r"^\S+ \S+ +\d+ \S+\] ", "", line) for line in said]
        why = " ".join(said[0].split())[:200] if said else f"exit status {probe.returncode}"
        return f"XLA_FLAGS={flags[:100]!r} ends XLA's start ({why}); fix or unset it"
    os.environ[XLA_FLAGS_CHECKED] = flags
    return None


def import_holding_interrupts(name: str) -> Any:
    """Imports module ``name`` with a Ctrl-C held until the import is done.

    Raised during the import (JAX: seconds) a KeyboardInterrupt can land in a callback
    of JAX's that swallows it, and the command would go on as if nothing had been
    pressed.  A process started with Ctrl-C ignored (``nohup``, ``&``) keeps ignoring it.

    Raises:
        KeyboardInterrupt: after the import, where Ctrl-C was pressed during it.
    """
    pressed: list[int] = []
    previous = signal.getsignal(signal.SIGINT)
    if previous is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, lambda signum, frame: pressed.append(signum))
    try:
        module = importlib.import_module(name)
    finally:
        signal.signal(signal.SIGINT, previous)
    if pressed:
        raise KeyboardInterrupt
    return module


def run_command(prog: str, command: Callable[[], int | None]) -> int:
    """Runs a command's ``main`` and flushes standard output before it ends.

    A write to a closed pipe ends quietly (``reader_gone``); one the system refuses
    (``gaitjax report runs > /dev/full``, a full disk) is one line on stderr and exit
    status 2.  The flush is here, not left to Python's exit, where its failure would
    be a traceback and the status 120; argparse's ``--help`` is flushed here too.

    Returns:
        The command's exit status (0 where it returned None).
    """
    # A closed stream (``>&-``, ``2>&-``) is None in Python: what would go there goes
    # nowhere, and the command still does its work.
    for name in ("stdout", "stderr"):
        if getattr(sys, name) is None:
            setattr(sys, name, open(os.devnull, "w"))  # noqa: SIM115 (for the process's life)
    ended: SystemExit | None = None
    if (wrong := unknown_xla_flag()) is not None:
        print(f"{prog}: error: {wrong}", file=sys.stderr)
        return 2
    try:
        try:
            status = command()
        except SystemExit as exit_info:  # argparse's --help and its one-line errors
            ended, status = exit_info, None
        except RuntimeError as error:
            # JAX_PLATFORMS naming a platform this machine lacks (gpu, tpu, a typo):
            # JAX raises this when the command first asks for a device.
            if "Unable to initialize backend" not in str(error):
                raise
            named = os.environ.get("JAX_PLATFORMS", "")
            print(
                f"{prog}: error: JAX cannot start the platform JAX_PLATFORMS={named!r} asks "
                f"for here ({str(error).splitlines()[0][:200]}); unset it or name cpu",
                file=sys.stderr,
            )
            return 2
        sys.stdout.flush()
    except BrokenPipeError:  # its reader went away: ``gaitjax report runs | head``
        return reader_gone()
    except OSError as error:
        _stdout_to_null()
        print(f"{prog}: error: {os_error_line(error)}", file=sys.stderr)
        return 2
    finally:
        _calm_exit()
    if ended is not None:
        raise ended
    return status or 0


@functools.cache  # once a process
def _calm_exit() -> None:
    """Ignores Ctrl-C once the process exits: pressed again while JAX's own exit
    handlers run (they run after this one, registered later), it would print their
    traceback.  The command's work is done, and saved, by then."""
    atexit.register(signal.signal, signal.SIGINT, signal.SIG_IGN)


def os_error_line(error: OSError) -> str:
    """What the system refused, in a few words with its path: for a one-line error."""
    where = f" ({error.filename})" if error.filename else ""
    return f"{error.strerror or error}{where}"


#: Every reader of a number argument (an argparse ``type=``): the one way numbers are
#: read, so that each option refuses "٣", "nan" and the like alike.  A test walks every
#: command's options and asserts that each number option uses one of these.
NUMBER_READERS: set[Callable[[str], Any]] = set()


def _number_reader(
    name: str, kind: type, what: str, accepts: Callable[[Any], bool]
) -> Callable[[str], Any]:
    """A ``type=`` for argparse: ``kind`` written in ASCII digits that ``accepts``, else
    the one-line error "'TEXT' is not WHAT"."""

    def read(text: str) -> Any:
        try:
            value = read_number(text, kind)  # refuses "٣", "1_0" and " 3"
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if not accepts(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
        return value

    read.__name__ = read.__qualname__ = name  # argparse names it in some messages
    NUMBER_READERS.add(read)
    return read


#: Whole numbers: any (a seed; ranges checked where used), from 0 (a rank), from 1 (a
#: count: --jobs, --repeats, --fps).
ascii_int = _number_reader("ascii_int", int, "a whole number", lambda v: True)
non_negative_int = _number_reader(
    "non_negative_int", int, "a whole number of at least 0", lambda v: v >= 0
)
positive_int = _number_reader("positive_int", int, "a whole number of at least 1", lambda v: v >= 1)
#: Finite numbers: any (ranges checked where used), from 0 (a tolerance), above 0 (a
#: size: milliseconds, seconds, a radius).
ascii_float = _number_reader("ascii_float", float, "a finite number", math.isfinite)
non_negative_float = _number_reader(
    "non_negative_float",
    float,
    "a finite number of at least 0",
    lambda v: math.isfinite(v) and v >= 0,
)
positive_float = _number_reader(
    "positive_float", float, "a finite number above 0", lambda v: math.isfinite(v) and v > 0
)


def given_path(text: str) -> Path:
    """A path argument: any path but the empty one, which ``Path`` would read as ``.``,
    the working folder (``--out ''`` is a slip, not a choice), nor one with a control
    character: a newline in it would split every line that names it (gaitjax makes no
    such path: ``--out`` refuses them too)."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path; give a folder or file name")
    # (A byte that is not UTF-8 arrives as a lone surrogate: no control character.)
    if not all(c.isprintable() or "\udc80" <= c <= "\udcff" for c in text):
        raise argparse.ArgumentTypeError(f"{text!r} holds a control character")
    return Path(text)


def output_file(text: str) -> Path:
    """A file argument to write at the end (``--markdown``): checked at the start, so
    that a long measurement is not lost to a missing folder."""
    path = given_path(text)
    if not text.isprintable():  # a byte that is not UTF-8, which ffmpeg cannot take
        raise argparse.ArgumentTypeError(f"{text!r} is not UTF-8 text; rename it")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: no folder {str(path.parent)!r} to write in")
    if path.exists() and not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder or a device, not a file to write")
    if (why := rundir.cannot_write_in(path.parent)) is not None:  # read-only, say
        raise argparse.ArgumentTypeError(f"{text!r}: cannot write in {str(path.parent)!r}: {why}")
    return path


#: Video formats by file suffix, which ``--video`` and ``gaitjax.sim.render`` accept.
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
    if not (sep and text.isascii() and width.isdigit() and height.isdigit()):  # not "٣٢٠"
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT, e.g. 640x480")
    size = (int(height), int(width))
    if any(v % 2 or not 16 <= v <= 4096 for v in size):
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be even, 16 to 4096")
    return size


NUMBER_READERS.add(frame_size)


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
        type=positive_int,
        default=25,
        help="video frames per second (default 25); it plays at the simulation's speed",
    )
    parser.add_argument(
        "--viewer",
        action="store_true",
        help="play the simulation in MuJoCo's viewer (needs a display)",
    )


def check_fps(parser: argparse.ArgumentParser, args: argparse.Namespace, control_hz: int) -> None:
    """Refuses a ``--fps`` above the control rate in one line, before any simulation:
    a video shows at most one frame per control step."""
    if args.video is not None and not 1 <= args.fps <= control_hz:
        parser.error(f"--fps must be 1 to {control_hz} (the control rate), got {args.fps}")


def check_viewer(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuses ``--viewer`` in one line, exit status 2, where no display exists or the
    one named cannot be reached: before any simulation."""
    if not args.viewer:
        return
    if not has_display():
        parser.error(
            "--viewer needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; "
            "use --video PATH to render offscreen"
        )
    if not opens_window():
        named = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        parser.error(
            f"--viewer cannot open a window on the display {named!r} (GLFW does not "
            "initialise there); use --video PATH to render offscreen"
        )


def render_video(
    path: Path,
    robot: Any,
    controls: Any,
    fitness: Any,
    trajectory: Any,
    size: tuple[int, int] = (480, 640),
    fps: int = 25,
) -> str:
    """Renders a simulation to the video ``path`` (``gaitjax.sim.render.save_video``).

    Args:
        path: ``.mp4`` or ``.gif``.
        robot: the ``gaitjax.robot.model.Robot`` simulated.
        controls: (steps, joints) joint targets.
        fitness: the ``gaitjax.robot.fitness.FitnessConfig`` (target, units, control rate).
        trajectory: (steps, 3) tracked positions of a simulation of ``controls``, metres.
        size: height and width of a frame, pixels.
        fps: frames per second asked for (a GIF's are capped: ``render.shown_fps``).

    Returns:
        The line that says what was written.

    Raises:
        UsageError: the video cannot be rendered (no OpenGL) or its frame rate is
            above the control rate.
        OSError: it could not be written (a full disk); nothing was replaced.
    """
    # Imported here: MuJoCo must be imported after the command chose its GL backend.
    import mujoco

    from gaitjax.sim import render

    try:
        count = render.save_video(
            path,
            robot.model,
            controls,
            robot.substeps,
            fitness,
            trajectory,
            size,
            fps,
            spec=robot.spec,
        )
    except ValueError as error:
        raise UsageError(str(error)) from None
    except (mujoco.FatalError, RuntimeError) as error:
        raise UsageError(
            f"cannot render offscreen ({error}); rendering without a display needs "
            "OSMesa (Debian's libosmesa6) or EGL, chosen by MUJOCO_GL=osmesa or egl"
        ) from None
    shown = render.shown_fps(path, fps)
    capped = f" (a GIF shows at most {shown}; {fps} asked)" if shown != fps else ""
    height, width = size
    return f"wrote {path}: {count} frames, {width}x{height} at {shown} fps{capped}"


def present(
    args: argparse.Namespace, robot: Any, controls: Any, fitness: Any, trajectory: Any
) -> None:
    """Writes ``--video`` and opens ``--viewer``, as the arguments ask.

    Args:
        args: parsed arguments of a parser with ``add_video_arguments``.
        robot: the ``gaitjax.robot.model.Robot`` simulated.
        controls: (steps, joints) joint targets.
        fitness: the ``gaitjax.robot.fitness.FitnessConfig`` (target, units, control rate).
        trajectory: (steps, 3) tracked positions of a simulation of ``controls``, metres.

    Raises:
        UsageError: the video cannot be rendered (``render_video``); the viewer
            cannot open.
        OSError: the video could not be written (a full disk).
    """
    if args.video is not None:
        line = render_video(args.video, robot, controls, fitness, trajectory, args.size, args.fps)
        print(line)
    if args.viewer:
        import mujoco

        from gaitjax.sim import render

        try:
            render.show(robot.model, controls, robot.substeps, fitness, trajectory, spec=robot.spec)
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
