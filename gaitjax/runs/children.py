"""Child processes that a command starts and stops together: the grid's runs
(``gaitjax.runs.grid``), and the reruns of ``experiments/reproduce.py``.

The parent owns its children's signals.  Each child lives in a session of its own, so
a terminal's Ctrl-C reaches it once, through the parent, and never twice (a second
SIGINT would cut short the checkpoint that the first one asked for).  A signal to the
parent (``kill``, ``timeout``, a closed terminal) is passed on to every child under
way, as SIGINT for a SIGINT and SIGTERM otherwise, and no child starts after it: each
run checkpoints its last step and exits.  Without this, a SIGTERM to the parent alone
ended it at once and left its children going, orphaned.  A parent killed outright
(SIGKILL, which it cannot pass on) stops its children too: each child started with
``PARENT_VARIABLE`` set asks Linux for a signal when its parent dies
(``stop_with_parent``), and checkpoints as for a SIGTERM.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence

#: The signals a parent passes on to its children.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

#: Set by a parent in its children's environment: its process id.
PARENT_VARIABLE = "GAITJAX_PARENT_PID"


def child_environment() -> dict[str, str]:
    """The environment for a child that must stop when this process dies."""
    return {**os.environ, PARENT_VARIABLE: str(os.getpid())}


#: The signal Linux sends a child when its parent dies (``stop_with_parent``).  Not
#: SIGTERM: it comes once for each of the parent's threads as they die (the child is
#: handed from thread to thread), and a second SIGTERM means "stop at once".
PARENT_GONE = signal.SIGUSR1


def stop_with_parent() -> None:
    """Where ``PARENT_VARIABLE`` names this process's parent, asks Linux to send it
    ``PARENT_GONE`` when that parent dies (the caller handles it as one request to
    stop, however often it comes); where the parent is already gone (it died before
    the request), sends it now.  Elsewhere (no variable, another OS) nothing."""
    parent = os.environ.pop(PARENT_VARIABLE, "")  # not passed on to grandchildren
    if not parent.isdigit() or not sys.platform.startswith("linux"):
        return
    import ctypes

    PR_SET_PDEATHSIG = 1  # <sys/prctl.h>
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, PARENT_GONE)
    if os.getppid() != int(parent):  # orphaned before the request: re-parented already
        os.kill(os.getpid(), PARENT_GONE)


class Interrupted(Exception):  # noqa: N818 (a signal, not an error)
    """A parent stopped on a signal, its children asked to stop (each checkpointed).

    Attributes:
        signum: the signal; a command exits with status 128 + signum.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class Children:
    """The children under way, and the signal that asked them to stop.

    ``run`` may be called from many threads at once; ``stop`` is the signal handler
    (``signal.signal(s, children.stop)`` for each of ``STOP_SIGNALS``).

    Attributes:
        signum: the signal that stopped them, or None while none came.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._running: set[subprocess.Popen] = set()
        self.signum: int | None = None

    def run(self, cmd: Sequence[str], **popen) -> subprocess.CompletedProcess | None:
        """Runs ``cmd`` to its end, in a session of its own.

        Args:
            cmd: the command.
            **popen: ``subprocess.Popen``'s other arguments (``cwd``, ``stdout``, ...).

        Returns:
            Its ``CompletedProcess`` (output where ``stdout``/``stderr`` were pipes), or
            None where a stop came before it started.
        """
        with self._lock:
            if self.signum is not None:
                return None
            proc = subprocess.Popen(cmd, start_new_session=True, **popen)
            self._running.add(proc)
        try:
            out, err = proc.communicate()
        finally:
            with self._lock:
                self._running.discard(proc)
        return subprocess.CompletedProcess(cmd, proc.returncode, out, err)

    def stop(self, signum: int, frame=None) -> None:
        """The signal handler: pass the stop on to every child under way."""
        with self._lock:
            self.signum = signum
            for proc in self._running:
                proc.send_signal(signal.SIGINT if signum == signal.SIGINT else signal.SIGTERM)
