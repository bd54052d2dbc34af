"""Constants the tests share: where the checkout is, the backends, the reference batch."""

from __future__ import annotations

from pathlib import Path

#: The checkout's root (the folder of pyproject.toml).
ROOT = Path(__file__).resolve().parent.parent

BACKENDS = ("native", "mjx")

#: The reference batch: rows of (name, targets) simulated once per backend.
REFERENCE = ("lying", "standing", "sanity")
