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
    "your_own_robot.py": "myrobot: 2 GP trees (one per joint of a leg), 4 direction bits",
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


def test_the_example_robot_is_the_guides_spec():
    """``examples/myrobot/myrobot.toml`` is the spec "Add your robot" shows, so the
    guide's commands run on it as written."""
    guide = (ROOT / "docs" / "guides" / "robots.md").read_text()
    shown = guide.split("```toml\n", 1)[1].split("```", 1)[0]
    assert (ROOT / "examples" / "myrobot" / "myrobot.toml").read_text() == shown
