"""Simulates the hand-written sanity gait and prints where it went: ``python -m gaitjax.cli.demo``.

``--video PATH`` renders it offscreen (.mp4 or .gif), ``--viewer`` plays it in MuJoCo's
viewer.  MuJoCo is imported in ``main``, after the GL backend is chosen (MuJoCo reads
``MUJOCO_GL`` once, at its first import).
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
    run_command,
)
from gaitjax.cli.display import choose_gl_quietly
from gaitjax.errors import UsageError


def build_parser(prog: str, backends: tuple[str, ...] | None = None) -> OneLineParser:
    """The demo's parser; ``--backend`` is checked against ``backends`` where given."""
    parser = OneLineParser(
        prog=prog, description="Simulate the hand-written sanity gait and print where it went."
    )
    parser.add_argument(
        "--backend",
        choices=backends,
        default="auto",
        help="physics backend (default: auto, MJX with an accelerator, else native MuJoCo)",
    )
    add_video_arguments(parser)
    return parser


def main(argv: list[str] | None = None, prog: str = "python -m gaitjax.cli.demo") -> int:
    """Runs the command.

    Args:
        argv: the arguments, ``sys.argv[1:]`` when None.
        prog: the command's name in messages.

    Returns:
        The exit status: 0, or 2 on bad input (one line on stderr).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if "-h" not in argv and "--help" not in argv:
        # Every argument but --backend's name is read before GL is chosen (a probe in a
        # child process, and a line): MuJoCo reads MUJOCO_GL once, at its first import,
        # and the backends' names come from gaitjax.sim, which imports it.
        parser = build_parser(prog)
        args = parser.parse_args(argv)
        check_viewer(parser, args)
        # Its line waits for --backend and --fps, read once MuJoCo may be imported: a
        # refusal of theirs is the command's only line.
        note = choose_gl_quietly(prog, render=args.video is not None)
        if note is None:
            return 2
    import numpy as np

    from gaitjax.robot.fitness import FitnessConfig, score_rollout
    from gaitjax.robot.model import load_robot
    from gaitjax.robot.sanity import sanity_gait
    from gaitjax.sim import BACKENDS, SimulationConfig, make_simulator

    parser = build_parser(prog, BACKENDS)
    args = parser.parse_args(argv)

    fitness_config = FitnessConfig()
    check_fps(parser, args, fitness_config.control_hz)  # before the physics
    if note:
        print(note, flush=True)
    robot = load_robot()
    simulator = make_simulator(robot, SimulationConfig(backend=args.backend))
    times = np.arange(fitness_config.total_steps) / fitness_config.control_hz
    controls = sanity_gait(times)
    rollout = simulator.rollout(controls[None])
    fitness = score_rollout(rollout, fitness_config)
    final = np.asarray(rollout.position[0, -1]) / fitness_config.block_edge
    print(
        f"backend {simulator.name}: the sanity gait ends at x={final[0]:.2f}, y={final[1]:.2f} "
        f"block edges; fitness {float(fitness.total[0]):.2f} (target {fitness_config.target})"
    )
    try:
        present(args, robot, controls, fitness_config, np.asarray(rollout.position[0]))
    except UsageError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"{prog}: error: {os_error_line(error)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(run_command("python -m gaitjax.cli.demo", main))
