site_name: gaitjax
site_description: Co-evolution of walking gaits for legged robots (the paper's crab-like quadruped, a hexapod, your own), vectorised in JAX and MuJoCo
docs_dir: docs
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            members_order: source
            show_root_heading: true
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
  __pycache__/
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The robot and its servos: concepts/robot.md
      - Fitness and units: concepts/fitness.md
      - GP trees and the stack machine: concepts/gp.md
      - Coordination and co-evolution: concepts/coevolution.md
      - The six algorithms as a grid: concepts/algorithms.md
  - Guides:
      - Running and settings: guides/running.md
      - Grids, Ray, reproducing: guides/grids.md
      - Replay, video, viewer: guides/replay.md
      - Reports: guides/reports.md
      - Beyond the paper: guides/beyond.md
      - Backends: guides/backends.md
      - Performance and GPUs: guides/performance.md
      - Add your robot: guides/robots.md
      - Extending gaitjax: guides/extending.md
  - Reference:
      - Python API: reference/api.md
      - Config keys: reference/config.md
      - The run directory: reference/rundir.md
      - What happens when: reference/faults.md
  - Results:
      - Table 1 and readings: results/index.md
      - Provenance: results/provenance.md
