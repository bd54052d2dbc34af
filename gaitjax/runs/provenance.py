"""Where a run comes from: package versions, the code's commit, the model's sha256.

``run_record`` is what a run's ``config.json`` holds: enough to re-simulate its result
in plain MuJoCo and to tell whether a checkout can resume it.
"""

from __future__ import annotations

import importlib.metadata
import subprocess
from pathlib import Path
from typing import Any

from gaitjax import config as cfg
from gaitjax.errors import UsageError
from gaitjax.robot.model import Robot, model_sha256
from gaitjax.runs.reader import RunDir

PACKAGES = ("gaitjax", "jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy", "orbax-checkpoint")


def versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


#: The committed results, relative to the checkout: outputs, whatever they hold.
RESULTS = "experiments/results"


def code_version() -> dict[str, Any]:
    """The git commit of gaitjax's checkout and whether it has uncommitted changes.

    ``{"commit": None, "dirty": None}`` where gaitjax is not a git checkout (an
    installed wheel) or git is missing.
    """
    root = Path(__file__).resolve().parents[2]  # gaitjax/runs/provenance.py: the checkout

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, check=True
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        # Run directories and logs are outputs, not code: only tracked files count, and
        # not the committed results (a rerun that replaces them must not count as a
        # change of the code that makes the next one).
        dirty = bool(
            git("status", "--porcelain", "--untracked-files=no", "--", ".", f":(exclude){RESULTS}")
        )
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}


def run_record(config: cfg.Config, robot: Robot, backend: str) -> dict[str, Any]:
    """Everything ``config.json`` holds: enough to re-simulate a result in plain MuJoCo.

    The model is recorded as the config names it (a name shipped in ``assets/`` stays
    valid when the checkout moves) and by the sha256 of its bytes; the code by its
    git commit.
    """
    return {
        "config": cfg.as_dict(config),
        "backend": backend,
        "versions": versions(),
        "code": code_version(),
        "replay": {
            "robot": config.simulation.robot,
            "robot_sha256": robot.spec.sha256,
            "model_file": config.simulation.model_file,
            "model_sha256": model_sha256(robot.model_file),
            "timestep": robot.timestep,
            "substeps": robot.substeps,
            "control_hz": config.fitness.control_hz,
            "block_edge_m": config.fitness.block_edge,
            "tracked_site": robot.spec.tracked_site,
            "position_sensor": robot.spec.position_sensor,
            "how": (
                "reset the model, then for every row of best_controls.npy set ctrl and take "
                "`substeps` mj_step calls; the position sensor after the last one is that "
                "control step's position.  best_genome.npz holds the best gait's genome "
                "at full precision; gaitjax.runs.genome.run_controls(run directory) rebuilds "
                "the same controls from it"
            ),
        },
    }


def resumed_record(saved: Path, record: dict[str, Any]) -> dict[str, Any]:
    """The record of a resumed run: refused if the model changed, first code kept.

    A run's results depend on the model's bytes, so resuming with another model would
    mix two robots in one run.  The commit the run started with stays its ``code``;
    a resume from another commit is listed under ``resumed_code``.
    """
    opened = RunDir(Path(saved).parent)
    old = opened.record
    opened.model_file  # noqa: B018 (refused where the model's bytes changed)
    # Where the run comes from is part of its result: a record without it (deleted, or
    # another program's) would be given today's commit and packages, silently.
    for key, kind in (("code", dict), ("versions", dict), ("resumed_code", list)):
        if key == "resumed_code" and key not in old:
            continue
        if not isinstance(old.get(key), kind):
            raise UsageError(
                f"{saved}: its {key!r} record (where the run comes from) is missing or "
                f"damaged; restore it from a copy of the run to resume"
            )
    if not isinstance(old["code"].get("commit"), str):
        raise UsageError(f"{saved}: its 'code' record names no commit; restore it to resume")
    code = old["code"]
    resumed = list(old.get("resumed_code", []))
    if record["code"] != code and record["code"] not in resumed:
        resumed.append(record["code"])
    out = {**record, "code": code}
    if resumed:
        out["resumed_code"] = resumed
    return out
