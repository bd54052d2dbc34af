"""Errors that reach the user as one line and exit status 2.

Every error gaitjax raises for bad input derives from ``GaitjaxError``:
``UsageError`` (an argument or path), ``ConfigError`` (settings), ``RunError`` (a run
directory), ``CheckpointError`` and ``NoOffscreenGLError``.  The ones a caller may
take for a bad value are also ``ValueError``s.  Its message
speaks Python (``resume=True``), as the library is called from Python; a message that
would name an argument also carries the command line's words for it (``--resume
DIR``), which the commands print instead (``cli_line``).
"""

from __future__ import annotations

import shlex
from pathlib import Path


class GaitjaxError(Exception):
    """Bad input or a refused request: reported in one line, exit status 2, nothing lost.

    Args:
        message: the problem, in the words of the Python API.
        cli: the same problem in the words of the command line, where they differ.
    """

    def __init__(self, message: str, *, cli: str | None = None):
        super().__init__(message)
        self.cli = cli


class UsageError(GaitjaxError):
    """Bad input from the user: an argument or a path that cannot serve."""


class ConfigError(GaitjaxError, ValueError):
    """Settings that are unknown, of the wrong type or out of range, named by key."""


class RunError(GaitjaxError, ValueError):
    """A run directory that cannot be read: a file missing, damaged or contradicting
    another, or a model that changed since the run; the message names the file."""


class CheckpointError(GaitjaxError, RuntimeError):
    """A checkpoint that cannot be saved or restored."""


class NoOffscreenGLError(GaitjaxError, RuntimeError):
    """No OpenGL platform renders offscreen here."""


def cli_line(error: BaseException) -> str:
    """What a command prints for ``error``: its command-line wording where it has one."""
    return getattr(error, "cli", None) or str(error)


def shell_path(path: Path | str) -> str:
    """``path`` as a shell takes it in a hint to paste: quoted where it holds a space or
    other shell characters, and ``./``-led where it starts with a dash (an option)."""
    text = str(path)
    return shlex.quote(f"./{text}" if text.startswith("-") else text)
