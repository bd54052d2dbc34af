"""Pytree helpers for populations: a population is a pytree whose leaves share a
leading axis, one entry per individual."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def take(population: Any, index: jax.Array) -> Any:
    """Individuals ``index`` of a population pytree (leading axis = individual)."""
    return jax.tree.map(lambda x: x[index], population)


def population_size(population: Any) -> int:
    """Number of individuals of a population pytree."""
    return jax.tree.leaves(population)[0].shape[0]


def select_tree(condition: jax.Array, on_true: Any, on_false: Any) -> Any:
    """Elementwise choice between two pytrees of equal structure by a scalar condition."""
    return jax.tree.map(lambda a, b: jnp.where(condition, a, b), on_true, on_false)
