"""Run the paper's experiment: all six algorithms x N seeds at one scale.

    python experiments/run.py --scale quick            # 6 x 10 runs, some 3 to 4 h on 2 cores
    python experiments/run.py --scale medium --seeds 10
    python -m gaitjax.report experiments/results/quick # Table 1, tests, figures

Runs go to ``experiments/results/<scale>/<algo>/seed<k>/`` (the run directory of
``gaitjax.experiment``), their logs to ``.../<scale>/logs/``.  A run that finished is
skipped and an interrupted one resumed, so the command can simply be started again.
``--jobs`` runs go on at once, each with ``cores / jobs`` simulation threads: on a CPU
one single-threaded run per core keeps every core busy, including while a run does
its (single-threaded) JAX work.

All runs of one results folder must come from one commit of the code (each run records
its commit in ``config.json``): the runner refuses to add runs made by another commit,
and warns when the checkout has uncommitted changes.  To finish an experiment after
the code moved on, run the runner of a checkout of the experiment's commit, e.g.
``git worktree add ../exp COMMIT && python ../exp/experiments/run.py --results
experiments/results``: it runs the code beside it, whatever is installed.

Scales (``gaitjax.config.SCALES``): ``smoke`` for tests; ``quick`` 4 to 8 minutes a run
on one core of this 2-core machine (the MX-64 robot); ``medium`` about 2.5 times that;
``paper`` as section 5.2, some 30 times a quick run.
"""

from __future__ import annotations

import sys
from pathlib import Path

#: The checkout this script belongs to: its gaitjax runs the experiment, whichever
#: gaitjax is installed.
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gaitjax.runs.grid import main  # noqa: E402

RESULTS = ROOT / "experiments" / "results"

if __name__ == "__main__":
    sys.exit(main(prog="experiments/run.py", default_results=RESULTS))
