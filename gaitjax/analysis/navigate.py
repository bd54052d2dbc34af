"""``gaitjax navigate RUN --waypoints "0,20;20,20;20,0;0,0"``: a path follower that
strings motion primitives together (Černý & Kubalík, section 6: primitives used "to
navigate a robot along some desired path").

The primitives are the best gaits of a co-evolution run (``forward``: the run's own,
which walks toward its target) and of its primitive runs (``gaitjax primitives``:
``turn_left``, ``turn_right``, ``backward``, ...), each an open-loop function of
time.  The follower is closed loop at the primitive level and open loop inside one:
the robot stands up with the forward gait's start-up, then every ``--segment``
seconds it reads its pose and picks the next primitive, whose walking controls it
plays for one segment:

- within ``--radius`` of the current waypoint, the next waypoint becomes current;
- the bearing of the waypoint against the robot's walking direction (the forward
  gait walks along the torso's +y at yaw 0) decides: within ``--turn-within`` degrees
  walk forward, beyond ``135`` degrees walk backward where a ``backward`` primitive
  exists, else turn toward it (``turn_left`` or ``turn_right``).

It stops when the last waypoint is reached or after ``--seconds``.  Each waypoint's
error is the path's closest approach to it while it was the waypoint walked to, in
block edges (one never walked to: the distance from the end of the path).  Writes
``navigate.json`` (the waypoints, the follower's settings and the code's commit, so
that it replays, with the paths of the run and its primitives relative to its
folder; the primitives chosen, their poses, each waypoint's error, the mean and the
worst) and ``path.png`` to ``--out``, and with ``--video`` a film of the whole
walk through the replay renderer: the decisions make one sequence of joint targets,
which replays from rest to the same path.
"""

from __future__ import annotations

import argparse
import io
import math
import numbers
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from gaitjax.checks import read_number
from gaitjax.cli.args import (
    OneLineParser,
    ascii_float,
    given_path,
    os_error_line,
    render_video,
    run_command,
    video_path,
)
from gaitjax.cli.display import choose_gl_for
from gaitjax.errors import GaitjaxError, UsageError, cli_line, shell_path
from gaitjax.runs.reader import RunDir
from gaitjax.runs.rundir import (
    GENOME_FILE,
    cannot_write_in,
    enclosing_run,
    is_run_directory,
    write_atomic,
    write_json,
)

PROG = "python -m gaitjax.analysis.navigate"
#: Beyond this bearing (degrees) the follower backs up, where it can.
BACKWARD_BEYOND = 135.0
#: The longest walk, seconds: an hour of joint targets is 450,000 control steps (22 MB).
MAX_SECONDS = 3600.0
#: The farthest waypoint, block edges from the start: 100 times the paper's target.
MAX_DISTANCE = 4000.0
#: The most waypoints: each costs a decision per segment (about 15 ms measured), and a
#: path of more is no navigation task (20,000 ran past two minutes).
MAX_WAYPOINTS = 1000


class Executor(Protocol):
    """Plays joint targets on one robot and says where it went.

    ``play(name, controls)`` runs the control rows of primitive ``name`` from the
    robot's present state and returns its pose after each row: (rows, 3) of x and y
    in block edges and yaw in radians.
    """

    def play(self, name: str, controls: np.ndarray) -> np.ndarray: ...


class MujocoExecutor:
    """The robot in native MuJoCo, stepped as every backend steps it (each control row
    held for ``substeps`` physics steps), from rest."""

    def __init__(self, robot, block_edge: float):
        import mujoco

        self._mujoco = mujoco
        self.robot = robot
        self.block_edge = block_edge
        self.data = mujoco.MjData(robot.model)
        mujoco.mj_resetData(robot.model, self.data)
        self._site = mujoco.mj_name2id(
            robot.model, mujoco.mjtObj.mjOBJ_SITE, robot.spec.tracked_site
        )

    def pose(self) -> np.ndarray:
        xy = self.data.site_xpos[self._site, :2] / self.block_edge
        rotation = self.data.site_xmat[self._site].reshape(3, 3)
        return np.array([xy[0], xy[1], math.atan2(rotation[1, 0], rotation[0, 0])])

    def play(self, name: str, controls: np.ndarray) -> np.ndarray:
        # MuJoCo's instability guard resets the state and counts it: finite poses alone
        # would pass a blown-up simulation off as a walk that went nowhere.
        guard = self.data.warning[self._mujoco.mjtWarning.mjWARN_BADQACC]
        resets = int(guard.number)
        poses = np.empty((len(controls), 3))
        from gaitjax.sim.native import hold, quiet_warnings  # MuJoCo: after the GL choice

        # Said once below, not printed by MuJoCo (nor logged to MUJOCO_LOG.TXT here).
        with quiet_warnings():
            for i, row in enumerate(controls):
                hold(self.robot.model, self.data, row, self.robot.substeps)
                poses[i] = self.pose()
        if not np.all(np.isfinite(poses)) or int(guard.number) != resets:
            raise UsageError(f"the simulation diverged while playing {name}")
        return poses


@dataclass
class Primitive:
    """A primitive's joint targets: its start-up and its walk, (steps, joints) each."""

    startup: np.ndarray
    walk: np.ndarray


@dataclass
class Walk:
    """A navigation: the primitives chosen, the poses, the joint targets played."""

    choices: list[str] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)
    controls: list[np.ndarray] = field(default_factory=list)


def bearing(pose: np.ndarray, point: np.ndarray) -> float:
    """Degrees from the robot's walking direction (the torso's +y) to ``point``,
    counter-clockwise positive, in (-180, 180]."""
    heading = pose[2] + math.pi / 2
    wanted = math.atan2(point[1] - pose[1], point[0] - pose[0])
    return math.degrees(math.remainder(wanted - heading, 2 * math.pi))


def choose(pose, point, available: set[str], turn_within: float) -> str:
    """The primitive that brings ``point`` closer (the module docstring's rule)."""
    error = bearing(pose, point)
    if abs(error) <= turn_within:
        return "forward"
    if abs(error) > BACKWARD_BEYOND and "backward" in available:
        return "backward"
    side = "turn_left" if error > 0 else "turn_right"
    if side in available:
        return side
    other = "turn_right" if side == "turn_left" else "turn_left"
    return other if other in available else "forward"


def follow(
    executor: Executor,
    primitives: dict[str, Primitive],
    waypoints: np.ndarray,
    segment_steps: int,
    max_steps: int,
    radius: float,
    turn_within: float,
) -> tuple[Walk, np.ndarray]:
    """Follows ``waypoints`` ((n, 2) block edges); returns the walk and each waypoint's
    closest approach (n,)."""
    walk = Walk()
    start = primitives["forward"].startup
    walk.controls.append(start)
    walk.poses.append(executor.play("forward", start))
    current, steps = 0, 0
    # Where in the path each waypoint became the one walked to (the first at the start).
    since = [0]
    played = len(walk.poses[-1])
    while current < len(waypoints) and steps < max_steps:
        pose = walk.poses[-1][-1]
        if np.hypot(*(waypoints[current] - pose[:2])) <= radius:
            current += 1
            since.append(played - 1)
            continue
        name = choose(pose, waypoints[current], set(primitives), turn_within)
        walk_rows = primitives[name].walk
        controls = np.resize(walk_rows, (segment_steps, walk_rows.shape[1]))  # cyclic
        walk.choices.append(name)
        walk.controls.append(controls)
        walk.poses.append(executor.play(name, controls))
        played += segment_steps
        steps += segment_steps
    path = np.concatenate(walk.poses)[:, :2]
    # A waypoint's error: the closest approach of the path while it was the one walked
    # to (so a waypoint at the start is not met by the start); one never walked to
    # measures from the end of the path.
    since += [len(path) - 1] * (len(waypoints) + 1 - len(since))
    errors = np.array(
        [
            np.hypot(*(path[since[i] : since[i + 1] + 1] - w).T).min()
            for i, w in enumerate(waypoints)
        ]
    )
    return walk, errors


def parse_waypoints(text: str) -> np.ndarray:
    """``"0,20;20,20"`` as [[0, 20], [20, 20]] (block edges).

    Raises:
        UsageError: not pairs of finite numbers separated by ``;``.
    """
    try:
        points = [
            tuple(read_number(v.strip(), float) for v in p.split(","))
            for p in text.split(";")
            if p.strip()
        ]
    except ValueError:
        points = []
    if not points or any(len(p) != 2 for p in points):
        raise UsageError(
            f"waypoints must be x,y pairs separated by ';', got {text!r}",
            cli=f"--waypoints must be x,y pairs separated by ';', got {text!r}",
        )
    return checked_waypoints(points)


def checked_waypoints(points) -> np.ndarray:
    """Waypoints as an (n, 2) array of block edges.

    Raises:
        UsageError: none, not finite, or beyond ``MAX_DISTANCE`` from the start.
    """

    def refuse(why: str) -> UsageError:  # the library's words, and the command's
        return UsageError(f"waypoints {why}", cli=f"--waypoints {why}")

    if isinstance(points, np.ndarray):
        points = points.tolist()
    try:
        pairs = [tuple(p) for p in points]
    except TypeError:  # no sequence of sequences
        raise refuse("must be one or more (x, y) pairs of finite numbers") from None
    if any(
        len(p) != 2 or not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in p)
        for p in pairs
    ):
        raise refuse("must be one or more (x, y) pairs of finite numbers")
    points = np.asarray(pairs, float).reshape(-1, 2)
    if not len(points) or not np.all(np.isfinite(points)):
        raise refuse("must be one or more (x, y) pairs of finite numbers")
    if np.abs(points).max() > MAX_DISTANCE:
        raise refuse(f"must lie within {MAX_DISTANCE:g} block edges of the start")
    if len(points) > MAX_WAYPOINTS:
        raise refuse(f"are {len(points):,}; give at most {MAX_WAYPOINTS:,}")
    return points


def load_primitives(run: Path, folder: Path) -> tuple[dict[str, Primitive], object]:
    """``forward`` from the run, and every finished primitive run in ``folder``."""
    from gaitjax.analysis.motion_primitives import best_legs, source_config

    _, config = source_config(run)
    startup = config.fitness.startup_steps
    leg = best_legs(run, config, 1)[0]
    found = {"forward": run}  # the run's own gait: a folder named forward does not count
    if folder.is_dir():
        for sub in sorted(folder.iterdir()):
            if sub.name == "forward" or not is_run_directory(sub):
                continue
            if not os.path.lexists(sub / "result.json"):  # never dropped without a word
                raise UsageError(
                    f"{sub}: the primitive {sub.name} is unfinished (no result.json); finish "
                    f"it with: gaitjax primitives {shell_path(run)} --tasks {sub.name}, or "
                    f"move it out of {folder}"
                )
            found[sub.name] = sub
    primitives = {}
    for name, where in found.items():
        needs = ("result.json", "best_controls.npy", GENOME_FILE)
        opened = RunDir(where, needs=needs)
        opened.model_file  # noqa: B018 (refused where its model or robot spec changed)
        controls, other = opened.controls, opened.config
        if name != "forward" and other.fitness.task != name:
            raise UsageError(f"{where}: a run of task {other.fitness.task}, not {name}")
        if name != "forward":
            frozen = other.primitive.leg_descriptions() if other.primitive.legs else []
            # Another run's primitives walk with other legs, and maybe on another robot.
            if not frozen or frozen[0] != leg:
                raise UsageError(
                    f"{where}: its frozen legs are not {run}'s best leg; make this run's "
                    f"primitives with: gaitjax primitives {run}"
                )
            robot = (other.fitness.control_hz, other.simulation.model_file, other.simulation.robot)
            if robot != (
                config.fitness.control_hz,
                config.simulation.model_file,
                config.simulation.robot,
            ):
                raise UsageError(f"{where}: another control rate, robot or model than {run}'s")
        if len(controls) <= startup:
            raise UsageError(
                f"{where}/best_controls.npy: {len(controls)} steps, none after the "
                f"{startup} of the start-up"
            )
        primitives[name] = Primitive(controls[:startup], controls[startup:])
    return primitives, config


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    # "--waypoints -5,5" is a value, not an option: read as "--waypoints=-5,5".
    parser = OneLineParser(
        prog=prog, description=__doc__.split("\n\n")[0], dashed_values=("--waypoints",)
    )
    parser.add_argument(
        "run", type=given_path, help="a finished co-evolution run (its gait: forward)"
    )
    parser.add_argument(
        "--waypoints",
        required=True,
        metavar="X,Y;X,Y;...",
        help='waypoints in block edges from the start, e.g. "0,20;-5,5" (quote the ;)',
    )
    parser.add_argument("--primitives", type=given_path, help="primitive runs (RUN-primitives)")
    parser.add_argument(
        "--segment",
        type=ascii_float,
        default=2.0,
        help="seconds per decision, rounded to whole control steps (2)",
    )
    parser.add_argument("--seconds", type=ascii_float, default=120.0, help="time limit (120)")
    parser.add_argument("--radius", type=ascii_float, default=3.0, help="reached within (3)")
    parser.add_argument("--turn-within", type=ascii_float, default=30.0,
                        help="walk forward within this bearing, degrees (30)")  # fmt: skip
    parser.add_argument("--out", type=given_path, help="folder of the results (RUN-navigate)")
    parser.add_argument("--video", type=video_path, help="also film the walk (.mp4 or .gif)")
    return parser


@dataclass
class Navigation:
    """A followed path (``follow_waypoints``).

    Attributes:
        record: what ``navigate.json`` holds: the waypoints, the primitives, the choices
            and poses, each waypoint's error and their mean and worst (block edges).
        walk: the primitives chosen, the poses after every control step and the joint
            targets played.
        robot: the robot simulated.
        fitness: its run's fitness settings (units, control rate).
    """

    record: dict
    walk: Walk
    robot: object
    fitness: object


def follow_waypoints(
    run: str | Path,
    waypoints,
    primitives: str | Path | None = None,
    *,
    segment: float = 2.0,
    seconds: float = 120.0,
    radius: float = 3.0,
    turn_within: float = 30.0,
) -> Navigation:
    """Follows ``waypoints`` ((n, 2) block edges, or ``"x,y;x,y"``) with the primitives of
    the co-evolution run ``run`` (from ``primitives``, default ``RUN-primitives``).

    Raises:
        UsageError: a setting out of range, no run or no turning primitive, or the
            simulation diverged.
    """
    from gaitjax import config as cfg
    from gaitjax.analysis.motion_primitives import default_out
    from gaitjax.runs.provenance import code_version

    run = Path(run)
    waypoints = (
        parse_waypoints(waypoints) if isinstance(waypoints, str) else checked_waypoints(waypoints)
    )
    numbers_given = {
        "segment": segment,
        "seconds": seconds,
        "radius": radius,
        "turn_within": turn_within,
    }
    for name, value in numbers_given.items():
        flag = "--" + name.replace("_", "-")
        if not isinstance(value, numbers.Real) or isinstance(value, bool):
            raise UsageError(
                f"{name} must be a number, got {value!r}", cli=f"{flag} must be a number"
            )
        if not (math.isfinite(value) and value > 0):
            raise UsageError(
                f"{name} must be a number above 0, got {value}",
                cli=f"{flag} must be a number above 0, got {value}",
            )
    if seconds > MAX_SECONDS or segment > seconds:
        raise UsageError(
            f"seconds must be at most {MAX_SECONDS:g} and segment at most seconds, "
            f"got {seconds:g} and {segment:g}",
            cli=f"--seconds must be at most {MAX_SECONDS:g} and --segment at most --seconds, "
            f"got {seconds:g} and {segment:g}",
        )
    if not 0 < turn_within < 180:
        raise UsageError(
            f"turn_within must be in (0, 180), got {turn_within}",
            cli=f"--turn-within must be in (0, 180), got {turn_within}",
        )
    folder = Path(primitives) if primitives is not None else default_out(run)
    found, config = load_primitives(run, folder)
    if not {"turn_left", "turn_right"} & set(found):
        why = "" if folder.is_dir() else " (no such folder)"
        raise UsageError(
            f"{folder}: no turn_left or turn_right primitive to steer with{why}; make them "
            f"with `gaitjax primitives {run} --tasks turn_left,turn_right`, or give --primitives"
        )
    hz = config.fitness.control_hz
    steps = max(1, round(segment * hz))
    robot = cfg.robot_of(config)
    executor = MujocoExecutor(robot, config.fitness.block_edge)
    walk, errors = follow(
        executor, found, waypoints, steps, round(seconds * hz), radius, turn_within
    )
    record = {
        "run": str(run),
        "waypoints": waypoints.tolist(),
        # Every setting of the follower, and the code: the record replays
        # (``follow_waypoints(**replay_arguments(record, folder))``).
        "settings": {
            "primitives": str(folder),
            "segment": segment,
            "seconds": seconds,
            "radius": radius,
            "turn_within": turn_within,
        },
        "code": code_version(),
        "primitives": sorted(found),
        "segment_seconds": steps / hz,
        "choices": walk.choices,
        "poses": [p[-1].round(4).tolist() for p in walk.poses],
        "waypoint_errors": errors.round(4).tolist(),
        "mean_error": float(errors.mean()),
        "worst_error": float(errors.max()),
        "seconds": sum(len(c) for c in walk.controls) / hz,
    }
    return Navigation(record, walk, robot, config.fitness)


def replay_arguments(record: dict, folder: Path) -> dict:
    """``follow_waypoints``'s arguments that remake the navigation of the ``navigate.json``
    in ``folder``, whose paths are relative to it."""
    settings = dict(record["settings"])
    settings["primitives"] = Path(folder) / settings["primitives"]
    return {"run": Path(folder) / record["run"], "waypoints": record["waypoints"], **settings}


def relative_paths(record: dict, folder: Path) -> dict:
    """The record with its run's and primitives' paths relative to ``folder``, where it
    is written: a navigation names no machine's folders, and moves with its runs."""
    out = Path(folder).resolve()
    settings = dict(record["settings"])
    settings["primitives"] = os.path.relpath(Path(settings["primitives"]).resolve(), out)
    return {
        **record,
        "run": os.path.relpath(Path(record["run"]).resolve(), out),
        "settings": settings,
    }


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Runs the command; returns its exit status (2 for bad input)."""
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    # Offscreen rendering for --video, before MuJoCo's first import.
    if not choose_gl_for(prog, render=args.video is not None):
        return 2
    run = args.run.resolve()
    out = args.out if args.out is not None else run.with_name(f"{run.name}-navigate")
    try:
        # Checked before the walk, so that no simulation is lost to a bad folder.
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {out} is not a folder")
        inside = out if is_run_directory(out) else enclosing_run(out)
        if inside is not None:
            raise UsageError(f"--out {out} lies in the run directory {inside}; choose another")
        made = next(p for p in (out, *out.parents) if p.exists())  # what mkdir starts from
        if (why := cannot_write_in(made)) is not None:
            raise UsageError(f"--out {out}: cannot write in {made}: {why}")
        result = follow_waypoints(
            args.run,
            parse_waypoints(args.waypoints),
            args.primitives,
            segment=args.segment,
            seconds=args.seconds,
            radius=args.radius,
            turn_within=args.turn_within,
        )
        out.mkdir(parents=True, exist_ok=True)
        write_results(out, relative_paths(result.record, out), np.concatenate(result.walk.poses))
        filmed = save_walk_video(args.video, result) if args.video is not None else None
    except (GaitjaxError, OSError) as error:  # OSError: a full disk, an unwritable folder
        line = os_error_line(error) if isinstance(error, OSError) else cli_line(error)
        print(f"{prog}: error: {line}", file=sys.stderr)
        return 2
    r = result.record
    print(
        f"{len(r['choices'])} primitives in {r['seconds']:.0f} s; waypoint error mean "
        f"{r['mean_error']:.2f}, worst {r['worst_error']:.2f} block edges; results in {out}"
    )
    if filmed is not None:
        print(filmed)
    return 0


def write_results(out: Path, record: dict, poses: np.ndarray) -> None:
    """Writes ``navigate.json`` and ``path.png`` to ``out``, each through a temporary
    file and a rename: a full disk leaves the earlier navigation's files whole."""
    write_json(out / "navigate.json", record)
    image = io.BytesIO()
    waypoints, errors = (np.asarray(record[k]) for k in ("waypoints", "waypoint_errors"))
    plot_path(image, poses, waypoints, errors)
    write_atomic(out / "path.png", image.getvalue())


def save_walk_video(path: Path, result: Navigation) -> str:
    """Films a navigation through the replay renderer, the last waypoint marked;
    returns the line that says what was written."""
    import dataclasses

    edge = result.fitness.block_edge
    xy = np.concatenate(result.walk.poses)[:, :2] * edge
    trajectory = np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)
    fitness = dataclasses.replace(result.fitness, target=tuple(result.record["waypoints"][-1]))
    controls = np.concatenate(result.walk.controls)
    return render_video(path, result.robot, controls, fitness, trajectory)


def plot_path(
    path: Path | io.BytesIO, poses: np.ndarray, waypoints: np.ndarray, errors: np.ndarray
) -> None:
    """The walked path with the waypoints, each labelled with its error."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    figure, axes = plt.subplots(figsize=(5, 5))
    axes.plot(poses[:, 0], poses[:, 1], lw=1.2, label="torso")
    axes.plot(*np.vstack([[0, 0], waypoints]).T, "k--", lw=0.8, label="planned")
    for (x, y), e in zip(waypoints, errors, strict=True):
        axes.plot(x, y, "ro")
        axes.annotate(f"{e:.1f}", (x, y), textcoords="offset points", xytext=(4, 4))
    axes.set_aspect("equal")
    axes.set_xlabel("x (block edges)")
    axes.set_ylabel("y (block edges)")
    axes.legend(loc="best")
    figure.tight_layout()
    figure.savefig(path, dpi=120, format="png")
    plt.close(figure)


if __name__ == "__main__":
    sys.exit(run_command(PROG, main))
