"""The report's numbers: Table 1, rank tests, the equal budget, variants, reality gaps.

Each function returns rows (one dict per algorithm or run) that ``gaitjax.report.tables``
writes as markdown and CSV.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from gaitjax.algorithms import ALGORITHMS, PAPER_NAMES
from gaitjax.reality_gap import check_run
from gaitjax.report.runs import Run

#: Table 1 of Černý & Kubalík: mean best (standard deviation) and best, 10 runs each.
PAPER_TABLE1 = {
    "gp_coevolution": (35.98, 1.58, 33.08),
    "gp_composite": (39.83, 1.71, 35.91),
    "gp": (38.67, 1.78, 35.16),
    "sine_coevolution": (39.13, 1.28, 35.54),
    "sine_composite": (39.26, 1.03, 37.78),
    "sine": (39.14, 1.61, 34.07),
}

#: The algorithm the paper tests every other against.
REFERENCE = "gp_coevolution"

#: The paper's target point (section 5.1), to which its Table 1 refers.
PAPER_TARGET = (0.0, 40.0)

#: Each representation family's co-evolutionary algorithm, from the registry's grid.
COEVOLUTION_OF = {
    family: algo
    for algo, (family, decomposition) in ALGORITHMS.items()
    if decomposition == "coevolution"
}


def summary(values: list[float]) -> dict:
    """Mean, sample standard deviation and best (smallest) of a list of best distances.

    Args:
        values: best distances, one per run.

    Returns:
        ``runs``, ``mean``, ``stdev`` (NaN for a single run) and ``best``.
    """
    values = np.asarray(values, dtype=float)
    return {
        "runs": len(values),
        "mean": float(values.mean()),
        "stdev": float(values.std(ddof=1)) if len(values) > 1 else float("nan"),
        "best": float(values.min()),
    }


def reality_gaps(runs: dict[str, list[Run]]) -> list[dict]:
    """Every run's reality-gap check (``gaitjax.reality_gap``), one row per run.

    Args:
        runs: runs by algorithm, as ``load_runs`` returns them.

    Returns:
        Per run: algorithm, seed, nominal progress, the fraction retained under each
        perturbation, the worst case and the peak joint speed.
    """
    rows = []
    for algo, algo_runs in runs.items():
        for run in algo_runs:
            report = check_run(run.path)
            rows.append(
                {"algorithm": PAPER_NAMES[algo], "seed": run.seed, "nominal": report.nominal}
                | report.retained
                | {"worst": report.worst, "peak_joint_speed": report.peak_joint_speed}
            )
    return rows


def table1(runs: dict[str, list[Run]], gaps: list[dict]) -> list[dict]:
    """Table 1, one row per algorithm: our summary and reality gap beside the paper's.

    Args:
        runs: runs by algorithm.
        gaps: the rows of ``reality_gaps(runs)``.

    Returns:
        Per algorithm: the summary of its best distances, mean simulations per run, the
        median worst-case progress kept over the seeds that walk north and how many do,
        the peak joint speed of any of its best gaits, and the paper's figures.
    """
    rows = []
    for algo, algo_runs in runs.items():
        paper = PAPER_TABLE1[algo]
        mine = [g for g in gaps if g["algorithm"] == PAPER_NAMES[algo]]
        worst = [g["worst"] for g in mine if not np.isnan(g["worst"])]
        rows.append(
            {"algorithm": PAPER_NAMES[algo]}
            | summary([r.result["fitness"] for r in algo_runs])
            | {
                "simulations": int(np.mean([r.result["simulations"] for r in algo_runs])),
                # Median over the seeds whose best gait walks north at all.
                "retained_median": float(np.median(worst)) if worst else float("nan"),
                "walking_north": len(worst),
                "peak_joint_speed": max(g["peak_joint_speed"] for g in mine),
                "paper_mean": paper[0],
                "paper_stdev": paper[1],
                "paper_best": paper[2],
            }
        )
    return rows


def rank_test(values: list[float], reference: list[float]) -> dict:
    """Two-tailed Mann-Whitney U of ``values`` against ``reference``.

    The effect size is the rank-biserial correlation ``r = 2 U / (n1 n2) - 1`` with
    ``U`` counted for ``values``: ``r > 0`` means ``values`` tend to be larger (worse
    distances), ``r = 1`` that every one is larger than every reference value.

    Args:
        values: one sample of best distances.
        reference: the sample it is tested against.

    Returns:
        ``U``, ``p`` and ``rank_biserial``.
    """
    test = stats.mannwhitneyu(values, reference, alternative="two-sided")
    return {
        "U": float(test.statistic),
        "p": float(test.pvalue),
        "rank_biserial": 2 * float(test.statistic) / (len(values) * len(reference)) - 1,
    }


def mann_whitney(runs: dict[str, list[Run]]) -> list[dict]:
    """The paper's tests: GP_co-evolution's best distances against each other algorithm's.

    Args:
        runs: runs by algorithm.

    Returns:
        One row per algorithm other than ``REFERENCE`` (none if it has no runs).
    """
    if REFERENCE not in runs:
        return []
    reference = [r.result["fitness"] for r in runs[REFERENCE]]
    rows = []
    for algo, algo_runs in runs.items():
        if algo == REFERENCE:
            continue
        values = [r.result["fitness"] for r in algo_runs]
        rows.append(
            {"algorithm": PAPER_NAMES[algo]}
            | rank_test(values, reference)
            | {"n": len(values), "n_reference": len(reference)}
        )
    return rows


def best_within(run: Run, budget: int) -> float:
    """The best fitness a run had found after at most ``budget`` simulations."""
    return min(float(h["best"]) for h in run.history if int(h["simulations"]) <= budget)


def equal_budget(runs: dict[str, list[Run]]) -> list[dict]:
    """Every algorithm at the smallest budget any run spent, against its family's co-evolution.

    Co-evolution spends about 3/4 of the simulations of the one-population algorithms
    (section 5.2 sizes them so), so Table 1 compares unequal budgets; this table cuts
    every run at the same number of simulations and asks, within each representation
    family, whether co-evolution beats composite individuals and no decomposition.

    Args:
        runs: runs by algorithm.

    Returns:
        One row per algorithm: the budget, the summary of its runs cut there, and the
        test against its family's co-evolution (empty ``against`` for co-evolution).
    """
    budget = min(int(r.result["simulations"]) for rs in runs.values() for r in rs)
    values = {algo: [best_within(r, budget) for r in rs] for algo, rs in runs.items()}
    rows = []
    for algo, algo_values in values.items():
        family, decomposition = ALGORITHMS[algo]
        reference = COEVOLUTION_OF[family]
        test = {"against": "", "U": float("nan"), "p": float("nan"), "rank_biserial": float("nan")}
        if decomposition != "coevolution" and reference in values:
            test = {"against": PAPER_NAMES[reference]}
            test |= rank_test(algo_values, values[reference])
        rows.append(
            {"algorithm": PAPER_NAMES[algo], "simulations": budget} | summary(algo_values) | test
        )
    return rows


def variants(runs: dict[str, list[Run]], others: dict[str, dict[str, list[Run]]]) -> list[dict]:
    """Runs made with another setting against the same algorithm's default runs.

    Args:
        runs: the default runs, by algorithm.
        others: label (e.g. ``cyclic_time``) to that variant's runs, by algorithm.

    Returns:
        One row per variant and algorithm present in both: the variant's summary and a
        two-tailed Mann-Whitney test against the default (r > 0: the variant is worse).
    """
    rows = []
    for label, variant in others.items():
        for algo, algo_runs in variant.items():
            if algo not in runs:
                continue
            values = [r.result["fitness"] for r in algo_runs]
            default = [r.result["fitness"] for r in runs[algo]]
            rows.append(
                {"variant": label, "algorithm": PAPER_NAMES[algo]}
                | summary(values)
                | {"default_mean": summary(default)["mean"], "n_default": len(default)}
                | rank_test(values, default)
            )
    return rows
