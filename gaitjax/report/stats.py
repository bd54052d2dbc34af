"""The report's numbers: Table 1, rank tests, the equal budget, variants, reality gaps.

Each function returns rows (one dict per algorithm or run) that ``gaitjax.report.tables``
writes as markdown and CSV.  A statistic without a value (the deviation of one run, a
test with too few runs) is NaN here and ``n/a`` in the tables; a test's row then says
why in its ``note``.  Each table's tests are one family for Holm's adjustment
(``p_holm``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy import stats

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS, PAPER_NAMES
from gaitjax.analysis.reality_gap import check_run, is_draw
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

#: A best gait that ends this close to its target (block edges) reached it.
REACHED = 1.0

#: The fewest runs on each side of a rank test; with fewer its statistics are NaN.
MIN_TEST_RUNS = 2

#: A statistic without a value (the report writes it as ``n/a``).
NAN = float("nan")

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
        ``runs``, ``mean``, ``stdev`` (NaN for a single run) and ``best`` (NaN for
        no run).
    """
    values = np.asarray(values, dtype=float)
    if not len(values):
        return {"runs": 0, "mean": NAN, "stdev": NAN, "best": NAN}
    return {
        "runs": len(values),
        "mean": float(values.mean()),
        "stdev": float(values.std(ddof=1)) if len(values) > 1 else NAN,
        "best": float(values.min()),
    }


def progress(run: Run) -> float:
    """How far north the run's best gait ended, block edges from the start (the arena's
    centre, where the robot lies)."""
    return float(run.result["final_xy"][1])


def speed(run: Run) -> float:
    """The best gait's mean speed north over its whole simulation, m/s."""
    f = run.settings["fitness"]
    return progress(run) * f["block_edge"] / (f["startup_seconds"] + f["walking_seconds"])


def reached(run: Run) -> bool:
    """Whether the run's best gait ended within ``REACHED`` of its target."""
    return float(run.result["distance"]) <= REACHED


def reality_gaps(
    runs: dict[str, list[Run]], progress: Callable[[int, int], None] | None = None
) -> list[dict]:
    """Every run's reality-gap check (``gaitjax.analysis.reality_gap``), one row per run.

    Args:
        runs: runs by algorithm, as ``load_runs`` returns them.
        progress: called with (runs checked, runs) after each run (a run's check
            simulates it some 30 times: seconds each), or None.

    Returns:
        Per run: algorithm, seed, nominal progress, the fraction retained under each
        one-at-a-time perturbation, their worst case, the 10th percentile over the
        random robots (``drawn_p10``), the foot slip and the peak joint speed.
    """
    rows = []
    total = sum(len(algo_runs) for algo_runs in runs.values())
    for algo, algo_runs in runs.items():
        for run in algo_runs:
            report = check_run(run.path)
            single = {k: v for k, v in report.retained.items() if not is_draw(k)}
            rows.append(
                {"algorithm": PAPER_NAMES[algo], "seed": run.seed, "nominal": report.nominal}
                | single
                | {
                    "worst": report.worst,
                    "drawn_p10": report.drawn,
                    "foot_slip": report.slip,
                    "peak_joint_speed": report.peak_joint_speed,
                }
            )
            if progress is not None:
                progress(len(rows), total)
    return rows


def _median(values: list[float]) -> float:
    """The median of the values that are numbers; NaN for none."""
    values = [v for v in values if not math.isnan(v)]
    return float(np.median(values)) if values else NAN


def table1(runs: dict[str, list[Run]], gaps: list[dict]) -> list[dict]:
    """Table 1, one row per algorithm: our summary and reality gap beside the paper's.

    Args:
        runs: runs by algorithm.
        gaps: the rows of ``reality_gaps(runs)``.

    Returns:
        Per algorithm: the summary of its best distances; the northward progress of its
        best gaits (mean, sample deviation and farthest, block edges; mean speed, m/s)
        and how many reached the target; mean simulations per run; over the seeds that
        walk north, the median worst-case progress kept, the median 10th percentile
        over the random robots, and how many walk north; the median foot slip; the
        peak joint speed of any of its best gaits; and the paper's figures, with the
        progress they imply toward its target 40 block edges away (40 minus the
        distance: at least that far north for a walk due north).
    """
    rows = []
    for algo, algo_runs in runs.items():
        paper = PAPER_TABLE1.get(algo, (NAN, NAN, NAN))  # none for an algorithm of one's own
        mine = [g for g in gaps if g["algorithm"] == PAPER_NAMES[algo]]
        worst = [g["worst"] for g in mine if not np.isnan(g["worst"])]
        north = summary([progress(r) for r in algo_runs])
        rows.append(
            {"algorithm": PAPER_NAMES[algo]}
            | summary([r.result["fitness"] for r in algo_runs])
            | {
                "progress_mean": north["mean"],
                "progress_stdev": north["stdev"],
                "progress_best": max(progress(r) for r in algo_runs),
                "speed_mean": float(np.mean([speed(r) for r in algo_runs])),
                "reached": sum(reached(r) for r in algo_runs),
                "simulations": int(np.mean([r.result["simulations"] for r in algo_runs])),
                # Medians over the seeds whose best gait walks north at all.
                "retained_median": float(np.median(worst)) if worst else NAN,
                "drawn_p10_median": _median([g["drawn_p10"] for g in mine]),
                "walking_north": len(worst),
                "foot_slip_median": _median([g["foot_slip"] for g in mine]),
                "peak_joint_speed": max(g["peak_joint_speed"] for g in mine),
                "paper_mean": paper[0],
                "paper_stdev": paper[1],
                "paper_best": paper[2],
                "paper_progress_mean": PAPER_TARGET[1] - paper[0],
                "paper_progress_best": PAPER_TARGET[1] - paper[2],
            }
        )
    return rows


def population(runs: dict[str, list[Run]]) -> list[dict]:
    """The last step's whole batch, not only its best: what the penalty hides in a mean.

    Args:
        runs: runs by algorithm.

    Returns:
        Per algorithm, over its seeds (means): the median fitness of the last step's
        batch, the share of it that walked (no posture penalty, no divergence) and the
        mean fitness of those walkers, over the seeds that had any.  NaN where the
        histories predate these columns (``gaitjax.runs.rundir.ADDED_HISTORY_COLUMNS``) or no
        seed had a walker; ``runs`` counts the algorithm's runs and ``recorded`` those
        whose history holds these columns.
    """
    rows = []
    for algo, algo_runs in runs.items():
        recorded = [r.history for r in algo_runs if "median" in r.history[-1]]
        last = [h[-1] for h in recorded]
        # The last step's batch: the simulations it added.
        sizes = [
            int(h[-1]["simulations"]) - int(h[-2]["simulations"] if len(h) > 1 else 0)
            for h in recorded
        ]
        walked = [float(h["walkers_mean"]) for h in last if h["walkers_mean"]]
        share = [int(h["walkers"]) / n for h, n in zip(last, sizes, strict=True)]
        rows.append(
            {
                "algorithm": PAPER_NAMES[algo],
                "runs": len(algo_runs),
                "recorded": len(last),
                "median": float(np.mean([float(h["median"]) for h in last])) if last else NAN,
                "walkers_share": float(np.mean(share)) if share else NAN,
                "walkers_mean": float(np.mean(walked)) if walked else NAN,
                "seeds_with_walkers": len(walked),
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
        ``U``, ``p``, ``rank_biserial`` and ``note``: NaN for the three and the reason
        in ``note`` where a sample has fewer than ``MIN_TEST_RUNS`` values; ``note`` is
        empty otherwise.
    """
    if min(len(values), len(reference)) < MIN_TEST_RUNS:
        note = f"too few runs ({len(values)} against {len(reference)}; a test needs "
        note += f"{MIN_TEST_RUNS} or more on each side)"
        return {"U": NAN, "p": NAN, "rank_biserial": NAN, "note": note}
    test = stats.mannwhitneyu(values, reference, alternative="two-sided")
    return {
        "U": float(test.statistic),
        "p": float(test.pvalue),
        "rank_biserial": 2 * float(test.statistic) / (len(values) * len(reference)) - 1,
        "note": "",
    }


def holm(p_values: list[float]) -> list[float]:
    """Holm's step-down adjustment of p-values for testing them as one family.

    The ``i``-th smallest of ``m`` p-values becomes ``(m - i + 1) p``, at most 1 and
    at least the adjusted value before it; a test rejects at level alpha after the
    adjustment exactly when Holm's procedure rejects it.  NaN (no test) stays NaN and
    does not count in ``m``.

    Args:
        p_values: the raw p-values of the family.

    Returns:
        The adjusted p-values, in the order given.
    """
    adjusted = [NAN] * len(p_values)
    tested = sorted((p, i) for i, p in enumerate(p_values) if not math.isnan(p))
    running = 0.0
    for rank, (p, i) in enumerate(tested):
        running = max(running, min(1.0, (len(tested) - rank) * p))
        adjusted[i] = running
    return adjusted


def with_holm(rows: list[dict]) -> list[dict]:
    """The rows with ``p_holm`` beside ``p``: Holm's adjustment over all the rows' tests."""
    adjusted = holm([row["p"] for row in rows])
    out = []
    for row, p_holm in zip(rows, adjusted, strict=True):
        out.append({})
        for key, value in row.items():
            out[-1][key] = value
            if key == "p":
                out[-1]["p_holm"] = p_holm
    return out


#: The columns of ``mannwhitney.csv``, the rows of ``mann_whitney``.
MANN_WHITNEY_COLUMNS = (
    "algorithm",
    "U",
    "p",
    "p_holm",
    "rank_biserial",
    "n",
    "n_reference",
    "note",
)


def mann_whitney(runs: dict[str, list[Run]]) -> list[dict]:
    """The paper's tests: GP_co-evolution's best distances against each other algorithm's.

    Args:
        runs: runs by algorithm.

    Returns:
        One row per algorithm here other than ``REFERENCE`` (``MANN_WHITNEY_COLUMNS``),
        with Holm's adjustment over them; none without ``REFERENCE`` runs, as no test
        is made against an algorithm the runs lack (``caveats`` says so).
    """
    reference = [r.result["fitness"] for r in runs.get(REFERENCE, [])]
    rows = []
    for algo, algo_runs in runs.items() if reference else ():
        if algo == REFERENCE:
            continue
        values = [r.result["fitness"] for r in algo_runs]
        test = rank_test(values, reference)
        rows.append(
            {"algorithm": PAPER_NAMES[algo]}
            | test
            | {"n": len(values), "n_reference": len(reference)}
        )
    rows = with_holm(rows)
    return [{key: row[key] for key in MANN_WHITNEY_COLUMNS} for row in rows]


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
        test against its family's co-evolution (empty ``against`` and NaN for
        co-evolution), with Holm's adjustment over the tests.
    """
    budget = min(int(r.result["simulations"]) for rs in runs.values() for r in rs)
    values = {algo: [best_within(r, budget) for r in rs] for algo, rs in runs.items()}
    rows = []
    for algo, algo_values in values.items():
        family, decomposition = ALGORITHMS[algo]
        reference = COEVOLUTION_OF[family]
        test = {"against": "", "U": NAN, "p": NAN, "rank_biserial": NAN, "note": ""}
        if decomposition != "coevolution":
            test = {"against": PAPER_NAMES[reference]}
            test |= rank_test(algo_values, values.get(reference, []))
            if reference not in values:
                test["note"] = f"no {PAPER_NAMES[reference]} runs to test against"
        rows.append(
            {"algorithm": PAPER_NAMES[algo], "simulations": budget} | summary(algo_values) | test
        )
    return with_holm(rows)


def variants(runs: dict[str, list[Run]], others: dict[str, dict[str, list[Run]]]) -> list[dict]:
    """Runs made with another setting against the same algorithm's default runs.

    Args:
        runs: the default runs, by algorithm.
        others: label (e.g. ``cyclic_time``) to that variant's runs, by algorithm.

    Returns:
        One row per variant and algorithm: what it is measured on (``measure``), the
        variant's summary of it and a two-tailed Mann-Whitney test against the default
        (r > 0: the variant is worse), with Holm's adjustment over all the rows, and
        the algorithm's rank by that mean among the variant's algorithms, in the
        default and in the variant (1: the best; ``rank_default``, ``rank_variant``).
        A variant with other fitness settings (another target, another walk) scores
        another fitness, so it is measured on the best gaits' progress north
        (``measure`` "progress", larger is better; ``best`` is then the farthest);
        otherwise on the fitness (``measure`` "fitness").  An algorithm without
        default runs gets NaN for the test and a ``note``.
    """
    rows = []
    for label, variant in others.items():
        on_progress = _other_fitness(variant, runs)
        # Larger progress is better: tested negated, so that r > 0 still says worse.
        value = (lambda r: -progress(r)) if on_progress else (lambda r: r.result["fitness"])
        sign = -1.0 if on_progress else 1.0
        means = {
            which: {
                algo: float(np.mean([value(r) for r in group[algo]]))
                for algo in variant
                if group.get(algo)
            }
            for which, group in (("default", runs), ("variant", variant))
        }
        for algo, algo_runs in variant.items():
            values = [value(r) for r in algo_runs]
            default = [value(r) for r in runs.get(algo, [])]
            test = rank_test(values, default)
            if not default:
                test["note"] = f"no {PAPER_NAMES[algo]} runs with the default settings"
            mine = summary(values)
            if on_progress:  # back to progress: the mean's sign, and the farthest
                mine |= {"mean": -mine["mean"], "best": -mine["best"]}
            rows.append(
                {"variant": label, "algorithm": PAPER_NAMES[algo]}
                | {"measure": "progress" if on_progress else "fitness"}
                | mine
                | {"default_mean": sign * summary(default)["mean"], "n_default": len(default)}
                | test
                | {
                    "rank_default": _rank(means["default"], algo),
                    "rank_variant": _rank(means["variant"], algo),
                }
            )
    return with_holm(rows)


def _other_fitness(variant: dict[str, list[Run]], runs: dict[str, list[Run]]) -> bool:
    """Whether a variant's runs score another fitness than the default runs."""
    mine = next(iter(variant.values()))[0].settings["fitness"]
    theirs = [rs[0].settings["fitness"] for rs in runs.values() if rs]
    return bool(theirs) and bool(cfg.differing_keys(mine, theirs[0]))


def _rank(means: dict[str, float], algo: str) -> float:
    """``algo``'s place by mean (smallest first, from 1); NaN where it has no mean."""
    if algo not in means:
        return NAN
    return float(1 + sum(m < means[algo] for m in means.values()))
