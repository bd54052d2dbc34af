"""Children (gaitjax.runs.children): a stop reaches each child under way once, in its
own session, and no child starts after it."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

from gaitjax.runs.children import Children
from tests.shared import ROOT


def test_the_grid_passes_a_stop_on_to_its_runs_and_starts_no_other(tmp_path):
    """``kill GRID`` (SIGTERM to the grid alone) reaches each run under way, once, as
    SIGTERM; a run not yet started is not started.  Runs live in sessions of their own,
    so a terminal's Ctrl-C reaches them only through the grid, once."""
    children = Children()
    marker = tmp_path / "got"
    child = (
        "import os, signal, sys, time\n"
        f"signal.signal(signal.SIGTERM, lambda s, f: (open({str(marker)!r}, 'w').write("
        "str(os.getsid(0) == os.getpid())), sys.exit(143)))\n"
        f"open({str(tmp_path / 'up')!r}, 'w').close()\n"
        "time.sleep(60)\n"
    )
    codes = []
    worker = threading.Thread(
        target=lambda: codes.append(children.run([sys.executable, "-c", child]).returncode)
    )
    worker.start()
    deadline = time.monotonic() + 60
    while not (tmp_path / "up").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    children.stop(signal.SIGTERM)
    worker.join(timeout=60)
    assert codes == [143] and marker.read_text() == "True"  # stopped, in its own session
    assert children.run([sys.executable, "-c", "pass"]) is None  # none starts after a stop


def test_a_child_is_stopped_when_its_parent_is_killed_outright(tmp_path):
    """``kill -9 GRID`` cannot be passed on; the runs, started with ``child_environment``,
    get ``PARENT_GONE`` from Linux (a run stops on it as on SIGTERM, checkpointing)."""
    marker, up = tmp_path / "got", tmp_path / "up"
    child = (
        "import signal, sys, time\n"
        "from gaitjax.runs.children import stop_with_parent\n"
        "from gaitjax.runs.children import PARENT_GONE\n"
        f"signal.signal(PARENT_GONE, lambda s, f: (open({str(marker)!r}, 'a').write('GONE'),"
        " sys.exit(143)))\n"
        "stop_with_parent()\n"
        f"open({str(up)!r}, 'w').close()\n"
        "time.sleep(60)\n"
    )
    parent = (
        "import sys\n"
        "from gaitjax.runs.children import Children, child_environment\n"
        f"Children().run([sys.executable, '-c', {child!r}], env=child_environment())\n"
    )
    grid = subprocess.Popen([sys.executable, "-c", parent], cwd=ROOT)
    deadline = time.monotonic() + 60
    while not up.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert up.exists()
    grid.kill()
    grid.wait(timeout=60)
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert marker.read_text() == "GONE"
