"""Assembly of whole-robot gaits: genomes in, joint targets (batch, steps, joints) out.

Every joint target is a function of time only (section 2), so a gait is a set of joint
functions, one per actuated joint (12 on the paper's robot: 4 legs of 3), sampled at
the control times ``t_k = k / 125 s`` of the start-up and walking periods.  A
representation family supplies ``joint_values(genome, times)``, which evaluates each
joint function at its own times: (..., joints, ...) genomes and (..., joints, T)
times give (..., joints, T) values.

Decomposed gaits (section 3.2.1) deploy one single-leg pattern of k joint functions
to all n legs (the robot's ``gaitjax.robot.spec.Layout``; 3 and 4 on the paper's).
Leg ``l`` runs the pattern at time

    tau_l(t) = s_l * (t + phi_l * period),    s_l = -1 if d_l (reverse) else +1,

so the direction bit mirrors the motion (the functions get negated time) and the
phase shifts it by up to one gait period.  The paper gives GP patterns no period: we
use a configured gait period (``GaitConfig.period``), or the leg pattern's own where
its family evolves one (``Family.period``: GP with ``gp.cadence``).  Shifting and negating time
keeps every target as continuous in time as the joint functions themselves.  All
targets are clipped to the joints' range of +-pi/2 (non-finite values of overflowing
formulas become 0 or the nearer limit).
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaitjax.checks import greater_than
from gaitjax.evolution.coordination import Coordination
from gaitjax.evolution.families import Family, exact_float
from gaitjax.robot.model import JOINT_LIMIT
from gaitjax.robot.spec import Layout

#: ``joint_values(genome, times)``: a family's joint functions evaluated at their times.
JointValues = Callable[[Any, jax.Array], jax.Array]


class DecomposedGait(NamedTuple):
    """A single-leg pattern and the coordination that deploys it (section 3.2.1).

    Attributes:
        leg: the family's genome for the k joints of a leg, leading axes (..., k).
        coordination: leading axes (...,).
    """

    leg: Any
    coordination: Coordination


@dataclasses.dataclass(frozen=True)
class GaitConfig:
    """How leg patterns become joint targets over time (sections 3.1.1, 3.2.1).

    Attributes:
        period: gait period in seconds over which a phase of 1 shifts a leg.  2 s is the
            period of sin(pi t), the simplest periodic pattern GP's primitive set builds
            (it has the terminal pi, section 3.1.1), and of the hand-written sanity gait.
        cyclic_time: feed the joint functions of families that are not periodic by
            construction (GP) the time wrapped over ``period``, ``tau mod period``, so every
            GP pattern repeats with the period.  The paper's phase "covers all possible
            shifts within one period of the corresponding single-leg motion" (section
            3.2.1), which reads as a periodic leg motion; it never says how GP's trees get
            a period.  On by default since the MX-64 rerun (issue 12): with raw time (off,
            the reading of our first results) GP_co-evolution's mean best was 26.68 over 10
            quick-scale seeds, with cyclic time 16.63 (Mann-Whitney p = 0.003), and raw
            time makes a phase shift no shift "within one period".  The servos' speed limit
            smooths the jump at each wrap.
    """

    period: float = 2.0
    cyclic_time: bool = True

    def __post_init__(self):
        greater_than(self, period=0)


def control_times(steps: int, control_hz: int) -> jax.Array:
    """(steps,) float32 control times ``k / control_hz`` in seconds.

    Computed by numpy and handed to XLA as a constant, so that every compiled program
    sees the same bits (XLA may compute a division by a constant as a multiplication
    by its reciprocal in one program and not in another).
    """
    return jnp.asarray((np.arange(steps) / control_hz).astype(np.float32))


def leg_times(coordination: Coordination, times: jax.Array, period: float | jax.Array) -> jax.Array:
    """Each leg's time under a coordination.

    Args:
        coordination: leading axes (...,), fields (..., legs).
        times: (T,) seconds.
        period: gait period, seconds: one, or one per coordination (...,).

    Returns:
        (..., legs, T) times ``s_l * (t + phi_l * period)``.
    """
    if not isinstance(period, float | int):
        period = period[..., None, None]  # each gait's own, over its legs and times
    shifted = times + coordination.phase[..., None] * period
    sign = jnp.where(coordination.direction[..., None] == 1, -1.0, 1.0)
    return sign * shifted


def _to_targets(values: jax.Array) -> jax.Array:
    """(batch, joints, T) joint values to (batch, T, joints) targets within the joint range.

    A GP formula can overflow (``sin(inf)`` is NaN): infinities go to the nearer joint
    limit and NaN to 0, so no simulation ever receives a non-finite target.
    """
    values = jnp.nan_to_num(values, nan=0.0, posinf=JOINT_LIMIT, neginf=-JOINT_LIMIT)
    return jnp.clip(jnp.swapaxes(values, -1, -2), -JOINT_LIMIT, JOINT_LIMIT)


def assemble_decomposed(
    joint_values: JointValues, gaits: DecomposedGait, times: jax.Array, period: float | jax.Array
) -> jax.Array:
    """Joint targets of gaits made of a single-leg pattern and a coordination each.

    Args:
        joint_values: the family's joint functions.
        gaits: leading axis (batch,): leg patterns (batch, k, ...) and coordinations of
            n legs.
        times: (T,) control times, seconds.
        period: gait period, seconds: one, or one per gait (batch,).

    Returns:
        (batch, T, n x k) joint targets, leg-major (joint ``k * l + j`` is joint j of leg l).
    """
    batch, n_legs = gaits.coordination.phase.shape
    n_joints = jax.tree.leaves(gaits.leg)[0].shape[1]
    tau = leg_times(gaits.coordination, times, period)  # (batch, n, T)
    # Every leg runs the same k joint functions, each at that leg's own time.
    per_leg = jax.tree.map(
        lambda x: jnp.broadcast_to(x[:, None], (batch, n_legs) + x.shape[1:]), gaits.leg
    )
    per_joint_tau = jnp.broadcast_to(tau[:, :, None], (batch, n_legs, n_joints, tau.shape[-1]))
    values = joint_values(per_leg, per_joint_tau)  # (batch, n, k, T)
    return _to_targets(values.reshape(batch, n_legs * n_joints, -1))


def assemble_full(joint_values: JointValues, genomes: Any, times: jax.Array) -> jax.Array:
    """Joint targets of non-decomposed gaits: a joint function per joint of the robot.

    Args:
        joint_values: the family's joint functions.
        genomes: pytree with leading axes (batch, joints).
        times: (T,) control times, seconds.

    Returns:
        (batch, T, joints) joint targets.
    """
    leaves = jax.tree.leaves(genomes)
    batch, n_joints = leaves[0].shape[:2]
    tau = jnp.broadcast_to(times, (batch, n_joints, times.shape[0]))
    return _to_targets(joint_values(genomes, tau))


def _check_joints(genome: Any, joints: int) -> None:
    found = jax.tree.leaves(genome)[0].shape[0]
    if found != joints:
        raise ValueError(f"the gait needs {joints} joint functions, got {found}")


@dataclasses.dataclass(frozen=True)
class GaitBuilder:
    """Turns complete gaits into joint targets for the whole simulation.

    A complete gait is either a ``DecomposedGait`` (a leg pattern deployed by a
    coordination) or a genome of a joint function per joint of the robot; the builder
    tells them apart by their type.

    Attributes:
        family: the representation family.
        steps: control steps per simulation, start-up included.
        control_hz: control rate.
        period: gait period of the coordination phases, seconds.
        cyclic_time: wrap time over ``period`` for families that are not periodic by
            construction (``GaitConfig.cyclic_time``).
        layout: the robot's legs and joints per leg.
    """

    family: Family
    steps: int
    control_hz: int
    period: float
    cyclic_time: bool
    layout: Layout

    def joint_values(self, genome: Any, times: jax.Array) -> jax.Array:
        """The family's joint functions, at wrapped times where ``cyclic_time`` asks."""
        if self.cyclic_time and not self.family.periodic:
            times = jnp.mod(times, self.period)
        return self.family.joint_values(genome, times)

    def targets(self, gaits: Any) -> jax.Array:
        """Joint targets (batch, steps, joints) of gaits with leading axis (batch,)."""
        times = control_times(self.steps, self.control_hz)
        if isinstance(gaits, DecomposedGait):
            own = self.family.period(gaits.leg)
            period = self.period if own is None else own
            return assemble_decomposed(self.joint_values, gaits, times, period)
        return assemble_full(self.joint_values, gaits, times)

    def from_description(self, description: dict) -> Any:
        """The gait of ``describe``'s readable form: ``{"joints": [n x k joints]}``, or
        ``{"leg": [k joints], "coordination": {"direction": [n bits], "phase": [n]}}``
        for a robot of n legs of k joints (4 and 3 on the paper's).

        Raises:
            ValueError: the description is not of that form (the message says how).
        """
        if isinstance(description, dict) and {"joints", "leg"} <= set(description):
            raise ValueError('a gait gives either "joints" or "leg" and "coordination", not both')
        if not isinstance(description, dict) or set(description) not in (
            {"joints"},
            {"leg", "coordination"},
        ):
            raise ValueError(
                'a gait is {"joints": [...]} or {"leg": [...], "coordination": {...}}, '
                "and nothing else"
            )
        part = "joints" if "joints" in description else "leg"
        if not isinstance(description[part], list | tuple) or not description[part]:
            raise ValueError(f'a gait\'s "{part}" is a non-empty list of joint functions')
        if "joints" in description:
            genome = self.family.from_description(description["joints"])
            _check_joints(genome, self.layout.joints)
            return genome
        leg = self.family.from_description(description["leg"])
        _check_joints(leg, self.layout.leg_joints)
        n = self.layout.legs
        coordination = description["coordination"]
        try:
            if set(coordination) != {"direction", "phase"}:
                raise ValueError
            bits, phases = coordination["direction"], coordination["phase"]
            # Bits exactly 0 or 1 (not 0.7, not "1"): a truncated number is another gait;
            # phases numbers (not "0.5", not True), as every number of a gait.
            if not all(type(b) is int and b in (0, 1) for b in bits):
                raise ValueError
            if not all(
                isinstance(p, numbers.Real) and not isinstance(p, bool | np.bool_) for p in phases
            ):
                raise ValueError
            direction = np.asarray(bits, np.int32)
            phase = np.asarray(phases, np.float64).astype(np.float32)
        except (KeyError, TypeError, ValueError, OverflowError):
            raise ValueError(
                f"coordination must give {n} direction bits (0 or 1) and {n} phases in [0, 1], "
                "and nothing else"
            ) from None
        if direction.shape != (n,) or phase.shape != (n,):
            raise ValueError(f"coordination must give {n} direction bits and {n} phases")
        if not (np.isin(direction, (0, 1)).all() and ((phase >= 0) & (phase <= 1)).all()):
            raise ValueError("direction bits must be 0 or 1 and phases lie in [0, 1]")
        return DecomposedGait(leg, Coordination(jnp.asarray(direction), jnp.asarray(phase)))

    def describe(self, one_gait: Any) -> dict:
        """A readable form of one gait: formulas or sine parameters, and its coordination."""
        if not isinstance(one_gait, DecomposedGait):
            return {"joints": self.family.describe(one_gait)}
        c = one_gait.coordination
        return {
            "leg": self.family.describe(one_gait.leg),
            "coordination": {
                "direction": [int(d) for d in jax.device_get(c.direction)],
                "phase": [exact_float(p) for p in jax.device_get(c.phase)],
            },
        }
