"""Spreading simulations over all devices, of one host or of many, in fixed-size chunks.

The physics of a batch runs in chunks of rows of one size, which depends on the batch
and the chunk setting alone (``chunk_size``), never on the devices: each chunk is one
compiled program of that shape, so every simulation does the same arithmetic on one
device or on many, and a run ends bit for bit alike however many devices it has.  The
chunks are spread over a one-axis ``Mesh`` of all devices (``jax.devices()``: every
accelerator of every process after ``jax.distributed.initialize``) with ``shard_map``;
each device runs its chunks one after the other.  A batch is padded with copies of its
last row to whole chunks, and to a number of chunks that divides the device count, and
the padding is dropped afterwards.  Everything else (populations, fitness, the
evolution state) is small and stays replicated on every device, so each process holds
the whole state and can log and checkpoint it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

AXIS = "batch"


def batch_mesh(devices: list | None = None) -> Mesh:
    """A one-axis mesh named ``"batch"`` over ``devices`` (default: all devices)."""
    return Mesh(np.asarray(devices if devices is not None else jax.devices()), (AXIS,))


def replicated(mesh: Mesh) -> NamedSharding:
    """The sharding of arrays that every device holds whole."""
    return NamedSharding(mesh, PartitionSpec())


def _ceil_div(n: int, d: int) -> int:
    return -(-n // d)


def chunk_size(batch: int, most: int) -> int:
    """Rows per chunk: the batch in the fewest chunks of at most ``most`` rows, balanced
    (0: one chunk).  A function of the batch and the setting alone, not of the devices.
    """
    if most <= 0 or batch <= most:
        return max(batch, 1)
    return _ceil_div(batch, _ceil_div(batch, most))


def over_batch(
    fn: Callable[[jax.Array], Any], mesh: Mesh, chunk: int = 0
) -> Callable[[jax.Array], Any]:
    """Wraps ``fn(batch, ...)`` to run in fixed-size chunks spread over the mesh's devices.

    Args:
        fn: a traceable function of an array with a leading batch axis whose outputs all
            have that leading batch axis, each row a function of its input row alone.
        mesh: from ``batch_mesh``.
        chunk: the most rows of one chunk (``chunk_size``); 0 for the whole batch.  The
            devices share the chunks, so a batch spreads over at most as many devices
            as it has chunks.

    Returns:
        The wrapped function; call it inside ``jax.jit``.  Every row comes from ``fn``
        on a chunk of ``chunk_size(batch, chunk)`` rows, whatever the device count.
    """
    devices = mesh.devices.size

    def wrapped(x: jax.Array) -> Any:
        batch = x.shape[0]
        size = chunk_size(batch, chunk)
        chunks = _ceil_div(_ceil_div(batch, size), devices) * devices
        padded = chunks * size
        if padded != batch:
            x = jnp.concatenate([x, jnp.repeat(x[-1:], padded - batch, axis=0)])
        x = x.reshape(chunks, size, *x.shape[1:])

        def one_chunk(rows: jax.Array) -> Any:  # (size, ...)
            # fn inside a loop of one.  Measured on XLA:CPU: a plain call, a loop over
            # one chunk and a program split over two devices each compile fn to other
            # arithmetic, but fn in a loop of one gives the same bits in all of them,
            # whatever loop or device surrounds it.
            return jax.tree.map(lambda y: y[0], jax.lax.map(fn, rows[None]))

        def run(block: jax.Array) -> Any:  # (chunks of this device, size, ...)
            return jax.lax.map(one_chunk, block)

        if devices > 1:
            run = jax.shard_map(
                run,
                mesh=mesh,
                in_specs=PartitionSpec(AXIS),
                out_specs=PartitionSpec(AXIS),
                # MJX's solver loops mix per-simulation and constant values, which
                # the varying-axes check refuses; every chunk is independent anyway.
                check_vma=False,
            )
        out = jax.tree.map(lambda y: y.reshape(padded, *y.shape[2:])[:batch], run(x))
        if devices == 1:
            return out
        # Whole on every device: what follows (fitness, the batch's mean and median)
        # then sums in one order, as on one device, not in per-device partial sums.
        return jax.lax.with_sharding_constraint(out, replicated(mesh))

    return wrapped
