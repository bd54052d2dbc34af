"""Whether this machine has a display, and which OpenGL MuJoCo renders with without one.

MuJoCo picks its GL backend from the environment variable ``MUJOCO_GL`` once, when
``mujoco`` is first imported.  This module imports nothing of MuJoCo, so a command can
ask it before that first import.
"""

from __future__ import annotations

import ctypes.util
import os
import platform
import subprocess
import sys

from gaitjax.errors import NoOffscreenGLError

#: MuJoCo's offscreen platforms, in the order they are tried where MUJOCO_GL names
#: none that works: EGL (a GPU's driver, or Mesa's), then OSMesa (Mesa in software).
OFFSCREEN = ("egl", "osmesa")

#: What a machine that renders with neither needs.
NO_GL = (
    "cannot render offscreen: neither EGL nor OSMesa works here; install Debian's libegl1 "
    "(EGL, with a GPU driver or Mesa) or libosmesa6 (OSMesa), or name a working platform "
    "with MUJOCO_GL"
)

#: Renders one small frame of an empty model: whether a platform renders here.
_PROBE = (
    "import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); "
    "r = mujoco.Renderer(m, 16, 16); r.update_scene(mujoco.MjData(m)); r.render(); r.close()"
)


def has_display() -> bool:
    """Whether an X or Wayland display is named in the environment (a window can open)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def choose_gl(render: bool = False) -> str | None:
    """Selects MuJoCo's GL platform; must run before ``mujoco`` is first imported.

    Args:
        render: the command will render offscreen (a video, the report's Figure 3).
            Then the platform ``MUJOCO_GL`` names, EGL and OSMesa are tried in that
            order, each by making a small context in a child process, and the first
            that works is set; on a display with ``MUJOCO_GL`` unset MuJoCo's default
            is kept.  Without rendering, OSMesa is set where there is no display and it
            is installed (a ``MUJOCO_GL`` already set is left alone).

    Returns:
        The platform set for rendering, or None where none was needed.

    Raises:
        NoOffscreenGLError: ``render`` and no platform works.
    """
    named = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not render:
        if not named and not has_display() and ctypes.util.find_library("OSMesa"):
            os.environ["MUJOCO_GL"] = "osmesa"
        return None
    # On a display MuJoCo's default (GLFW) comes first; a display that cannot be
    # reached (DISPLAY=:99) falls back to the offscreen platforms like a broken MUJOCO_GL.
    if not named and has_display() and renders("glfw"):
        return None
    for candidate in dict.fromkeys([named, *OFFSCREEN]):
        if candidate and candidate in gl_values() and renders(candidate):
            os.environ["MUJOCO_GL"] = candidate
            return candidate
    raise NoOffscreenGLError(NO_GL)


def choose_gl_for(prog: str, render: bool, hint: str = "") -> bool:
    """``choose_gl(render)`` for a command: prints the platform it renders with; where
    none works, prints one error line on stderr (ending in ``hint``, if any) and
    returns False (exit status 2)."""
    note = choose_gl_quietly(prog, render, hint)
    if note is None:
        return False
    if note:
        print(note, flush=True)
    return True


def choose_gl_quietly(prog: str, render: bool, hint: str = "") -> str | None:
    """``choose_gl_for`` that returns the line naming the platform ("" where nothing
    renders) instead of printing it, for a command that checks more arguments once
    MuJoCo may be imported (a ``--fps`` against the run's control rate): a refusal
    there is then the command's only line.  None where no platform renders (the error
    line printed)."""
    named = os.environ.get("MUJOCO_GL", "").strip()
    try:
        gl = choose_gl(render=render)
    except NoOffscreenGLError as error:
        print(f"{prog}: error: {error}{'; ' + hint if hint else ''}", file=sys.stderr)
        return None
    if not gl:
        return ""
    # Where the platform asked for (MUJOCO_GL's, or the display's) does not render.
    asked = f"MUJOCO_GL={named}" if named else "the display" if has_display() else ""
    instead = f"{asked} does not render here; " if asked and gl != named.lower() else ""
    return f"{instead}rendering offscreen with MUJOCO_GL={gl}"


#: Initialises GLFW, as MuJoCo's viewer does before it opens its window.
_WINDOW_PROBE = "import glfw, sys; sys.exit(0 if glfw.init() else 1)"


def opens_window() -> bool:
    """Whether GLFW initialises on the display named (in a child process: its failure
    in MuJoCo's viewer thread ends this process with status 1 and no word of why)."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", _WINDOW_PROBE], capture_output=True, timeout=120
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def renders(gl: str) -> bool:
    """Whether MuJoCo makes an OpenGL context with ``MUJOCO_GL=gl`` (in a child process:
    a platform cannot be changed once MuJoCo has loaded one)."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env={**os.environ, "MUJOCO_GL": gl},
            capture_output=True,
            timeout=120,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def gl_values() -> tuple[str, ...]:
    """The values of ``MUJOCO_GL`` MuJoCo accepts on this system ("" for unset).

    MuJoCo raises at its import for any other value, before a command could say so in
    one line; these are the values its ``gl_context`` module accepts.
    """
    values = ("", "disable", "disabled", "off", "false", "0")
    values += ("enable", "enabled", "on", "true", "1", "glfw")
    system = platform.system()
    if system == "Linux":
        values += ("glx", "egl", "osmesa")
    elif system == "Windows":
        values += ("wgl",)
    elif system == "Darwin":
        values += ("cgl",)
    return values


def gl_setting_error() -> str | None:
    """Why ``MUJOCO_GL`` would make importing MuJoCo fail; None where it would not."""
    gl = os.environ.get("MUJOCO_GL", "")
    if gl.lower().strip() in gl_values():
        return None
    return f"MUJOCO_GL={gl!r} is not one of {', '.join(v for v in gl_values() if v)}"
