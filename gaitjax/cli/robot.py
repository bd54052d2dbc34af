"""``gaitjax robot check SPEC``: a robot spec checked against its model, before any run.

It reads the spec (``gaitjax.robot.spec``), loads its model, checks every name the
spec gives and the timestep its control rate and substeps ask for, prints the legs and
joints it found, then simulates the robot lying still with all joints held at zero:
a model that drifts, sinks or blows up at rest is no robot to evolve gaits on.
``--video PATH`` films that rest (.mp4 or .gif).
"""

from __future__ import annotations

import sys

from gaitjax.cli.args import (
    OneLineParser,
    add_video_arguments,
    check_fps,
    check_viewer,
    os_error_line,
    present,
)
from gaitjax.cli.display import choose_gl_quietly
from gaitjax.errors import UsageError

#: Seconds the robot lies still in the check.
REST_SECONDS = 2.0
#: The most the tracked site may move while the robot lies still, metres: a model at
#: rest that creeps further is unsettled (interpenetrating parts, a start above the
#: floor).  The shipped robots settle by 3 micrometres; 5 mm is a centimetre-sized
#: robot's visible creep, and in metres, so that a robot's unit of distance (its
#: ``block_edge``) does not move the line.
REST_DRIFT = 0.005


def build_parser(prog: str) -> OneLineParser:
    parser = OneLineParser(
        prog=prog,
        description=(
            "Check a robot spec against its model: print the legs and joints found, and "
            "simulate the robot lying still."
        ),
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="check")
    check = commands.add_parser(
        "check", help="check a spec (a shipped robot's name, or a TOML file)", prog=f"{prog} check"
    )
    check.add_argument("spec", help="a shipped robot (crab, hexapod) or the path of a spec file")
    add_video_arguments(check)
    return parser


def main(argv: list[str] | None = None, prog: str = "gaitjax robot") -> int:
    """Runs the command.

    Returns:
        0 when the spec and model pass, 2 on a bad spec or model (one line on stderr).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    check_viewer(parser, args)
    note = choose_gl_quietly(prog, render=args.video is not None)
    if note is None:
        return 2
    try:
        return _check(parser, args, note)
    except (ValueError, FileNotFoundError, UsageError) as error:
        print(f"{prog}: error: {str(error).splitlines()[0]}", file=sys.stderr)
        return 2
    except OSError as error:  # the video: a full disk, an unwritable folder
        print(f"{prog}: error: {os_error_line(error)}", file=sys.stderr)
        return 2


def _check(parser: OneLineParser, args, note: str) -> int:
    import numpy as np

    from gaitjax.robot.fitness import FitnessConfig
    from gaitjax.robot.model import load_robot
    from gaitjax.robot.spec import check_timestep, load_spec
    from gaitjax.sim import SimulationConfig, make_simulator
    from gaitjax.sim.native import at_rest  # the robot as the model places it

    spec = load_spec(args.spec)
    check_fps(parser, args, spec.control_hz)  # a video's frames: at most one a step
    if note:  # the platform's line, once the arguments are read
        print(note, flush=True)
    robot = load_robot(robot=spec)
    check_timestep(spec, robot.model)
    model = robot.model
    print(f"robot {spec.name}: {spec.source}")
    print(f"  model {robot.model_file}: {model.nbody - 1} bodies, {sum(model.body_mass):.3g} kg")
    print(
        f"  {spec.layout.legs} legs of {spec.layout.leg_joints} joints "
        f"({', '.join(spec.roles)}): a leg pattern of {spec.layout.leg_joints} joint "
        f"functions, a coordination of {spec.layout.legs} direction bits and "
        f"{spec.layout.legs} phases"
    )
    for leg, joints in zip(spec.legs, spec.joints, strict=True):
        print(f"    {leg}: {', '.join(joints)}")
    print(
        f"  control {spec.control_hz} Hz, {spec.substeps} physics steps of "
        f"{model.opt.timestep:g} s each; unit of distance {spec.block_edge:g} m"
    )
    # The target at the start: the video's "distance to target" is the drift.
    fitness = FitnessConfig(
        target=spec.start,
        control_hz=spec.control_hz,
        block_edge=spec.block_edge,
        min_height=spec.min_height,
        startup_seconds=0.0,
        walking_seconds=REST_SECONDS,
    )
    simulator = make_simulator(robot, SimulationConfig(backend="native"))
    controls = np.zeros((fitness.total_steps, model.nu))
    rollout = simulator.rollout(controls[None])
    if bool(np.asarray(rollout.diverged)[0]):
        raise UsageError(f"{spec.source}: the robot's simulation diverged while lying still")
    placed = at_rest(model).site(spec.tracked_site).xpos / spec.block_edge
    path = np.asarray(rollout.position[0]) / spec.block_edge
    drift = float(np.linalg.norm(path[-1] - placed))  # in 3D: a drop is a move too
    print(
        f"  lying still {REST_SECONDS:g} s: the tracked site {spec.tracked_site!r} moved "
        f"{drift:.3g} block edges (its height {placed[2]:.3g} to {path[-1, 2]:.3g}; the "
        f"posture penalty's height is {spec.min_height:g})"
    )
    if drift * spec.block_edge > REST_DRIFT:
        raise UsageError(
            f"{spec.source}: the robot does not lie still: its tracked site moved {drift:.3g} "
            f"block edges in {REST_SECONDS:g} s with every joint held at 0 (more than "
            f"{REST_DRIFT * 1000:g} mm); does it start above the floor, or do its parts "
            "overlap? Place it resting on the floor, as it is to start every walk"
        )
    present(args, robot, controls, fitness, np.asarray(rollout.position[0]))
    print("ok")
    return 0


if __name__ == "__main__":
    from gaitjax.cli.args import run_command

    sys.exit(run_command("python -m gaitjax.cli.robot", main))
