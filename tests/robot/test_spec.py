# ruff: noqa: E501 (the table of bad specs keeps one case to a line)
"""Robot specs: the shipped robots load, and every bad spec is refused in one line that
names its key, before anything runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from gaitjax import config as cfg
from gaitjax.robot.model import CRAB, load_robot
from gaitjax.robot.spec import Layout, load_spec, shipped_robots
from tests.shared import ROOT

CRAB_TOML = (ROOT / "gaitjax" / "assets" / "crab.toml").read_text()


def write_spec(tmp_path, old: str = "", new: str = "", name: str = "mine.toml"):
    """The crab's spec with ``old`` replaced by ``new``, written to ``tmp_path``."""
    assert old in CRAB_TOML
    path = tmp_path / name
    path.write_text(CRAB_TOML.replace(old, new, 1))
    return path


def test_the_shipped_robots():
    assert {"crab", "hexapod"} <= set(shipped_robots())
    assert CRAB.layout == Layout(legs=4, leg_joints=3)
    assert load_spec("hexapod").layout == Layout(legs=6, leg_joints=3)


@pytest.mark.parametrize("name", shipped_robots())
def test_every_shipped_robot_loads_and_lies_still(name):
    robot = load_robot(robot=name)
    spec = robot.spec
    actuators = [robot.model.actuator(i).name for i in range(robot.model.nu)]
    assert tuple(actuators) == spec.joint_names  # the shipped robots name them alike
    assert robot.substeps == spec.substeps
    data = mujoco.MjData(robot.model)
    for _ in range(250):  # 1 s, every joint held at 0
        mujoco.mj_step(robot.model, data)
    xy = data.site(spec.tracked_site).xpos[:2] / spec.block_edge
    np.testing.assert_allclose(xy, spec.start, atol=1e-3)


def test_the_hexapod_is_the_crabs_modules():
    """23 blocks of the crab's 0.5 kg each, its servo class on all 18 joints."""
    crab, hexapod = load_robot(), load_robot(robot="hexapod")
    assert sum(hexapod.model.body_mass) == pytest.approx(23 * 0.5)
    for field in ("actuator_gainprm", "actuator_forcerange", "dof_damping", "dof_armature"):
        ours, theirs = getattr(hexapod.model, field), getattr(crab.model, field)
        np.testing.assert_array_equal(
            np.unique(ours[-18:], axis=0), np.unique(theirs[-12:], axis=0)
        )


def test_the_hexapod_can_stand():
    robot = load_robot(robot="hexapod")
    data = mujoco.MjData(robot.model)
    data.ctrl[:] = np.tile([1.0, -0.6, 0.0], 6)  # the crab's standing leg
    for _ in range(500):
        mujoco.mj_step(robot.model, data)
    height = data.site("center").xpos[2] / robot.spec.block_edge
    assert height > robot.spec.min_height + 0.3


def test_setting_the_robot_sets_what_its_spec_gives():
    hexapod = cfg.override(cfg.default_config("gp_coevolution"), {"simulation.robot": "hexapod"})
    assert hexapod.simulation.model_file == "hexapod.xml"
    assert cfg.robot_spec(hexapod).layout.legs == 6
    # Set together, the setting given wins over the spec's.
    both = cfg.override(
        cfg.default_config(), {"simulation.robot": "hexapod", "fitness.min_height": "1.2"}
    )
    assert both.fitness.min_height == 1.2
    # The default robot is the crab, and its configs are those of every committed run.
    assert cfg.default_config().simulation.robot == "crab"
    assert cfg.default_config().simulation.model_file == "crab_quadruped.xml"


def test_a_relative_spec_is_recorded_absolute(tmp_path, monkeypatch):
    write_spec(tmp_path)
    monkeypatch.chdir(tmp_path)
    config = cfg.override(cfg.default_config(), {"simulation.robot": "mine.toml"})
    assert config.simulation.robot == str(tmp_path / "mine.toml")
    monkeypatch.chdir("/")
    assert cfg.robot_spec(config).layout == CRAB.layout


#: The crab's actuators as a spec table, with ``{}`` for the north-west leg's.
ACTUATORS = (
    '[actuators]\nnw = [{}]\nne = ["ne_lift", "ne_knee", "ne_twist"]\n'
    'sw = ["sw_lift", "sw_knee", "sw_twist"]\nse = ["se_lift", "se_knee", "se_twist"]\n\n[legs]'
)
NW = 'nw = ["nw_lift", "nw_knee", "nw_twist"]'
NE = 'ne = ["ne_lift", "ne_knee", "ne_twist"]'

#: (what to change in the crab's spec, what the one line must say): a table, one case
#: a line.
BAD_SPECS = {
    "missing joint": ('"nw_knee", "nw_twist"]', '"nw_kne", "nw_twist"]', r"legs\.nw\[1\]: no joint named 'nw_kne'"),
    "unequal legs": ('ne = ["ne_lift", "ne_knee", "ne_twist"]', 'ne = ["ne_lift", "ne_knee"]', r"legs\.ne: 2 joints where legs\.nw has 3"),
    "no free joint": ('torso = "torso"', 'torso = "nw_block1"', r"torso: body 'nw_block1' has no free joint"),
    "missing sensor": ('position = "center_pos"', 'position = "centre_pos"', r"sensors\.position: no sensor named 'centre_pos'"),
    "missing site": ('tracked_site = "center"', 'tracked_site = "middle"', r"tracked_site: no site named 'middle'"),
    "missing actuator": ("[legs]", ACTUATORS.format('"nw_lift", "nw_knee", "nw_twst"'), r"actuators\.nw\[2\]: no actuator named 'nw_twst'"),
    "wrong actuator": ("[legs]", ACTUATORS.format('"nw_knee", "nw_lift", "nw_twist"'), r"actuators\.nw\[0\]: actuator 'nw_knee' does not drive 'nw_lift'"),
    "legs out of the model's order": (f"{NW}\n{NE}", f"{NE}\n{NW}", r"legs: the legs' actuators are ne_lift, .* in the spec's order, and nw_lift, .* in the model's"),
    "unknown key": ("[sensors]", 'leggs = 4\n\n[sensors]', r"leggs: unknown key"),
    "missing key": ('block_edge = 0.1 ', "", r"block_edge: missing"),
    "wrong type": ("control_hz = 125", 'control_hz = "125"', r"control_hz: must be a whole number"),
    "a joint twice": ('"sw_lift", "sw_knee"', '"nw_lift", "sw_knee"', r"legs: joint 'nw_lift' is named twice"),
    "no such model": ('model = "crab_quadruped.xml"', 'model = "crab.xml"', r"mine\.toml: model: model file not found: .*crab\.xml"),
    "not TOML": ("[sensors]", "[sensors", r"not a TOML robot spec"),
    "a leg's name of two lines": (NW, NW.replace("nw", '"n\\nw"', 1), r"legs: must be a name .*got 'n\\nw'"),
    "a name that writes a heading": ('name = "crab"', 'name = "crab\\n# INJECTED"', r"name: must be a name"),
    "start elsewhere": ("start = [0.0, 0.0]", "start = [0.0, 5.0]", r"start: must be \[0.0, 0.0\], got \[0.0, 5.0\]: the fitness.s target"),
}  # fmt: skip


@pytest.mark.parametrize("case", BAD_SPECS)
def test_a_bad_spec_is_refused_naming_its_key(case, tmp_path):
    old, new, message = BAD_SPECS[case]
    path = write_spec(tmp_path, old, new)
    with pytest.raises((ValueError, FileNotFoundError), match=message) as error:
        cfg.robot_of(cfg.override(cfg.default_config(), {"simulation.robot": str(path)}))
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("case", ["missing joint", "unknown key"])
def test_a_run_with_a_bad_spec_stops_before_anything_runs(case, tmp_path):
    old, new, message = BAD_SPECS[case]
    path = write_spec(tmp_path, old, new)
    out = tmp_path / "run"
    command = [sys.executable, "-m", "gaitjax", "run", "--algo", "sine", "--scale", "smoke"]
    command += ["--set", f"simulation.robot={path}", "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert path.name in done.stderr
    assert not out.exists()


def test_robot_check_prints_the_legs_and_refuses_a_bad_spec(tmp_path):
    command = [sys.executable, "-m", "gaitjax", "robot", "check"]
    done = subprocess.run([*command, "hexapod"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "6 legs of 3 joints" in done.stdout and "nc: nc_lift, nc_knee, nc_twist" in done.stdout
    assert done.stdout.strip().endswith("ok")
    bad = write_spec(tmp_path, *BAD_SPECS["no free joint"][:2])
    done = subprocess.run([*command, str(bad)], capture_output=True, text=True)
    assert done.returncode == 2
    assert (
        done.stderr.count("\n") == 1 and "torso: body 'nw_block1' has no free joint" in done.stderr
    )


def test_a_run_on_a_spec_of_ones_own_replays_and_knows_its_spec(tmp_path, monkeypatch):
    """The run records the spec's absolute path and sha256; it replays from its own
    directory wherever the command starts, and refuses a spec edited since."""
    from gaitjax.analysis.replay import replay_run
    from gaitjax.cli.run import main
    from gaitjax.errors import RunError

    spec = write_spec(tmp_path, 'name = "crab"', 'name = "mine"')
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "run"
    argv = ["--algo", "sine", "--scale", "smoke", "--set", "simulation.robot=mine.toml"]
    assert main([*argv, "--out", str(run), "--quiet"]) == 0
    record = json.loads((run / "config.json").read_text())
    assert record["config"]["simulation"]["robot"] == str(spec)
    assert record["replay"]["robot_sha256"] == load_spec(spec).sha256
    monkeypatch.chdir("/")
    assert replay_run(run).bit_for_bit
    spec.write_text(spec.read_text() + "\n# edited\n")
    with pytest.raises(RunError, match="the robot spec .* changed since the run"):
        replay_run(run)


#: Edits of the crab's model, and what its spec's check must say.
BAD_MODELS = {
    "a motor, not a servo": (
        '<position name="nw_knee" joint="nw_knee" class="servo"/>',
        '<motor name="nw_knee" joint="nw_knee" gear="1"/>',
        r"legs\.nw\[1\]: actuator 'nw_knee' of joint 'nw_knee' is no position servo",
    ),
    "two actuators on a joint": (
        "  </actuator>",
        '    <position name="extra" joint="se_twist" class="servo"/>\n  </actuator>',
        r"legs\.se\[2\]: 2 actuators drive joint 'se_twist', where one should",
    ),
    "resting elsewhere": ('<body name="torso" pos="0 0 0.05">', '<body name="torso" pos="0.3 0 0.05">', r"start: the robot rests at \(3, 0\) block edges, not at the origin"),
    "a site of the world": ('    <body name="torso"', '    <site name="fixed" pos="0 0 0.05"/>\n    <body name="torso"', None),
    "dropped from the air": ('<body name="torso" pos="0 0 0.05">', '<body name="torso" pos="0 0 0.45">', None),
    "a clipped position": ('objname="center"/>', 'objname="center" cutoff="0.06"/>', r"sensors\.position: sensor 'center_pos' sets cutoff"),
    "a position relative to the torso": ('<framepos name="center_pos" objtype="site" objname="center"/>', '<framepos name="center_pos" objtype="site" objname="center" reftype="body" refname="torso"/>', r"sensors\.position: sensor 'center_pos' sets reftype/refname"),
    "sensors disabled": ('<flag eulerdamp="disable"/>', '<flag eulerdamp="disable" sensor="disable"/>', r"sensors: the model disables its sensors"),
    "a clipped clock": ('<clock name="clock"/>', '<clock name="clock" cutoff="0.5"/>', r"sensors\.clock: sensor 'clock' sets cutoff"),
    "a delayed velocity": ('<framelinvel name="center_vel" objtype="site" objname="center"/>', '<framelinvel name="center_vel" objtype="site" objname="center" nsample="2" delay="0.004"/>', r"sensors\.velocity: sensor 'center_vel' sets delay, nsample"),
}  # fmt: skip


@pytest.mark.parametrize("case", BAD_MODELS)
def test_a_model_that_is_no_robot_of_servos_is_refused(case, tmp_path):
    old, new, message = BAD_MODELS[case]
    text = (ROOT / "gaitjax" / "assets" / "crab_quadruped.xml").read_text()
    assert old in text
    (tmp_path / "edited.xml").write_text(text.replace(old, new))
    spec = write_spec(tmp_path, 'model = "crab_quadruped.xml"', 'model = "edited.xml"')
    if case == "a site of the world":
        spec.write_text(
            spec.read_text().replace('tracked_site = "center"', 'tracked_site = "fixed"')
        )
        message = r"tracked_site: site 'fixed' is not on the torso 'torso' or a body it carries"
    if message is None:  # it loads, and the check's rest shows the fall
        done = subprocess.run(
            [sys.executable, "-m", "gaitjax", "robot", "check", str(spec)],
            capture_output=True,
            text=True,
        )
        assert done.returncode == 2 and "does not lie still" in done.stderr, done.stderr
        return
    with pytest.raises(ValueError, match=message):
        load_robot(robot=spec)


def test_an_actuator_of_no_leg_is_refused(tmp_path):
    text = (ROOT / "gaitjax" / "assets" / "crab_quadruped.xml").read_text()
    extra = '    <position name="tail" joint="se_twist" class="servo"/>\n  </actuator>'
    (tmp_path / "edited.xml").write_text(text.replace("  </actuator>", extra))
    table = ACTUATORS.format('"nw_lift", "nw_knee", "nw_twist"')
    spec = write_spec(tmp_path, "[legs]", table)
    spec.write_text(
        spec.read_text().replace('model = "crab_quadruped.xml"', 'model = "edited.xml"')
    )
    with pytest.raises(ValueError, match=r"legs: the model's actuators tail belong to no leg"):
        load_robot(robot=spec)


def test_a_model_beside_a_copied_spec_is_that_copy(tmp_path):
    """A spec's model is relative to the spec's folder, even where it has a shipped
    model's name: the copy, edited, is the robot, not the model shipped."""
    text = (ROOT / "gaitjax" / "assets" / "crab_quadruped.xml").read_text()
    heavier = text.replace('mass="2.5"', 'mass="3.5"')
    (tmp_path / "crab_quadruped.xml").write_text(heavier)
    spec = write_spec(tmp_path)
    robot = load_robot(robot=spec)
    assert robot.model_file == tmp_path / "crab_quadruped.xml"
    assert sum(robot.model.body_mass) == pytest.approx(9.5)
    config = cfg.override(cfg.default_config(), {"simulation.robot": str(spec)})
    assert config.simulation.model_file == str(tmp_path / "crab_quadruped.xml")


@pytest.mark.parametrize(
    "robot, message",
    [(None, "robot must be a shipped robot's name or a spec's path"), (123, "got 123")],
)
def test_a_robot_that_is_no_name_is_refused_by_the_api(robot, message):
    with pytest.raises(ValueError, match=message):
        load_spec(robot)


def test_a_spec_that_is_a_fifo_or_nested_too_deep_is_one_line(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.toml")
    with pytest.raises(ValueError, match="is no regular file"):
        load_spec(tmp_path / "fifo.toml")
    (tmp_path / "deep.toml").write_text("name = " + "[" * 600 + "]" * 600 + "\n")
    with pytest.raises(ValueError, match="nested too deeply"):
        load_spec(tmp_path / "deep.toml")
    (tmp_path / "bom.toml").write_bytes(b"\xef\xbb\xbf" + CRAB_TOML.encode())
    assert load_spec(tmp_path / "bom.toml").layout == CRAB.layout


def test_a_grid_passes_a_relative_spec_on_as_the_runs_record_it(tmp_path):
    """The grid's runs start in the checkout: a spec named relative to where the grid
    started is passed on absolute; a spec whose model is missing stops it at once."""
    write_spec(tmp_path, 'name = "crab"', 'name = "mine"')
    command = [sys.executable, "-m", "gaitjax", "grid", "--scale", "smoke", "--seeds", "1"]
    command += ["--algos", "sine", "--jobs", "1", "--results", str(tmp_path / "runs")]
    command += ["--set", "evolution.generations=2"]
    done = subprocess.run(
        [*command, "--set", "simulation.robot=mine.toml"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "runs/smoke/sine/seed0/config.json").read_text())
    assert record["config"]["simulation"]["robot"] == str(tmp_path / "mine.toml")
    write_spec(tmp_path, 'model = "crab_quadruped.xml"', 'model = "gone.xml"', "gone.toml")
    done = subprocess.run(
        [*command, "--set", "simulation.robot=gone.toml", "--results", str(tmp_path / "other")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert done.returncode == 2 and "model: model file not found" in done.stderr, done.stderr
    assert done.stderr.count("\n") <= 2 and not (tmp_path / "other").exists()


def test_a_spec_path_holding_a_newline_is_refused(tmp_path):
    folder = tmp_path / "new\nline"
    folder.mkdir()
    spec = write_spec(folder, 'name = "crab"', 'name = "crab"')
    with pytest.raises(ValueError, match="control character") as error:
        load_spec(str(spec))
    assert "\n" not in str(error.value)


def test_a_model_including_a_fifo_is_refused_not_waited_on(tmp_path):
    text = (ROOT / "gaitjax" / "assets" / "crab_quadruped.xml").read_text()
    (tmp_path / "edited.xml").write_text(
        text.replace("  <sensor>", '  <include file="part.xml"/>\n  <sensor>')
    )
    os.mkfifo(tmp_path / "part.xml")
    spec = write_spec(tmp_path, 'model = "crab_quadruped.xml"', 'model = "edited.xml"')
    with pytest.raises(ValueError, match=r"the file .*part\.xml it names is no regular file"):
        load_robot(robot=spec)


def test_a_spec_of_megabytes_is_refused_before_it_is_parsed(tmp_path):
    spec = write_spec(tmp_path, 'name = "crab"', 'name = "crab"\n' + "# x\n" * 300_000)
    with pytest.raises(ValueError, match="longer than 65,536 bytes"):
        load_spec(str(spec))


@pytest.mark.parametrize(
    "addition",
    [
        '<include file="sub/a.xml"/>',  # which includes fifo2, looked up beside the model
        '<!-- a -- b --><include file="fifo2"/>',  # XML that strict parsers refuse
        '<asset><texture name="sky" type="skybox" fileright="fifo2" fileleft="fifo2" '
        'fileup="fifo2" filedown="fifo2" filefront="fifo2" fileback="fifo2"/></asset>',
    ],
    ids=["nested include", "odd comment", "cube texture"],
)
def test_a_fifo_named_anywhere_in_a_model_is_refused(addition, tmp_path):
    text = (ROOT / "gaitjax" / "assets" / "crab_quadruped.xml").read_text()
    (tmp_path / "edited.xml").write_text(
        text.replace("  <worldbody>", f"  {addition}\n  <worldbody>")
    )
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.xml").write_text('<mujoco><include file="fifo2"/></mujoco>')
    os.mkfifo(tmp_path / "fifo2")
    spec = write_spec(tmp_path, 'model = "crab_quadruped.xml"', 'model = "edited.xml"')
    with pytest.raises(ValueError, match=r"fifo2 it names is no regular file"):
        load_robot(robot=spec)
