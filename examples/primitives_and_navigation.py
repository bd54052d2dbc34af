"""Motion primitives and navigation, from a committed run of the repository.

    python examples/primitives_and_navigation.py

A motion primitive is a new motion (turn, walk backward, sideways) evolved for the
*frozen* best leg of a finished co-evolution run by re-evolving its coordination only
(``gaitjax.primitive_config``, a config for ``gaitjax.run_experiment``).  The path
follower (``gaitjax.follow_waypoints``) strings a run's primitives together: every 2 s
it plays the one that brings the current waypoint closer.

Evolving primitives at quick scale takes minutes each, so this script walks a square
with the committed GP co-evolution run of seed 0 and its committed primitives
(experiments/results/), and only shows the config a new primitive would run with.
"""

from pathlib import Path

import gaitjax

RESULTS = Path(__file__).resolve().parent.parent / "experiments" / "results"
run = RESULTS / "near_target" / "quick" / "gp_coevolution" / "seed0"
primitives = RESULTS / "primitives" / "quick" / "gp_coevolution" / "seed0"

# A primitive's config: the source run's settings, its best leg frozen, the task's
# fitness, and the budget of a whole co-evolution run.  To evolve it:
# gaitjax.run_experiment(config, "runs/turn_left").
config = gaitjax.primitive_config(run, "turn_left")
print(f"a turn_left primitive would run {config.fitness.task!r} on the frozen legs")
print(f"  {config.primitive.legs}")

# A square of side 20 block edges (2 m), clockwise; a waypoint within 3 is reached.
navigation = gaitjax.follow_waypoints(run, "0,20;20,20;20,0;0,0", primitives)
record = navigation.record
print("primitives played:", " ".join(record["choices"]))
errors = ", ".join(f"{e:.2f}" for e in record["waypoint_errors"])
worst = record["worst_error"]
print(f"closest approach to each waypoint (block edges): {errors}; worst {worst:.2f}")
