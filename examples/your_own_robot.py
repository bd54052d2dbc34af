"""Evolve a gait for a robot of your own: the spec and model of "Add your robot".

    python examples/your_own_robot.py                       # a smoke run into runs/myrobot
    gaitjax robot check examples/myrobot/myrobot.toml       # the spec, checked alone
    gaitjax replay runs/myrobot --video myrobot.mp4         # then film its best gait

``examples/myrobot/`` holds the guide's spec (``myrobot.toml``, 4 legs of a hip and a
knee) beside its MJCF model: copy both, rename the bodies, joints and actuators to
your robot's, and run it with ``--set simulation.robot=PATH/myrobot.toml``.  A leg of
2 joints gets 2 GP trees, 4 legs 4 direction bits and 4 phases.  Smoke scale takes
well under a minute; its gait is no walk yet, use "quick" for one.
"""

from pathlib import Path

import gaitjax

spec = Path(__file__).resolve().parent / "myrobot" / "myrobot.toml"
config = gaitjax.default_config("gp_coevolution", "smoke", seed=0)
config = gaitjax.override(
    config,
    {"simulation.robot": str(spec), "simulation.nthread": 1, "simulation.backend": "native"},
)

run = gaitjax.run_experiment(config, "runs/myrobot", resume="auto")
gait = gaitjax.read_run("runs/myrobot").gait
trees, legs = gait.leg.ops.shape[0], gait.coordination.phase.shape[0]
print(f"myrobot: {trees} GP trees (one per joint of a leg), {legs} direction bits and phases")
print(f"myrobot: fitness {run.result['fitness']:.3f} after {run.result['simulations']} simulations")
