"""The paper's fitness (sections 3.3.1 and 5.1), minimised.

The robot starts lying in the centre of a flat arena, gets a start-up period to
stand up, then walks.  Its fitness is the distance of the central torso block's
final xy from a target straight to the north (or the term of another task,
``gaitjax.robot.tasks``, set by ``FitnessConfig.task``), plus a posture penalty: a fixed
amount for every control step of the walking period in which the central block is
lower than a minimum height.  Distances are measured in block edges, the paper's unit
(its target (0, 40), Table 1's 33 to 40).  Our default target is (0, 400), out of
reach (``FitnessConfig.target``), so that the fitness is 400 minus the progress north
for a gait that walks straight.

The fitness is a weighted sum of small named terms; ``FitnessConfig.scales`` holds
the weights.  A diverged simulation gets ``worst_fitness``: finite, and worse than
anything a simulation that did not diverge can score.

Terms beyond the paper's two are named by config (``fitness.extra_terms``), so that a
run's ``config.json`` records them and ``--resume`` uses them again: a name is a term
of ``TERMS`` or an importable ``module:function``, called as the built-in terms are.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import re
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from gaitjax.checks import at_least, at_most, greater_than, one_of
from gaitjax.robot.model import CRAB
from gaitjax.robot.tasks import TASKS, TURNS, reach_term, task_term

#: The largest worst fitness: float32 holds every whole number up to 2**24 exactly.
WORST_FITNESS_MAX = 2**24


@dataclasses.dataclass(frozen=True)
class FitnessConfig:
    """Fitness settings; every length is in block edges.

    Attributes:
        target: the target point, straight to the north as in section 5.1, 400 block
            edges away where the paper's is 40.  The paper's robots never reached
            theirs: they were "let to walk as far as possible" (section 5.1) and got
            4-7 block edges closer (Table 1: 33.08-37.78 best), 10-18 % of the way.
            Ours walk 18-38.5 block edges north in the 12 s at quick scale, and the
            paper-scale GP_co-evolution run ended 0.047 from (0, 40): at 40 the
            fitness floors out and the optimisation becomes "arrive on time".  At 400
            our fastest gait covers under 10 % of the way, the paper's regime again;
            reaching it in the 12 s would take 33 block edges (3.3 m) per second,
            10 times our fastest.  The distance stays far inside ``distance_cap`` (1000), and a
            float32 near 400 resolves 3e-5 block edges.  ``fitness.target=0,40`` is
            the paper's target, the reading of our earlier results.
        min_height: the tracked site's minimum height (the crab's: its central torso
            block's), by default the robot spec's; this one is the crab's.  The paper gives
            no value
            (section 3.3.1).  Lying flat the block's centre is at 0.5; a relaxed stance
            of the model puts it at about 1.5.  1.0 means the torso's underside is at
            least half a block above the floor, which dragging the body never reaches.
        penalty: added for every walking step spent below ``min_height``.  The paper
            only says "very high" (section 3.3.1) and that every crawling gait must lose
            to every gait with an elevated body (section 5.3).  A 12 s walk of this robot
            covers well under 80 block edges, the spread of the distance term, so one
            low step (100) costs more than any difference in distance.
        startup_seconds: time given to stand up before walking is scored (section 5.1
            gives "a fixed amount of simulation steps"; 2 s is ample for the model).
        walking_seconds: length of the scored walk (section 5.1: 10 s).
        block_edge: the block edge in metres, the unit of all lengths here; by default
            the robot spec's (``simulation.robot``), 0.1 m on the paper's.
        control_hz: control steps per second, by default the robot spec's: 125 on the
            paper's (section 3.3.1, footnote 3).
        distance_cap: the distance term is clipped here so the worst fitness is finite
            and a diverged simulation can be scored below everything else.
        extra_terms: costs added to the paper's fitness, as ``name=weight`` separated by
            commas (empty: the paper's fitness).  A name is one of ``TERMS`` beyond the
            paper's two, or a ``module:function`` to import; weights are at least 0, and
            each term's value is clipped to [0, distance_cap].
        task: what the gait is asked to do, one of ``gaitjax.robot.tasks.TASKS``: ``reach``
            (the paper's: walk to ``target``), ``backward``, ``sideways_left`` or
            ``sideways_right`` (walk to ``target`` turned about the start), or
            ``turn_left`` or ``turn_right`` (turn in place; section 6's primitives).
        turn_degrees: the angle of the turning tasks.  90 degrees: the paper's section
            6 names left and right turns without an angle, and a right angle strings
            into the square paths of ``gaitjax.analysis.navigate``.
        staged_seconds: staged evaluation (``gaitjax.robot.staging``; the paper's section 6):
            every candidate is first simulated for the start-up and this much walking,
            and only those that stood through it are simulated whole.  0 (the
            default) turns it off; it needs host-side physics (native or ray).
        yaw_scale: block edges per radian of a turning task's angle error.  40 / pi, so
            that a turn missed by half a revolution costs what standing still costs in
            the paper's task (its target is 40 block edges away, not our default's
            400); the paper has no turning task to take a value from.
    """

    target: tuple[float, float] = (0.0, 400.0)
    min_height: float = 1.0
    penalty: float = 100.0
    startup_seconds: float = 2.0
    walking_seconds: float = 10.0
    block_edge: float = CRAB.block_edge
    control_hz: int = CRAB.control_hz
    distance_cap: float = 1000.0
    extra_terms: str = ""
    task: str = "reach"
    turn_degrees: float = 90.0
    yaw_scale: float = 40.0 / math.pi
    staged_seconds: float = 0.0

    def __post_init__(self):
        # One spelling per setting ("bounce = 1" is "bounce=1.0"), so that a resume or
        # the report compares settings, not their typing; raises ValueError on a bad one.
        canonical = ", ".join(f"{n}={w!r}" for n, w in parse_extra_terms(self.extra_terms))
        object.__setattr__(self, "extra_terms", canonical)
        one_of(self, "task", TASKS)
        # Bounds of sanity, not physics, checked first: beyond them the step counts
        # below overflow.  An hour is 300 times the paper's 12 s (section 5.1).
        at_most(self, yaw_scale=1e6, startup_seconds=3600, walking_seconds=3600)
        at_most(self, control_hz=100_000)
        greater_than(
            self, min_height=0, walking_seconds=0, block_edge=0, distance_cap=0, yaw_scale=0
        )
        if not 0 <= self.staged_seconds < self.walking_seconds:
            raise ValueError(
                f"staged_seconds must be at least 0 (0: off) and less than walking_seconds="
                f"{self.walking_seconds}, got {self.staged_seconds}"
            )
        short = round(self.staged_seconds * self.control_hz)
        if self.staged_seconds and not 1 <= short < self.walking_steps:
            raise ValueError(
                f"staged_seconds x control_hz must give at least one control step and fewer "
                f"than the walk's {self.walking_steps}, got {self.staged_seconds} x "
                f"{self.control_hz}"
            )
        if not 0 < self.turn_degrees <= 720:
            raise ValueError(f"turn_degrees must be in (0, 720], got {self.turn_degrees}")
        at_least(self, penalty=0, startup_seconds=0, control_hz=1)
        if len(self.target) != 2:
            raise ValueError(f"target must be two numbers (x, y), got {self.target}")
        # A robot standing still scores this on its task; at or beyond the cap every gait
        # would score the cap, selection would be blind and the run a lottery.
        if self.task in TURNS:
            still = self.yaw_scale * math.radians(self.turn_degrees)
            what = f"a turn of {self.turn_degrees:g} degrees scores {still:g} standing still"
            fix = "lower yaw_scale or turn_degrees"
        else:
            still = math.hypot(*self.target)  # from the start, (0, 0), turned or not
            what = f"target {tuple(self.target)} is {still:g} block edges from the start"
            fix = "bring the target nearer"
        if not still < self.distance_cap:
            raise ValueError(
                f"{what}, not less than distance_cap={self.distance_cap:g}: every gait "
                f"would score the cap; raise distance_cap or {fix}"
            )
        if self.walking_steps < 1:
            raise ValueError(
                f"walking_seconds x control_hz must give at least one control step, got "
                f"{self.walking_seconds} x {self.control_hz}"
            )
        if not self.worst_fitness <= WORST_FITNESS_MAX:
            # Fitness is float32: beyond 2**24 adding 1 may change nothing, and a diverged
            # simulation would tie with the worst that did not diverge.
            raise ValueError(
                f"distance_cap x (1 + the extra terms' weights) + penalty x walking steps + "
                f"1 (the worst fitness) must be at most {WORST_FITNESS_MAX}, got "
                f"{self.worst_fitness:.6g}"
            )

    @property
    def startup_steps(self) -> int:
        return round(self.startup_seconds * self.control_hz)

    @property
    def walking_steps(self) -> int:
        return round(self.walking_seconds * self.control_hz)

    @property
    def total_steps(self) -> int:
        """Control steps of one simulation, start-up included."""
        return self.startup_steps + self.walking_steps

    @property
    def scales(self) -> dict[str, float]:
        """Weights of the fitness terms."""
        return {"distance": 1.0, "posture": self.penalty}

    @property
    def extra_scales(self) -> dict[str, float]:
        """Weights of the extra terms (``extra_terms``), by name."""
        return dict(parse_extra_terms(self.extra_terms))

    @property
    def worst_fitness(self) -> float:
        """Worse than any simulation that did not diverge; given to those that did."""
        extra = self.distance_cap * sum(self.extra_scales.values())
        return self.distance_cap + self.penalty * self.walking_steps + extra + 1.0


class Fitness(NamedTuple):
    """Fitness of a batch of simulations, each entry shaped (batch,).

    Attributes:
        total: the fitness, minimised.
        distance: the task's term (``gaitjax.robot.tasks``): for the paper's task, the distance
            of the final position from the target, block edges.
        penalty: the posture penalty.
        extra: the weighted sum of the extra terms (``FitnessConfig.extra_terms``).
        diverged: whether the simulation diverged (its total is the worst fitness).
    """

    total: jax.Array
    distance: jax.Array
    penalty: jax.Array
    extra: jax.Array
    diverged: jax.Array


def posture_term(position: jax.Array, config: FitnessConfig) -> jax.Array:
    """Number of walking-period steps in which the central block is below the minimum height.

    Args:
        position: tracked positions in metres, (batch, steps, 3); the walking period is
            the last ``config.walking_steps`` steps.
        config: fitness settings.

    Returns:
        (batch,) counts, as floats.
    """
    return low_steps(position, config, config.walking_steps)


def low_steps(position: jax.Array, config: FitnessConfig, steps: int) -> jax.Array:
    """Number of the last ``steps`` steps in which the central block is below
    ``config.min_height``: the posture rule, over any window (a staged evaluation's
    short walk, ``gaitjax.robot.staging``).

    Args:
        position: tracked positions in metres, (batch, at least ``steps``, 3).
        config: fitness settings.
        steps: the window, the last steps of ``position``.

    Returns:
        (batch,) counts, as floats of ``position``'s type.
    """
    height = position[:, -steps:, 2] / config.block_edge
    return jnp.sum(height < config.min_height, axis=-1).astype(position.dtype)


def bounce_term(position: jax.Array, config: FitnessConfig) -> jax.Array:
    """Mean rise and fall of the central block per walking step, block edges per step.

    A gait that hops or rocks its body loads a real robot's servos and frame; weigh
    this term in (``extra_terms="bounce=..."``) to favour a level body.

    Args:
        position: tracked positions in metres, (batch, steps, 3).
        config: fitness settings.

    Returns:
        (batch,) mean absolute height changes.
    """
    height = position[:, -config.walking_steps :, 2] / config.block_edge
    return jnp.mean(jnp.abs(jnp.diff(height, axis=-1)), axis=-1)


#: A fitness term: tracked positions (batch, steps, 3) in metres and the fitness
#: settings to (batch,) values.
Term = Callable[[jax.Array, FitnessConfig], jax.Array]

#: The fitness terms by name.  ``FitnessConfig.scales`` weighs the paper's two; any
#: other is weighed in by naming it in ``FitnessConfig.extra_terms``.
TERMS: dict[str, Term] = {
    "distance": reach_term,  # the reach tasks' term (gaitjax.robot.tasks)
    "posture": posture_term,
    "bounce": bounce_term,
}

#: The paper's terms, always in the fitness, weighed by ``FitnessConfig.scales``.
PAPER_TERMS = ("distance", "posture")

_WEIGHT = re.compile(r"^[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?$")
_NAME = re.compile(r"^[A-Za-z_][\w.]*(:[A-Za-z_]\w*)?$")


def parse_extra_terms(text: str) -> tuple[tuple[str, float], ...]:
    """``"bounce=2, pkg.mod:fn=0.5"`` as ``(("bounce", 2.0), ("pkg.mod:fn", 0.5))``.

    Raises:
        ValueError: an entry is not ``name=weight``, a name is neither a term of
            ``TERMS`` beyond the paper's nor a ``module:function``, repeats, or a weight
            is not a finite number at least 0.
    """
    if not isinstance(text, str):
        raise ValueError(f"extra_terms must be text, got {text!r}")
    terms: dict[str, float] = {}
    for entry in filter(None, (part.strip() for part in text.split(","))):
        name, equals, weight = (part.strip() for part in entry.partition("="))
        if not equals or not _NAME.match(name):
            raise ValueError(
                f"extra_terms: {entry!r} is not name=weight (a name is a term of "
                f"{_extra_names()} or a module:function)"
            )
        if name in PAPER_TERMS:
            raise ValueError(
                f"extra_terms: {name} is the paper's own term; set its weight "
                "with fitness.penalty (posture) or leave it (distance)"
            )
        if ":" not in name and name not in TERMS:
            raise ValueError(
                f"extra_terms: no term {name!r}; one of {_extra_names()}, or a module:function"
            )
        if name in terms:
            raise ValueError(f"extra_terms: {name} is named twice")
        # ASCII decimals only: float() also reads "1_000" and other scripts' digits.
        value = float(weight) if _WEIGHT.match(weight) else math.nan
        value = 0.0 if value == 0 else value  # no -0.0
        if not (math.isfinite(value) and 0 <= value <= 1e6) or 0 < value < 1e-30:
            raise ValueError(
                f"extra_terms: the weight of {name} must be 0 or a number in [1e-30, 1e6], "
                f"got {weight!r}"
            )
        terms[name] = value
    return tuple(terms.items())


def _extra_names() -> str:
    """The built-in terms that ``extra_terms`` can name."""
    return ", ".join(sorted(set(TERMS) - set(PAPER_TERMS)))


@functools.cache
def resolve_term(name: str) -> Term:
    """The term called ``name``: one of ``TERMS``, or ``module:function`` imported.

    Raises:
        ValueError: it cannot be imported, or is not callable (one line, the reason).
    """
    if ":" not in name:
        return TERMS[name]
    module_name, function_name = name.split(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # noqa: BLE001 - any failure to import is the user's to fix
        raise ValueError(
            f"fitness term {name}: cannot import {module_name} ({type(error).__name__}: {error})"
        ) from None
    function = getattr(module, function_name, None)
    if not callable(function):
        raise ValueError(f"fitness term {name}: {module_name} has no function {function_name}")
    return function


def check_extra_terms(config: FitnessConfig) -> None:
    """Imports every extra term and traces it once on a small batch, before a run starts.

    Raises:
        ValueError: a term cannot be imported, fails, or does not give one number per
            simulation (the message names it).
    """
    for name in config.extra_scales:
        term = resolve_term(name)
        # Two batch sizes: a term whose output does not follow the batch fails here.
        for batch in (2, 3):
            example = jax.ShapeDtypeStruct((batch, config.total_steps, 3), jnp.float32)
            try:
                out = jax.eval_shape(functools.partial(_call, term, config=config), example)
            except Exception as error:  # noqa: BLE001 - a user's term may fail in any way
                first = (str(error).strip().splitlines() or [""])[0]
                raise ValueError(
                    f"fitness term {name} fails on a batch of trajectories "
                    f"({type(error).__name__}: {first}); a term is traced by JAX, so it "
                    "must use jax.numpy, not numpy or Python branches on values"
                ) from None
            shape, dtype = getattr(out, "shape", None), getattr(out, "dtype", None)
            if shape != (batch,) or not jnp.issubdtype(dtype, jnp.number):
                got = f"{dtype}{list(shape)}" if shape is not None else type(out).__name__
                raise ValueError(
                    f"fitness term {name} must give one number per simulation, shaped "
                    f"(batch,); it gave {got} for a batch of {batch}"
                )


def _call(term: Term, position: jax.Array, config: FitnessConfig) -> jax.Array:
    return term(position, config)


def extra_term(position: jax.Array, config: FitnessConfig) -> jax.Array:
    """The weighted sum of the extra terms, each clipped to [0, distance_cap] (NaN: the cap).

    Args:
        position: tracked positions in metres, (batch, steps, 3), finite.
        config: fitness settings.

    Returns:
        (batch,) values; zeros where there are no extra terms.
    """
    total = jnp.zeros(position.shape[:1], position.dtype)
    for name, weight in config.extra_scales.items():
        value = jnp.asarray(resolve_term(name)(position, config), position.dtype)
        value = jnp.clip(jnp.nan_to_num(value, nan=config.distance_cap), 0, config.distance_cap)
        total = total + weight * value
    return total


def score_rollout(rollout, config: FitnessConfig) -> Fitness:
    """``evaluate_fitness`` of a ``gaitjax.sim.Rollout``, with what it recorded."""
    return evaluate_fitness(
        rollout.position, rollout.diverged, config, yaw=rollout.yaw, ground=rollout.ground
    )


def evaluate_fitness(
    position: jax.Array,
    diverged: jax.Array,
    config: FitnessConfig,
    yaw: jax.Array | None = None,
    ground: jax.Array | None = None,
) -> Fitness:
    """Scores a batch of simulated trajectories.

    Args:
        position: tracked positions in metres, (batch, steps, 3) with
            ``steps == config.total_steps``; entries of diverged simulations may be NaN.
        diverged: (batch,) bool, true where the simulation diverged.
        config: fitness settings.
        yaw: the torso's yaw in radians, (batch, steps), where the simulation recorded
            it (``Rollout.yaw``); the turning tasks need it.
        ground: the height of the ground beneath the torso in metres, (batch, steps),
            on a terrain (``Rollout.ground``): every term then sees heights above it.

    Returns:
        The ``Fitness``, every field (batch,); finite everywhere.
    """
    if position.shape[1] != config.total_steps:
        raise ValueError(
            f"trajectories have {position.shape[1]} steps, the fitness needs "
            f"{config.total_steps} (start-up {config.startup_steps} + walk {config.walking_steps})"
        )
    diverged = diverged | ~jnp.all(jnp.isfinite(position), axis=(1, 2))
    if yaw is not None:
        diverged = diverged | ~jnp.all(jnp.isfinite(yaw), axis=1)
        yaw = jnp.where(diverged[:, None], 0.0, yaw)
    if ground is not None:  # heights above the ground beneath, on a terrain
        position = jnp.asarray(position).at[..., 2].add(-ground)
    # NaN must not reach the terms (NaN < h is False, and norms of NaN are NaN).
    position = jnp.where(diverged[:, None, None], 0.0, position)
    terms = {
        "distance": task_term(position, yaw, config),
        "posture": TERMS["posture"](position, config),
    }
    scales = config.scales
    total = sum(scales[name] * value for name, value in terms.items())
    if config.extra_scales:
        extra = extra_term(position, config)
        total = total + extra
    else:
        extra = jnp.zeros_like(total)  # the paper's fitness: its arithmetic unchanged
    worst = jnp.asarray(config.worst_fitness, total.dtype)
    return Fitness(
        total=jnp.where(diverged, worst, total),
        distance=jnp.where(diverged, config.distance_cap, terms["distance"]),
        penalty=jnp.where(diverged, 0.0, scales["posture"] * terms["posture"]),
        extra=jnp.where(diverged, 0.0, extra),
        diverged=diverged,
    )
