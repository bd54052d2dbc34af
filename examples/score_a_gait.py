"""Score gaits written by hand, as a run would score them.

    python examples/score_a_gait.py

A decomposed gait is one leg's three joint functions of the time t (lift, knee,
twist; radians, clipped to ±π/2) and a coordination that deploys them to the four
legs (nw, ne, sw, se): a direction bit (1 runs the leg's motion backwards in time) and
a phase (a shift by that fraction of the 2 s period).  ``evaluate_gait`` simulates it
in MuJoCo and returns its fitness: the distance of the torso's end point from the
target in block edges (0.1 m) plus 100 per walking step spent too low.  Lower is better.
"""

import gaitjax

# Smoke scale: 0.4 s to stand up and 1.2 s of walking, so fitnesses are only comparable
# with each other, not with quick or paper-scale runs.
config = gaitjax.default_config("gp_coevolution", "smoke")
config = gaitjax.override(config, {"simulation.nthread": 1, "simulation.backend": "native"})

leg = ["sin(pi * t) * 0.6", "0.8", "cos(pi * t) * 0.4"]
# The pronk moves all four legs alike, in mirror symmetry about the body's axes, so its
# pushes cancel: the torso rises and falls on the spot and ends where it started (0, 0),
# 400 block edges from the target, and it is lower than 1 block edge (0.68 at the end)
# for 57 walking steps, 100 each: fitness 400 + 5,700.  The trot's diagonal pairs
# break that symmetry, and it moves.
gaits = {
    "trot (diagonal legs together)": {"direction": [0, 1, 0, 1], "phase": [0, 0.5, 0.5, 0]},
    "pronk (all legs in step)": {"direction": [0, 0, 0, 0], "phase": [0, 0, 0, 0]},
}
for name, coordination in gaits.items():
    score = gaitjax.evaluate_gait({"leg": leg, "coordination": coordination}, config)
    x, y, _ = score.trajectory[-1] / config.fitness.block_edge  # metres to block edges
    print(
        f"{name}: fitness {score.fitness:.2f} (distance {score.distance:.2f},"
        f" penalty {score.penalty:.0f}), ended at ({x:.2f}, {y:.2f})"
    )
