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
import os
import re
import stat
from pathlib import Path

import mujoco
import numpy as np

from gaitjax.robot.spec import (
    ASSETS,
    DEFAULT_ROBOT,
    RobotSpec,
    check_model,
    is_bare_name,
    load_spec,
    model_path,
    recorded_path,
)

#: Name of the default model in ``ASSETS``; run files record models by such names.
DEFAULT_MODEL = "crab_quadruped.xml"

#: Default model file, shipped in the package's ``assets/`` folder.
DEFAULT_MODEL_FILE = ASSETS / DEFAULT_MODEL

#: The default robot, the paper's crab (``assets/crab.toml``).  Code that serves any
#: robot reads ``Robot.spec``; the names below are the crab's, for scripts and tests
#: about it.
CRAB = load_spec(DEFAULT_ROBOT)

#: Edge of one cube block in metres; fitness distances are measured in block edges.
BLOCK_EDGE = CRAB.block_edge

#: Control rate of the paper's simulator (section 3.3.1, footnote 3).
CONTROL_HZ = CRAB.control_hz

#: The crab's legs in the order of the coordination chromosome ``[d1..d4 | phi1..phi4]``.
LEGS = CRAB.legs

#: Joints of one of the crab's legs from the torso outwards; see the model's header.
LEG_JOINTS = CRAB.roles

#: The crab's 12 actuated joints, leg-major: joint ``3 * leg + k`` is joint k of leg ``leg``.
JOINT_NAMES = CRAB.joint_names

#: The site at the centre of the central torso block, whose position the fitness reads.
TRACKED_SITE = CRAB.tracked_site

#: Sensors the simulators record at every physics step, in this order.
SENSORS = CRAB.sensors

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
        substeps: physics steps per control step.
        terrain: the arena built onto the model (``gaitjax.robot.terrain``).
        spec: what its parts are (``gaitjax.robot.spec``): legs, joints, sensors.
    """

    model: mujoco.MjModel
    model_file: Path
    substeps: int
    terrain: str = "flat"
    spec: RobotSpec = CRAB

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


def recorded_model_name(model_file: str) -> str:
    """A model setting as a run records it: a name shipped in ``ASSETS`` as it is, any
    other relative path made absolute against the working directory of the moment.

    A run resumed or replayed from another folder then finds the file the run was
    made with (its sha256 checks that it is the same), instead of one of that name
    beside wherever the command happens to start.
    """
    shipped = is_bare_name(model_file) and (ASSETS / model_file).is_file()
    return recorded_path(model_file, shipped)


def model_sha256(path: str | Path) -> str:
    """Hex sha256 of a model, recorded with every run: of its file's bytes, and where it
    names other files (an ``<include>``, a mesh, a texture), of theirs too, each with
    its path relative to the model's folder: an edit to an included file changes the
    physics as surely as one to the model.  (A model of one file hashes as its bytes
    alone, as before included files counted.)"""
    path = Path(path)
    digest = hashlib.sha256(path.read_bytes())
    others = referenced_files(path)
    if not others:
        return digest.hexdigest()
    whole = hashlib.sha256(digest.digest())
    for other in others:
        name = os.path.relpath(other, path.parent)
        whole.update(name.encode("utf-8", "surrogateescape") + b"\0")
        whole.update(hashlib.sha256(other.read_bytes()).digest())
    return whole.hexdigest()


def load_robot(
    model_file: str | Path | None = None,
    control_hz: int | None = None,
    orientation: bool = False,
    terrain: str = "flat",
    robot: RobotSpec | str = DEFAULT_ROBOT,
) -> Robot:
    """Loads a robot's model and checks it against its spec.

    Args:
        model_file: path of an MJCF file with the parts the spec names, or the name of a
            model in ``ASSETS`` (see ``model_path``); None: the spec's own model.
        control_hz: control rate; the model's timestep must divide its period.  None:
            the spec's.
        orientation: also record the tracked site's orientation
            (``ORIENTATION_SENSOR``), for tasks scored on the torso's yaw.
        terrain: the arena (``gaitjax.robot.terrain``): ``flat`` is the model file's own.
        robot: the robot's spec, or a shipped robot's name or a spec file's path
            (``gaitjax.robot.spec.load_spec``).

    Returns:
        The loaded ``Robot``.

    Raises:
        FileNotFoundError: the model file does not exist.
        ValueError: the spec is unreadable, the model does not have the joints,
            actuators, site or sensors that its spec names, or its timestep does not
            divide the control period.
    """
    spec = robot if isinstance(robot, RobotSpec) else load_spec(robot)
    model_file = spec.model_file if model_file is None else model_file
    own = model_path(model_file) == spec.model_file  # named by the spec's key ``model``
    control_hz = spec.control_hz if control_hz is None else control_hz
    if isinstance(control_hz, bool) or not isinstance(control_hz, int) or control_hz < 1:
        raise ValueError(f"control_hz must be a whole number of at least 1, got {control_hz!r}")
    path = model_path(model_file)
    if not path.is_file():
        where = f"{spec.source or spec.name}: model: " if own else ""
        what = "no regular file" if path.exists() else "not found"
        raise FileNotFoundError(f"{where}model file {what}: {path}")
    _check_referenced_files(path)
    try:
        model = _compile(path, orientation, terrain, spec)
    except ValueError as error:  # MuJoCo's XML errors arrive as ValueError
        said = " ".join(str(error).split())
        raise ValueError(f"cannot load model {path}: {said}") from None  # one line
    check_model(spec, model, path)
    ratio = 1.0 / (control_hz * model.opt.timestep)
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > 1e-6:
        raise ValueError(
            f"{path}: timestep {model.opt.timestep} s does not divide the control period "
            f"1/{control_hz} s"
        )
    return Robot(model=model, model_file=path, substeps=substeps, terrain=terrain, spec=spec)


#: The most of a model file searched for the files it names (the shipped ones: 10 KB).
TEXT_LIMIT = 16 * 2**20

#: An attribute naming a file in MJCF: ``file``, and a cube texture's ``fileright`` etc.
_FILE_ATTRIBUTE = re.compile(r"""\bfile\w*\s*=\s*(["'])(.*?)\1""", re.DOTALL)
#: The compiler's folders that asset files are looked up in.
_ASSET_FOLDER = re.compile(r"""\b(?:meshdir|texturedir|assetdir)\s*=\s*(["'])(.*?)\1""")


def _check_referenced_files(path: Path) -> None:
    """Refuses a model whose files include a fifo or a device (``referenced_files``)."""
    referenced_files(path)


def referenced_files(path: Path) -> list[Path]:
    """The regular files a model names (an ``<include>``, a mesh, a texture, a height
    field), sorted; a fifo or a device among them is refused: MuJoCo would open it and
    wait for a writer for ever, or read without end.  The files are found in the text
    itself, not through an XML parser (MuJoCo reads what some parsers refuse), and
    looked up where MuJoCo may look: beside the main model, beside the file naming
    them, and in the compiler's asset folders.  Included XML files are searched in turn.

    Raises:
        ValueError: naming the file and the model.
    """
    path = Path(path)
    base, seen, todo, found = path.parent, {path}, [path], set()
    while todo:
        current = todo.pop()
        try:
            with open(current, "rb") as file:
                text = file.read(TEXT_LIMIT).decode("utf-8", "replace")
        except OSError:
            continue  # MuJoCo's own load says what is wrong, in one line
        folders = [base / m.group(2) for m in _ASSET_FOLDER.finditer(text)]
        for match in _FILE_ATTRIBUTE.finditer(text):
            name = match.group(2)
            for candidate in {base / name, current.parent / name, *(f / name for f in folders)}:
                try:
                    mode = candidate.stat().st_mode
                except (OSError, ValueError):
                    continue
                if stat.S_ISREG(mode):
                    found.add(candidate)
                    if candidate.suffix.lower() == ".xml" and candidate not in seen:
                        seen.add(candidate)
                        todo.append(candidate)
                elif not stat.S_ISDIR(mode):
                    raise ValueError(
                        f"cannot load model {path}: the file {candidate} it names is no "
                        "regular file (a fifo or a device)"
                    )
    return sorted(found - {path})


def _compile(path: Path, orientation: bool, terrain: str, robot: RobotSpec) -> mujoco.MjModel:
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
            objname=robot.tracked_site,
        )
    build_terrain(spec, terrain, robot.block_edge)
    return spec.compile()


def initial_state(model: mujoco.MjModel) -> np.ndarray:
    """The full physics state of the robot lying flat at rest (``mjSTATE_FULLPHYSICS``)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state
