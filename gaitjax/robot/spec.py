"""A robot spec: what gaitjax needs to know about a legged MJCF model, in one small file.

The paper's method is not about one robot: it targets "multi-legged robots that
exhibit features of symmetry and module repetition" (section 1).  One evolved leg
pattern of k joint functions is deployed to every one of n legs by a coordination of
n direction bits and n phases (section 3.2.1).  A spec says which parts of a model
are those legs, and what the fitness reads::

    name = "crab"
    model = "crab_quadruped.xml"   # beside the spec, or a path relative to it
    torso = "torso"                # the body with the free joint
    tracked_site = "center"        # whose final xy the fitness scores
    control_hz = 125
    substeps = 2                   # physics steps per control step: timestep 1/250 s
    block_edge = 0.1               # metres: the unit of every length of the fitness
    min_height = 1.0               # block edges: the posture penalty's height
    start = [0.0, 0.0]             # block edges: where the tracked site lies at rest
    roles = ["lift", "knee", "twist"]   # optional: what each joint of a leg does

    [sensors]                      # recorded at every control step
    position = "center_pos"        # framepos of tracked_site
    velocity = "center_vel"        # framelinvel of tracked_site (divergence check)
    clock = "clock"                # MuJoCo's clock (its instability guard resets it)

    [legs]                         # in the coordination chromosome's order
    nw = ["nw_lift", "nw_knee", "nw_twist"]   # joints from the torso outwards
    ...

    [actuators]                    # optional: by default each joint's own actuator
    nw = ["nw_lift", "nw_knee", "nw_twist"]

``load_spec`` reads and checks a spec file on its own (types, keys, legs alike);
``check_model`` checks it against the compiled model (every name exists, the torso
has a free joint, the model's actuators are the legs' in leg-major order).  Both
raise ``ValueError`` naming the spec key.  A spec is plain data, not a pytree: the
leg and joint counts are static shapes of every compiled program.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.resources
import math
import os
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np

#: The package's ``assets/`` folder, where the shipped models and specs live.  gaitjax
#: installs as plain files (a wheel is unpacked, ``zip-safe`` is off), so it is a folder.
ASSETS = Path(str(importlib.resources.files("gaitjax").joinpath("assets")))

#: Name of the default robot: the shipped spec ``assets/crab.toml``.
DEFAULT_ROBOT = "crab"

#: Top-level keys of a spec file; ``roles`` and ``actuators`` may be left out.
KEYS = (
    "name",
    "model",
    "torso",
    "tracked_site",
    "control_hz",
    "substeps",
    "block_edge",
    "min_height",
    "start",
    "roles",
    "sensors",
    "legs",
    "actuators",
)
SENSOR_KEYS = ("position", "velocity", "clock")

#: The most legs and joints per leg: shapes, not limits of the method (a centipede of
#: 100 legs would compile, slowly); beyond them a spec is a typo.
MAX_LEGS = 64
MAX_LEG_JOINTS = 32


class Layout(NamedTuple):
    """The static shapes of a robot's gaits.

    Attributes:
        legs: legs of the robot: direction bits and phases of a coordination.
        leg_joints: joints per leg: joint functions of a single-leg pattern.
    """

    legs: int
    leg_joints: int

    @property
    def joints(self) -> int:
        return self.legs * self.leg_joints


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """A legged robot as gaitjax sees it (see the module docstring for the file).

    Attributes:
        name: a short name, shown in reports.
        model_file: the MJCF model, as a path (resolved against the spec's folder).
        torso: the body with the free joint.
        tracked_site: the site whose position the fitness reads.
        sensors: (position, velocity, clock) sensor names.
        legs: leg names, in the order of the coordination chromosome.
        joints: per leg, its joint names from the torso outwards.
        actuators: per leg, the actuators of those joints; empty: each joint's own (the
            one actuator whose transmission is that joint).
        roles: what joint k of every leg does (labels for reports and rules).
        control_hz: control rate, Hz.
        substeps: physics steps per control step.
        block_edge: metres per unit of distance.
        min_height: the posture penalty's height, in block edges.
        start: where the tracked site lies at rest, xy in block edges.
        source: the spec file, or "" for a spec made in Python.
        sha256: hex sha256 of the spec file's bytes ("" for one made in Python).
    """

    name: str
    model_file: Path
    torso: str
    tracked_site: str
    sensors: tuple[str, str, str]
    legs: tuple[str, ...]
    joints: tuple[tuple[str, ...], ...]
    actuators: tuple[tuple[str, ...], ...]
    roles: tuple[str, ...]
    control_hz: int
    substeps: int
    block_edge: float
    min_height: float
    start: tuple[float, float]
    source: str = ""
    sha256: str = ""

    def __post_init__(self):
        # A spec made in Python is checked as a file's is: legs alike, a role a joint.
        joints = {len(leg) for leg in self.joints}
        if len(self.legs) != len(self.joints) or len(joints) != 1:
            raise ValueError("a robot spec gives every leg a name and the same number of joints")
        if len(self.roles) != joints.pop():
            raise ValueError("a robot spec gives one role per joint of a leg")
        if self.actuators and [len(a) for a in self.actuators] != [len(j) for j in self.joints]:
            raise ValueError("a robot spec's actuators are one per joint of every leg")

    @property
    def layout(self) -> Layout:
        """n legs of k joints: k GP trees (or k sine triples) per leg pattern, n
        direction bits and n phases per coordination."""
        return Layout(len(self.legs), len(self.roles))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every actuated joint, leg-major: joint ``k * leg + j`` is joint j of leg ``leg``."""
        return tuple(name for leg in self.joints for name in leg)

    @property
    def position_sensor(self) -> str:
        return self.sensors[0]


def spec_path(robot: str | Path) -> Path:
    """The file a robot setting names: a spec shipped in gaitjax's ``assets/`` by its
    name (``crab``, ``hexapod``), else a path to a TOML file."""
    text = str(robot)
    return ASSETS / f"{text}.toml" if text and _is_shipped_name(text) else Path(text)


def shipped_robots() -> list[str]:
    """Names of the robots shipped in gaitjax's ``assets/``."""
    return sorted(p.stem for p in ASSETS.glob("*.toml"))


def recorded_path(setting: str, shipped: bool) -> str:
    """A file's setting as a run records it: a name of gaitjax's ``assets/`` (``shipped``)
    as it is, any other relative path made absolute against the working directory of
    the moment, so that a run resumed or replayed from another folder finds the file
    it was made with (its sha256 checks that it is the same)."""
    return setting if not setting or shipped else os.path.abspath(setting)


def recorded_robot_name(robot: str) -> str:
    """A robot setting as a run records it (``recorded_path``)."""
    return recorded_path(robot, _is_shipped_name(robot))


def _is_shipped_name(robot: str) -> bool:
    return is_bare_name(robot) and not robot.endswith(".toml")


#: The longest spec file read: the shipped ones are about 1 KB, and a file of megabytes
#: is no spec (it would take seconds to be refused).
SPEC_BYTES = 64 * 1024


def load_spec(robot: str | Path = DEFAULT_ROBOT) -> RobotSpec:
    """Reads and checks a spec file (not yet against its model: ``check_model``).

    Args:
        robot: a shipped robot's name, or the path of a TOML spec.

    Raises:
        ValueError: no such file, unreadable TOML, or a key missing, unknown or of the
            wrong type; the message names the file and the key.
    """
    if not isinstance(robot, str | os.PathLike):
        raise ValueError(f"robot must be a shipped robot's name or a spec's path, got {robot!r}")
    path = spec_path(robot)
    if not str(robot):
        raise ValueError("simulation.robot is empty: name a shipped robot or a spec file")
    if not str(robot).isprintable():  # a newline would split every line that names it
        raise ValueError(f"robot spec {str(robot)!r}: its path holds a control character")
    try:
        if path.exists() and not path.is_file():  # a fifo would hang the read
            kind = "a folder" if path.is_dir() else "no regular file"
            raise ValueError(f"robot spec {path} is {kind}, not a TOML file")
        with open(path, "rb") as file:
            data = file.read(SPEC_BYTES + 1)
        if len(data) > SPEC_BYTES:
            raise ValueError(f"robot spec {path} is longer than {SPEC_BYTES:,} bytes")
    except FileNotFoundError:
        known = ", ".join(shipped_robots())
        raise ValueError(
            f"robot spec not found: {path} (a spec file's path, or a shipped robot: {known})"
        ) from None
    except OSError as error:  # permissions, a folder
        raise ValueError(f"cannot read robot spec {path}: {error.strerror or error}") from None
    return _parse(data, str(path.resolve()))


@functools.lru_cache(maxsize=32)
def _parse(data: bytes, source: str) -> RobotSpec:
    where = source
    try:
        table = tomllib.loads(data.decode("utf-8-sig"))  # an editor's BOM is no error
    except RecursionError:
        raise ValueError(f"{where}: not a TOML robot spec: nested too deeply") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        said = " ".join(str(error).split())
        raise ValueError(f"{where}: not a TOML robot spec: {said}") from None
    return from_table(table, source=source, sha256=hashlib.sha256(data).hexdigest())


def from_table(table: dict[str, Any], source: str = "", sha256: str = "") -> RobotSpec:
    """A spec from the table a TOML file holds (``load_spec``), checked.

    Raises:
        ValueError: as ``load_spec``.
    """
    where = source or "robot spec"

    def fail(key: str, message: str):
        raise ValueError(f"{where}: {key if key.isprintable() else repr(key)}: {message}")

    unknown = sorted(set(table) - set(KEYS))
    if unknown:
        fail(unknown[0], f"unknown key (a spec has {', '.join(KEYS)})")
    for key in KEYS:
        if key not in table and key not in ("roles", "actuators"):
            fail(key, "missing")

    def text(key: str, value: Any) -> str:
        if (
            not isinstance(value, str)
            or not value
            or value != value.strip()
            or not value.isprintable()  # a newline in a name would split reports' lines
        ):
            fail(key, f"must be a name (text without surrounding spaces), got {value!r}")
        return value

    def number(key: str, value: Any, low: float, high: float) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            fail(key, f"must be a number, got {value!r}")
        if not (math.isfinite(value) and low < value <= high):
            fail(key, f"must be more than {low:g} and at most {high:g}, got {value!r}")
        return float(value)

    def whole(key: str, value: Any, high: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
            fail(key, f"must be a whole number from 1 to {high}, got {value!r}")
        return value

    def names(key: str, value: Any) -> tuple[str, ...]:
        if not isinstance(value, list) or not value:
            fail(key, f"must be a list of names, got {value!r}")
        return tuple(text(f"{key}[{i}]", v) for i, v in enumerate(value))

    sensors = table["sensors"]
    if not isinstance(sensors, dict) or set(sensors) != set(SENSOR_KEYS):
        fail("sensors", f"must be a table of exactly {', '.join(SENSOR_KEYS)}")
    legs = table["legs"]
    if not isinstance(legs, dict) or not legs:
        fail("legs", "must be a table of legs, each a list of joint names")
    if len(legs) > MAX_LEGS:
        fail("legs", f"at most {MAX_LEGS} legs, got {len(legs)}")
    for leg in legs:
        text("legs", leg)  # a leg's name, as the spec's other names
    joints = tuple(names(f"legs.{leg}", value) for leg, value in legs.items())
    first = next(iter(legs))
    for leg, leg_joints in zip(legs, joints, strict=True):
        if len(leg_joints) != len(joints[0]):
            fail(
                f"legs.{leg}",
                f"{len(leg_joints)} joints where legs.{first} has {len(joints[0])}: one leg "
                "pattern drives every leg, so all legs have the same joints",
            )
    if len(joints[0]) > MAX_LEG_JOINTS:
        fail(f"legs.{first}", f"at most {MAX_LEG_JOINTS} joints per leg")
    flat = [name for leg in joints for name in leg]
    if len(set(flat)) != len(flat):
        twice = next(name for name in flat if flat.count(name) > 1)
        fail("legs", f"joint {twice!r} is named twice")
    actuators = table.get("actuators")
    if actuators is None:
        actuators_by_leg = None
    else:
        if not isinstance(actuators, dict) or list(actuators) != list(legs):
            fail("actuators", f"must name the actuators of the legs {', '.join(legs)}, in order")
        actuators_by_leg = tuple(names(f"actuators.{leg}", v) for leg, v in actuators.items())
        for leg, leg_joints, leg_actuators in zip(legs, joints, actuators_by_leg, strict=True):
            if len(leg_actuators) != len(leg_joints):
                fail(f"actuators.{leg}", f"one actuator per joint of legs.{leg}")
    roles = table.get("roles")
    roles = (
        tuple(f"joint{k + 1}" for k in range(len(joints[0])))
        if roles is None
        else names("roles", roles)
    )
    if len(roles) != len(joints[0]):
        fail("roles", f"one role per joint of a leg ({len(joints[0])}), got {len(roles)}")
    start = table["start"]
    if not (isinstance(start, list) and len(start) == 2):
        fail("start", f"must be [x, y] in block edges, got {start!r}")
    if start != [0, 0]:
        fail(
            "start",
            f"must be [0.0, 0.0], got {start!r}: the fitness's target, the progress and "
            "the terrains are measured from the arena's origin, so a robot starts there "
            "(place its torso so that the tracked site rests at x = y = 0)",
        )
    model = text("model", table["model"])
    base = Path(source).parent if source else Path.cwd()
    return RobotSpec(
        name=text("name", table["name"]),
        model_file=_model_file(model, base),
        torso=text("torso", table["torso"]),
        tracked_site=text("tracked_site", table["tracked_site"]),
        sensors=tuple(text(f"sensors.{k}", sensors[k]) for k in SENSOR_KEYS),
        legs=tuple(text("legs", leg) for leg in legs),
        joints=joints,
        actuators=actuators_by_leg or (),  # each joint's own: found on loading
        roles=roles,
        control_hz=whole("control_hz", table["control_hz"], 100_000),
        substeps=whole("substeps", table["substeps"], 1000),
        block_edge=number("block_edge", table["block_edge"], 1e-4, 1e3),
        min_height=number("min_height", table["min_height"], 0.0, 1e3),
        start=tuple(number(f"start[{i}]", v, -1e6, 1e6) for i, v in enumerate(start)),
        source=source,
        sha256=sha256,
    )


def _model_file(model: str, base: Path) -> Path:
    """A spec's model: relative to the spec's folder (the shipped specs' is ``ASSETS``),
    so a model beside a copied spec is that copy, whatever its name; a bare name with
    no such file beside the spec is a shipped model's (a copy of ``crab.toml``
    elsewhere still finds ``crab_quadruped.xml``)."""
    beside = base / model
    shipped = ASSETS / model
    if beside.exists() or not is_bare_name(model) or not shipped.is_file():
        return beside
    return shipped


def model_path(model_file: str | Path) -> Path:
    """The file a model setting names: a model shipped in ``ASSETS``, else a path.

    A bare name such as ``crab_quadruped.xml`` means the model shipped with gaitjax,
    even where the working directory holds a file of that name, so a run directory
    that records it stays valid when the checkout moves; ``./crab_quadruped.xml`` is
    the file of the working directory.
    """
    if is_bare_name(model_file) and (ASSETS / str(model_file)).is_file():
        return ASSETS / str(model_file)
    return Path(model_file)


def is_bare_name(setting: str | Path) -> bool:
    """Whether a file setting is a bare name (``crab``, ``hexapod.xml``), which names
    what gaitjax ships, rather than a path (``./hexapod.xml``, ``models/x.xml``)."""
    text = str(setting)
    return bool(text) and os.sep not in text and (os.altsep or os.sep) not in text


# MuJoCo's enumerations, as the ints its model arrays hold.
_HINGE, _SLIDE, _FREE = (
    int(t)
    for t in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_FREE)
)
_BY_JOINT = int(mujoco.mjtTrn.mjTRN_JOINT)
_AFFINE = int(mujoco.mjtBias.mjBIAS_AFFINE)
_SITE = int(mujoco.mjtObj.mjOBJ_SITE)
#: Each spec sensor's MuJoCo type, and its MJCF element.
_SENSOR_TYPES = {
    "position": (int(mujoco.mjtSensor.mjSENS_FRAMEPOS), "framepos"),
    "velocity": (int(mujoco.mjtSensor.mjSENS_FRAMELINVEL), "framelinvel"),
    "clock": (int(mujoco.mjtSensor.mjSENS_CLOCK), "clock"),
}


def check_timestep(spec: RobotSpec, model: mujoco.MjModel) -> None:
    """Checks that the model's timestep makes the spec's ``control_hz`` with its
    ``substeps`` (``gaitjax robot check``; a run derives its substeps from the timestep
    and ``fitness.control_hz``, so a model of another timestep still runs).

    Raises:
        ValueError: it does not, naming the spec key.
    """
    where = spec.source or spec.name
    step = 1.0 / (spec.control_hz * spec.substeps)
    if abs(model.opt.timestep - step) > 1e-9 * step + 1e-12:
        raise ValueError(
            f"{where}: substeps: "
            f"control_hz {spec.control_hz} x substeps {spec.substeps} needs a timestep of "
            f"{step:g} s, the model has {model.opt.timestep:g} s"
        )


def check_model(spec: RobotSpec, model: mujoco.MjModel, path: Path | None = None) -> None:
    """Checks that ``model`` has every part ``spec`` names, as gaitjax uses it.

    Raises:
        ValueError: a joint, actuator, body, site or sensor is missing, the torso has
            no free joint, the model's actuators are not the legs' in leg-major order,
            or the robot does not rest at ``start``; the message names the spec key.
    """
    where = spec.source or spec.name

    def fail(key: str, message: str):
        raise ValueError(f"{where}: {key}: {message} in {path or spec.model_file}")

    def exists(kind: mujoco.mjtObj, name: str) -> int:
        return mujoco.mj_name2id(model, kind, name)

    def name(a: int) -> str:
        return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"

    wanted = []  # the actuators of the legs' joints, leg-major
    given = spec.actuators or tuple((None,) * len(joints) for joints in spec.joints)
    for leg, joints, actuators in zip(spec.legs, spec.joints, given, strict=True):
        for k, (joint, actuator) in enumerate(zip(joints, actuators, strict=True)):
            j = exists(mujoco.mjtObj.mjOBJ_JOINT, joint)
            if j < 0:
                fail(f"legs.{leg}[{k}]", f"no joint named {joint!r}")
            if int(model.jnt_type[j]) not in (_HINGE, _SLIDE):
                fail(f"legs.{leg}[{k}]", f"joint {joint!r} is not a hinge or slide joint")
            driving = [
                a
                for a in range(model.nu)
                if int(model.actuator_trntype[a]) == _BY_JOINT and model.actuator_trnid[a, 0] == j
            ]
            if actuator is None:  # the joint's own actuator
                if len(driving) != 1:
                    fail(
                        f"legs.{leg}[{k}]",
                        f"{len(driving)} actuators drive joint {joint!r}, where one should; "
                        "name each joint's actuator in an [actuators] table",
                    )
                a = driving[0]
            else:
                a = exists(mujoco.mjtObj.mjOBJ_ACTUATOR, actuator)
                if a < 0:
                    fail(f"actuators.{leg}[{k}]", f"no actuator named {actuator!r}")
                if a not in driving:
                    fail(f"actuators.{leg}[{k}]", f"actuator {actuator!r} does not drive {joint!r}")
            servo = (
                int(model.actuator_biastype[a]) == _AFFINE
                and model.actuator_gainprm[a, 0] > 0
                and model.actuator_biasprm[a, 1] == -model.actuator_gainprm[a, 0]
            )
            if not servo:
                fail(
                    f"legs.{leg}[{k}]",
                    f"actuator {name(a)!r} of joint {joint!r} is no position servo (MJCF "
                    "<position>): gaitjax's controls are target angles",
                )
            wanted.append(a)
    others = sorted(set(range(model.nu)) - set(wanted))
    if others:
        fail(
            "legs",
            f"the model's actuators {', '.join(name(a) for a in others)} belong to no leg: "
            "every actuator gets a leg's joint target, so a robot's other actuators (a "
            "head, a tail) must go, or their joints be fixed",
        )
    if wanted != sorted(wanted):
        fail(
            "legs",
            f"the legs' actuators are {', '.join(name(a) for a in wanted)} in the spec's "
            f"order, and {', '.join(name(a) for a in sorted(wanted))} in the model's: list "
            "the legs (and their joints) in the model's order of actuators, or reorder "
            "its <actuator> block (the controls are written in the model's order)",
        )
    body = exists(mujoco.mjtObj.mjOBJ_BODY, spec.torso)
    if body < 0:
        fail("torso", f"no body named {spec.torso!r}")
    first = model.body_jntadr[body]
    own = model.jnt_type[first : first + model.body_jntnum[body]] if first >= 0 else []
    if _FREE not in [int(x) for x in own]:
        fail("torso", f"body {spec.torso!r} has no free joint (a walking robot moves freely)")
    site = exists(mujoco.mjtObj.mjOBJ_SITE, spec.tracked_site)
    if site < 0:
        fail("tracked_site", f"no site named {spec.tracked_site!r}")
    carrier = int(model.site_bodyid[site])
    while carrier not in (body, 0):  # up the tree to the torso, or to the world
        carrier = int(model.body_parentid[carrier])
    if carrier != body:
        fail(
            "tracked_site",
            f"site {spec.tracked_site!r} is not on the torso {spec.torso!r} or a body it "
            "carries: the fitness would track something that does not walk",
        )
    if model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SENSOR:
        fail(
            "sensors",
            'the model disables its sensors (<flag sensor="disable"/>), which the fitness reads',
        )
    for key, sensor in zip(SENSOR_KEYS, spec.sensors, strict=True):
        s = exists(mujoco.mjtObj.mjOBJ_SENSOR, sensor)
        if s < 0:
            fail(f"sensors.{key}", f"no sensor named {sensor!r}")
        kind, element = _SENSOR_TYPES[key]
        if int(model.sensor_type[s]) != kind:
            fail(f"sensors.{key}", f"sensor {sensor!r} is not a {element} sensor")
        reads = int(model.sensor_objtype[s]) == _SITE and model.sensor_objid[s] == site
        if key != "clock" and not reads:
            fail(f"sensors.{key}", f"sensor {sensor!r} does not read site {spec.tracked_site!r}")
        # The fitness reads the site's world position, the divergence test its speed,
        # the reset test the clock, each as it is now: a clipped, relative, delayed or
        # sampled reading would score every gait wrongly, silently.
        altered = [
            attribute
            for attribute, off in (
                ("cutoff", model.sensor_cutoff[s] == 0),
                ("reftype/refname", model.sensor_refid[s] < 0),
                ("delay", not np.any(model.sensor_delay[s])),
                ("interval", not np.any(model.sensor_interval[s])),
                ("nsample", not np.any(model.sensor_history[s])),
            )
            if not off
        ]
        if altered:
            fail(
                f"sensors.{key}",
                f"sensor {sensor!r} sets {', '.join(altered)}: gaitjax reads its plain "
                "world-frame value at every step; remove the attribute",
            )
    from gaitjax.sim.native import at_rest  # physics lives in gaitjax.sim

    rest = at_rest(model).site(spec.tracked_site).xpos[:2] / spec.block_edge
    if not np.allclose(rest, spec.start, atol=1e-6):
        fail(
            "start",
            f"the robot rests at ({rest[0]:.6g}, {rest[1]:.6g}) block edges, not at the "
            "origin: place its torso so that the tracked site rests at x = y = 0",
        )
