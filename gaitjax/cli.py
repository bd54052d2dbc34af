"""What gaitjax's commands share: an argument parser whose errors are one line.

Bad input gets one line on stderr naming the problem and exit status 2, never a
usage block or a traceback.
"""

from __future__ import annotations

import argparse


class OneLineParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` that reports an error in one line, exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def os_error_line(error: OSError) -> str:
    """What the system refused, in a few words with its path: for a one-line error."""
    where = f" ({error.filename})" if error.filename else ""
    return f"{error.strerror or error}{where}"
