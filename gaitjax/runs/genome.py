"""The best gait's genome at full precision: ``best_genome.npz`` in a run directory.

``result.json`` shows the best gait readably (formulas, sine parameters, phases), but
rounded, and contact physics is sensitive to the last digits.  ``best_genome.npz``
holds every array of the gait pytree exactly, one entry per leaf named by its path
(e.g. ``.leg.ops``), so the gait can be rebuilt, re-assembled into the very joint
targets it was simulated with, varied or re-used (``load_genome``, ``run_controls``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gaitjax.algorithms import make_builder
from gaitjax.evolution import sine
from gaitjax.gp import program
from gaitjax.robot.gait import GaitBuilder
from gaitjax.robot.model import MAX_CADENCE, MIN_CADENCE
from gaitjax.runs import rundir

GENOME_FILE = rundir.GENOME_FILE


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
        ValueError: the file's arrays do not match ``like``'s leaves, shapes or dtypes,
            or hold values outside the encoding (``_out_of_range``).
    """
    leaves, treedef = jax.tree_util.tree_flatten_with_path(like)
    # A genome that is one array (sine, no decomposition) is stored under "".
    names = [jax.tree_util.keystr(key) for key, _ in leaves]
    wanted = {
        name: (template.shape, template.dtype)
        for name, (_, template) in zip(names, leaves, strict=True)
    }
    try:
        stored = rundir.read_npz(path, wanted)
    except OSError as error:
        raise ValueError(f"{path}: unreadable genome ({error.strerror or error})") from None
    except ValueError as error:
        raise ValueError(f"{error} (an unreadable genome)") from None
    values = []
    for name in names:
        value = stored[name]
        problem = _out_of_range(name, value)
        if problem is not None:
            raise ValueError(f"{path}: {name or 'the genome'} {problem}; the file is damaged")
        values.append(value)
    return treedef.unflatten(values)


def _out_of_range(name: str, value: np.ndarray) -> str | None:
    """Why a genome's leaf holds values no algorithm makes (None where it holds none).

    A leaf is known by its field's name: ``ops`` and ``consts`` of GP programs,
    ``direction`` and ``phase`` of a coordination, ``cadence`` of a cadenced GP leg
    pattern, and otherwise sine parameters.  An
    opcode of 127 or a phase of 1e30 would replay as some other gait, which would read
    as a run that does not reproduce rather than as a damaged file.
    """
    field = name.rsplit(".", 1)[-1]
    if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
        return "holds non-finite values"
    if field == "ops":
        programs = program.Programs(value, np.zeros(value.shape, np.float32))
        if not np.all(np.asarray(program.is_valid(programs))):
            return f"holds no valid program (opcodes 0 to {program.NUM_OPS - 1}, in postfix)"
    elif field == "direction":
        if not np.all(np.isin(value, (0, 1))):
            return "holds directions other than 0 and 1"
    elif field == "phase":
        if not np.all((value >= 0) & (value <= 1)):
            return "holds phases outside 0..1"
    elif field == "cadence":  # a GP leg pattern's own (gp.cadence)
        low, high = np.float32(MIN_CADENCE), np.float32(MAX_CADENCE)
        if not np.all((value >= low) & (value <= high)):
            return f"holds cadences outside {low} to {high} Hz"
    elif field != "consts" and not np.all((value >= sine.LOWER) & (value <= sine.UPPER)):
        return f"holds sine parameters ({', '.join(sine.PARAMS)}) outside their bounds"
    return None


def controls_of(builder: GaitBuilder, gait: Any) -> np.ndarray:
    """Joint targets (steps, 12) of one gait, bit for bit as a run computes them.

    Jitted as in the run's step: XLA may round a jitted program and an eager one
    differently, and contact physics is sensitive to the last bit.
    """
    batch = jax.tree.map(lambda x: jnp.asarray(x)[None], gait)
    return np.asarray(jax.jit(builder.targets)(batch))[0]


def run_controls(run: Path) -> np.ndarray:
    """Joint targets (steps, 12) of a finished run's best gait, rebuilt from its genome."""
    from gaitjax.runs.reader import RunDir

    opened = RunDir(run, needs=(GENOME_FILE,))
    return controls_of(make_builder(opened.config), opened.gait)
