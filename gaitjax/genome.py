"""The best gait's genome at full precision: ``best_genome.npz`` in a run directory.

``result.json`` shows the best gait readably (formulas, sine parameters, phases), but
rounded, and contact physics is sensitive to the last digits.  ``best_genome.npz``
holds every array of the gait pytree exactly, one entry per leaf named by its path
(e.g. ``.leg.ops``), so the gait can be rebuilt, re-assembled into the very joint
targets it was simulated with, varied or re-used (``load_genome``, ``run_controls``).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gaitjax import config as cfg
from gaitjax import rundir
from gaitjax.algorithms import make_algorithm, make_builder
from gaitjax.engine import gait_template
from gaitjax.gait import GaitBuilder

GENOME_FILE = "best_genome.npz"


def save_genome(path: Path, gait: Any) -> None:
    """Writes a gait pytree (no batch axis) to ``path`` as an ``.npz``, atomically."""
    leaves, _ = jax.tree_util.tree_flatten_with_path(gait)
    arrays = {jax.tree_util.keystr(key): np.asarray(value) for key, value in leaves}
    rundir.write_npz(Path(path), arrays)


def load_genome(path: Path, like: Any) -> Any:
    """Reads a gait written by ``save_genome`` into the structure of ``like``.

    Args:
        path: the ``.npz`` file.
        like: a gait pytree (or its ``jax.eval_shape``) of the same algorithm.

    Returns:
        The gait, numpy leaves of the recorded dtypes.

    Raises:
        ValueError: the file's arrays do not match ``like``'s leaves, shapes or dtypes.
    """
    leaves, treedef = jax.tree_util.tree_flatten_with_path(like)
    # A genome that is one array (sine, no decomposition) is stored under "".
    names = [jax.tree_util.keystr(key) for key, _ in leaves]
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):  # one .npy array, not an archive
            raise ValueError("not an .npz archive of arrays")
        with data:
            stored = {name: data[name] for name in data.files}
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as error:
        raise ValueError(f"{path}: unreadable genome ({error})") from None
    if sorted(stored) != sorted(names):
        raise ValueError(f"{path}: holds {sorted(stored)}, the algorithm needs {names}")
    values = []
    for name, (_, template) in zip(names, leaves, strict=True):
        value = stored[name]
        if value.shape != template.shape or value.dtype != template.dtype:
            raise ValueError(
                f"{path}: {name or 'the genome'} is {value.dtype}{list(value.shape)}, the "
                f"algorithm needs {template.dtype}{list(template.shape)}"
            )
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            raise ValueError(f"{path}: {name or 'the genome'} holds non-finite values")
        values.append(value)
    return treedef.unflatten(values)


def run_gait(run: Path) -> tuple[cfg.Config, Any]:
    """A finished run's config and best gait, read from its directory."""
    run = Path(run)
    config = cfg.from_dict(json.loads((run / "config.json").read_text())["config"])
    return config, load_genome(run / GENOME_FILE, gait_template(make_algorithm(config)))


def controls_of(builder: GaitBuilder, gait: Any) -> np.ndarray:
    """Joint targets (steps, 12) of one gait, bit for bit as a run computes them.

    Jitted as in the run's step: XLA may round a jitted program and an eager one
    differently, and contact physics is sensitive to the last bit.
    """
    batch = jax.tree.map(lambda x: jnp.asarray(x)[None], gait)
    return np.asarray(jax.jit(builder.targets)(batch))[0]


def run_controls(run: Path) -> np.ndarray:
    """Joint targets (steps, 12) of a finished run's best gait, rebuilt from its genome."""
    config, gait = run_gait(run)
    return controls_of(make_builder(config), gait)
