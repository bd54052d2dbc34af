"""What the report warns of, one line each: too few runs, settings that are not the
paper's while its Table 1 stands beside ours, tests that cannot be made, runs left out.

``report`` writes them at the top of ``table1.md`` and issues each as a
``ReportWarning``; ``python -m gaitjax.report`` prints them on stderr.
"""

from __future__ import annotations

from pathlib import Path

from gaitjax import config as cfg
from gaitjax.algorithms import PAPER_NAMES
from gaitjax.report.groups import Experiment, as_json, settings_text
from gaitjax.report.stats import PAPER_TARGET, REFERENCE

#: Fewer runs of an algorithm than this draw a warning (the paper made 10).
MIN_RUNS = 5

#: The scale of the paper's experiment (section 5.2), whose Table 1 the report shows.
PAPER_SCALE = "paper"

#: Where the paper's fitness differs from our defaults: its target (section 5.1), which
#: our default moved out of reach (``gaitjax.robot.fitness.FitnessConfig.target``).
PAPER_FITNESS = {"fitness.target": PAPER_TARGET}


class ReportWarning(UserWarning):
    """A caveat of the report: its numbers stand, but read them with it in mind."""


def caveats_of(experiment: Experiment, tests: list[dict]) -> list[str]:
    """The report's warnings for Table 1's runs.

    Args:
        experiment: the folder's runs, as ``groups.load_experiment`` returns them.
        tests: the rows of ``stats.mann_whitney`` for its runs.

    Returns:
        One line per warning, none when there is nothing to warn of.
    """
    runs = experiment.runs
    out = []
    few = {PAPER_NAMES[algo]: len(rs) for algo, rs in runs.items() if len(rs) < MIN_RUNS}
    if few:
        counts = set(few.values())
        which = (
            f"{counts.pop()} each"
            if len(few) == len(runs) and len(counts) == 1
            else ", ".join(f"{name} {n}" for name, n in few.items())
        )
        out.append(
            f"fewer than {MIN_RUNS} runs per algorithm ({which}): means, standard "
            "deviations and rank tests of so few runs say little (the paper made 10 each)"
        )
    apart = not_the_paper(next(iter(runs.values()))[0].settings) if runs else ""
    if apart:
        out.append(
            f"not the paper's settings ({apart}): the paper's columns beside ours come "
            "from another experiment"
        )
    robot = (
        next(iter(runs.values()))[0].settings["simulation"].get("robot", "crab") if runs else "crab"
    )
    if robot != "crab":
        out.append(
            f"the robot is {robot_label(robot)}, not the paper's crab: the reality-gap columns "
            "scale its actuators by the MX-64 servo's ratios (the servo at 11.1 V, the "
            "motor BAM identified), whatever its own servos are"
        )
    if runs and not tests:
        why = "is the only algorithm here" if REFERENCE in runs else "has no runs here"
        out.append(f"no Mann-Whitney tests: {PAPER_NAMES[REFERENCE]} {why}")
    if experiment.passed:
        many = "run directory" if len(experiment.passed) == 1 else "run directories"
        out.append(f"{len(experiment.passed)} {many} left out: {'; '.join(experiment.passed)}")
    return out


def not_the_paper(settings: dict) -> str:
    """Where a run's scale and fitness settings differ from the paper's, or "".

    Args:
        settings: a run's config, as ``config.json`` holds it.

    Returns:
        E.g. ``scale=quick, fitness.target=0.0,30.0 where the paper has scale=paper,
        fitness.target=0.0,40.0``.
    """
    # The paper's settings: our paper scale with its target, not our default's.
    paper = cfg.override(cfg.default_config(settings["algo"], PAPER_SCALE), PAPER_FITNESS)
    paper = as_json(paper)
    keys = ["scale"] if settings["scale"] != PAPER_SCALE else []
    simulation = settings.get("simulation", {})
    # Another robot (runs older than robot specs record none: the crab).
    keys += [
        f"simulation.{key}"
        for key in ("robot", "model_file")
        if simulation.get(key, paper["simulation"][key]) != paper["simulation"][key]
    ]
    keys += cfg.differing_keys(settings["fitness"], paper["fitness"], "fitness.")
    if not keys:
        return ""
    return f"{settings_text(settings, keys)} where the paper has {settings_text(paper, keys)}"


def robot_label(setting: str) -> str:
    """How a report names a run's robot: "" for the paper's crab, else its spec's name
    (the file's, where the spec cannot be read any more)."""
    from gaitjax.robot.spec import DEFAULT_ROBOT, load_spec

    if setting == DEFAULT_ROBOT:
        return ""
    try:
        return load_spec(setting).name
    except ValueError:
        return Path(setting).stem
