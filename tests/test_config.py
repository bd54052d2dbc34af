"""Config: locked defaults per scale, dotted overrides with conversion and checks."""

from __future__ import annotations

import dataclasses
import json

import pytest

from gaitjax import config as cfg
from gaitjax.algorithms import ALGORITHMS


@pytest.mark.parametrize("algo", ALGORITHMS)
@pytest.mark.parametrize("scale", cfg.SCALES)
def test_every_algorithm_has_a_default_at_every_scale(algo, scale):
    config = cfg.default_config(algo, scale)
    assert config.algo == algo and config.scale == scale
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.seed = 3  # locked


def test_paper_scale_is_section_5_2():
    co = cfg.default_config("gp_coevolution", "paper").evolution
    assert (co.population, co.generations, co.tournament_size) == (500, 200, 7)
    assert (co.coordination_population, co.startup_generations) == (50, 20)
    assert (co.generations_per_phase, co.coordination_children) == (2, 30)
    single = cfg.default_config("sine", "paper").evolution
    assert (single.population, single.generations) == (600, 250)
    assert cfg.default_config("gp", "paper").coordination.tournament_size == 3


def test_overrides_convert_text_to_field_types():
    config = cfg.override(
        cfg.Config(),
        {
            "evolution.population": "64",
            "fitness.min_height": "1.2",
            "sine.directions": "true",
            "fitness.target": "0, 20",
            "simulation.backend": "native",
        },
    )
    assert config.evolution.population == 64
    assert config.fitness.min_height == 1.2
    assert config.sine.directions is True
    assert config.fitness.target == (0.0, 20.0)
    assert config.simulation.backend == "native"


def test_related_fields_are_checked_together():
    # Shrinking the GA population below the default number of children is fine when the
    # children shrink in the same override.
    config = cfg.override(
        cfg.Config(),
        {"evolution.coordination_population": "4", "evolution.coordination_children": "2"},
    )
    assert config.evolution.coordination_children == 2
    with pytest.raises(cfg.ConfigError, match="coordination_children"):
        cfg.override(cfg.Config(), {"evolution.coordination_population": "4"})
    # The one-population algorithms have no GA: its settings do not bind them.
    sine = cfg.override(cfg.default_config("sine"), {"evolution.coordination_population": "4"})
    assert sine.evolution.coordination_population == 4


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("evolution.populaton", "5", "did you mean evolution.population"),
        ("evolution.population", "-3", "evolution: population must be at least 2"),
        ("evolution.generations", "0", "generations must be at least 1"),
        ("evolution.population", "many", "cannot read 'many' as a whole number"),
        ("fitness.penalty", "-1", "penalty must be at least 0"),
        ("gait.period", "0", "period must be greater than 0"),
        ("simulation.backend", "gpu", "backend must be one of"),
        ("coordination.mutation_rate", "1.5", r"mutation_rate must lie in \[0, 1\]"),
        ("evolution", "3", "is a section"),
        ("nonsense", "3", "unknown config key"),
    ],
)
def test_bad_overrides_name_the_problem(key, value, message):
    with pytest.raises(cfg.ConfigError, match=message):
        cfg.override(cfg.Config(), {key: value})


def test_unknown_algo_and_scale():
    with pytest.raises(cfg.ConfigError, match="did you mean sine_composite"):
        cfg.default_config("sine_compsite")
    with pytest.raises(cfg.ConfigError, match="unknown scale"):
        cfg.default_config("gp", "huge")


def test_round_trip_through_a_dict():
    config = cfg.override(cfg.default_config("sine", "smoke"), {"fitness.target": "1,2"})
    assert cfg.from_dict(cfg.as_dict(config)) == config


def test_primitives_of_one_task_over_seeds_are_one_experiment():
    def ordinary() -> dict:
        return json.loads(json.dumps(cfg.as_dict(cfg.default_config("gp_coevolution", "smoke"))))

    def primitive(seed: int, legs: int) -> dict:
        settings = ordinary()
        settings["seed"] = seed
        # Each seed's legs (and source) come from its own run: other formulas.
        frozen = [{"leg": f"seed {seed}, leg {i}"} for i in range(legs)]
        settings["primitive"]["legs"] = json.dumps(frozen)
        settings["primitive"]["source"] = f"runs/seed{seed}"
        return settings

    assert cfg.experiment_differences(primitive(0, 1), primitive(1, 1)) == []
    assert cfg.experiment_differences(primitive(0, 1), primitive(1, 2)) == ["primitive.legs"]
    assert cfg.experiment_differences(primitive(0, 1), ordinary()) == ["primitive.legs"]
