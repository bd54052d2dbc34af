"""Every script in examples/ runs as its docstring says, from a fresh folder, and says
what it measured."""

import os
import subprocess
import sys

import pytest

from tests.shared import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("*.py"))

#: What each example's output must show: the measurement it exists for.
SAYS = {
    "custom_fitness_term.py": "+ extra terms ",
    "evolve_and_replay.py": "replayed: fitness ",
    "primitives_and_navigation.py": "closest approach to each waypoint",
    "score_a_gait.py": "pronk (all legs in step): fitness ",
}


def test_every_example_is_tested():
    assert [p.name for p in EXAMPLES] == sorted(SAYS)


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_the_example_runs(script, tmp_path):
    done = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert SAYS[script.name] in done.stdout, done.stdout
    assert "Traceback" not in done.stderr
