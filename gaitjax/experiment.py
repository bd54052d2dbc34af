"""``python -m gaitjax.experiment --algo ALGO``: a run, the documented command (the same
as ``gaitjax run``).  The command lives in ``gaitjax.cli.run``; this module keeps its
name, which the docs, the grid runner and users' scripts call.
"""

from __future__ import annotations

import sys

from gaitjax.cli.args import quiet_xla_logs

quiet_xla_logs()  # XLA reads its log level when jax is imported

from gaitjax.cli.run import main  # noqa: E402

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
