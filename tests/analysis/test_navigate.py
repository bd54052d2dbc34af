"""The path follower (gaitjax.analysis.navigate): its decisions on a kinematic stand-in robot,
and the command's answers to bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitjax.analysis.navigate import (
    Primitive,
    bearing,
    choose,
    follow,
    follow_waypoints,
    main,
    parse_waypoints,
)
from gaitjax.errors import UsageError


class KinematicRobot:
    """A stand-in executor: each primitive moves the pose by a fixed amount per control
    row (forward and backward along the walking direction, turns about the spot)."""

    MOTION = {"forward": (0.2, 0.0), "backward": (-0.2, 0.0),
              "turn_left": (0.0, 0.05), "turn_right": (0.0, -0.05)}  # fmt: skip

    def __init__(self):
        self.pose = np.zeros(3)

    def play(self, name: str, controls: np.ndarray) -> np.ndarray:
        speed, turn = self.MOTION[name]
        poses = []
        for _ in controls:
            heading = self.pose[2] + math.pi / 2
            self.pose = self.pose + [speed * math.cos(heading), speed * math.sin(heading), turn]
            poses.append(self.pose.copy())
        return np.array(poses)


def primitives(names) -> dict[str, Primitive]:
    return {n: Primitive(startup=np.zeros((5, 12)), walk=np.zeros((20, 12))) for n in names}


def test_the_follower_walks_a_square_through_its_waypoints():
    square = np.array([[0, 20], [20, 20], [20, 0], [0, 0]], float)
    walk, errors = follow(
        KinematicRobot(),
        primitives(KinematicRobot.MOTION),
        square,
        segment_steps=10,
        max_steps=5000,
        radius=2.0,
        turn_within=20.0,
    )
    assert errors.max() <= 2.0
    assert {"forward", "turn_right"} <= set(walk.choices)
    # Controls played: the start-up, then one segment per choice.
    assert sum(len(c) for c in walk.controls) == 5 + 10 * len(walk.choices)


def test_a_waypoint_at_the_start_is_not_met_by_the_start():
    there_and_back = np.array([[0, 10], [0, 0]], float)
    _, errors = follow(KinematicRobot(), primitives(["forward", "turn_left"]), there_and_back,
                       segment_steps=10, max_steps=80, radius=1.0, turn_within=20.0)  # fmt: skip
    # It never turns round in time: the start is where it went from, not an arrival.
    assert errors[0] <= 1.0 and errors[1] > 1.0


def test_without_turns_the_follower_stops_at_its_time_limit():
    walk, errors = follow(
        KinematicRobot(),
        primitives(["forward"]),
        np.array([[20.0, 0.0]]),
        segment_steps=10,
        max_steps=200,
        radius=1.0,
        turn_within=20.0,
    )
    assert len(walk.choices) == 20 and errors[0] > 10


def test_bearings_and_choices():
    at_rest = np.zeros(3)
    assert bearing(at_rest, np.array([0.0, 10.0])) == pytest.approx(0)
    assert bearing(at_rest, np.array([-10.0, 0.0])) == pytest.approx(90)
    assert bearing(at_rest, np.array([10.0, 0.0])) == pytest.approx(-90)
    every = set(KinematicRobot.MOTION)
    assert choose(at_rest, np.array([1.0, 10.0]), every, 30) == "forward"
    assert choose(at_rest, np.array([-10.0, 1.0]), every, 30) == "turn_left"
    assert choose(at_rest, np.array([0.5, -10.0]), every, 30) == "backward"
    assert choose(at_rest, np.array([0.5, -10.0]), every - {"backward"}, 30) == "turn_right"


@pytest.mark.parametrize("text", ["", "1", "1,2;3", "a,b", "1,nan", ";;", "1e308,0", "0,-5000"])
def test_bad_waypoints_are_refused(text):
    with pytest.raises(UsageError, match="^waypoints") as refused:  # the library's words
        parse_waypoints(text)
    assert refused.value.cli.startswith("--waypoints")  # and the command's


@pytest.mark.parametrize(
    "call, needle",
    [
        (dict(waypoints=[(0, 5, 1)]), "waypoints must be one or more (x, y) pairs"),
        (dict(waypoints=[(True, 5)]), "waypoints must be one or more (x, y) pairs"),
        (dict(waypoints=5), "waypoints must be one or more (x, y) pairs"),
        (dict(waypoints=[(0, 5)], seconds="2"), "seconds must be a number, got '2'"),
        (dict(waypoints=[(0, 5)], turn_within=None), "turn_within must be a number"),
    ],
)
def test_the_library_refuses_bad_arguments_in_its_own_words(tmp_path, call, needle):
    with pytest.raises(UsageError) as refused:
        follow_waypoints(tmp_path / "no-run", **call)
    assert needle in str(refused.value) and "--" not in str(refused.value)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--waypoints", "0,10", "--segment", "0"], "--segment"),
        (["--waypoints", "0,10", "--seconds", "nan"], "--seconds"),
        (["--waypoints", "0,10", "--turn-within", "200"], "--turn-within"),
        (["--waypoints", "x"], "--waypoints"),
        (["--waypoints", "\u0663,\u0664"], "--waypoints"),  # Arabic-Indic digits
        # Sizes no walk needs, which would allocate terabytes or never end.
        (["--waypoints", "0,10", "--segment", "1e300"], "--segment at most --seconds"),
        (["--waypoints", "0,10", "--seconds", "1e308"], "--seconds must be at most 3600"),
    ],
)
def test_bad_arguments_are_one_line_and_status_2(tmp_path, args, message, capsys):
    try:
        code = main([str(tmp_path / "no-run"), *args])
    except SystemExit as refused:  # the parser's (a number that does not read)
        code = refused.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_a_bad_out_or_video_is_refused_before_the_walk(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{}")
    (run / "history.csv").write_text("")
    (tmp_path / "a_file").write_text("x")
    for args, message in [
        (["--out", str(run)], "lies in the run directory"),
        (["--out", str(run / "sub")], "lies in the run directory"),
        (["--out", str(tmp_path / "a_file")], "is not a folder"),
    ]:
        assert main([str(run), "--waypoints", "0,10", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    with pytest.raises(SystemExit) as refused:  # argparse: before anything runs
        main([str(run), "--waypoints", "0,10", "--video", str(tmp_path / "x.avi")])
    assert refused.value.code == 2
    assert not (tmp_path / "run-navigate").exists()


def test_a_missing_run_is_one_line_and_status_2(tmp_path, capsys):
    assert main([str(tmp_path / "no-run"), "--waypoints", "0,10"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no such run directory" in err and len(err.splitlines()) == 1


def test_a_simulation_that_blows_up_is_said_to_have_diverged(tmp_path):
    # Stiff servos without damping or a torque limit: MuJoCo's guard resets the blown-up
    # state, so every pose stays finite; the guard's count tells.
    from gaitjax.analysis.navigate import MujocoExecutor
    from gaitjax.errors import UsageError
    from gaitjax.robot.model import DEFAULT_MODEL, load_robot, model_path

    text = model_path(DEFAULT_MODEL).read_text()
    for old, new in [('forcerange="-6 6"', 'forcerange="-1e9 1e9"'), ('kp="29.3"', 'kp="2e5"'),
                     ('damping="0.909" armature="0.012"', 'damping="0" armature="0"')]:  # fmt: skip
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "unstable.xml").write_text(text)
    executor = MujocoExecutor(load_robot(tmp_path / "unstable.xml"), 0.1)
    controls = np.sin(np.arange(250)[:, None] * 0.05 + np.arange(12)) * 1.5
    with pytest.raises(UsageError, match="diverged while playing forward"):
        executor.play("forward", controls)
