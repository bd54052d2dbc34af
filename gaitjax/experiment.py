"""``python -m gaitjax.experiment --algo ALGO``: a run, the documented command (the same
as ``gaitjax run``).  The command lives in ``gaitjax.cli.run``; this module keeps its
name, which the docs, the grid runner and users' scripts call.
"""

from __future__ import annotations

import sys

try:  # a Ctrl-C while Python imports (NumPy, JAX: seconds) is one line, no traceback
    from gaitjax.cli.args import (
        import_holding_interrupts,
        jax_import_error,
        jax_setting_error,
        quiet_xla_logs,
        run_command,
    )

    quiet_xla_logs()  # XLA reads its log level when jax is imported

    if __name__ == "__main__":  # held until the import is done (JAX could swallow it)
        if (problem := jax_setting_error()) is not None:  # before JAX reads them
            sys.exit(sys.stderr.write(f"python -m gaitjax.experiment: error: {problem}\n") and 2)
        main = import_holding_interrupts("gaitjax.cli.run").main
    else:
        from gaitjax.cli.run import main
except KeyboardInterrupt:
    if __name__ != "__main__":
        raise
    sys.exit(sys.stderr.write("python -m gaitjax.experiment: interrupted\n") and 130)
except ValueError as error:  # JAX's import, refusing a variable of its own
    if __name__ != "__main__" or (line := jax_import_error(error)) is None:
        raise
    sys.exit(sys.stderr.write(f"python -m gaitjax.experiment: error: {line}\n") and 2)

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(run_command("python -m gaitjax.experiment", main))
