"""Whether this machine has a display, and which OpenGL MuJoCo renders with without one.

MuJoCo picks its GL backend from the environment variable ``MUJOCO_GL`` once, when
``mujoco`` is first imported.  This module imports nothing of MuJoCo, so a command can
ask it before that first import.
"""

from __future__ import annotations

import ctypes.util
import os
import platform


def has_display() -> bool:
    """Whether an X or Wayland display is named in the environment (a window can open)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def choose_gl() -> None:
    """Selects OSMesa as MuJoCo's GL backend where there is no display and it is installed.

    Must run before ``mujoco`` is first imported.  A ``MUJOCO_GL`` already set is left
    alone, and so is a machine without OSMesa: asking for it there makes importing
    mujoco fail, even for commands that render nothing.
    """
    if "MUJOCO_GL" not in os.environ and not has_display() and ctypes.util.find_library("OSMesa"):
        os.environ["MUJOCO_GL"] = "osmesa"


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
