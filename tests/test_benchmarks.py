"""Every benchmark runs as docs/guides/performance.md documents it, from the repository
root, in its tiny mode: a documented benchmark command cannot break silently.  The figures of a
tiny run mean nothing; only that every code path runs and reports is tested."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.shared import ROOT

BENCHMARKS = sorted(p.name for p in (ROOT / "benchmarks").glob("*.py") if p.name != "timing.py")


def test_every_benchmark_has_a_tiny_mode():
    for name in BENCHMARKS:
        assert "--tiny" in (ROOT / "benchmarks" / name).read_text(), name


@pytest.mark.slow
@pytest.mark.parametrize("name", BENCHMARKS)
def test_benchmark_runs_in_tiny_mode(name, tmp_path):
    extra = ["--markdown", str(tmp_path / "out.md")] if name == "throughput.py" else []
    done = subprocess.run(
        [sys.executable, f"benchmarks/{name}", "--tiny", *extra],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    # Each prints its figures as one JSON object (pretty-printed or on its last line).
    text = done.stdout.strip()
    figures = json.loads(text if text.startswith("{") else text.splitlines()[-1])
    assert figures
    if name == "throughput.py":
        assert "ratio_to_bound" in figures["native"]
        sweeps = {s["size"]: s for s in figures["scaling"]["sweeps"]}
        assert set(sweeps) == {"population", "steps", "max_len"}
        assert all(s["points"][0]["cost_per_unit_relative"] == 1 for s in sweeps.values())
        assert figures["ray"] is None or figures["ray"]["speedup_2_vs_1_actor"] > 0
        assert (tmp_path / "out.md").read_text().startswith("# Throughput")


@pytest.mark.parametrize(
    "args",
    [
        ["gp_throughput.py", "--samples", "0"],
        ["peers.py", "--trees", "-3"],
        ["ray_scaling.py", "--batch", "x"],
        ["timestep_convergence.py", "--reference-ms", "nan"],
        ["timestep_convergence.py", "/nonexistent", "--tiny"],
        ["throughput.py", "--tiny", "--markdown", "/nonexistent/x.md"],
    ],
)
def test_a_benchmark_refuses_bad_arguments_in_one_line(args):
    name, *rest = args
    done = subprocess.run(
        [sys.executable, f"benchmarks/{name}", *rest], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.count("\n") == 1 and "error:" in done.stderr, done.stderr
    assert not Path("/nonexistent").exists()
