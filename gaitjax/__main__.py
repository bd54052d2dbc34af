"""The ``gaitjax`` command: ``gaitjax run|grid|report|replay|demo ...``.

Each subcommand is a module's own command line, under one name:

- ``run``: evolve a gait (``python -m gaitjax.experiment``);
- ``grid``: the runner of many runs, seeds x algorithms (``experiments/run.py``);
- ``report``: Table 1, statistics and figures from a folder of runs;
- ``replay``: re-simulate a run's best gait from its genome, check it, watch it;
- ``demo``: simulate the hand-written sanity gait;
- ``primitives``: motion primitives from a co-evolution run, by re-evolving
  coordination only (``python -m gaitjax.analysis.motion_primitives``);
- ``navigate``: follow waypoints with a run's primitives (``python -m gaitjax.analysis.navigate``);
- ``robot``: check a robot spec against its model (``gaitjax robot check SPEC``).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

try:  # a Ctrl-C in the first moments, while Python imports NumPy, is no traceback
    from gaitjax.cli.args import (
        import_holding_interrupts,
        jax_import_error,
        jax_setting_error,
        quiet_xla_logs,
        run_command,
    )
    from gaitjax.cli.display import gl_setting_error
except KeyboardInterrupt:
    sys.exit(sys.stderr.write("gaitjax: interrupted\n") and 130)

#: Subcommand -> (module whose ``main(argv, prog)`` runs it, one-line description).
COMMANDS = {
    "run": ("gaitjax.cli.run", "evolve a gait with one of the six algorithms"),
    "grid": ("gaitjax.runs.grid", "run algorithms x seeds, skipping finished runs"),
    "report": ("gaitjax.report.__main__", "Table 1, statistics and figures from runs"),
    "replay": ("gaitjax.analysis.replay", "re-simulate a run's best gait; check, film or view it"),
    "demo": ("gaitjax.cli.demo", "simulate the hand-written sanity gait"),
    "primitives": (
        "gaitjax.analysis.motion_primitives",
        "turn, back up, step aside: new GA for frozen legs",
    ),
    "navigate": ("gaitjax.analysis.navigate", "follow waypoints by stringing primitives together"),
    "robot": (
        "gaitjax.cli.robot",
        "check a robot spec against its model (gaitjax robot check SPEC)",
    ),
}


def _usage() -> str:
    lines = ["usage: gaitjax COMMAND [ARGS ...]   (gaitjax COMMAND --help for its options)", ""]
    lines += [f"  {name:<11}{text}" for name, (_, text) in COMMANDS.items()]
    return "\n".join(lines) + "\n"


def _help(args: list[str]) -> int:
    """The list of commands: asked for (``--help``), on stdout, or for want of a
    command, on stderr with exit status 2."""
    (sys.stdout if args else sys.stderr).write(_usage())
    return 0 if args else 2


def main(argv: Sequence[str] | None = None) -> int:
    """Runs ``gaitjax COMMAND ...``; returns the exit status (2 for an unknown command)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        return run_command("gaitjax", lambda: _help(args))
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        sys.stderr.write(
            f"gaitjax: error: unknown command {name!r} (choose from {', '.join(COMMANDS)})\n"
        )
        return 2
    quiet_xla_logs()  # before jax's import
    problem = jax_setting_error() or gl_setting_error()
    if problem is not None:
        sys.stderr.write(f"gaitjax: error: {problem}\n")
        return 2
    # As ``python -m gaitjax`` does: modules in the working directory import, so that
    # a fitness term of one's own (fitness.extra_terms="myterms:f=1") is found.
    if "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, "")
    try:
        # A Ctrl-C while the command imports (JAX: seconds) is held until it is done.
        module = import_holding_interrupts(COMMANDS[name][0])
        prog = f"gaitjax {name}"
        return run_command(prog, lambda: module.main(rest, prog=prog))
    except KeyboardInterrupt:  # before the command took charge of its interrupts
        sys.stderr.write(f"gaitjax {name}: interrupted\n")
        return 130
    except ValueError as error:  # JAX's import, refusing a variable of its own
        if (line := jax_import_error(error)) is None:
            raise
        sys.stderr.write(f"gaitjax {name}: error: {line}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
