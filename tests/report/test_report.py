"""The experiment runner and the report end to end at smoke scale with 2 seeds."""

from __future__ import annotations

import csv
import ctypes.util
import hashlib
import importlib.util
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS, PAPER_NAMES
from gaitjax.report import (
    Experiment,
    ReportWarning,
    Run,
    caveats_of,
    convergence_figure,
    holm,
    load_runs,
    mann_whitney,
    trajectories_figure,
)
from gaitjax.report.__main__ import main as report_main
from gaitjax.report.caveats import not_the_paper
from gaitjax.report.groups import as_json
from gaitjax.runs.loop import run_experiment
from gaitjax.runs.rundir import ADDED_HISTORY_COLUMNS, HISTORY_COLUMNS, read_history
from tests.shared import ROOT


def run(*args: str, env: dict | None = None) -> str:
    done = subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


@pytest.fixture(scope="module")
def results(tmp_path_factory, stop_after):
    results = tmp_path_factory.mktemp("results")
    # One run starts and is interrupted before the runner comes: the runner resumes it.
    interrupted = results / "smoke" / "gp" / "seed1"
    config = cfg.override(cfg.default_config("gp", "smoke", seed=1), {"simulation.nthread": 1})
    assert not run_experiment(config, interrupted, callback=stop_after(2)).finished
    out = run("experiments/run.py", "--scale", "smoke", "--seeds", "2", "--results", str(results))
    assert "0 of 12 runs already done" in out
    assert out.count(": done in") == 12
    log = (results / "smoke" / "logs" / "gp-seed1.log").read_text()
    assert "--resume" in log
    again = run("experiments/run.py", "--scale", "smoke", "--seeds", "2", "--results", str(results))
    assert "12 of 12 runs already done; 0 to run" in again
    return results / "smoke"


def report_cli(folder: Path, cwd: Path = ROOT, render: bool = False) -> subprocess.CompletedProcess:
    """``python -m gaitjax.report FOLDER --no-render`` (or rendering) of this checkout,
    output captured."""
    return subprocess.run(
        [sys.executable, "-m", "gaitjax.report", str(folder), *([] if render else ["--no-render"])],
        cwd=cwd,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def value(text: str) -> float:
    """A number of the report's CSV files: ``n/a`` reads as NaN."""
    return float("nan") if text == "n/a" else float(text)


def osmesa_available() -> bool:
    return ctypes.util.find_library("OSMesa") is not None


def ink(image: Image.Image) -> float:
    """The fraction of an image's pixels that differ from its top-left (background) pixel."""
    pixels = np.asarray(image.convert("RGB"), dtype=int)
    return float((np.abs(pixels - pixels[0, 0]).sum(axis=-1) > 30).mean())


def rendered(fig) -> Image.Image:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return Image.open(buffer)


def test_report_writes_table1_tests_and_figures(results):
    out = run("-m", "gaitjax.report", str(results))
    assert "GP_co-evolution" in out
    with open(results / "table1.csv") as f:
        table = list(csv.DictReader(f))
    assert [row["algorithm"] for row in table] == [PAPER_NAMES[a] for a in ALGORITHMS]
    assert all(row["runs"] == "2" for row in table)
    for row in table:
        assert float(row["best"]) <= float(row["mean"])
    with open(results / "mannwhitney.csv") as f:
        tests = list(csv.DictReader(f))
    assert len(tests) == 5 and all(0 < float(row["p"]) <= 1 for row in tests)
    with open(results / "equal_budget.csv") as f:
        budget = list(csv.DictReader(f))
    spent = min(int(row["simulations"]) for row in table)
    assert len(budget) == 6 and all(int(row["simulations"]) == spent for row in budget)
    for row, algo in zip(budget, ALGORITHMS, strict=True):
        family, decomposition = ALGORITHMS[algo]
        tested = decomposition != "coevolution"
        assert bool(row["against"]) == tested
        if tested:
            assert row["against"] == PAPER_NAMES[f"{family}_coevolution"]
            assert 0 < float(row["p"]) <= 1
        # A run's best within a smaller budget can only be worse than its final best.
        final = next(t for t in table if t["algorithm"] == row["algorithm"])
        assert float(row["best"]) >= float(final["best"])
    # figsize x 110 dpi; axes, labels and titles alone cover about 5 % of Figure 4.
    for name, size in (("figure4_trajectories.png", (1210, 825)), ("convergence.png", (880, 550))):
        with Image.open(results / name) as image:
            assert image.format == "PNG" and image.size == size
            assert ink(image) > 0.03
    if osmesa_available():
        # The best GP_co-evolution run, 10 frames a second: 8 frames side by side and a GIF.
        best = min(load_runs(results)["gp_coevolution"], key=lambda r: r.result["fitness"])
        every = best.record["replay"]["control_hz"] // 10
        with Image.open(results / "figure3_filmstrip.png") as image:
            assert image.format == "PNG" and image.size == (8 * 320, 240)
            assert ink(image) > 0.02
        with Image.open(results / "figure3_gait.gif") as image:
            assert image.format == "GIF" and image.size == (320, 240)
            assert image.n_frames == -(-len(best.controls) // every)
            first = np.asarray(image.convert("RGB"))
            image.seek(image.n_frames - 1)
            assert not np.array_equal(first, np.asarray(image.convert("RGB")))  # it moves
    table_md = (results / "table1.md").read_text()
    assert "paper: mean" in table_md and "Mann-Whitney" in table_md
    assert "progress kept, worst case" in table_md
    assert "The last step's whole batch" in table_md
    with open(results / "population.csv") as f:
        population = list(csv.DictReader(f))
    assert [row["algorithm"] for row in population] == [PAPER_NAMES[a] for a in ALGORITHMS]
    for row, algo in zip(population, ALGORITHMS, strict=True):
        assert row["recorded"] == "2"
        runs = load_runs(results)[algo]
        medians = [float(r.history[-1]["median"]) for r in runs]
        assert float(row["median"]) == pytest.approx(np.mean(medians))
        assert 0 <= float(row["walkers_share"]) <= 1
        walked = [r.history[-1]["walkers_mean"] for r in runs if r.history[-1]["walkers_mean"]]
        assert int(row["seeds_with_walkers"]) == len(walked)
        assert (row["walkers_mean"] == "n/a") == (not walked)
    with open(results / "reality_gap.csv") as f:
        gaps = list(csv.DictReader(f))
    assert len(gaps) == 12 and {row["seed"] for row in gaps} == {"0", "1"}
    for row in gaps:
        retained = [value(row[name]) for name in ("friction x0.7", "mass x1.2", "low-pass 5 Hz")]
        walks = float(row["nominal"]) >= 1.0
        assert all(np.isfinite(retained)) == walks
        if walks:
            assert value(row["worst"]) <= min(retained)
        else:
            assert row["worst"] == "n/a"  # no value, and no "nan"
        assert 0 < float(row["peak_joint_speed"]) < 50


def test_report_of_an_empty_folder_is_a_clear_error(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "gaitjax.report", str(tmp_path)], capture_output=True, text=True
    )
    assert done.returncode == 2 and "no finished runs" in done.stderr


def _damage_result(run):
    (run / "result.json").write_text("{broken")


def _drop_fitness(run):
    record = json.loads((run / "result.json").read_text())
    del record["fitness"]
    (run / "result.json").write_text(json.dumps(record))


def another_target(run: Path) -> list[float]:
    """A target other than the run's at the same distance from where its best gait ended
    (the run's target mirrored through that point), so that its files still agree."""
    end = json.loads((run / "result.json").read_text())["final_xy"]
    target = json.loads((run / "config.json").read_text())["config"]["fitness"]["target"]
    return [2 * e - t for e, t in zip(end, target, strict=True)]


def _other_target(run):
    record = json.loads((run / "config.json").read_text())
    record["config"]["fitness"]["target"] = another_target(run)  # not the default
    (run / "config.json").write_text(json.dumps(record))


def _misnamed(run):
    run.rename(run.parent / "seed7")


def _edit_json(name, key, value):
    def edit(run):
        record = json.loads((run / name).read_text())
        record[key] = value
        (run / name).write_text(json.dumps(record))

    return edit


def _edit_history(column, value):
    def edit(run):
        with open(run / "history.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        rows[-1][column] = value
        with open(run / "history.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, rows[0].keys())
            writer.writeheader()
            writer.writerows(rows)

    return edit


def _write_file(name, content):
    def edit(run):
        (run / name).unlink()
        if content is not None:
            (run / name).write_bytes(content)

    return edit


def _save_array(name, array):
    def edit(run):
        np.save(run / name, array)

    return edit


def _edit_trajectory(change):
    def edit(run):
        trajectory = np.load(run / "best_trajectory.npy")
        change(trajectory)
        np.save(run / "best_trajectory.npy", trajectory)

    return edit


def _nan_in_the_middle(trajectory):
    trajectory[len(trajectory) // 2] = np.nan


def _drop_history_column(column):
    def edit(run):
        with open(run / "history.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        kept = [c for c in rows[0] if c != column]
        with open(run / "history.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, kept, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)

    return edit


@pytest.mark.parametrize(
    ("damage", "needle"),
    [
        (_damage_result, "result.json: not JSON"),
        (_drop_fitness, "'fitness' is missing"),
        (_other_target, "other settings for fitness.target"),
        (_misnamed, "holds the run of sine seed 1"),
        (_edit_json("result.json", "fitness", 0.5), "fitness is not distance + penalty"),
        (_edit_json("result.json", "seed", 7), "result.json's seed is not config.json's"),
        (_edit_history("best", "0.1"), "not history.csv's last best"),
        (_edit_history("best", "nan"), "non-finite"),
        (_edit_history("simulations", "99999"), "simulations differ"),
        (_edit_history("walkers", "99999"), "fewer than 1 or than its walkers"),
        (_edit_history("walkers", "5_0"), "is not a history row"),
        (_edit_history("median", "-1"), "below 0"),
        (_drop_history_column("walkers_mean"), "but not all"),
        (_write_file("best_trajectory.npy", b"garbage"), "best_trajectory.npy: unreadable"),
        (_write_file("best_trajectory.npy", None), "best_trajectory.npy: missing"),
        (_save_array("best_trajectory.npy", np.zeros((5, 2))), "shaped (steps, 3)"),
        (_save_array("best_trajectory.npy", np.zeros((5, 3))), "5 rows, where the run has"),
        (_edit_trajectory(lambda t: t.fill(np.nan)), "NaN or infinite positions"),
        (_edit_trajectory(_nan_in_the_middle), "NaN or infinite positions among finite"),
        (_edit_trajectory(lambda t: t.__setitem__(-1, 0.0)), "it was edited or damaged"),
    ],
)
def test_report_refuses_damaged_or_mixed_runs_in_one_line(
    results, tmp_path, damage, needle, monkeypatch, capsys
):
    # In this process, not a subprocess: the refusals are many and the command's own
    # exit path is tested by the subprocess tests around.  MUJOCO_GL is pinned so that
    # the command's GL choice does not outlive the test.
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "disable"))
    copy = tmp_path / "smoke"
    subprocess.run(["cp", "-r", str(results), str(copy)], check=True)
    (copy / "table1.md").write_text("an earlier report\n")  # kept whole by a refusal
    before = {p.name: p.read_bytes() for p in copy.iterdir() if p.is_file()}
    # A stray copy of a run directory is no run of the report's.
    subprocess.run(["cp", "-r", str(copy / "gp" / "seed0"), str(copy / "gp" / "seed0.bak")])
    damage(copy / "sine" / "seed1")
    capsys.readouterr()
    assert report_main([str(copy), "--no-render"]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err
    # The folder's report files (an earlier test's report among them) are untouched.
    assert {p.name: p.read_bytes() for p in copy.iterdir() if p.is_file()} == before


def test_a_best_gait_whose_physics_diverged_is_drawn_as_far_as_it_went(results, tmp_path):
    copy = tmp_path / "smoke"
    subprocess.run(["cp", "-r", str(results), str(copy)], check=True)
    trajectory = np.load(copy / "sine" / "seed1" / "best_trajectory.npy")
    trajectory[len(trajectory) // 2 :] = np.nan
    np.save(copy / "sine" / "seed1" / "best_trajectory.npy", trajectory)
    done = report_cli(copy)
    assert done.returncode == 0, done.stderr
    assert (copy / "figure4_trajectories.png").stat().st_size > 0


def test_report_compares_a_variant_with_the_default(results, tmp_path):
    from gaitjax.report import report

    # The runs against themselves: equal samples, U = n1 n2 / 2 and p = 1.
    with pytest.warns(ReportWarning) as caught:
        out = report(results, render=False, variant_dirs={"same": results})
    said = [str(w.message) for w in caught if w.category is ReportWarning]
    assert said[0].startswith("variant same: its runs have the same settings")  # a copy
    assert said[1:] == out["caveats"]
    assert out["caveats"][0].startswith("fewer than 5 runs per algorithm (2 each)")
    rows = out["variants"]
    assert len(rows) == 6 and all(row["variant"] == "same" for row in rows)
    assert all(row["U"] == 2.0 and row["p"] == 1.0 for row in rows)
    assert "| same | GP_co-evolution |" in (results / "table1.md").read_text()
    with pytest.raises(FileNotFoundError, match="variant empty"):
        report(results, render=False, variant_dirs={"empty": tmp_path})


def test_figure4_draws_every_run_inside_its_panel(results):
    runs = load_runs(results)
    target = tuple(runs["gp"][0].record["config"]["fitness"]["target"])
    fig = trajectories_figure(runs, target)
    panels = fig.get_axes()
    assert [ax.get_title() for ax in panels] == [PAPER_NAMES[a] for a in ALGORITHMS]
    for ax, algo in zip(panels, ALGORITHMS, strict=True):
        labels = [line.get_label() for line in ax.get_lines()]
        assert len(runs[algo]) == 2
        assert [k for k in labels if k.startswith("seed")] == [f"seed {r.seed}" for r in runs[algo]]
        lines = dict(zip(labels, ax.get_lines(), strict=True))
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        for run in runs[algo]:
            path = run.trajectory[:, :2] / run.record["replay"]["block_edge_m"]
            line = lines[f"seed {run.seed}"]
            np.testing.assert_allclose(np.c_[line.get_xdata(), line.get_ydata()], path)
            assert x0 < path[:, 0].min() and path[:, 0].max() < x1
            assert y0 < path[:, 1].min() and path[:, 1].max() < y1
    # The run lines show: without them the figure has visibly less ink.
    with_runs = ink(rendered(fig))
    for ax in panels:
        for line in list(ax.get_lines()):
            if line.get_label().startswith("seed"):
                line.remove()
    assert with_runs - ink(rendered(fig)) > 0.0005


def test_convergence_draws_each_algorithm_mean_and_band(results):
    runs = load_runs(results)
    fig = convergence_figure(runs)
    (ax,) = fig.get_axes()
    lines = ax.get_lines()
    names = [PAPER_NAMES[a] for a in ALGORITHMS]
    assert [line.get_label() for line in lines] == names
    assert [t.get_text() for t in ax.get_legend().get_texts()] == names
    assert len(ax.collections) == len(runs)  # one band per algorithm
    for line, algo in zip(lines, ALGORITHMS, strict=True):
        # At the largest budget every seed's curve holds its final best.
        final = [float(r.history[-1]["best"]) for r in runs[algo]]
        assert line.get_ydata()[-1] == pytest.approx(np.mean(final))
        assert np.all(np.diff(line.get_ydata()) <= 1e-9)  # the best so far never worsens
    with_data = ink(rendered(fig))
    for artist in [*lines, *ax.collections]:
        artist.remove()
    assert with_data - ink(rendered(fig)) > 0.05


def test_importing_the_report_changes_nothing_process_wide():
    # The command chooses MuJoCo's GL backend before mujoco is imported, so importing the
    # package (which runs before its __main__) must not import mujoco either.
    code = (
        "import os, sys; env = dict(os.environ)\n"
        "import gaitjax.report, gaitjax.report.__main__\n"
        "assert dict(os.environ) == env, 'environment changed'\n"
        "assert 'mujoco' not in sys.modules, 'mujoco imported'\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported'\n"
        "assert callable(gaitjax.report.report) and 'mujoco' in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]


def test_the_runner_refuses_to_mix_commits_in_one_results_folder(tmp_path):
    stranger = tmp_path / "smoke" / "sine" / "seed7"
    stranger.mkdir(parents=True)
    (stranger / "config.json").write_text(
        '{"config": {}, "code": {"commit": "deadbeef", "dirty": false}}'
    )
    done = subprocess.run(
        [sys.executable, "experiments/run.py", "--scale", "smoke", "--results", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2
    assert "holds runs of commit deadbeef" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "smoke" / "gp").exists()  # nothing ran


def test_reproduce_reruns_a_run_bit_for_bit_and_finds_a_change(results, tmp_path):
    # gp/seed1 was interrupted and resumed by the runner: its rerun in one go is the same.
    resumed = results / "gp" / "seed1"
    log = tmp_path / "log.csv"
    out = run("experiments/reproduce.py", str(resumed), "--log", str(log))
    assert "yes" in out.splitlines()[-1]
    changed = tmp_path / "changed"
    subprocess.run(["cp", "-r", str(results / "sine" / "seed0"), str(changed)], check=True)
    controls = np.load(changed / "best_controls.npy")
    controls.flat[7] = np.nextafter(controls.flat[7], np.float32(np.inf))
    np.save(changed / "best_controls.npy", controls)
    done = subprocess.run(
        [sys.executable, "experiments/reproduce.py", str(changed), "--log", str(log)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 1
    assert "best_controls.npy" in done.stdout and "history.csv" not in done.stdout
    with open(log) as f:
        rows = list(csv.DictReader(f))
    assert [r["identical"] for r in rows] == ["yes", "no"]
    # The log is the record: a second call reruns nothing already in it.
    again = run("experiments/reproduce.py", str(resumed), "--log", str(log))
    assert "1 checked, 0 to rerun" in again


def test_reproduce_replaces_an_older_run_with_its_identical_rerun(results, tmp_path):
    """A run made before history.csv's added columns and result.json's "extra" is
    identical in what it holds; --replace puts today's files in its place."""
    older = tmp_path / "sine" / "seed0"
    older.parent.mkdir()
    subprocess.run(["cp", "-r", str(results / "sine" / "seed0"), str(older)], check=True)
    rows = read_history(older / "history.csv")
    kept = [c for c in rows[0] if c not in ADDED_HISTORY_COLUMNS]
    with open(older / "history.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, kept, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    result = json.loads((older / "result.json").read_text())
    del result["extra"]
    # Older runs wrote the readable gait's numbers rounded to 6 decimals.
    result["gait"] = json.loads(
        json.dumps(result["gait"]),
        parse_float=lambda text: round(float(np.float32(float(text))), 6),
    )
    (older / "result.json").write_text(json.dumps(result))
    record = json.loads((older / "config.json").read_text())
    del record["config"]["fitness"]["extra_terms"]  # a key later code added
    (older / "config.json").write_text(json.dumps(record))
    log = tmp_path / "log.csv"
    out = run("experiments/reproduce.py", str(older), "--log", str(log), "--replace")
    assert out.splitlines()[-1].startswith("yes")
    with open(log) as f:
        assert [(r["identical"], r["replaced"]) for r in csv.DictReader(f)] == [("yes", "yes")]
    assert list(read_history(older / "history.csv")[0]) == list(HISTORY_COLUMNS)
    assert "extra" in json.loads((older / "result.json").read_text())
    assert not list(older.parent.glob(".seed0.*"))  # nothing of the swap left behind


def test_reproduce_rounds_a_readable_number_as_older_runs_did():
    """0.5804285, the shortest decimal of a float32 phase, is 0.58042848... exactly:
    older runs wrote 0.580428, and rounding the decimal gives 0.580429."""
    spec = importlib.util.spec_from_file_location("reproduce", ROOT / "experiments/reproduce.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module._rounded({"phase": [0.5804285, 0.0]}) == {"phase": [0.580428, 0.0]}


def test_the_runner_refuses_other_settings_in_one_results_folder(results, tmp_path):
    folder = tmp_path / "r"
    folder.mkdir()
    subprocess.run(["cp", "-r", str(results), str(folder / "smoke")], check=True)
    for args, needle in [
        (["--set", "fitness.target=0,30"], "other settings for fitness.target"),
        (["--seeds", "4000000000"], "--seeds must be from 1 to 10,000"),
        (["--set", "fitness.penalty=nan"], "cannot read 'nan'"),
    ]:
        done = subprocess.run(
            [
                sys.executable,
                "experiments/run.py",
                "--scale",
                "smoke",
                "--results",
                str(folder),
                "--algos",
                "sine",
                *args,
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        assert done.returncode == 2 and needle in done.stderr, done.stderr
        # One line of error (a dirty checkout adds a line of warning before it).
        errors = [line for line in done.stderr.splitlines() if not line.startswith("warning:")]
        assert len(errors) == 1, done.stderr


def test_reproduce_refuses_an_unreadable_run_before_any_rerun(results, tmp_path):
    copy = tmp_path / "run"
    subprocess.run(["cp", "-r", str(results / "sine" / "seed0"), str(copy)], check=True)
    (copy / "config.json").write_text("{")
    done = subprocess.run(
        [sys.executable, "experiments/reproduce.py", str(copy), "--log", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "cannot make its command" in done.stderr, done.stderr
    assert done.stderr.count("\n") == 1
    # A config.json the experiment would refuse, and a log of something else.
    subprocess.run(["cp", str(results / "sine" / "seed0" / "config.json"), str(copy)], check=True)
    record = json.loads((copy / "config.json").read_text())
    record["config"]["evolution"]["population"] = 8.0
    (copy / "config.json").write_text(json.dumps(record))
    other = tmp_path / "other.csv"
    other.write_text("foo,bar\n1,2\n")
    for args, needle in [
        ([str(copy)], "not a whole number"),
        ([str(results / "sine" / "seed0"), "--log", str(other)], "not a log"),
    ]:
        done = subprocess.run(
            [sys.executable, "experiments/reproduce.py", *args],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        assert done.returncode == 2 and needle in done.stderr, done.stderr


def test_reproduce_stopped_by_sigterm_stops_its_rerun_and_leaves_no_scratch(results, tmp_path):
    """A ``kill`` of the script alone (not of its process group) stops the rerun child
    too, removes its half-made scratch run and logs nothing."""
    import signal
    import time

    scratch, log = tmp_path / "scratch", tmp_path / "log.csv"
    scratch.mkdir()
    proc = subprocess.Popen(
        [
            sys.executable,
            "experiments/reproduce.py",
            str(results / "gp" / "seed1"),
            "--scratch",
            str(scratch),
            "--log",
            str(log),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # so that the test's signal reaches the script alone
    )
    deadline = time.monotonic() + 120
    while not list(scratch.glob("*/run/config.json")) and time.monotonic() < deadline:
        time.sleep(0.2)  # the rerun has made its run directory
    assert list(scratch.glob("*/run/config.json")), proc.communicate(timeout=60)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "reproduce.py: interrupted"
    assert list(scratch.iterdir()) == []
    assert not log.exists() or "gp/seed1" not in log.read_text()
    # No rerun child was left behind in the script's session.
    left = subprocess.run(["pgrep", "-s", str(proc.pid)], capture_output=True, text=True)
    assert left.stdout.strip() == "", left.stdout


# The report of any folder: the runs/ of gaitjax.experiment, single runs, reruns,
# settings grouped into variants; Holm's adjustment; warnings; n/a.

#: The stamp of a run directory name of ``python -m gaitjax.experiment``.
STAMP = "20250101-000000"


def experiment_name(algo: str, seed: int) -> str:
    """The name ``python -m gaitjax.experiment`` gives a smoke run by default."""
    return f"{algo}-smoke-seed{seed}-{STAMP}"


def flat_copy(results: Path, folder: Path, algos=tuple(ALGORITHMS), seeds=(0, 1)) -> Path:
    """The runner's runs copied into ``folder`` as the experiment names them."""
    folder.mkdir(parents=True, exist_ok=True)
    for algo in algos:
        for seed in seeds:
            shutil.copytree(results / algo / f"seed{seed}", folder / experiment_name(algo, seed))
    return folder


def set_config(run: Path, key: str, setting) -> None:
    record = json.loads((run / "config.json").read_text())
    *path, leaf = key.split(".")
    section = record["config"]
    for name in path:
        section = section[name]
    section[leaf] = setting
    (run / "config.json").write_text(json.dumps(record))


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def warnings_of(done: subprocess.CompletedProcess) -> list[str]:
    prefix = "python -m gaitjax.report: warning: "
    lines = done.stderr.splitlines()
    assert all(line.startswith(prefix) for line in lines), done.stderr  # one line each
    return [line.removeprefix(prefix) for line in lines]


def test_report_reads_the_runs_folder_of_the_experiment_command(results, tmp_path):
    from gaitjax.report import report

    # `python -m gaitjax.report runs/` where the experiment's default --out put its runs,
    # beside an unfinished run (no result.json) and a hidden folder.
    runs = flat_copy(results, tmp_path / "runs")
    unfinished = runs / experiment_name("gp", 5)
    shutil.copytree(runs / experiment_name("gp", 0), unfinished)
    (unfinished / "result.json").unlink()
    shutil.copytree(runs / experiment_name("gp", 0), runs / ".trash" / "gp-copy")
    done = report_cli(Path("runs"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    notes = warnings_of(done)
    # The hidden folder is not searched, but a run in it is named, not passed over.
    left = next(n for n in notes if "run directories left out" in n)
    assert f"runs/{unfinished.name} (unfinished" in left and "2 run directories" in left, left
    assert "runs/.trash (a hidden folder, not searched: it holds a run)" in left, left
    # The same numbers as the runner's layout of the same runs.
    with pytest.warns(ReportWarning):
        report(results, render=False)
    for name in ("table1.csv", "mannwhitney.csv", "equal_budget.csv"):
        assert (runs / name).read_text() == (results / name).read_text(), name
    assert [row["seed"] for row in read_csv(runs / "reality_gap.csv")] == ["0", "1"] * 6
    assert "left out: runs/" in (runs / "table1.md").read_text()
    # A run directory on its own is a folder of one run.
    single = report_cli(runs / experiment_name("sine", 1))
    assert single.returncode == 0, single.stderr
    (row,) = read_csv(runs / experiment_name("sine", 1) / "table1.csv")
    assert row["algorithm"] == "Sine" and row["runs"] == "1"


def test_single_runs_are_shown_as_such_and_no_statistic_reads_nan(results, tmp_path):
    folder = flat_copy(results, tmp_path / "runs", seeds=(0,))
    done = report_cli(folder)
    assert done.returncode == 0, done.stderr
    notes = warnings_of(done)
    assert notes[0].startswith("fewer than 5 runs per algorithm (1 each)")
    markdown = (folder / "table1.md").read_text()
    assert "1 run per algorithm" in markdown and "1 seeds" not in markdown
    assert "(1 run)" in markdown and "(nan)" not in markdown and "(—)" not in markdown
    for name in ("table1.md", "table1.csv", "mannwhitney.csv", "equal_budget.csv"):
        assert "nan" not in (folder / name).read_text().lower(), name
    assert {row["stdev"] for row in read_csv(folder / "table1.csv")} == {"n/a"}
    tests = read_csv(folder / "mannwhitney.csv")
    assert len(tests) == 5
    for row in tests:
        assert row["U"] == row["p"] == row["p_holm"] == row["rank_biserial"] == "n/a"
        assert row["note"].startswith("too few runs (1 against 1")
    assert "- GP: too few runs (1 against 1" in markdown


def test_mann_whitney_is_never_silently_empty(results, tmp_path):
    # Only the reference algorithm: no test can be made, and the report says so.
    folder = flat_copy(results, tmp_path / "runs", algos=("gp_coevolution",))
    done = report_cli(folder)
    assert done.returncode == 0, done.stderr
    message = "no Mann-Whitney tests: GP_co-evolution is the only algorithm here"
    assert message in warnings_of(done)
    assert message in (folder / "table1.md").read_text()
    assert (folder / "mannwhitney.csv").read_text().splitlines() == [
        "algorithm,U,p,p_holm,rank_biserial,n,n_reference,note"
    ]
    # No reference: no test against an algorithm the folder lacks; a warning says so.
    runs = {"sine": [load_run_of("sine", 0)], "gp": [load_run_of("gp", 0)]}
    assert mann_whitney(runs) == []
    experiment = Experiment(runs=runs, variants={}, passed=[])
    assert "no Mann-Whitney tests: GP_co-evolution has no runs here" in caveats_of(experiment, [])


def test_other_settings_in_a_folder_are_compared_as_variants(results, tmp_path):
    folder = flat_copy(results, tmp_path / "runs")
    # GP's runs rerun with raw time, under names of the user's choosing.
    for seed in (0, 1):
        copy = folder / "raw" / f"gp-raw-{seed}"
        shutil.copytree(results / "gp" / f"seed{seed}", copy)
        set_config(copy, "gait.cyclic_time", False)
    done = report_cli(folder)
    assert done.returncode == 0, done.stderr
    assert all(row["runs"] == "2" for row in read_csv(folder / "table1.csv"))  # not 4
    (row,) = read_csv(folder / "variants.csv")
    assert (row["variant"], row["algorithm"], row["runs"]) == ("gait.cyclic_time=false", "GP", "2")
    assert 0 < float(row["p"]) <= 1 and row["p_holm"] == row["p"]  # one test: unchanged
    assert "| gait.cyclic_time=false | GP | fitness | 2 |" in (folder / "table1.md").read_text()


def _rerun(folder: Path) -> None:
    shutil.copytree(folder / experiment_name("gp", 0), folder / "rerun")


def _misnamed(folder: Path) -> None:
    (folder / experiment_name("sine", 1)).rename(folder / experiment_name("sine", 4))


def _two_settings_no_default(folder: Path) -> None:
    for seed in (0, 1):
        set_config(folder / experiment_name("gp", seed), "gait.period", 1.5 + seed)


def _table_would_mix_targets(folder: Path) -> None:
    """Both sine runs get one other target, each at its own distance from where it
    ended (the target mirrored in the line through their two ends), so their files
    still agree."""
    runs = [folder / experiment_name("sine", seed) for seed in (0, 1)]
    ends = [np.array(json.loads((r / "result.json").read_text())["final_xy"]) for r in runs]
    target = np.array(
        json.loads((runs[0] / "config.json").read_text())["config"]["fitness"]["target"]
    )
    along = (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0])
    foot = ends[0] + np.dot(target - ends[0], along) * along
    for run in runs:
        set_config(run, "fitness.target", list(2 * foot - target))


def _two_scales(folder: Path) -> None:
    run = folder / experiment_name("gp", 0)
    set_config(run, "scale", "quick")
    _edit_json("result.json", "scale", "quick")(run)
    run.rename(folder / "gp-other")


@pytest.mark.parametrize(
    ("damage", "needle"),
    [
        (_rerun, "are both gp seed 0 with the same settings (a rerun?)"),
        (_misnamed, "holds the run of sine at scale smoke seed 1, not the one its name says"),
        (
            _two_settings_no_default,
            "runs of gp were made with 2 settings (differing in gait.period",
        ),
        (_table_would_mix_targets, "other settings for fitness.target"),
        (_two_scales, "the runs are at scales quick and smoke"),
    ],
)
def test_a_folder_that_cannot_make_one_table_is_refused_in_one_line(
    results, tmp_path, damage, needle
):
    folder = flat_copy(results, tmp_path / "runs")
    damage(folder)
    done = report_cli(folder)
    assert done.returncode == 2, done.stderr
    assert needle in done.stderr and done.stderr.count("\n") == 1, done.stderr


def test_holm_matches_a_hand_computed_example():
    # Sorted: 0.005 x 4 = 0.02; 0.01 x 3 = 0.03; 0.03 x 2 = 0.06; 0.04 x 1 = 0.04, raised
    # to 0.06 (adjusted p-values never fall with the raw ones).  NaN is no test.
    nan = float("nan")
    adjusted = holm([0.01, 0.04, 0.03, 0.005, nan])
    np.testing.assert_allclose(adjusted[:4], [0.03, 0.06, 0.06, 0.02])
    assert np.isnan(adjusted[4])
    assert holm([0.5, 0.6]) == [1.0, 1.0]  # at most 1
    assert holm([0.2]) == [0.2] and holm([]) == []


def fake_run(algo: str, seed: int, scale: str = "quick", **fitness) -> Run:
    """A run as the report's statistics and warnings see it: its settings and fitness."""
    settings = as_json(cfg.default_config(algo, scale, seed))
    settings["fitness"] |= fitness
    return Run(Path(f"{algo}-{seed}"), seed, {"fitness": 30.0 + seed}, [], {"config": settings})


def test_the_report_warns_of_few_runs_and_of_settings_not_the_papers():
    paper = as_json(cfg.default_config("gp", "paper"))
    # Our default target lies out of reach (issue 27); the paper's is (0, 40).
    assert not_the_paper(paper) == (
        "fitness.target=0.0,400.0 where the paper has fitness.target=0.0,40.0"
    )
    paper["fitness"]["target"] = [0.0, 40.0]
    assert not_the_paper(paper) == ""
    paper["fitness"]["target"] = [0.0, 30.0]
    assert not_the_paper(paper) == (
        "fitness.target=0.0,30.0 where the paper has fitness.target=0.0,40.0"
    )

    def warned(runs):
        experiment = Experiment(runs=runs, variants={}, passed=[])
        return caveats_of(experiment, mann_whitney(runs))

    # Ten runs each at the paper's settings: nothing to warn of.
    near = {"target": [0.0, 40.0]}
    ten = {
        a: [fake_run(a, k, "paper", **near) for k in range(10)] for a in ("gp_coevolution", "sine")
    }
    assert warned(ten) == []
    few = {"gp_coevolution": ten["gp_coevolution"], "sine": ten["sine"][:4]}
    (note,) = warned(few)
    assert note.startswith("fewer than 5 runs per algorithm (Sine 4)")
    quick = {
        a: [fake_run(a, k, "quick", **near) for k in range(5)] for a in ("gp_coevolution", "sine")
    }
    (note,) = warned(quick)
    assert note.startswith("not the paper's settings (scale=quick where the paper has scale=paper)")
    far = {a: [fake_run(a, k, "paper", target=[0.0, 30.0]) for k in range(5)] for a in ten}
    (note,) = warned(far)
    assert "fitness.target=0.0,30.0 where the paper has fitness.target=0.0,40.0" in note


def _reproduce_module():
    path = ROOT / "experiments" / "reproduce.py"
    spec = importlib.util.spec_from_file_location("reproduce", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_swap_keeps_the_folder_s_other_files_and_a_cut_short_one_is_put_right(results, tmp_path):
    reproduce = _reproduce_module()
    root, rerun = tmp_path / "results", tmp_path / "rerun"
    run = root / "sine" / "seed0"
    run.parent.mkdir(parents=True)
    for target in (run, rerun):
        subprocess.run(["cp", "-r", str(results / "sine" / "seed0"), str(target)], check=True)
    (run / "notes.txt").write_text("mine")
    (run / "orphaned-20240101-000000").mkdir()
    (run / "orphaned-20240101-000000" / "result.json").write_text("{}")
    (rerun / "history.csv").write_text("new")
    reproduce._swap(run, rerun)
    assert (run / "notes.txt").read_text() == "mine" and (run / "history.csv").read_text() == "new"
    assert sorted(p.name for p in run.parent.iterdir()) == ["seed0"]
    # A folder inside a run, or a hidden one, holds no run of its own.
    assert reproduce.finished_runs([root]) == [run]
    # Killed between the two renames: the run is missing and its .old holds it.
    os.replace(run, run.with_name(".seed0.old"))
    subprocess.run(["cp", "-r", str(rerun), str(run.with_name(".seed0.rerun"))], check=True)
    assert reproduce.finished_runs([root]) == []
    done = reproduce.recover_swaps([root])
    assert len(done) == 2 and sorted(p.name for p in run.parent.iterdir()) == ["seed0"]
    assert (run / "notes.txt").read_text() == "mine"


def walked_run(algo: str, seed: int, north: float, target: float) -> Run:
    """A run whose best gait ended ``north`` block edges north, toward (0, ``target``)."""
    settings = as_json(cfg.default_config(algo, "quick", seed))
    settings["fitness"]["target"] = [0.0, target]
    result = {"fitness": abs(target - north), "distance": abs(target - north), "simulations": 9}
    result["final_xy"] = [0.0, north]
    return Run(Path(f"{algo}-{seed}"), seed, result, [], {"config": settings})


def test_a_variant_with_another_target_is_compared_on_progress_and_ranked(monkeypatch):
    from gaitjax.report.stats import table1, variants

    far = {
        "gp": [walked_run("gp", k, 20.0 + k, 400.0) for k in range(5)],
        "sine": [walked_run("sine", k, 30.0 + k, 400.0) for k in range(5)],
    }
    # At the near target the sine runs arrive; the GP runs walk past it.
    near = {
        "gp": [walked_run("gp", k, 41.5 + k / 10, 40.0) for k in range(5)],
        "sine": [walked_run("sine", k, 37.0 + k, 40.0) for k in range(5)],
    }
    rows = {row["algorithm"]: row for row in variants(far, {"near": near})}
    gp, sine = rows["GP"], rows["Sine"]
    assert gp["measure"] == sine["measure"] == "progress"
    assert gp["mean"] == pytest.approx(41.7) and gp["default_mean"] == pytest.approx(22.0)
    assert gp["best"] == pytest.approx(41.9)  # the farthest
    assert gp["rank_biserial"] == -1.0  # every near run walked farther: r < 0, not worse
    assert (gp["rank_default"], gp["rank_variant"]) == (2, 1)  # the ranking changed
    assert (sine["rank_default"], sine["rank_variant"]) == (1, 2)
    # Another setting of the same fitness is compared on the fitness.
    same = {"gp": [walked_run("gp", k, 25.0 + k, 400.0) for k in range(5)]}
    (row,) = variants(far, {"same": same})
    assert row["measure"] == "fitness" and row["mean"] == pytest.approx(373.0)
    gaps = [
        {"algorithm": PAPER_NAMES[a], "worst": 0.5, "drawn_p10": 0.4, "foot_slip": 0.3}
        | {"peak_joint_speed": 7.0}
        for a in near
        for _ in range(5)
    ]
    by_algo = {row["algorithm"]: row for row in table1(near, gaps)}
    assert by_algo["Sine"]["reached"] == 3  # 39, 40 and 41 end within 1 of 40
    assert by_algo["GP"]["reached"] == 0
    assert by_algo["GP"]["progress_best"] == pytest.approx(41.9)
    assert by_algo["GP"]["speed_mean"] == pytest.approx(41.7 * 0.1 / 12)
    # An algorithm the paper did not run has no paper figures: n/a, not a KeyError.
    from gaitjax.report import stats
    from gaitjax.report.tables import tables_markdown

    paperless = {k: v for k, v in stats.PAPER_TABLE1.items() if k != "gp"}
    monkeypatch.setattr(stats, "PAPER_TABLE1", paperless)
    rows = table1(near, gaps)
    text = tables_markdown(rows, [], [], "quick", [5] * len(rows))
    (line,) = [line for line in text.splitlines() if line.startswith("| GP |")]
    assert "| n/a | n/a | n/a / n/a |" in line and "nan" not in text


#: Finished runs committed with the project: a folder of them needs no run of its own.
COMMITTED = ROOT / "experiments" / "results" / "quick"


def committed_copy(folder: Path, algo: str = "sine", seeds=(0, 1)) -> Path:
    """Committed finished runs of ``algo`` copied into ``folder/<algo>/seed<k>``."""
    for seed in seeds:
        shutil.copytree(COMMITTED / algo / f"seed{seed}", folder / algo / f"seed{seed}")
    return folder


def _replace_by(kind: str):
    def edit(path: Path) -> None:
        path.unlink()
        if kind == "folder":
            path.mkdir()
        elif kind == "link":
            path.symlink_to(path.parent / "nowhere")
        elif kind == "fifo":
            os.mkfifo(path)

    return edit


def _append(text: str):
    def edit(path: Path) -> None:
        with open(path, "a") as f:
            f.write(text)

    return edit


@pytest.mark.parametrize(
    ("name", "edit", "needle"),
    [
        ("history.csv", _replace_by("missing"), "whose history.csv is missing"),
        ("history.csv", _replace_by("folder"), "whose history.csv is a folder"),
        ("history.csv", _replace_by("link"), "whose history.csv is a link to nothing"),
        ("history.csv", _replace_by("fifo"), "whose history.csv is a fifo"),
        ("config.json", _replace_by("missing"), "whose config.json is missing"),
        ("config.json", _replace_by("fifo"), "whose config.json is a fifo"),
        ("result.json", _replace_by("fifo"), "whose result.json is a fifo"),
        ("history.csv", _append("1," * 70_000 + "\n"), "history.csv: longer than"),
        ("history.csv", _append("1,generation,1,1,1,1,1,1,1,1,1,1\n" * 20_000), "longer than"),
    ],
)
def test_a_finished_run_with_a_missing_odd_or_huge_file_is_refused_in_one_line(
    tmp_path, name, edit, needle, monkeypatch, capsys
):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "disable"))
    folder = committed_copy(tmp_path / "runs")
    edit(folder / "sine" / "seed1" / name)
    assert report_main([str(folder), "--no-render"]) == 2  # a fifo is never waited on
    err = capsys.readouterr().err
    assert needle in err and str(folder / "sine" / "seed1") in err and err.count("\n") == 1, err
    assert not (folder / "table1.md").exists()


def test_a_history_field_beyond_csvs_limit_is_one_line_naming_the_file(tmp_path):
    history = tmp_path / "history.csv"
    history.write_text("step\n" + "x" * 200_000 + "\n")
    with pytest.raises(ValueError, match=r"history.csv: not a run's history \(field larger"):
        read_history(history)
    history.write_bytes(b"step\n\xff\n")
    with pytest.raises(ValueError, match="history.csv: not UTF-8"):
        read_history(history)


def test_a_folder_nested_a_thousand_deep_is_refused_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "disable"))
    deep = tmp_path / "deep"
    deep.mkdir()
    monkeypatch.chdir(deep)
    for _ in range(1100):  # deeper than Python's recursion limit
        os.mkdir("d")
        os.chdir("d")
    monkeypatch.chdir(tmp_path)
    try:
        assert report_main([str(deep), "--no-render"]) == 2
    finally:  # pytest's own clean-up of tmp_path recurses, and would overflow
        subprocess.run(["rm", "-rf", str(deep)], check=True)
    err = capsys.readouterr().err
    assert "holds folders more than 32 deep" in err and err.count("\n") == 1, err


def test_a_report_writes_all_its_outputs_or_none_and_removes_its_stale_ones(
    tmp_path, monkeypatch, capsys
):
    import errno

    import gaitjax.report.write as write

    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "disable"))
    folder = committed_copy(tmp_path / "runs", seeds=(0,))
    # An earlier report, with variants and Figure 3; and a file of the user's.
    old = {name: f"earlier {name}".encode() for name in write.OUTPUTS}
    for name, content in old.items():
        (folder / name).write_bytes(content)
    shas = {name: [hashlib.sha256(content).hexdigest()] for name, content in old.items()}
    (folder / write.MANIFEST).write_text(json.dumps(shas))  # the earlier report's note
    (folder / "notes.txt").write_text("mine")
    written = []

    def full_disk(path, data):  # the disk fills up at the fourth output
        if len(written) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        written.append(path)
        rundir_write(path, data)

    rundir_write = write.write_atomic
    monkeypatch.setattr(write, "write_atomic", full_disk)
    capsys.readouterr()
    assert report_main([str(folder), "--no-render"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and str(folder / "equal_budget.csv") in err, err
    assert err.count("\n") == 1, err
    assert {name: (folder / name).read_bytes() for name in old} == old  # all earlier ones
    listed = sorted([*old, write.MANIFEST, "notes.txt", "sine"])
    assert sorted(p.name for p in folder.iterdir()) == listed
    monkeypatch.undo()
    # Room again: the new report, and nothing of the earlier one beside it.
    done = report_cli(folder, render=osmesa_available())
    assert done.returncode == 0, done.stderr
    assert not (folder / "variants.csv").exists() and (folder / "notes.txt").read_text() == "mine"
    # One algorithm, not GP_co-evolution: no test against algorithms the folder lacks.
    assert "no Mann-Whitney tests: GP_co-evolution has no runs here" in warnings_of(done)
    assert len((folder / "mannwhitney.csv").read_text().splitlines()) == 1
    markdown = (folder / "table1.md").read_text()
    if osmesa_available():  # Figure 3 names the run it films
        assert "the best gait of Sine, seed 0, fitness" in markdown
        assert str(folder / "sine" / "seed0") in markdown
        assert (folder / "figure3_gait.gif").read_bytes() != old["figure3_gait.gif"]
    else:
        assert not (folder / "figure3_gait.gif").exists()
    with Image.open(folder / "figure4_trajectories.png") as image:  # one panel, not six
        assert image.size[0] < 1210


def test_a_file_of_the_users_where_an_output_goes_is_neither_replaced_nor_deleted(tmp_path, capsys):
    """A user's variants.csv, or a replay's GIF saved as figure3_gait.gif, is no earlier
    report's output: the report refuses to start, and both stay as they were."""
    folder = committed_copy(tmp_path / "runs", seeds=(0,))
    (folder / "variants.csv").write_text("notes")
    assert report_main([str(folder), "--no-render"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a file that no report wrote" in err, err
    assert (folder / "variants.csv").read_text() == "notes"
    assert not (folder / "table1.md").exists()
    (folder / "variants.csv").unlink()
    assert report_main([str(folder), "--no-render"]) == 0  # its own outputs, then again
    (folder / "figure3_gait.gif").write_bytes(b"GIF89a a replay's")
    assert report_main([str(folder), "--no-render"]) == 2
    assert (folder / "figure3_gait.gif").read_bytes() == b"GIF89a a replay's"
    (folder / "figure3_gait.gif").unlink()
    assert report_main([str(folder), "--no-render"]) == 0


def test_a_killed_reports_staging_folder_is_removed_and_no_other(tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "disable"))
    folder = committed_copy(tmp_path / "runs", seeds=(0,))
    killed, mine = folder / ".report-abcd1234", folder / ".report-notes"
    for where in (killed, mine):
        where.mkdir()
        (where / "table1.md").write_text("half")
    assert report_main([str(folder), "--no-render"]) == 0
    assert not killed.exists() and (mine / "table1.md").read_text() == "half"


def test_a_run_in_a_hidden_folder_is_named_as_left_out(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "disable"))
    folder = committed_copy(tmp_path / "runs", seeds=(0,))
    hidden = [folder / ".sine-quick-seed1-20261222-000000", folder / ".old" / "sine" / "seed1"]
    for where in hidden:
        shutil.copytree(COMMITTED / "sine" / "seed1", where)
    assert report_main([str(folder), "--no-render"]) == 0
    err = capsys.readouterr().err
    for name in (hidden[0], folder / ".old"):
        assert f"{name} (a hidden folder, not searched: it holds a run)" in err, err


def test_a_folder_of_runs_of_another_task_gets_no_table1(tmp_path, monkeypatch, capsys):
    """A turn's score is no distance to a target: beside the paper's columns it would
    read as one."""
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "disable"))
    folder = committed_copy(tmp_path / "runs", seeds=(0,))
    record = json.loads((folder / "sine" / "seed0" / "config.json").read_text())
    record["config"]["fitness"]["task"] = "turn_left"
    (folder / "sine" / "seed0" / "config.json").write_text(json.dumps(record))
    assert report_main([str(folder), "--no-render"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fitness.task=turn_left, not the paper's reach" in err, err


def test_a_variant_of_the_same_settings_is_said_to_be_a_copy(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "disable"))
    folder = committed_copy(tmp_path / "runs", seeds=(0,))
    copy = committed_copy(tmp_path / "copy", seeds=(0,))
    assert report_main([str(folder), "--no-render", "--variant", f"x={copy}"]) == 0
    err = capsys.readouterr().err
    assert "variant x: its runs have the same settings as the report's own" in err, err


def test_a_distance_that_is_not_where_the_gait_ended_is_refused():
    """Fitness, distance and history edited alike still contradict final_xy."""
    from gaitjax.report.runs import _check_consistent, load_run

    run = load_run(COMMITTED / "sine" / "seed0")
    result = {**run.result, "fitness": run.result["fitness"] - 50}
    result["distance"] = run.result["distance"] - 50
    history = [dict(row) for row in run.history]
    history[-1]["best"] = str(result["fitness"])
    config = cfg.from_dict(run.record["config"])
    with pytest.raises(ValueError, match="distance is not final_xy's distance from the target"):
        _check_consistent(run.path, result, history, config)
    _check_consistent(run.path, run.result, run.history, config)  # as committed: consistent


def test_figure4_has_a_panel_per_algorithm_present_only():
    runs = {"sine": [load_run_of("sine", 0)], "gp": [load_run_of("gp", 0)]}
    fig = trajectories_figure(runs, (0.0, 400.0))
    assert [ax.get_title() for ax in fig.get_axes()] == [PAPER_NAMES["gp"], PAPER_NAMES["sine"]]


def load_run_of(algo: str, seed: int) -> Run:
    from gaitjax.report import load_run

    return load_run(COMMITTED / algo / f"seed{seed}")


@pytest.mark.parametrize("inner", ["", "base", ".."])
def test_a_variant_folder_that_holds_or_lies_in_the_report_folder_is_refused(
    tmp_path, capsys, inner
):
    """Runs compared with themselves would say nothing: the folders must lie side by side."""
    folder = tmp_path / "runs"
    (folder / "base").mkdir(parents=True)
    with pytest.raises(SystemExit) as done:
        report_main([str(folder), "--no-render", "--variant", f"x={folder / inner}"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert "hold each other's runs" in err and err.count("\n") == 1, err
    assert sorted(p.name for p in folder.iterdir()) == ["base"]  # nothing written


def test_a_variant_that_holds_the_reports_own_runs_by_a_link_is_refused(tmp_path, capsys):
    """A link into the report's folder, or one folder under two labels, would compare
    runs with themselves; a label is one line of a table."""
    folder, other = tmp_path / "runs", tmp_path / "other"
    (folder / "sine").mkdir(parents=True)
    shutil.copytree(COMMITTED / "sine" / "seed0", folder / "sine" / "seed0")
    (other / "sine").mkdir(parents=True)
    (other / "sine" / "seed0").symlink_to(folder / "sine" / "seed0")
    for argv, needle in [
        (["--variant", f"x={other}"], "hold the same run"),
        (["--variant", f"x={other}", "--variant", f"y={other}"], "hold the same run"),
        (["--variant", f"x\ny={other}"], "or a control"),
    ]:
        with pytest.raises(SystemExit) as done:
            report_main([str(folder), "--no-render", *argv])
        assert done.value.code == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err
    assert sorted(p.name for p in folder.iterdir()) == ["sine"]  # nothing written
