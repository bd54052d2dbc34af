"""mkdocs hooks: pages that are generated, not pasted.

- ``<!-- config-keys -->`` becomes the table of every ``--set`` key, made from the config
  dataclasses' docstrings by ``gaitjax.config.key_help``, as ``--help`` makes its list.
- ``<!-- include: PATH -->`` becomes the file at PATH (relative to the repository root),
  e.g. a report's ``table1.md`` or ``experiments/results/beyond.md``, as it is committed.
- The figures those pages show live beside the runs under ``experiments/results``; they
  are added to the site at their repository paths rather than copied into ``docs/``.
  Pages link them by their path in the repository (``../../experiments/...`` from
  ``docs/results/``), so the links work on GitHub too; on the site, where
  ``experiments/`` sits beside the pages, they are rewritten to the site's path.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files
from mkdocs.structure.pages import Page

ROOT = Path(__file__).resolve().parent.parent
CONFIG_MARKER = "<!-- config-keys -->"
INCLUDE = re.compile(r"<!-- include: (\S+) -->")
#: A Markdown link or image target that climbs out of ``docs/``.
REPOSITORY_LINK = re.compile(r"\]\(((?:\.\./)+experiments/[^)\s]+)\)")
#: The committed figures the docs show, by their path in the repository.
FIGURES = (
    "experiments/results/quick/figure4_trajectories.png",
    "experiments/results/quick/convergence.png",
    "experiments/results/near_target/quick/figure4_trajectories.png",
    "experiments/results/near_target/quick/convergence.png",
    "experiments/results/near_target/quick/figure3_filmstrip.png",
    "experiments/results/near_target/quick/figure3_gait.gif",
    "experiments/results/navigate/quick/gp_coevolution/seed0/path.png",
)


def config_table() -> str:
    """Every settable key with its type, default (GP co-evolution, quick) and meaning."""
    from gaitjax import config as cfg

    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for item in cfg.key_help(cfg.default_config()):
        if item.key in cfg.PRESET_KEYS:
            continue  # algo and scale are --algo and --scale, not --set keys
        value = ",".join(map(str, item.value)) if isinstance(item.value, tuple) else item.value
        meaning = item.meaning.replace("|", "\\|")
        rows.append(f"| `{item.key}` | {item.kind} | `{value}` | {meaning} |")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page: Page, config: MkDocsConfig, files: Files) -> str:
    if CONFIG_MARKER in markdown:
        markdown = markdown.replace(CONFIG_MARKER, config_table())

    def include(match: re.Match) -> str:
        path = ROOT / match.group(1)
        if not path.is_file():
            raise FileNotFoundError(f"{page.file.src_uri}: no file {match.group(1)} to include")
        return path.read_text()

    def site_link(match: re.Match) -> str:
        # The page's folder in the repository, and the figure's path from the root.
        folder = posixpath.dirname(f"docs/{page.file.src_uri}")
        target = posixpath.normpath(posixpath.join(folder, match.group(1)))
        if target not in FIGURES:
            raise FileNotFoundError(f"{page.file.src_uri}: {match.group(1)} is not in FIGURES")
        return f"]({posixpath.relpath(target, posixpath.dirname(page.file.src_uri) or '.')})"

    return REPOSITORY_LINK.sub(site_link, INCLUDE.sub(include, markdown))


def on_files(files: Files, config: MkDocsConfig) -> Files:
    for figure in FIGURES:
        files.append(File(figure, str(ROOT), config["site_dir"], config["use_directory_urls"]))
    return files
