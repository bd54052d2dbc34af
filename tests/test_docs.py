"""The documentation: the site builds strictly, its config reference holds every key,
and the README stays one screen whose links lead somewhere."""

import html
import importlib.util
import os
import re
import subprocess
import sys

import pytest

from gaitjax import config as cfg
from tests.shared import ROOT


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    for module in ("mkdocs", "material", "mkdocstrings_handlers.python"):
        if importlib.util.find_spec(module.split(".")[0]) is None:
            pytest.skip(f"{module} is not installed: pip install -e '.[docs]'")
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT), "NO_MKDOCS_2_WARNING": "1"},
    )
    assert done.returncode == 0, done.stderr[-4000:]
    return out


def test_the_docs_build_strictly(site):
    for page in ("index.html", "reference/api/index.html", "results/index.html"):
        assert (site / page).is_file(), page
    api = (site / "reference/api/index.html").read_text()
    assert "run_experiment" in api and "evaluate_gait" in api
    # The results are included from the committed files at build time, not pasted.
    results = html.unescape((site / "results/index.html").read_text())
    assert "<!-- include:" not in results
    table1 = (ROOT / "experiments/results/near_target/quick/table1.md").read_text()
    first_row = next(line for line in table1.splitlines() if line.startswith("| GP_co"))
    assert first_row.split(" | ")[1] in results


def test_the_config_reference_holds_every_key(site):
    page = html.unescape((site / "reference/config/index.html").read_text())
    assert "<!-- config-keys -->" not in page
    # The first cell of each row is its key.
    listed = set(re.findall(r"<tr>\s*<td><code>([\w.]+)</code></td>", page))
    expected = set(cfg.keys()) - set(cfg.PRESET_KEYS)
    assert expected - listed == set(), "config keys missing from the reference"
    assert listed - expected == set(), "the reference lists keys the config does not have"


def test_the_readme_is_one_screenful_and_its_links_resolve():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert links
    for link in links:
        if "://" not in link:
            assert (ROOT / link).exists(), f"README links to {link}, which does not exist"


def test_the_package_layout_table_names_every_module_of_its_folders():
    """The layout table of docs/concepts/algorithms.md: where a row lists a folder's
    modules, it lists each one there is, and no other."""
    import re

    table = (ROOT / "docs" / "concepts" / "algorithms.md").read_text()
    rows = re.findall(r"^\| `([a-z_/]+)/` \| (.*) \|$", table, re.MULTILINE)
    assert {"gaitjax", "cli", "runs", "evolution", "robot", "sim", "analysis"} <= {
        folder for folder, _ in rows
    }
    checked = 0
    for folder, cell in rows:
        named = set(re.findall(r"`([a-z_]+\.py)`", cell)) - {"__init__.py"}
        if not named:
            continue
        where = ROOT / "gaitjax" / ("" if folder == "gaitjax" else folder)
        there = {p.name for p in where.glob("*.py")} - {"__init__.py"}
        assert named == there, (folder, sorted(named ^ there))
        checked += 1
    assert checked >= 7
    top = {p.name for p in (ROOT / "gaitjax").glob("*.py")}
    assert len(top) <= 12, sorted(top)  # at most 12 modules at the top of the package


def test_the_tests_mirror_the_package():
    """Each folder of tests/ tests the package folder of its name (tests/gp: gaitjax.gp),
    so a module's tests are found where the module is."""
    folders = {p.parent.name for p in (ROOT / "tests").glob("*/test_*.py")}
    assert folders, "no test folders"
    for folder in folders:
        assert (ROOT / "gaitjax" / folder / "__init__.py").is_file(), folder
