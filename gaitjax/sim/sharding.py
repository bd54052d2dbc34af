"""Spreading simulations over all devices, of one host or of many, in fixed-size chunks.

The physics of a batch runs in chunks of rows of one size, which depends on the batch
and the chunk setting alone (``chunk_size``), never on the devices, and every chunk
goes through ``fn`` in a loop of one (``over_batch``'s ``one_chunk``).  On one device
that loop sits inside the fused step (``over_batch``).  On several it is one compiled
executable (``spread_chunks``) that the host hands each device's chunks to, and the
results are gathered back: measured on XLA:CPU (AMD EPYC, AVX2 and no AVX-512), a
``shard_map`` of the same loop over two devices compiles ``fn`` to other arithmetic
(positions 1e-5 m apart after 200 steps), while the one executable gives the fused
one-device program's bits on every device.  So a run ends bit for bit alike however
many devices it has.  The devices are a one-axis ``Mesh`` of all devices
(``jax.devices()``: every accelerator of every process after
``jax.distributed.initialize``); each process computes the chunks of its own devices
and the processes exchange the results.  A batch is padded with copies of its last
row to whole chunks, and to a number of chunks that divides the device count, and the
padding is dropped afterwards.  Everything else (populations, fitness, the evolution
state) is small and stays replicated on every device, so each process holds the
whole state and can log and checkpoint it.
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


def _one_chunk(fn: Callable[[jax.Array], Any]) -> Callable[[jax.Array], Any]:
    """``fn`` of one chunk (size, ...) inside a loop of one."""

    def one_chunk(rows: jax.Array) -> Any:
        # Measured on XLA:CPU: a plain call, a loop over one chunk and a program split
        # over two devices each compile fn to other arithmetic, but fn in a loop of one
        # gives the same bits inside a bigger program as on its own.
        return jax.tree.map(lambda y: y[0], jax.lax.map(fn, rows[None]))

    return one_chunk


def spread_chunks(
    fn: Callable[[jax.Array], jax.Array], mesh: Mesh, chunk: int = 0
) -> Callable[[np.ndarray], np.ndarray]:
    """``fn(batch)`` run host-side in fixed-size chunks by one executable on every device.

    Args:
        fn: a traceable function of an array with a leading batch axis to one array with
            that leading axis, each row a function of its input row alone.
        mesh: from ``batch_mesh``; its devices may belong to several processes, each of
            which calls the returned function with the same batch.
        chunk: the most rows of one chunk (``chunk_size``); 0 for the whole batch.

    Returns:
        A function of a host array (batch, ...) to the host array of ``fn``'s rows, each
        computed by ``fn`` in a loop of one on a chunk of ``chunk_size(batch, chunk)``
        rows: the bits of ``over_batch`` on one device.
    """
    from jax.experimental import multihost_utils

    devices = list(mesh.devices.flat)
    local = [d for d in devices if d.process_index == jax.process_index()]
    processes = len({d.process_index for d in devices})
    executable = jax.jit(_one_chunk(fn))

    def spread(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        batch = x.shape[0]
        size = chunk_size(batch, chunk)
        chunks = _ceil_div(_ceil_div(batch, size), len(devices)) * len(devices)
        padded = np.concatenate([x, np.repeat(x[-1:], chunks * size - batch, axis=0)])
        padded = padded.reshape(chunks, size, *x.shape[1:])
        # Each process takes an equal run of chunks, dealt out over its own devices;
        # dispatch is asynchronous, so the devices work at once.
        mine = chunks // processes
        first = jax.process_index() * mine if processes > 1 else 0
        futures = [
            executable(jax.device_put(padded[first + i], local[i % len(local)]))
            for i in range(mine)
        ]
        out = np.stack([np.asarray(f) for f in futures])
        if processes > 1:  # every process gets every process's chunks, in rank order
            out = np.asarray(multihost_utils.process_allgather(out)).reshape(-1, *out.shape[1:])
        return out.reshape(chunks * size, *out.shape[2:])[:batch]

    return spread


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

        one_chunk = _one_chunk(fn)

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
