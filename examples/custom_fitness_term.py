"""Add a fitness term of your own: here, a cost for drifting sideways off the line north.

    python examples/custom_fitness_term.py

A term is a function ``term(position, config)``: the tracked torso positions
(batch, steps, 3) in metres and the run's ``gaitjax.robot.fitness.FitnessConfig`` in, one
value per simulation (batch,) out.  It is traced by JAX, so it uses ``jax.numpy`` and
no Python ``if`` on values.  A run names it as ``module:function=weight`` in
``fitness.extra_terms``, where ``module`` is importable: this file is, as
``custom_fitness_term``, because Python puts the script's folder on its path (for a run
started elsewhere, put your terms in a module on ``PYTHONPATH``).  The weighted terms
are added to the paper's fitness, recorded in ``config.json`` and scored again on
``--resume`` and replay, which therefore need the module importable too:
``PYTHONPATH=examples gaitjax replay runs/no-drift`` from the repository's root.
"""

import jax
import jax.numpy as jnp


def drift(position: jax.Array, config) -> jax.Array:
    """Mean distance from the line x = 0 over the walk, in block edges."""
    x = position[:, -config.walking_steps :, 0] / config.block_edge
    return jnp.mean(jnp.abs(x), axis=-1)


if __name__ == "__main__":  # the run imports this module for ``drift``: do not run twice
    import gaitjax

    config = gaitjax.default_config("sine_composite", "smoke", seed=3)
    config = gaitjax.override(
        config,
        {
            "simulation.nthread": 1,
            "simulation.backend": "native",
            # Our term, and the built-in bounce term (gaitjax.robot.fitness.TERMS), weighed in.
            "fitness.extra_terms": "custom_fitness_term:drift=2, bounce=1",
        },
    )
    run = gaitjax.run_experiment(config, "runs/no-drift", resume="auto")
    result = run.result
    print(
        f"fitness {result['fitness']:.3f} = distance {result['distance']:.3f}"
        f" + penalty {result['penalty']:.0f} + extra terms {result['extra']:.3f}"
    )
    saved = gaitjax.read_run("runs/no-drift")
    assert gaitjax.evaluate_gait(saved.gait, saved.config).extra == result["extra"]
