"""Evolve a gait, then replay it: simulate its best gait again and check the fitness.

    python examples/evolve_and_replay.py             # a smoke-scale run into runs/evolved
    gaitjax replay runs/evolved --video evolved.mp4  # then film its best gait

The run is one call; its run directory holds everything a replay needs (config.json,
best_genome.npz), so the gait is rebuilt from the files alone, as ``gaitjax replay
runs/evolved`` does.  Smoke scale takes well under a minute; use "quick" for a real run.
"""

import gaitjax

config = gaitjax.default_config("sine_composite", "smoke", seed=3)
# One MuJoCo thread on the native backend: the run is the same on any machine.
config = gaitjax.override(config, {"simulation.nthread": 1, "simulation.backend": "native"})

# resume="auto" continues the run where there is one, so the script can run again.
run = gaitjax.run_experiment(config, "runs/evolved", resume="auto")
print(f"evolved: fitness {run.result['fitness']:.3f} after {run.result['simulations']} simulations")

saved = gaitjax.read_run("runs/evolved")
print("its gait:", saved.result["gait"])
score = gaitjax.evaluate_gait(saved.gait, saved.config)
print(f"replayed: fitness {score.fitness:.3f}, {score.distance:.2f} block edges from the target")
assert score.fitness == saved.result["fitness"], "the replay did not reproduce the run"
