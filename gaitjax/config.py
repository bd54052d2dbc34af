"""Run configuration: one locked default per algorithm and scale, dotted overrides, checks.

A config is a tree of frozen dataclasses.  ``default_config(algo, scale)`` builds the
locked default; ``override(config, {"evolution.population": "64"})`` replaces fields
by dotted key in one generic loop, converting text to each field's type and
suggesting the nearest key for a mistyped one.  Every section checks its own values
when built, so an override can never produce an invalid config.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import inspect
import json
import math
import numbers
import re
import typing
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from gaitjax.checks import at_least, at_most, greater_than, read_number
from gaitjax.errors import ConfigError
from gaitjax.evolution.coordination import CoordinationConfig
from gaitjax.evolution.registry import ALGORITHMS
from gaitjax.evolution.sine import SineConfig
from gaitjax.gp.config import GPConfig
from gaitjax.robot.fitness import FitnessConfig
from gaitjax.robot.gait import GaitConfig
from gaitjax.robot.model import Robot, load_robot
from gaitjax.robot.spec import ASSETS, RobotSpec, load_spec
from gaitjax.robot.tasks import needs_yaw
from gaitjax.sim.common import SimulationConfig

#: The most steps (generations, GA phases) a run's schedule may list.
MAX_STEPS = 1_000_000


@dataclasses.dataclass(frozen=True)
class EvolutionConfig:
    """Population sizes and the schedule (section 5.2).

    Attributes:
        population: the main population: single-leg patterns (co-evolution), composite
            individuals, or whole-robot genomes, 12 joints on the crab (no decomposition).
        generations: generations of the main population, the first (random) one included.
        tournament_size: tournament of the main population.  7 for the GP module
            (section 5.2); the paper omits it for the non-co-evolutionary algorithms and
            we use the same 7, so that only the decomposition differs.
        coordination_population: GA population of co-evolution (section 5.2: 50).
        startup_generations: leg generations before the GA first runs (section 5.2: 20).
        generations_per_phase: leg generations between two GA phases (section 5.2: 2).
        coordination_children: new GA individuals per GA phase (section 5.2: 30).
        coordination_candidates: leg patterns each new GA individual is tried with; it
            takes the best result as its fitness (section 3.3.2 says "several").  5: the
            best leg of the population and 4 picked by tournament, so a new coordination
            meets the best pattern and some diversity at the price of 5 simulations.
        link_unconditionally: a new coordination is linked to the candidate it did best
            with even when that pairing is worse than the candidate's present one.
            Section 4.1.1 says a new set of synchronization parameters is "linked with
            the best performing one in the end"; by default (False) we link only when
            the pairing improves that leg, so that a good pairing is never broken.
    """

    population: int = 500
    generations: int = 200
    tournament_size: int = 7
    coordination_population: int = 50
    startup_generations: int = 20
    generations_per_phase: int = 2
    coordination_children: int = 30
    coordination_candidates: int = 5
    link_unconditionally: bool = False

    def __post_init__(self):
        at_least(self, population=2, generations=1, tournament_size=1)
        # A schedule is a list of steps: a million is days of physics, more is a typo.
        at_most(self, generations=MAX_STEPS)
        at_least(self, coordination_population=1, startup_generations=1)
        at_least(self, generations_per_phase=1, coordination_children=1)
        at_least(self, coordination_candidates=1)


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """How a run is driven.  Checkpoints never change a run's results.

    Attributes:
        checkpoint_seconds: write a checkpoint once this much wall time has passed
            since the last one.  60 s bounds the work a SIGKILL or a power cut loses
            to a minute, at a cost of one save a minute (0.13 to 0.29 s measured at
            the quick and paper scales, beside other work: under 0.5 %).  A run also
            checkpoints at its end and when interrupted (SIGINT or SIGTERM).
        checkpoint_every: also write one every this many steps; 0 (the default) for
            none but the timed ones.
        keep_checkpoints: checkpoints kept; older ones are deleted.  At least 2, so a
            damaged latest one can fall back to the one before.
        cache_simulations: distinct gaits whose simulation the native backend keeps,
            so that a gait met again is not simulated again (``gaitjax.sim.cache``);
            the results are the same at any size.  0 turns the cache off.  Each kept
            simulation holds its sensor rows in float64, 84 KB for the 12 s episodes
            of the paper (1,500 control steps x 7 sensor values x 8 bytes), so 2,048
            keep about 170 MB: four generations of the paper's GP population of 500.
    """

    checkpoint_seconds: float = 60.0
    checkpoint_every: int = 0
    keep_checkpoints: int = 2
    cache_simulations: int = 2048

    def __post_init__(self):
        greater_than(self, checkpoint_seconds=0)
        at_least(self, checkpoint_every=0, keep_checkpoints=2, cache_simulations=0)


@dataclasses.dataclass(frozen=True)
class PrimitiveConfig:
    """A motion primitive (the paper's section 6): only coordinations evolve, by the GA
    module, for single-leg patterns frozen from a finished co-evolution run
    (``gaitjax primitives``, ``gaitjax.algorithms.primitive``).

    Attributes:
        legs: the frozen leg patterns, as JSON: a list of legs in ``result.json``'s
            readable form (``gait.leg``: 3 formulas, or 3 joints' sine parameters), which
            reads back exactly.  Empty (the default): an ordinary run.
        generations: GA phases after the initial population is evaluated; each breeds
            ``evolution.coordination_children`` coordinations, each simulated with
            every frozen leg.
        source: the run the legs came from; recorded for the reader, never read.
    """

    legs: str = ""
    generations: int = 0
    source: str = ""

    def __post_init__(self):
        at_least(self, generations=0)
        at_most(self, generations=MAX_STEPS)
        if self.legs:
            self.leg_descriptions()  # raises ValueError on a bad one

    def leg_descriptions(self) -> list:
        """The legs' readable forms (``legs`` parsed), at least one.

        Raises:
            ValueError: ``legs`` is not a JSON list of legs.
        """
        try:
            legs = json.loads(self.legs)
        except ValueError:
            raise ValueError("primitive.legs must be JSON: a list of legs") from None
        if not (isinstance(legs, list) and legs and all(isinstance(x, list) for x in legs)):
            raise ValueError("primitive.legs must be a JSON list of legs, each a list of 3 joints")
        return legs


@dataclasses.dataclass(frozen=True)
class Config:
    """A whole run.

    Attributes:
        algo: the algorithm, a key of ``gaitjax.algorithms.ALGORITHMS`` (Table 1).
        scale: the preset of population sizes and simulation lengths, a key of ``SCALES``.
        seed: the random seed; a run is a function of its config, seed included.
    """

    algo: str = "gp_coevolution"
    scale: str = "quick"
    seed: int = 0
    evolution: EvolutionConfig = EvolutionConfig()
    gp: GPConfig = GPConfig()
    sine: SineConfig = SineConfig()
    coordination: CoordinationConfig = CoordinationConfig()
    gait: GaitConfig = GaitConfig()
    fitness: FitnessConfig = FitnessConfig()
    simulation: SimulationConfig = SimulationConfig()
    run: RunConfig = RunConfig()
    primitive: PrimitiveConfig = PrimitiveConfig()

    def __post_init__(self):
        if self.algo not in ALGORITHMS:
            close = difflib.get_close_matches(self.algo, ALGORITHMS, n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ValueError(f"unknown algo {self.algo!r}{hint} (one of {', '.join(ALGORITHMS)})")
        if self.scale not in SCALES:
            raise ValueError(f"unknown scale {self.scale!r} (one of {', '.join(SCALES)})")
        if isinstance(self.seed, numbers.Integral) and not isinstance(self.seed, bool):
            object.__setattr__(self, "seed", int(self.seed))  # numpy's ints as Python's
        if isinstance(self.seed, bool) or not (
            isinstance(self.seed, int) and 0 <= self.seed <= MAX_SEED
        ):
            # JAX's PRNG takes 32 bits of a seed: larger ones would alias smaller ones.
            raise ValueError(f"seed must be a whole number from 0 to {MAX_SEED}, got {self.seed!r}")
        for key, value in _leaves(self, ""):
            _check_number(key, value)
        if self.decomposition == "coevolution":
            _check_coevolution(self.evolution)
        if self.simulation.terrain != "flat" and self.fitness.task != "reach":
            raise ValueError(
                f"simulation.terrain={self.simulation.terrain} lies to the north, on the way "
                f"of the paper's task (reach); task {self.fitness.task} walks elsewhere"
            )
        target = self.fitness.target
        if self.simulation.terrain != "flat" and (target[0] != 0 or target[1] <= 0):
            raise ValueError(
                f"simulation.terrain={self.simulation.terrain} lies to the north, on the way "
                f"to a target (0, y > 0); fitness.target={list(target)} is elsewhere"
            )
        if self.primitive.legs and self.decomposition != "coevolution":
            raise ValueError(
                f"primitive.legs: a primitive freezes the legs of a co-evolution run, and "
                f"{self.algo} has no GA module to evolve coordinations with"
            )

    @property
    def decomposition(self) -> str:
        return ALGORITHMS[self.algo][1]

    @property
    def most_steps(self) -> int:
        """At least as many steps as its algorithm's schedule lists, without building the
        algorithm: co-evolution adds a GA phase to at most each of its generations, frozen
        legs one initial step to theirs.  It bounds what a ``history.csv`` may hold."""
        return 2 * self.evolution.generations + self.primitive.generations + 1


#: The largest seed: JAX's default PRNG keys hold 32 bits of it (``jax.random.key``).
MAX_SEED = 2**32 - 1
#: Bounds for any number of the config: every float becomes a float32 and every whole
#: number a shape or an int32 on the device.
FLOAT32_MAX = float(np.finfo(np.float32).max)
FLOAT32_TINY = float(np.finfo(np.float32).tiny)
INT32_MAX = 2**31 - 1


def _fields(section: Any, prefix: str = ""):
    """Every setting under ``section``: (dotted key, value, its section, its field name)."""
    for field in dataclasses.fields(section):
        value = getattr(section, field.name)
        if dataclasses.is_dataclass(value):
            yield from _fields(value, f"{prefix}{field.name}.")
        else:
            yield prefix + field.name, value, section, field.name


def _leaves(section: Any, prefix: str):
    for key, value, _, _ in _fields(section, prefix):
        yield key, value


def _check_number(key: str, value: Any) -> None:
    numbers = value if isinstance(value, tuple) else (value,)
    for x in numbers:
        if isinstance(x, bool) or key == "seed":
            continue
        if isinstance(x, float) and not (math.isfinite(x) and abs(x) <= FLOAT32_MAX):
            raise ValueError(f"{key} must be a finite float32 number, got {x}")
        if isinstance(x, float) and x != 0 and abs(x) < FLOAT32_TINY:
            # XLA on CPUs flushes float32 subnormals to zero: a divisor would become 0.
            raise ValueError(f"{key} must be 0 or at least {FLOAT32_TINY:.3g} in size, got {x}")
        if isinstance(x, int) and abs(x) > INT32_MAX:
            raise ValueError(f"{key} must be at most {INT32_MAX} in size, got {x}")


def _check_coevolution(e: EvolutionConfig) -> None:
    """Checks that relate the GA's settings to each other and to the main population;
    only co-evolution has a GA (the one-population algorithms do not read them)."""
    if e.coordination_children > e.coordination_population:
        raise ValueError(
            f"evolution.coordination_children ({e.coordination_children}) must not exceed "
            f"evolution.coordination_population ({e.coordination_population})"
        )
    if e.coordination_candidates > e.population:
        raise ValueError(
            f"evolution.coordination_candidates ({e.coordination_candidates}) must not "
            f"exceed evolution.population ({e.population})"
        )
    if e.startup_generations + e.generations_per_phase > e.generations:
        raise ValueError(
            f"evolution.generations ({e.generations}) must be at least "
            f"evolution.startup_generations + evolution.generations_per_phase "
            f"({e.startup_generations} + {e.generations_per_phase}), or the GA never runs"
        )


#: Scale presets as dotted overrides, smallest first: for every algorithm ("all"), then
#: for co-evolution or for the one-population algorithms ("single").  ``paper`` is section 5.2; the
#: one-population algorithms get 600 x 250 there, which the paper chose so that they
#: spend at least the simulations of co-evolution; the smaller scales keep that ratio
#: (about 1.3).
SCALES: dict[str, dict[str, dict[str, Any]]] = {
    # Plumbing only: tiny populations and 1.6 s simulations, well under a minute.
    "smoke": {
        "all": {"fitness.startup_seconds": 0.4, "fitness.walking_seconds": 1.2},
        "coevolution": {
            "evolution.population": 8,
            "evolution.generations": 4,
            "evolution.coordination_population": 4,
            "evolution.startup_generations": 2,
            "evolution.generations_per_phase": 1,
            "evolution.coordination_children": 2,
            "evolution.coordination_candidates": 2,
        },
        "single": {"evolution.population": 8, "evolution.generations": 4},
    },
    # 3,800 and 5,000 simulations, a few minutes per run on one CPU core with the native
    # backend, so that 6 algorithms x 10 seeds fit in a few hours on a small machine.
    "quick": {
        "all": {},
        "coevolution": {
            "evolution.population": 80,
            "evolution.generations": 40,
            "evolution.coordination_population": 20,
            "evolution.startup_generations": 10,
            "evolution.coordination_children": 10,
            "evolution.coordination_candidates": 4,
        },
        "single": {"evolution.population": 100, "evolution.generations": 50},
    },
    # 10,500 and 12,600 simulations: about 2.5 times a quick run.
    "medium": {
        "all": {},
        "coevolution": {
            "evolution.population": 150,
            "evolution.generations": 60,
            "evolution.coordination_population": 30,
            "evolution.startup_generations": 10,
            "evolution.coordination_children": 20,
            "evolution.coordination_candidates": 3,
        },
        "single": {"evolution.population": 180, "evolution.generations": 70},
    },
    # Section 5.2.
    "paper": {
        "all": {},
        "coevolution": {},
        "single": {"evolution.population": 600, "evolution.generations": 250},
    },
}


def robot_of(config: Config) -> Robot:
    """The robot a run of ``config`` simulates: its model at its control rate, recording
    what its task is scored on (``gaitjax.robot.model.load_robot``, whose errors it raises)."""
    return load_robot(
        config.simulation.model_file,
        config.fitness.control_hz,
        orientation=needs_yaw(config.fitness.task),
        terrain=config.simulation.terrain,
        robot=robot_spec(config),
    )


def robot_spec(config: Config) -> RobotSpec:
    """The spec of the robot ``config`` simulates (``simulation.robot``): its legs and
    joints are the static shapes of the run's gaits."""
    return load_spec(config.simulation.robot)


def robot_settings(robot: str) -> dict[str, Any]:
    """The settings a robot's spec gives, by dotted key: what setting
    ``simulation.robot`` sets too, unless they are set with it."""
    spec = load_spec(robot)
    model = spec.model_file
    shipped = model.parent == ASSETS
    return {
        "simulation.model_file": model.name if shipped else str(model),
        "fitness.control_hz": spec.control_hz,
        "fitness.block_edge": spec.block_edge,
        "fitness.min_height": spec.min_height,
    }


def default_config(algo: str = "gp_coevolution", scale: str = "quick", seed: int = 0) -> Config:
    """The locked default config of an algorithm at a scale.

    Raises:
        ConfigError: unknown algorithm or scale.
    """
    for name, value in (("algo", algo), ("scale", scale)):
        if not isinstance(value, str):
            raise ConfigError(f"{name} is a name, got {value!r}")
    try:
        config = Config(algo=algo, scale=scale, seed=seed)
    except (TypeError, ValueError) as error:
        raise ConfigError(str(error)) from None
    preset = SCALES[scale]
    kind = "coevolution" if config.decomposition == "coevolution" else "single"
    return override(config, {**preset["all"], **preset[kind]})


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def keys(config: Any = None, prefix: str = "") -> list[str]:
    """Every dotted key of a config (default: ``Config()``)."""
    config = Config() if config is None else config
    return [key for key, _, _, _ in _fields(config, prefix)]


@dataclasses.dataclass(frozen=True)
class KeyHelp:
    """One settable key, for ``--help``: its type, its value in a config, its meaning."""

    key: str
    kind: str
    value: Any
    meaning: str


def key_help(config: Any = None, prefix: str = "") -> list[KeyHelp]:
    """Every dotted key of a config (default: ``Config()``) with its type, value and meaning.

    The meaning is the first sentence of the field's entry in its section's
    ``Attributes:`` docstring: the docstrings are the one place a setting is explained.
    """
    config = Config() if config is None else config
    return [
        KeyHelp(
            key,
            _short_type(_field_types(type(section))[name]),
            value,
            _first_sentence(_attribute_docs(type(section)).get(name, "")),
        )
        for key, value, section, name in _fields(config, prefix)
    ]


@functools.cache
def _attribute_docs(cls: type) -> dict[str, str]:
    """Field name -> its text in the class docstring's Google-style ``Attributes:`` block."""
    doc = inspect.getdoc(cls) or ""
    _, found, block = doc.partition("Attributes:\n")
    out: dict[str, str] = {}
    name = None
    for line in block.splitlines() if found else []:
        entry = re.match(r"^    (\w+)(?: \([^)]*\))?: (.*)", line)
        if entry:
            name = entry.group(1)
            out[name] = entry.group(2)
        elif name and line.startswith("        "):
            out[name] += " " + line.strip()
        elif line.strip():
            break  # the block ended
    return out


def _first_sentence(text: str) -> str:
    # A sentence ends at a full stop before two spaces (the docstrings' habit), or
    # before a capital or an opening bracket: "e.g. x" and "section 5.2" end none.
    return re.split(r"(?<=\.)(?:\s{2,}|\s+(?=[A-Z(]))", text.strip(), maxsplit=1)[0]


def _short_type(kind: Any) -> str:
    if typing.get_origin(kind) is tuple:
        return ",".join(["float"] * len(typing.get_args(kind)))
    return {int: "int", float: "float", bool: "bool", str: "text"}.get(kind, str(kind))


def parse_value(text: str, kind: Any, key: str) -> Any:
    """Converts override text to a field's type (int, float, bool, str or a tuple of floats)."""
    try:
        if kind is bool:  # as config.json writes a flag, or as 1 and 0
            lowered = text.lower()
            if lowered not in ("true", "false", "1", "0"):
                raise ValueError
            return lowered in ("true", "1")
        if kind is int:
            return read_number(text, int)
        if kind is float:
            return _finite(read_number(text, float))
        if typing.get_origin(kind) is tuple:
            # Numbers separated by commas, each optionally after spaces ("0, 40", as
            # Python writes a list), within one pair of brackets or none: each part a
            # number written as numbers are.
            inner = re.fullmatch(r"\((.*)\)|\[(.*)\]|([^()\[\]]*)", text, re.DOTALL)
            if inner is None:
                raise ValueError
            body = next(group for group in inner.groups() if group is not None)
            first, *rest = body.split(",")
            parts = [
                _finite(read_number(p, float)) for p in [first, *(r.lstrip(" ") for r in rest)]
            ]
            if len(parts) != len(typing.get_args(kind)):
                raise ValueError
            return tuple(parts)
        return str(text)
    except ValueError:
        raise ConfigError(f"{key}: cannot read {_shown(text)} as {_type_name(kind)}") from None


def _shown(text: str, most: int = 60) -> str:
    """``text`` quoted for a one-line error, cut short where it is long."""
    return repr(text) if len(text) <= most else f"{text[:most]!r}... ({len(text):,} characters)"


def _typed(value: Any, kind: Any, key: str) -> Any:
    """A typed value (from Python or a JSON file) checked against its field's type."""

    def number(v: Any) -> bool:
        return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))

    if kind is float and number(value):
        return float(value)
    if kind is int and isinstance(value, numbers.Integral) and number(value):
        return int(value)
    if typing.get_origin(kind) is tuple and isinstance(value, (list, tuple)):
        if len(value) == len(typing.get_args(kind)) and all(number(v) for v in value):
            return tuple(float(v) for v in value)
    elif kind in (bool, str) and isinstance(value, kind):
        return value
    raise ConfigError(f"{key}: {value!r} is not {_type_name(kind)}")


def _finite(value: float) -> float:
    # inf and nan read as floats, but no setting means them and JSON cannot hold them.
    if not math.isfinite(value):
        raise ValueError
    return value


def _type_name(kind: Any) -> str:
    if typing.get_origin(kind) is tuple:
        return f"{len(typing.get_args(kind))} comma-separated finite numbers"
    if kind is float:
        return "a finite float"
    return {int: "a whole number", bool: "true or false", str: "text"}.get(kind, str(kind))


def read_settings(items: Iterable[str]) -> dict[str, str]:
    """``--set KEY=VALUE`` items as a dict of dotted key to value text, as written.

    Nothing is stripped: a value is read as its field's type by ``override`` (so
    `` 8`` is refused as a whole number, as everywhere), and a key with a space is an
    unknown key.

    Raises:
        ConfigError: an item without ``=`` or key, or a key given twice (the last would
            win silently).
    """
    settings: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set takes KEY=VALUE, got {item!r}")
        if key in settings:
            raise ConfigError(f"--set {key}= is given twice; give it once")
        settings[key] = value
    return settings


#: Keys that pick a preset (``default_config``): set when a config is made, never after.
PRESET_KEYS = ("algo", "scale")


def override(config: Any, overrides: Mapping[str, Any]) -> Any:
    """Replaces fields by dotted key; text values are converted to the field's type.

    All changes to one section are applied together, so checks that relate two fields
    (say, GA children and GA population) see the final values.

    Args:
        config: a config dataclass (usually ``Config``).
        overrides: dotted key to value; values may be text (from the command line) or
            already typed.

    Returns:
        A new, checked config.

    Raises:
        ConfigError: unknown key (with the nearest known one), unreadable value, a
            value out of range, or a change of ``algo`` or ``scale``.
    """
    return _override(config, overrides, parse_text=True)


def _override(config: Any, overrides: Mapping[str, Any], parse_text: bool) -> Any:
    """``override``; with ``parse_text`` False a text value of a number or flag field is
    refused rather than read (a recorded config holds numbers as numbers)."""
    if not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise ConfigError(f"config must be a gaitjax Config, got {type(config).__name__}")
    if not isinstance(overrides, Mapping):
        raise ConfigError(
            f"overrides must map dotted keys to values, got {type(overrides).__name__}"
        )
    robot = overrides.get("simulation.robot")
    if isinstance(robot, str) and isinstance(config, Config):
        # A robot's spec gives the defaults of the settings that are facts about it.
        try:
            overrides = {**robot_settings(robot), **overrides}
        except ValueError as error:
            raise ConfigError(f"simulation.robot: {error}") from None
    changes: dict[str, Any] = {}
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise ConfigError(f"a setting's key is dotted text, got {key!r}")
        if key in PRESET_KEYS and value != getattr(config, key):
            # Relabelling would leave the old preset's sizes under the new name.
            raise ConfigError(
                f"{key} selects a preset and cannot be overridden; choose it with "
                f"--{key} (or default_config(algo, scale))"
            )
        section, node = config, changes
        *path, leaf = key.split(".")
        for name in path:
            section = getattr(section, name, None)
            if not dataclasses.is_dataclass(section):
                raise ConfigError(_unknown_key_message(key))
            node = node.setdefault(name, {})
        if leaf not in {f.name for f in dataclasses.fields(section)}:
            raise ConfigError(_unknown_key_message(key))
        if dataclasses.is_dataclass(getattr(section, leaf)):
            example = keys(getattr(section, leaf), key + ".")[0]
            raise ConfigError(f"{key} is a section; set one of its keys, e.g. {example}")
        kind = _field_types(type(section))[leaf]
        node[leaf] = (
            parse_value(value, kind, key)
            if isinstance(value, str) and kind is not str and parse_text
            else _typed(value, kind, key)
        )
    return _apply(config, changes, "")


def _apply(section: Any, changes: Mapping[str, Any], prefix: str) -> Any:
    values = {
        name: _apply(getattr(section, name), value, f"{prefix}{name}.")
        if isinstance(value, Mapping)
        else value
        for name, value in changes.items()
    }
    try:
        return dataclasses.replace(section, **values)
    except ConfigError:
        raise
    except (TypeError, ValueError) as error:
        # Checks name the field within its section; say which section.
        where = prefix.rstrip(".") or "config"
        raise ConfigError(f"{where}: {error}") from None


def _unknown_key_message(key: str) -> str:
    close = difflib.get_close_matches(key, keys(), n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]}?" if close else "; see --help for the keys"
    return f"unknown config key {key!r}{hint}"


def differing_keys(a: Mapping, b: Mapping, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two nested dicts (e.g. two ``as_dict``)."""
    out = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, Mapping) and isinstance(y, Mapping):
            out += differing_keys(x, y, f"{prefix}{key}.")
        elif x != y:
            out.append(prefix + key)
    return out


def command_settings(recorded: Mapping[str, Any], skip: tuple[str, ...] = ()) -> list[str]:
    """``key=value``, as ``--set`` reads them, for every setting of a recorded config
    (``normalised``) that differs from the preset of its algo, scale and seed, apart
    from keys that start with one of ``skip``: the command line that remakes it."""
    preset = default_config(recorded["algo"], recorded["scale"], recorded["seed"])
    # Through JSON, as config.json was written, so that a tuple equals its list.
    preset = json.loads(json.dumps(as_dict(preset)))
    return [
        f"{key}={_setting_text(recorded, key)}"
        for key in differing_keys(preset, recorded)
        if not key.startswith(skip)
    ]


def _setting_text(tree: Mapping[str, Any], dotted: str) -> str:
    value: Any = tree
    for part in dotted.split("."):
        value = value[part]
    # JSON, so that lists (a target) and booleans read back as the config parses them.
    return json.dumps(value) if isinstance(value, (list, bool)) else str(value)


#: Settings that may differ between the runs of one experiment: the seed, how a run
#: was driven (checkpoints, threads), which changes no result, and a primitive's source
#: run, recorded for the reader and never read.
FREE_KEYS = ("seed", "run.", "simulation.nthread", "primitive.source")
#: What may also differ between its algorithms: the algorithm and its population sizes.
PER_ALGORITHM_KEYS = ("algo", "evolution.")


#: Settings that only some algorithms read, by family or decomposition (the
#: ``ALGORITHMS`` grid): the others' runs may hold any value of them.
READ_ONLY_BY = {
    "gp.": "gp",
    "gait.cyclic_time": "gp",  # sine patterns are periodic by construction
    "sine.": "sine",
    "coordination.": "coevolution",
    "evolution.coordination_": "coevolution",
    "evolution.startup_generations": "coevolution",
    "evolution.generations_per_phase": "coevolution",
    "evolution.link_unconditionally": "coevolution",
    # A phase shifts by a share of the period, and GP's cyclic time wraps over it; the
    # one-population sine has neither.
    "gait.period": ("gp", "coevolution", "composite"),
}


def reads(algo: str, key: str) -> bool:
    """Whether runs of ``algo`` read the setting ``key`` (a dotted key)."""
    readers = [who for prefix, who in READ_ONLY_BY.items() if key.startswith(prefix)]
    tags = ALGORITHMS.get(algo, ())
    return not readers or any(
        tag in tags for who in readers for tag in ((who,) if isinstance(who, str) else who)
    )


#: Settings read only where another setting makes them count: key prefix to the
#: test of the config.
READ_ONLY_WHEN: dict[str, Callable[[Config], bool]] = {
    "primitive.generations": lambda c: bool(c.primitive.legs),
    "primitive.source": lambda c: bool(c.primitive.legs),
    "fitness.turn_degrees": lambda c: needs_yaw(c.fitness.task),
    "fitness.yaw_scale": lambda c: needs_yaw(c.fitness.task),
    "simulation.ray_": lambda c: c.simulation.backend == "ray",
    # Direction bits of sine coordinations: only where there are coordinations.
    "sine.directions": lambda c: c.decomposition != "none",
}


def run_reads(config: Config, key: str) -> bool:
    """Whether a run of ``config`` reads ``key``: as ``reads``, and the settings of
    ``READ_ONLY_WHEN`` only where their condition holds (a primitive's settings only
    for a primitive, a turn's only for a turning task, Ray's only on Ray)."""
    if any(key.startswith(k) and not counts(config) for k, counts in READ_ONLY_WHEN.items()):
        return False
    return reads(config.algo, key)


def experiment_differences(a: Mapping, b: Mapping) -> list[str]:
    """The settings (of two ``as_dict`` trees) that keep two runs out of one experiment:
    those both runs read, apart from the seed, how they were driven and, between
    algorithms, their population sizes."""
    free = FREE_KEYS if a.get("algo") == b.get("algo") else (*FREE_KEYS, *PER_ALGORITHM_KEYS)
    return [
        key
        for key in differing_keys(a, b)
        if not key.startswith(free)
        and reads(a.get("algo"), key)
        and reads(b.get("algo"), key)
        and not (key == "primitive.legs" and frozen_legs(a) == frozen_legs(b))
    ]


def frozen_legs(settings: Mapping) -> int:
    """How many legs a primitive freezes (0: an ordinary run).  The legs themselves come
    from the source run of each seed, as the seed's own evolution would: primitives of
    one task over seeds are one experiment when they freeze as many legs."""
    legs = settings.get("primitive", {}).get("legs", "")
    try:
        return len(json.loads(legs)) if legs else 0
    except (TypeError, ValueError):
        return -1  # unreadable: apart from every readable one


def as_dict(config: Any) -> dict[str, Any]:
    """The config as plain JSON-ready nested dicts."""
    return dataclasses.asdict(config)


def normalised(data: Mapping[str, Any]) -> dict[str, Any]:
    """A recorded config (``config.json``'s) as today's ``as_dict`` writes it, through JSON:
    keys that later code added get their defaults, so old and new runs compare equal
    where their settings are.

    Raises:
        ConfigError: it is not a config (``from_dict``).
    """
    return json.loads(json.dumps(as_dict(from_record(data))))


#: Sections of ``Config`` that code added after runs were first committed: a recorded
#: config may lack them (its run had no such settings), and gets their defaults.
#: ``primitive`` came with motion primitives (5d5d091, issue 17).
SECTIONS_ADDED_LATER = ("primitive",)


def from_record(data: Mapping[str, Any]) -> Config:
    """``from_dict`` of a run's recorded config (``config.json``'s ``config``), which
    must hold every setting section its run had: a deleted section would otherwise be
    filled with today's defaults, and the run replayed or resumed with settings it never
    had.  (A key deleted within a section is not told from one added since the run.)

    Raises:
        ConfigError: a section or the algo, scale or seed is missing, or ``from_dict``'s.
    """
    config = from_dict(data)  # its values' errors first: they say more
    fields = (f.name for f in dataclasses.fields(Config))
    missing = [name for name in fields if name not in data and name not in SECTIONS_ADDED_LATER]
    if missing:
        raise ConfigError(
            f"config: {', '.join(missing)} missing (deleted); restore it from a copy of the run"
        )
    return config


def from_dict(data: Mapping[str, Any]) -> Config:
    """Rebuilds a ``Config`` from ``as_dict`` output (e.g. a run's ``config.json``).

    Raises:
        ConfigError: ``data`` is no mapping, or holds an unknown key or a value of the
            wrong type (``"8"`` for a population) or out of range.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"a config is a mapping of sections, got {type(data).__name__}")
    flat: dict[str, Any] = {}

    def walk(node: Mapping[str, Any], prefix: str) -> None:
        for name, value in node.items():
            if isinstance(value, Mapping):
                walk(value, f"{prefix}{name}.")
            else:
                flat[prefix + name] = tuple(value) if isinstance(value, list) else value

    walk(data, "")
    try:
        base = Config(**{k: flat.pop(k) for k in PRESET_KEYS if k in flat})
    except (TypeError, ValueError) as error:
        raise ConfigError(f"config: {error}") from None
    return _override(base, flat, parse_text=False)
