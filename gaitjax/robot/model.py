"""The crab-like quadruped of Černý & Kubalík (section 2, Fig. 2) as a MuJoCo model.

The model ships as package data, ``gaitjax/assets/crab_quadruped.xml`` (the repository's
``assets/`` links to it); its header comment describes the
blocks, the legs and what every joint does.  This module names the parts the rest
of gaitjax relies on (joint order, the tracked site, the sensors) and loads the
model with checks, so that a wrong or edited model fails with a clear message
instead of a silent mismatch.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import os
from pathlib import Path

import mujoco
import numpy as np

#: The package's ``assets/`` folder, where the shipped models live.  gaitjax installs as
#: plain files (a wheel is unpacked, ``zip-safe`` is off), so the resource is a folder.
ASSETS = Path(str(importlib.resources.files("gaitjax").joinpath("assets")))

#: Name of the default model in ``ASSETS``; run files record models by such names.
DEFAULT_MODEL = "crab_quadruped.xml"

#: Default model file, shipped in the package's ``assets/`` folder.
DEFAULT_MODEL_FILE = ASSETS / DEFAULT_MODEL

#: Edge of one cube block in metres; fitness distances are measured in block edges.
BLOCK_EDGE = 0.1

#: Control rate of the paper's simulator (section 3.3.1, footnote 3).
CONTROL_HZ = 125

#: Legs in the order of the coordination chromosome ``[d1..d4 | phi1..phi4]``:
#: north-west, north-east (the side facing the walking direction), south-west, south-east.
LEGS = ("nw", "ne", "sw", "se")

#: Joints of one leg from the torso outwards; see the model's header comment.
LEG_JOINTS = ("lift", "knee", "twist")

#: All 12 actuated joints, leg-major: joint ``3 * leg + k`` is joint ``k`` of leg ``leg``.
JOINT_NAMES = tuple(f"{leg}_{joint}" for leg in LEGS for joint in LEG_JOINTS)

#: The site at the centre of the central torso block, whose position the fitness reads.
TRACKED_SITE = "center"

#: Sensors the simulators record at every physics step, in this order.
SENSORS = ("center_pos", "center_vel", "clock")

#: The tracked site's orientation (a unit quaternion), added to the model where a task
#: needs the torso's yaw (``load_robot(orientation=True)``).  It is added when loading,
#: not written in the model file, so that the paper's task runs the very model, and
#: the very compiled programs, that its committed runs were made with; a sensor reads
#: the state and changes no physics (``tests/robot/test_tasks.py`` checks this).
ORIENTATION_SENSOR = "center_quat"

#: Joint limits of the blocks' arms (section 2).
JOINT_LIMIT = np.pi / 2

#: No-load speed of the joints' servo, rad/s: ROBOTIS Dynamixel MX-64 e-Manual
#: (specifications), 63 rpm at 12 V.  The model's damping makes it the servo's top speed.
SERVO_SPEED = 63 * 2 * np.pi / 60

#: The fastest joint cadence the controllers may ask for, Hz: one swing over half the
#: joint range (pi/2 rad, from -pi/4 to +pi/4, the mean amplitude of a random sine
#: gene) and back at the servo's no-load speed, 2 x (pi/2) / SERVO_SPEED = 0.476 s, is
#: SERVO_SPEED / pi = 2.10 Hz.  Faster, the servo covers less than half its range per
#: swing, and the target's shape is lost to the speed limit.  The sine frequencies and
#: the GP leg patterns' evolved cadence share it (Table 1's GP-against-sine question
#: then compares functions, not cadences).
MAX_CADENCE = SERVO_SPEED / np.pi

#: The slowest evolved GP cadence, Hz: one cycle per 10 s walk (section 5.1); slower,
#: a leg pattern never repeats within the walk.
MIN_CADENCE = 0.1


@dataclasses.dataclass(frozen=True)
class Robot:
    """A loaded robot model and the facts about it that simulation needs.

    Attributes:
        model: the compiled MuJoCo model.
        model_file: where it was loaded from.
        substeps: physics steps per control step (control at ``CONTROL_HZ``).
        terrain: the arena built onto the model (``gaitjax.robot.terrain``).
    """

    model: mujoco.MjModel
    model_file: Path
    substeps: int
    terrain: str = "flat"

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def control_dt(self) -> float:
        return self.timestep * self.substeps

    def has_sensor(self, name: str) -> bool:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name) >= 0

    def sensor_slice(self, name: str) -> slice:
        """Columns of ``sensordata`` that hold sensor ``name``."""
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        adr, dim = int(self.model.sensor_adr[i]), int(self.model.sensor_dim[i])
        return slice(adr, adr + dim)


def model_path(model_file: str | Path) -> Path:
    """The file a model setting names: a model shipped in ``ASSETS``, else a path.

    A bare name such as ``crab_quadruped.xml`` means the model shipped with gaitjax,
    even where the working directory holds a file of that name, so a run directory
    that records it stays valid when the checkout moves.
    """
    path = Path(model_file)
    if len(path.parts) == 1 and (ASSETS / path).is_file():
        return ASSETS / path
    return path


def recorded_model_name(model_file: str) -> str:
    """A model setting as a run records it: a name shipped in ``ASSETS`` as it is, any
    other relative path made absolute against the working directory of the moment.

    A run resumed or replayed from another folder then finds the file the run was
    made with (its sha256 checks that it is the same), instead of one of that name
    beside wherever the command happens to start.
    """
    if not model_file or len(Path(model_file).parts) == 1 and (ASSETS / model_file).is_file():
        return model_file
    return os.path.abspath(model_file)


def model_sha256(path: str | Path) -> str:
    """Hex sha256 of a model file's bytes, recorded with every run."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_robot(
    model_file: str | Path = DEFAULT_MODEL,
    control_hz: int = CONTROL_HZ,
    orientation: bool = False,
    terrain: str = "flat",
) -> Robot:
    """Loads and checks the quadruped model.

    Args:
        model_file: path of an MJCF file with the layout of ``assets/crab_quadruped.xml``,
            or the name of a model in ``ASSETS`` (see ``model_path``).
        control_hz: control rate; the model's timestep must divide its period.
        orientation: also record the tracked site's orientation
            (``ORIENTATION_SENSOR``), for tasks scored on the torso's yaw.
        terrain: the arena (``gaitjax.robot.terrain``): ``flat`` is the model file's own.

    Returns:
        The loaded ``Robot``.

    Raises:
        FileNotFoundError: the model file does not exist.
        ValueError: the model does not have the joints, actuators, site or sensors that
            gaitjax needs, or its timestep does not divide the control period.
    """
    path = model_path(model_file)
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    try:
        model = _compile(path, orientation, terrain)
    except ValueError as error:  # MuJoCo's XML errors arrive as ValueError
        said = " ".join(str(error).split())
        raise ValueError(f"cannot load model {path}: {said}") from None  # one line
    _check_model(model, path)
    ratio = 1.0 / (control_hz * model.opt.timestep)
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > 1e-6:
        raise ValueError(
            f"{path}: timestep {model.opt.timestep} s does not divide the control period "
            f"1/{control_hz} s"
        )
    return Robot(model=model, model_file=path, substeps=substeps, terrain=terrain)


def _check_model(model: mujoco.MjModel, path: Path) -> None:
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)]
    if tuple(names) != JOINT_NAMES:
        raise ValueError(f"{path}: actuators must be {JOINT_NAMES}, found {tuple(names)}")
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TRACKED_SITE) < 0:
        raise ValueError(f"{path}: no site named {TRACKED_SITE!r} to track")
    for name in SENSORS:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name) < 0:
            raise ValueError(f"{path}: no sensor named {name!r}")


def _compile(path: Path, orientation: bool, terrain: str) -> mujoco.MjModel:
    from gaitjax.robot.terrain import build_terrain, parse_terrain

    model = mujoco.MjModel.from_xml_path(str(path))
    recorded = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, ORIENTATION_SENSOR) >= 0
    orientation = orientation and not recorded  # a model of the user's own may record it
    if not orientation and parse_terrain(terrain)[0] == "flat":
        return model  # the model file as it is: the paper's runs compile exactly this
    spec = mujoco.MjSpec.from_file(str(path))
    if orientation:
        spec.add_sensor(
            name=ORIENTATION_SENSOR,
            type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=TRACKED_SITE,
        )
    build_terrain(spec, terrain, BLOCK_EDGE)
    return spec.compile()


def initial_state(model: mujoco.MjModel) -> np.ndarray:
    """The full physics state of the robot lying flat at rest (``mjSTATE_FULLPHYSICS``)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state
