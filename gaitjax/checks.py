"""Range checks for the settings dataclasses; each raises ``ValueError`` naming the field.

And the one way a number is read from text, by the commands' options and by ``--set``
alike (``read_number``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any

#: Numbers as they are written: ASCII digits, a sign, a point, an exponent.  Python's
#: ``int`` and ``float`` also read "٣" as 3, "1_0" as 10 and " 3" as 3.
_WRITTEN = {
    int: re.compile(r"[+-]?[0-9]+"),
    float: re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?|[+-]?(inf|nan)", re.I),
}


def read_number(text: str, kind: type) -> int | float:
    """``text`` as an ``int`` or a ``float``, written as numbers are written.

    Raises:
        ValueError: ``text`` is no such number (non-ASCII digits, underscores, spaces
            around it).  ``inf`` and ``nan`` read as floats: finiteness is the caller's.
    """
    if not _WRITTEN[kind].fullmatch(text):
        raise ValueError(f"{text!r} is not written as a number")
    return kind(text)


def at_least(section: Any, **minimums: float) -> None:
    """Every named field is ``>=`` its minimum."""
    for name, minimum in minimums.items():
        value = getattr(section, name)
        if not value >= minimum:  # also catches NaN
            raise ValueError(f"{name} must be at least {minimum}, got {value}")


def at_most(section: Any, **maximums: float) -> None:
    """Every named field is ``<=`` its maximum."""
    for name, maximum in maximums.items():
        value = getattr(section, name)
        if not value <= maximum:
            raise ValueError(f"{name} must be at most {maximum:g}, got {value}")


def greater_than(section: Any, **bounds: float) -> None:
    """Every named field is ``>`` its bound."""
    for name, bound in bounds.items():
        value = getattr(section, name)
        if not value > bound:
            raise ValueError(f"{name} must be greater than {bound}, got {value}")


def probabilities(section: Any, *names: str) -> None:
    """Every named field lies in [0, 1]."""
    for name in names:
        value = getattr(section, name)
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{name} must lie in [0, 1], got {value}")


def one_of(section: Any, name: str, choices: Iterable[str]) -> None:
    """The named field is one of ``choices``."""
    choices = tuple(choices)
    value = getattr(section, name)
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
