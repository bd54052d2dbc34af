"""Reality-gap check: how much of a gait's northward progress survives other physics.

Evolution exploits whatever the simulator allows, so a gait that only walks on the
nominal model is a gait of the model, not of a robot.  This module replays a gait's
joint targets in plain MuJoCo under perturbations of the kind a real robot differs by
from its model, and reports the progress north it keeps:

- friction x0.7 and x1.3: another floor, or worn shells;
- mass x1.2: heavier blocks (masses and inertias together, same shapes);
- torque x0.8: a weaker servo (the whole torque-speed line: stall torque, position
  gain and back-EMF damping x0.8, the no-load speed unchanged), e.g. a sagging battery
  or a hot motor;
- latency of one control step: each target arrives 8 ms late, as over a servo bus;
- a 5 Hz low-pass filter on the targets: a servo or a controller that smooths;
- physics steps of half the size: not the robot but the simulator, so that a gait
  living on integration error (the model's 4 ms steps drift a few per cent from the
  converged motion) shows;
- the servo at 11.1 V, a 3S pack's nominal: the MX-64 datasheet's 11.1 V row, 5.5 N m
  stall torque and 58 rpm, where the model has the 12 V row's 6.0 N m and 63 rpm;
- the motor that Rhoban's BAM identified on a real MX-64 (``BAM_STALL``,
  ``BAM_DAMPING``): some 18 % weaker than the datasheet's line.

Beside these one-at-a-time cases, ``DRAWS`` random robots draw friction, mass,
torque, latency and a low-pass filter together (``draw_perturbations``; the same
draws for every gait, so that gaits compare on the same robots), and the 10th
percentile of the progress kept over them says what a gait keeps on most real robots
of its kind.  The nominal replay also measures foot slip (``slip_share``): the share
of the floor's contact force carried by contacts that slide faster than
``SLIP_SPEED``, over the walk.  A gait that slides its feet walks on the friction
model, not on its legs.

Progress is the northward (+y) displacement of the tracked site over the whole
simulation, in block edges; *retained* progress is perturbed over nominal.  A gait
that does not walk north (nominal progress under ``MIN_PROGRESS``) has nothing to
retain, and its ratios are NaN.  A perturbed simulation that diverges (non-finite
state, a tracked speed above the run's ``simulation.max_speed``, or a reset by
MuJoCo's instability guard) keeps nothing: its retained fraction is 0.

    python -m gaitjax.analysis.reality_gap RUN [RUN ...]      # a table per run
    python -m gaitjax.analysis.reality_gap RUN --json out.json
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from gaitjax.cli.args import OneLineParser, given_path, output_file
from gaitjax.config import robot_spec
from gaitjax.errors import RunError
from gaitjax.robot.model import CRAB, SERVO_SPEED, initial_state, model_path
from gaitjax.robot.spec import RobotSpec
from gaitjax.runs.reader import RunDir
from gaitjax.runs.rundir import write_json
from gaitjax.sim.common import SimulationConfig
from gaitjax.sim.native import at_rest, rollout_models, slip_share

#: Nominal progress (block edges) below which a gait counts as not walking north.
MIN_PROGRESS = 1.0

#: The MX-64 datasheet's stall torque at 12 V, the model's ``forcerange`` (N m).  The
#: two motors below are stated against it.
DATASHEET_STALL = 6.0

#: The MX-64 datasheet's 11.1 V row (ROBOTIS e-Manual, MX-64 specifications): stall
#: torque 5.5 N m, no-load speed 58 rpm.  Both scale with the voltage while the
#: back-EMF constant stays: 5.5 N m over the model's damping of 0.909 N m s/rad gives
#: 6.05 rad/s = 57.8 rpm, the row's 58 rpm, so only torque and position gain change.
STALL_11V = 5.5

#: Rhoban's BAM identification of an MX-64 (Duclusaud et al., "Extended friction
#: models for the physics simulation of servo actuators", 2024, model M1): kt = 1.622
#: N m/A and R = 3.949 ohm give, at 12 V, a stall torque kt V / R = 4.93 N m and a
#: back-EMF damping kt^2 / R = 0.666 N m s/rad (the model: 6.0 and 0.909).
BAM_STALL = 1.622 * 12.0 / 3.949
BAM_DAMPING = 1.622**2 / 3.949
DATASHEET_DAMPING = DATASHEET_STALL / SERVO_SPEED  # the datasheet's line, 0.909

#: Random robots per gait, each drawing every perturbation together (issue 27: at
#: least 16), and the seed of their draws, one for all gaits.
DRAWS = 16
DRAW_SEED = 0

#: A contact whose two surfaces slide past each other faster than this (m/s) slips.
#: 10 cm/s is a block edge per second: a planted foot of a walking gait moves far less.
SLIP_SPEED = 0.1

_log = logging.getLogger(__name__)


#: How closely (block edges) a replay must end where the run recorded: the run and the
#: replay run the same float64 physics, so only an edit moves it by more.
REPLAY_TOLERANCE = 1e-3


def _scale_friction(factor: float) -> Callable[[mujoco.MjModel], None]:
    def apply(model: mujoco.MjModel) -> None:
        # Contacts take the larger sliding friction of their two geoms: scale all.
        model.geom_friction[:, 0] *= factor

    return apply


def _scale_mass(factor: float) -> Callable[[mujoco.MjModel], None]:
    def apply(model: mujoco.MjModel) -> None:
        model.body_mass[1:] *= factor
        model.body_inertia[1:] *= factor

    return apply


def _motor_line(torque: float, emf: float) -> Callable[[mujoco.MjModel], None]:
    """Scales the servos' torque-speed line: stall torque and position (and velocity)
    gain by ``torque``, the back-EMF damping by ``emf``."""

    def apply(model: mujoco.MjModel) -> None:
        model.actuator_forcerange *= torque
        model.actuator_gainprm[:, 0] *= torque  # kp: the same error gives less torque
        model.actuator_biasprm[:, 1:3] *= torque  # -kp, -kv
        hinges = model.jnt_dofadr[model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE]
        model.dof_damping[hinges] *= emf

    return apply


def _scale_torque(factor: float) -> Callable[[mujoco.MjModel], None]:
    """A weaker or stronger servo whose line keeps its no-load speed (back-EMF scaled
    with the torque)."""
    return _motor_line(factor, factor)


def _motor(stall: float, damping: float) -> Callable[[mujoco.MjModel], None]:
    """Another motor line: stall torque and back-EMF damping, stated against the
    datasheet's 12 V line that the model holds (``DATASHEET_STALL``, ``DATASHEET_DAMPING``)."""
    return _motor_line(stall / DATASHEET_STALL, damping / DATASHEET_DAMPING)


def _delay(steps: int) -> Callable[[np.ndarray, float], np.ndarray]:
    def apply(controls: np.ndarray, control_hz: float) -> np.ndarray:
        if steps == 0:
            return controls
        # Before the first target arrives the servos hold their start position, 0.
        return np.concatenate([np.zeros_like(controls[:steps]), controls[:-steps]])

    return apply


def _low_pass(cutoff_hz: float) -> Callable[[np.ndarray, float], np.ndarray]:
    def apply(controls: np.ndarray, control_hz: float) -> np.ndarray:
        # First-order filter sampled at the control rate, starting from the rest pose.
        alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz / control_hz)
        out = np.empty_like(controls)
        state = np.zeros(controls.shape[1])
        for k, row in enumerate(controls):
            state = state + alpha * (row - state)
            out[k] = state
        return out

    return apply


def _unchanged_model(model: mujoco.MjModel) -> None:
    pass


def _unchanged_controls(controls: np.ndarray, control_hz: float) -> np.ndarray:
    return controls


@dataclasses.dataclass(frozen=True)
class Perturbation:
    """One way the robot may differ from its model.

    Attributes:
        name: shown in tables.
        model: changes a copy of the model in place.
        controls: ``(targets (steps, 12), control_hz) -> targets`` the servos receive.
        refine: physics steps are this many times shorter (and as many more).
    """

    name: str
    model: Callable[[mujoco.MjModel], None] = _unchanged_model
    controls: Callable[[np.ndarray, float], np.ndarray] = _unchanged_controls
    refine: int = 1


#: The perturbations of the check, in table order.
PERTURBATIONS: tuple[Perturbation, ...] = (
    Perturbation("friction x0.7", model=_scale_friction(0.7)),
    Perturbation("friction x1.3", model=_scale_friction(1.3)),
    Perturbation("mass x1.2", model=_scale_mass(1.2)),
    Perturbation("torque x0.8", model=_scale_torque(0.8)),
    Perturbation("latency 1 step", controls=_delay(1)),
    Perturbation("low-pass 5 Hz", controls=_low_pass(5.0)),
    Perturbation("half timestep", refine=2),
    Perturbation("servo 11.1 V", model=_motor(STALL_11V, DATASHEET_DAMPING)),
    Perturbation("BAM motor", model=_motor(BAM_STALL, BAM_DAMPING)),
)


def draw_perturbations(count: int = DRAWS, seed: int = DRAW_SEED) -> tuple[Perturbation, ...]:
    """``count`` random robots, each with every perturbation drawn at once, uniformly
    within the one-at-a-time cases' bounds: friction x0.7-1.3, mass x1.0-1.2, torque
    x0.8-1.0, 0 or 1 control step of latency and a low-pass filter of 5-50 Hz (log-
    uniform: at 50 Hz a 125 Hz controller's targets pass nearly unchanged).

    Args:
        count: how many.
        seed: the draws' seed; one seed for all gaits makes them meet the same robots.

    Returns:
        Perturbations named ``"draw k"``.
    """
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        friction, mass, torque = rng.uniform(0.7, 1.3), rng.uniform(1.0, 1.2), rng.uniform(0.8, 1)
        latency, cutoff = int(rng.integers(0, 2)), float(np.exp(rng.uniform(np.log(5), np.log(50))))
        changes = (_scale_friction(friction), _scale_mass(mass), _scale_torque(torque))
        delay, smooth = _delay(latency), _low_pass(cutoff)

        def model(m: mujoco.MjModel, changes=changes) -> None:
            for change in changes:
                change(m)

        def controls(c: np.ndarray, hz: float, delay=delay, smooth=smooth) -> np.ndarray:
            return delay(smooth(c, hz), hz)

        out.append(Perturbation(f"draw {k}", model=model, controls=controls))
    return tuple(out)


#: The random robots of every check.
DRAWN: tuple[Perturbation, ...] = draw_perturbations()


@dataclasses.dataclass(frozen=True)
class Replay:
    """Simulations of one gait, nominal first, then one per perturbation.

    Attributes:
        names: ``"nominal"`` and the perturbations' names.
        origin: (3,) the tracked site at rest before the first step, metres.
        position: (n, steps, 3) tracked position after every control step, metres.
        joint_speed: (n,) peak absolute hinge speed, rad/s.
        diverged: (n,) bool, the simulation diverged.
        slip: the nominal simulation's foot slip over the walk (``slip_share``); NaN
            where it diverged.
        block_edge: the robot's unit of distance, metres.
    """

    names: tuple[str, ...]
    origin: np.ndarray
    position: np.ndarray
    joint_speed: np.ndarray
    diverged: np.ndarray
    slip: float = math.nan
    block_edge: float = CRAB.block_edge


def replay(
    model_file: str | Path,
    controls: np.ndarray,
    substeps: int,
    control_hz: float,
    perturbations: Sequence[Perturbation] = PERTURBATIONS,
    startup_steps: int = 0,
    max_speed: float = SimulationConfig.max_speed,
    spec: RobotSpec = CRAB,
) -> Replay:
    """Simulates one gait's joint targets nominally and under each perturbation.

    Args:
        model_file: the robot model (a path, or a name in ``gaitjax.robot.model.ASSETS``).
        controls: (steps, 12) joint targets, one row per control step.
        substeps: physics steps per control step.
        control_hz: control rate, for the filters.
        perturbations: what to vary.
        startup_steps: control steps before the walk, left out of the foot slip.
        max_speed: a tracked speed above this (m/s) marks a simulation as diverged, as
            ``simulation.max_speed`` does in a run.
        spec: the robot's spec (its tracked site, sensors and unit of distance).

    Returns:
        The ``Replay``; sensors are read as the simulators read them, at the last
        physics substep of each control step.
    """
    base = mujoco.MjModel.from_xml_path(str(model_path(model_file)))
    controls = np.asarray(controls, dtype=np.float64)
    cases = [Perturbation("nominal"), *perturbations]
    position_adr = base.sensor(spec.sensors[0]).adr[0]
    velocity_adr = base.sensor(spec.sensors[1]).adr[0]
    position = np.empty((len(cases), controls.shape[0], 3))
    speed = np.empty(len(cases))
    diverged = np.zeros(len(cases), bool)
    origin = at_rest(base).site(spec.tracked_site).xpos.copy()
    slip = math.nan
    datas = [mujoco.MjData(base) for _ in range(min(len(cases), os.cpu_count() or 1))]
    # One rollout call per step size (a call needs one step count for all its models).
    for refine in sorted({case.refine for case in cases}):
        chosen = [i for i, case in enumerate(cases) if case.refine == refine]
        sub = substeps * refine
        models, inputs = [], []
        for i in chosen:
            model = copy.deepcopy(base)
            model.opt.timestep /= refine
            cases[i].model(model)
            # Quantities MuJoCo derives from masses and inertias at compile time
            # (subtree masses, the inverse weights behind contact softness) follow.
            mujoco.mj_setConst(model, mujoco.MjData(model))
            models.append(model)
            inputs.append(np.repeat(cases[i].controls(controls, control_hz), sub, axis=0))
        states, sensors = rollout_models(
            models, datas, np.stack([initial_state(m) for m in models]), np.stack(inputs)
        )
        position[chosen] = sensors[:, sub - 1 :: sub, position_adr : position_adr + 3]
        # The full-physics state is [time, qpos, qvel, ...]: hinge speeds follow the
        # free joint's 6 velocities.
        hinge_vel = states[:, :, 1 + base.nq + 6 : 1 + base.nq + base.nv]
        speed[chosen] = np.abs(hinge_vel).max(axis=(1, 2))
        # MuJoCo's instability guard resets a simulation, which restarts its clock.
        clock_runs = np.all(np.diff(states[:, :, 0], axis=1) > 0, axis=1)
        finite = np.all(np.isfinite(states), axis=(1, 2)) & np.all(
            np.isfinite(sensors), axis=(1, 2)
        )
        tracked = np.linalg.norm(sensors[:, :, velocity_adr : velocity_adr + 3], axis=-1)
        diverged[chosen] = ~(clock_runs & finite & np.all(tracked <= max_speed, axis=1))
        if refine == 1 and not diverged[0]:  # the nominal case is the first of this call
            walk = states[0, startup_steps * sub :]
            slip = slip_share(base, walk, inputs[0][startup_steps * sub :], SLIP_SPEED)
    names = tuple(c.name for c in cases)
    return Replay(names, origin, position, speed, diverged, slip, spec.block_edge)


def progress_north(
    position: np.ndarray, origin: np.ndarray, block_edge: float = CRAB.block_edge
) -> np.ndarray:
    """Northward displacement in block edges from ``origin`` (3,) to the last of
    ``position`` (..., steps, 3), both in metres."""
    return (position[..., -1, 1] - origin[1]) / block_edge


@dataclasses.dataclass(frozen=True)
class GapReport:
    """What a gait keeps under each perturbation.

    Attributes:
        nominal: nominal progress north, block edges.
        progress: perturbation name to progress north under it.
        retained: perturbation name to progress / nominal (NaN if the gait does not
            walk north, 0 where the perturbed simulation diverged).
        worst: the smallest retained fraction of the one-at-a-time perturbations (NaN
            if none).
        peak_joint_speed: nominal peak hinge speed, rad/s.
        diverged: names of the simulations that diverged (``"nominal"`` among them if
            the gait's own simulation did).
        drawn: the 10th percentile of the retained fractions over the random robots
            (``"draw k"``; NaN if none, or the gait does not walk north).
        slip: the nominal walk's foot slip (``slip_share``).
    """

    nominal: float
    progress: dict[str, float]
    retained: dict[str, float]
    worst: float
    peak_joint_speed: float
    diverged: tuple[str, ...] = ()
    drawn: float = math.nan
    slip: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        def clean(x: float) -> float | None:
            return None if math.isnan(x) else round(x, 4)

        return {
            "nominal_progress": clean(self.nominal),
            "progress": {k: clean(v) for k, v in self.progress.items()},
            "retained": {k: clean(v) for k, v in self.retained.items()},
            "worst_retained": clean(self.worst),
            "drawn_p10_retained": clean(self.drawn),
            "foot_slip": clean(self.slip),
            "peak_joint_speed": clean(self.peak_joint_speed),
            "diverged": list(self.diverged),
        }


def gap_report(result: Replay) -> GapReport:
    """Summarises a ``Replay``: progress and retained fractions per perturbation."""
    north = progress_north(result.position, result.origin, result.block_edge)
    progress = np.where(result.diverged, np.nan, north)
    nominal = float(progress[0])
    walks = nominal >= MIN_PROGRESS  # False for NaN: a diverged gait does not walk
    names = result.names[1:]
    by_name = {name: float(p) for name, p in zip(names, progress[1:], strict=True)}
    retained = {
        name: (0.0 if bad else p / nominal) if walks else math.nan
        for (name, p), bad in zip(by_name.items(), result.diverged[1:], strict=True)
    }
    single = [v for name, v in retained.items() if not is_draw(name)]
    drawn = [v for name, v in retained.items() if is_draw(name)]
    worst = min(single) if walks and single else math.nan
    p10 = float(np.percentile(drawn, 10)) if walks and drawn else math.nan
    diverged = tuple(n for n, bad in zip(result.names, result.diverged, strict=True) if bad)
    speed = float(result.joint_speed[0])
    return GapReport(nominal, by_name, retained, worst, speed, diverged, p10, result.slip)


def is_draw(name: str) -> bool:
    """Whether a perturbation's name is one of the random robots' (``draw_perturbations``)."""
    return name.startswith("draw ")


def _load_run(run: Path) -> tuple[RunDir, dict[str, Any], np.ndarray, int]:
    """A run, its replay facts, best controls and start-up in control steps, checked.

    Raises:
        RunError: a missing or unreadable file, a fact of the wrong type, controls that
            are not finite numbers shaped (steps, 12), or a model that is not the one
            the run was made with.
    """
    opened = RunDir(run, needs=("best_controls.npy", "result.json"))
    facts = opened.record.get("replay")
    if not isinstance(facts, dict):
        raise RunError(f"{opened.file('config.json')}: no replay section")
    substeps, control_hz = facts.get("substeps"), facts.get("control_hz")
    if not isinstance(substeps, int) or isinstance(substeps, bool) or substeps < 1:
        raise RunError(f"{opened.file('config.json')}: replay.substeps must be a whole number >= 1")
    if (
        not isinstance(control_hz, int | float)
        or isinstance(control_hz, bool)
        or not 0 < control_hz < math.inf
    ):
        raise RunError(f"{opened.file('config.json')}: replay.control_hz must be a positive number")
    opened.model_file  # noqa: B018 (the model's sha256 check)
    controls = opened.controls
    if controls.shape[0] < 2:
        raise RunError(f"{opened.file('best_controls.npy')}: needs at least 2 rows of targets")
    config = opened.config
    # The start-up, which the foot slip leaves out, as the run's fitness does.
    startup = min(max(0, round(config.fitness.startup_seconds * control_hz)), len(controls) - 1)
    facts = {**facts, "max_speed": config.simulation.max_speed, "spec": robot_spec(config)}
    return opened, facts, controls, startup


def check_run(run: Path) -> GapReport:
    """The reality-gap check of a run directory's best gait (``best_controls.npy``).

    Raises:
        RunError: the run directory cannot be read (see ``_load_run``).
    """
    opened, facts, controls, startup = _load_run(Path(run))
    try:
        result = replay(
            facts["model_file"],
            controls,
            facts["substeps"],
            facts["control_hz"],
            perturbations=PERTURBATIONS + DRAWN,
            startup_steps=startup,
            max_speed=facts["max_speed"],
            spec=facts["spec"],
        )
    except ValueError as error:  # MuJoCo's XML errors
        raise RunError(f"{run}: {str(error).splitlines()[0] or error}") from None
    _check_replays_to_result(opened, result)
    return gap_report(result)


def _check_replays_to_result(run: RunDir, result: Replay) -> None:
    """The nominal replay must end where the run's ``result.json`` says its best gait
    ended: controls, substeps or timestep edited since would replay another gait."""
    try:
        recorded = np.asarray(run.result["final_xy"], dtype=float).reshape(2)
    except (ValueError, KeyError, TypeError) as error:
        raise RunError(f"{run.file('result.json')}: no readable final_xy ({error})") from None
    replayed = result.position[0, -1, :2] / result.block_edge
    # A best gait that diverged (a run where every gait did) replays to the same end:
    # its worst fitness is the run's finding, not a disagreement of its files.
    if not np.allclose(replayed, recorded, atol=REPLAY_TOLERANCE, equal_nan=True):
        raise RunError(
            f"{run.path}: best_controls.npy does not replay to result.json's final position "
            f"({replayed.round(3).tolist()} against {recorded.round(3).tolist()} block edges); "
            f"the run's files disagree"
        )


def format_report(run: Path, report: GapReport) -> str:
    """A small table of one run's check."""
    lines = [
        f"{run}: nominal progress north {report.nominal:.2f} block edges, "
        f"peak joint speed {report.peak_joint_speed:.2f} rad/s",
        f"  {'perturbation':<16} {'progress':>9} {'retained':>9}",
    ]
    for name, progress in report.progress.items():
        retained = report.retained[name]
        shown = "—" if math.isnan(retained) else f"{100 * retained:.0f} %"
        if name in report.diverged:
            shown = "diverged"
        lines.append(f"  {name:<16} {progress:>9.2f} {shown:>9}")
    worst = "— (does not walk north)" if math.isnan(report.worst) else f"{100 * report.worst:.0f} %"
    lines.append(f"  worst case retained (one at a time): {worst}")
    drawn = "—" if math.isnan(report.drawn) else f"{100 * report.drawn:.0f} %"
    lines.append(f"  10th percentile retained over {len(DRAWN)} random robots: {drawn}")
    slip = "—" if math.isnan(report.slip) else f"{100 * report.slip:.0f} %"
    lines.append(f"  foot slip (contact force on feet sliding > {SLIP_SPEED:g} m/s): {slip}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m gaitjax.analysis.reality_gap",
        description="Replay run directories' best gaits under perturbed physics and report "
        "the northward progress each keeps.",
    )
    parser.add_argument("runs", nargs="+", type=given_path, help="finished run directories")
    parser.add_argument(
        "--json", type=output_file, metavar="FILE", help="also write the figures here"
    )
    args = parser.parse_args(argv)
    prog = parser.prog
    if args.json is not None:
        target = args.json.resolve()
        if any(target.is_relative_to(run.resolve()) for run in args.runs):
            print(f"{prog}: error: --json {args.json} lies inside a run directory", file=sys.stderr)
            return 2
    out = {}
    for run in args.runs:
        try:
            report = check_run(run)
        except (RunError, OSError) as error:
            print(f"{prog}: error: {error}", file=sys.stderr)
            return 2
        print(format_report(run, report))
        out[str(run)] = report.as_dict()
    if args.json is not None:
        try:
            write_json(args.json, out)
        except OSError as error:
            print(f"{prog}: error: cannot write {args.json}: {error.strerror}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
