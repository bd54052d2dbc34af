"""The GP module: single-leg motion patterns as trees of a function of time.

A JAX engine in which a population of trees is a pytree of fixed-size postfix arrays
(:mod:`gaitjax.gp.program` documents the encoding) and every operator is a pure, jitted
function of a whole population.  The operators take their settings as arguments and
have no defaults of their own; :class:`GPConfig` is the one home of every default.

* :func:`evaluate`, :func:`evaluate_at`: the stack machine (:mod:`.interpreter`).
* :func:`parse`, :func:`to_infix`: infix text form (:mod:`.text`).
* :func:`ramped_half_and_half`: initialisation (:mod:`.initialisation`).
* :func:`crossover`, :func:`mutate`: variation (:mod:`.crossover`).
* :func:`proportional_tournament`: selection with bloat control (:mod:`.selection`).
* :func:`vary`: variation of selected pairs, crossover or copy and then mutation
  (:mod:`.breeding`); ``gaitjax.evolution.generational.generational_step`` makes a generation
  of it and of :func:`proportional_tournament`.
* :class:`GPConfig`: the module's settings (:mod:`.config`).
"""

from gaitjax.gp.breeding import vary
from gaitjax.gp.config import GPConfig
from gaitjax.gp.crossover import crossover, mutate
from gaitjax.gp.initialisation import generate, ramp, ramped_half_and_half
from gaitjax.gp.interpreter import evaluate, evaluate_at, evaluate_scan
from gaitjax.gp.program import Programs, depths, is_valid, sizes
from gaitjax.gp.selection import proportional_tournament
from gaitjax.gp.text import parse, to_infix

__all__ = [
    "GPConfig",
    "Programs",
    "crossover",
    "depths",
    "evaluate",
    "evaluate_at",
    "evaluate_scan",
    "generate",
    "is_valid",
    "mutate",
    "parse",
    "proportional_tournament",
    "ramp",
    "ramped_half_and_half",
    "sizes",
    "to_infix",
    "vary",
]
