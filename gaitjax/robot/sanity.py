"""Hand-written controls that check the model and the simulators: a standing pose and
a sine crab gait.  They are no output of evolution; the tests use them to show that
the robot can stand and walk at all.
"""

from __future__ import annotations

import numpy as np

from gaitjax.robot.model import LEGS

#: Joint targets (lift, knee, twist) of one leg that hold the torso up.
STANDING_LEG = (1.0, -0.6, 0.0)

#: The sanity gait: every joint follows centre + amplitude * sin(2 pi f t + phase).
SANITY_FREQUENCY = 0.5  # Hz
SANITY_LIFT = (0.8, 0.6)  # (centre, amplitude), radians
SANITY_KNEE = (0.0, 0.3)  # (centre, amplitude); a quarter period ahead of the lift


def standing_pose() -> np.ndarray:
    """(12,) joint targets of a standing robot."""
    return np.tile(np.asarray(STANDING_LEG), len(LEGS))


def sanity_gait(times: np.ndarray) -> np.ndarray:
    """Joint targets of a sine crab gait that walks north.

    The north legs (nw, ne) pull while the south legs (sw, se) push: the south legs run
    the same motion with time reversed, which is what the GA's direction bit does.  The
    diagonal pairs (nw, se) and (ne, sw) are half a period apart, a trot.

    Args:
        times: (steps,) seconds.

    Returns:
        (steps, 12) joint targets in radians.
    """
    times = np.asarray(times, dtype=np.float64)
    columns = []
    for leg in LEGS:
        direction = 1.0 if leg.startswith("n") else -1.0
        shift = 0.0 if leg in ("nw", "se") else np.pi
        angle = 2 * np.pi * SANITY_FREQUENCY * direction * times + shift
        columns += [
            SANITY_LIFT[0] + SANITY_LIFT[1] * np.sin(angle),
            SANITY_KNEE[0] + SANITY_KNEE[1] * np.sin(angle + np.pi / 2),
            np.zeros_like(times),
        ]
    return np.stack(columns, axis=-1)
