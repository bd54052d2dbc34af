"""A folder's runs grouped by their settings: the runs of Table 1, and the variants.

Runs of one algorithm form a group when their settings differ only where
``gaitjax.config.experiment_differences`` lets the runs of one experiment differ: the
seed, how a run was driven (``FREE_KEYS``), and settings the algorithm does not read.
Table 1 takes one group per algorithm: its only group or, where it has several, the
one made with its scale's default settings (``gaitjax.config.default_config``).  Every
other group is a variant, labelled with the settings that set it apart from that
algorithm's Table 1 group, as ``--set`` would take them (``gait.cyclic_time=false``),
and compared with it as a ``--variant`` folder is.

Refused, each with a one-line error (``ValueError``):

- runs in one results folder of ``experiments/run.py`` (the parent of its
  ``<algo>/seed<k>/``) made with different settings: the runner never mixes settings
  in one folder, so such a run was edited or copied in;
- runs at more than one scale: report one scale at a time;
- an algorithm with several groups, none of them its defaults: which one is Table 1's
  would be a guess;
- Table 1 groups of two algorithms that differ in a setting both read, beyond their
  population sizes: the table would set two experiments side by side;
- two runs of one algorithm and seed in one group (a rerun, say): the mean would count
  the seed twice.  Keep one of them in the folder (the report does not guess which).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS
from gaitjax.report.runs import SEED_NAME, Run, find_runs, load_run


@dataclasses.dataclass
class Experiment:
    """The runs of a folder, sorted by setting.

    Attributes:
        runs: Table 1's runs, by algorithm in the registry's order, each in seed order.
        variants: label (the settings that differ, ``key=value, ...``) to the runs made
            with those settings, by algorithm.
        passed: one line per run directory left out (unfinished, or misnamed).
    """

    runs: dict[str, list[Run]]
    variants: dict[str, dict[str, list[Run]]]
    passed: list[str]


def load_experiment(directory: Path) -> Experiment:
    """Every finished run under ``directory`` (see ``runs.find_runs``), sorted by setting.

    Raises:
        FileNotFoundError: ``directory`` is not a folder.
        ValueError: a run cannot be read, or the runs cannot be sorted (see above).
    """
    paths, passed = find_runs(directory)
    return sort_runs([load_run(path) for path in paths], passed)


def load_runs(directory: Path) -> dict[str, list[Run]]:
    """Table 1's runs under ``directory``: ``load_experiment(directory).runs``.

    Args:
        directory: a folder of run directories, in any layout.

    Returns:
        Algorithm key to its runs, in the registry's order; algorithms without a
        finished run are left out.

    Raises:
        FileNotFoundError: ``directory`` is not a folder.
        ValueError: a run cannot be read, or the runs cannot form one table.
    """
    return load_experiment(directory).runs


def sort_runs(runs: list[Run], passed: list[str] | None = None) -> Experiment:
    """Groups runs by setting and picks Table 1's group of each algorithm.

    Args:
        runs: loaded runs, in any order.
        passed: the lines of run directories left out, kept in the result.

    Raises:
        ValueError: the runs cannot be sorted (see the module's docstring).
    """
    order = list(ALGORITHMS)
    runs = sorted(runs, key=lambda r: (order.index(r.algo), r.seed, str(r.path)))
    _check_runner_folders(runs)
    scales = sorted({run.settings["scale"] for run in runs})
    if len(scales) > 1:
        raise ValueError(
            f"the runs are at scales {' and '.join(scales)}; report one scale at a time "
            "(move the others to another folder)"
        )
    table: dict[str, list[Run]] = {}
    variants: dict[str, dict[str, list[Run]]] = {}
    for algo in order:
        groups = group_runs([run for run in runs if run.algo == algo])
        if not groups:
            continue
        main = _table_group(algo, groups)
        table[algo] = main
        for group in groups:
            if group is not main:
                variants.setdefault(variant_label(group[0], main[0]), {})[algo] = group
    _check_one_experiment([group[0] for group in table.values()])
    return Experiment(runs=table, variants=variants, passed=list(passed or []))


def group_runs(runs: list[Run]) -> list[list[Run]]:
    """Runs of one algorithm grouped by setting, in order of their first run.

    Raises:
        ValueError: two runs of one group share a seed.
    """
    groups: list[list[Run]] = []
    for run in runs:
        group = next((g for g in groups if same_setting(g[0], run)), None)
        if group is None:
            groups.append([run])
            continue
        twin = next((other for other in group if other.seed == run.seed), None)
        if twin is not None:
            raise ValueError(
                f"{twin.path} and {run.path} are both {run.algo} seed {run.seed} with the "
                "same settings (a rerun?); keep one of them in the folder, or the report "
                "would count the seed twice"
            )
        group.append(run)
    return groups


def same_setting(a: Run, b: Run) -> bool:
    """Whether two runs belong to one group: one algorithm, no setting of an experiment apart."""
    return a.algo == b.algo and not cfg.experiment_differences(a.settings, b.settings)


def is_default(run: Run, changes: dict | None = None) -> bool:
    """Whether a run was made with the default settings of its algorithm and scale.

    Args:
        run: a loaded run.
        changes: dotted keys to values that the defaults take first (``{"fitness.target":
            (0.0, 40.0)}``: the defaults of a reading).
    """
    default = cfg.default_config(run.algo, run.settings["scale"])
    if changes:
        default = cfg.override(default, changes)
    return not cfg.experiment_differences(run.settings, as_json(default))


def variant_label(run: Run, reference: Run) -> str:
    """The settings of ``run`` that set it apart from ``reference`` (same algorithm)."""
    return settings_text(run.settings, cfg.experiment_differences(run.settings, reference.settings))


def settings_text(settings: dict, keys: list[str]) -> str:
    """Settings as ``key=value`` in ``--set``'s syntax, joined by ``, ``.

    Args:
        settings: a config as ``config.json`` holds it.
        keys: the dotted keys to show.
    """
    return ", ".join(f"{key}={value_text(settings, key)}" for key in keys)


def value_text(settings: dict, key: str) -> str:
    """One setting's value in ``--set``'s syntax (``false``, ``0.0,40.0``)."""
    value = settings
    for name in key.split("."):
        value = value.get(name) if isinstance(value, dict) else None
    if isinstance(value, (list, tuple)):
        return ",".join(json.dumps(v) for v in value)
    if isinstance(value, str):
        # Quoted where it holds a separator, as a shell needs it (extra_terms="a=1, b=2").
        return json.dumps(value) if ("," in value or " " in value) else value
    return json.dumps(value)


def _table_group(algo: str, groups: list[list[Run]]) -> list[Run]:
    if len(groups) == 1:
        return groups[0]
    default = [group for group in groups if is_default(group[0])]
    if len(default) == 1:
        return default[0]
    first = groups[0][0].settings
    keys = {k for g in groups[1:] for k in cfg.experiment_differences(g[0].settings, first)}
    raise ValueError(
        f"the runs of {algo} were made with {len(groups)} settings (differing in "
        f"{', '.join(sorted(keys))}), none of them the defaults; report each from its own folder "
        "(one can be a --variant)"
    )


def _check_runner_folders(runs: list[Run]) -> None:
    """Runs in one results folder of ``experiments/run.py`` must share their settings."""
    folders: dict[Path, list[Run]] = {}
    for run in runs:
        if run.path.parent.name in ALGORITHMS and SEED_NAME.fullmatch(run.path.name):
            folders.setdefault(run.path.parent.parent, []).append(run)
    for folder_runs in folders.values():
        _check_one_experiment(folder_runs)


def _check_one_experiment(runs: list[Run]) -> None:
    # Every pair: a setting that one algorithm ignores cannot stand for all the runs.
    for i, run in enumerate(runs):
        for other in runs[:i]:
            differ = cfg.experiment_differences(run.settings, other.settings)
            if differ:
                raise ValueError(
                    f"{run.path} and {other.path} were made with other settings for "
                    f"{', '.join(differ)}; report them from separate folders (or one as a "
                    f"--variant)"
                )


def as_json(config: cfg.Config) -> dict:
    """A config as its ``config.json`` holds it (tuples as lists)."""
    return json.loads(json.dumps(cfg.as_dict(config)))
