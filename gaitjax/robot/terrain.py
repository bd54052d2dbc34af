"""Arenas beyond the flat floor: slopes and stairs (Černý & Kubalík, section 6, "sloped
surfaces or walking up and down stairs").

Heights in the fitness are above the ground beneath the torso (``ground_height``), so
that the posture penalty means the same on every terrain.

A terrain is built onto the robot's model as it loads (``load_robot(terrain=...)``),
so the model file stays the paper's flat arena, and the paper's runs simulate it
untouched.  Terrains are named by ``simulation.terrain``:

- ``flat``: the model as it is (the default);
- ``slope:DEG``: a ramp of DEG degrees (-20 to 20; positive climbs toward the target,
  which lies to the north), for instance ``slope:5`` or ``slope:-10``;
- ``stairs:H``: steps of H block edges (-1 to 1; positive climbs), for instance
  ``stairs:0.2`` or ``stairs:-0.5``.

Geometry, in block edges (the fitness's unit): the robot lies and stands up on flat
ground; the terrain begins ``START`` north of the start, past the robot's half-length
of 2.5, and continues beyond the paper's target at 40.  A slope climbs or falls for
``RAMP`` and then levels off; stairs are ``STEPS`` treads of ``TREAD``, then a
landing.  Going down, the floor plane is lowered by the whole drop and a platform at
the floor's former height carries the start, so the start is the same on every
terrain.  Every surface is a box with the floor's own contact settings (friction and
solver parameters copied from its geom, whose values cite their sources in the
model's header), and only the robot touches them, as only the robot touches the floor.
"""

from __future__ import annotations

import math
import re

import jax
import jax.numpy as jnp
import mujoco

#: The floor geom of the model that terrains replace or build on.
FLOOR = "floor"
#: Where the terrain starts, north of the start (block edges).
START = 5.0
#: A slope's length along the walk (block edges): it ends past the target at 40.
RAMP = 50.0
#: Stairs: treads (block edges) and their number; 5 x 8 = 40 reaches the target.
TREAD = 8.0
STEPS = 5
#: Half-width of every terrain box across the walk, and the length of the landing
#: after the last step or the end of a ramp (block edges).
HALF_WIDTH = 30.0
LANDING = 40.0
#: Half-thickness of a slab (block edges): thick enough that no foot passes through.
SLAB = 1.0
#: Bounds of a terrain's parameter: steeper slopes and higher steps than this robot,
#: whose feet lift at most about 1.5 block edges, could meet.
MAX_DEGREES = 20.0
MAX_STEP = 1.0

# ASCII digits only, and the whole text (``$`` would also match before a newline).
_TERRAIN = re.compile(r"\A(flat|slope:[+-]?\d+(\.\d+)?|stairs:[+-]?\d+(\.\d+)?)\Z", re.ASCII)


def parse_terrain(name: str) -> tuple[str, float]:
    """``"slope:-5"`` as ``("slope", -5.0)``; ``"flat"`` as ``("flat", 0.0)``.

    Raises:
        ValueError: not a terrain's name, or its parameter out of bounds.
    """
    match = _TERRAIN.match(name) if isinstance(name, str) else None
    if match is None:
        raise ValueError(f"terrain must be flat, slope:DEG or stairs:H (block edges), got {name!r}")
    kind = name.split(":")[0]
    value = 0.0 if kind == "flat" else float(name.split(":")[1])
    bound = MAX_DEGREES if kind == "slope" else MAX_STEP
    if kind != "flat" and not (0 < abs(value) <= bound):
        raise ValueError(
            f"terrain {name}: the {'angle' if kind == 'slope' else 'step height'} must be "
            f"nonzero and at most {bound:g} either way"
        )
    return kind, value


def canonical_terrain(name: str) -> str:
    """One spelling per terrain (``slope:+05`` is ``slope:5``), so that runs compare."""
    kind, value = parse_terrain(name)
    return kind if kind == "flat" else f"{kind}:{value:g}"


def build_terrain(spec: mujoco.MjSpec, name: str, block_edge: float) -> None:
    """Adds terrain ``name`` to a model's spec, in place (``flat`` adds nothing).

    Args:
        spec: the robot's model spec; it must have a plane geom named ``floor``.
        name: the terrain (``parse_terrain``).
        block_edge: metres per block edge.
    """
    kind, value = parse_terrain(name)
    if kind == "flat":
        return
    floors = [g for g in spec.geoms if g.name == FLOOR]
    if not floors:
        raise ValueError(f"terrain {name}: the model has no geom named {FLOOR!r} to build on")
    floor = floors[0]
    e = block_edge

    def box(label: str, y0: float, y1: float, top: float, tilt: float = 0.0) -> None:
        """A slab from y0 to y1 (block edges, along its own length) whose top face's
        southern edge is at height ``top``, tilted by ``tilt`` radians about x."""
        half = (y1 - y0) / 2
        # The centre sits half a length along the tilted top face and a slab below it.
        cy = y0 + half * math.cos(tilt) + SLAB * math.sin(tilt)
        cz = top + half * math.sin(tilt) - SLAB * math.cos(tilt)
        spec.worldbody.add_geom(
            name=f"terrain_{label}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[HALF_WIDTH * e, half * e, SLAB * e],
            pos=[0.0, cy * e, cz * e],
            quat=[math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0],
            friction=floor.friction,
            solref=floor.solref,
            solimp=floor.solimp,
            condim=floor.condim,
            contype=floor.contype,
            conaffinity=floor.conaffinity,
            material=floor.material,
        )

    if kind == "slope":
        tilt = math.radians(value)
        rise = RAMP * math.sin(tilt)
        end = START + RAMP * math.cos(tilt)
        drop = min(rise, 0.0)
        box("ramp", START, START + RAMP, 0.0, tilt)
        box("top", end, end + LANDING, rise)
    else:
        drop = min(value * STEPS, 0.0)
        for i in range(STEPS):
            y = START + i * TREAD
            last = i == STEPS - 1
            box(f"step{i}", y, y + TREAD + (LANDING if last else 0.0), (i + 1) * value)
    if drop < 0:
        floor.pos = [floor.pos[0], floor.pos[1], floor.pos[2] + (drop - SLAB) * e]
        box("start", -LANDING, START, 0.0)


def ground_height(y: jax.Array, name: str) -> jax.Array:
    """The height of terrain ``name``'s surface at northward positions ``y`` (both in
    block edges), where the robot walks: what a height above the ground subtracts.

    Raises:
        ValueError: ``name`` is no terrain.
    """
    kind, value = parse_terrain(name)
    if kind == "slope":
        tilt = math.radians(value)
        return jnp.clip(y - START, 0.0, RAMP * math.cos(tilt)) * math.tan(tilt)
    if kind == "stairs":
        return jnp.clip(jnp.floor((y - START) / TREAD) + 1, 0, STEPS) * value
    return jnp.zeros_like(y)
