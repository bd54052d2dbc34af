"""The grid on a Ray cluster: each run one Ray task, retried where its node dies.

``gaitjax grid --ray ADDRESS`` sends every run of the grid (``gaitjax.runs.grid.Job``) to
the cluster as a task that asks for the run's simulation threads as CPUs.  A task runs
``gaitjax.runs.grid.run_one`` on its node: the same ``python -m gaitjax.experiment``
process as the local runner, started in that node's gaitjax, writing into the results
folder, which must be shared storage that every node sees at the same path.  Where a
node (or its worker) dies, Ray runs the task again, up to ``RETRIES`` times; the task
makes its command when it starts, so the retry resumes the run from its last
checkpoint, and the run ends as it would have uninterrupted.  A run that fails on its
own (exit status not 0) is not retried: it would fail again.

Ray is an optional extra: ``pip install 'gaitjax[cluster]'``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from gaitjax.config import ConfigError
from gaitjax.runs.grid import Job, run_one

#: Times a task is run again after its node or worker died.
RETRIES = 3
#: The exit status reported for a run whose task was lost (its node died every time).
LOST = 255


#: Seconds to wait for a cluster's head to answer before giving up on it.
CONNECT_TIMEOUT_S = 10.0


def connect(address: str, what: str = "--ray") -> None:
    """Joins the Ray cluster at ``address`` (``auto``, ``local`` or host:port), unless this
    process has joined one already.

    Args:
        address: where the cluster is.
        what: the setting that named it, for the error message.

    Raises:
        ConfigError: Ray is not installed, or no cluster answers at ``address`` (within
            ``CONNECT_TIMEOUT_S`` for a host:port, which Ray itself would retry forever).
    """
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--ray needs Ray: pip install 'gaitjax[cluster]' (or pip install ray)"
        ) from None
    if ray.is_initialized():
        return
    if address not in ("auto", "local"):
        _check_reachable(address, what)
    try:
        ray.init(
            # "local" starts a cluster here, whatever RAY_ADDRESS or `ray start` left.
            address=address,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    except (ConnectionError, ValueError, RuntimeError):
        # Ray's own message names its flags, which gaitjax does not have.
        local = f"{what} local" if what.startswith("--") else f"--set {what}=local"
        hint = f"; start one with `ray start --head`, or give {local} to start one here"
        raise ConfigError(
            f"{what} {address}: no Ray cluster to join{hint if address == 'auto' else ''}"
        ) from None


def _check_reachable(address: str, what: str) -> None:
    import socket

    host, _, port = address.rpartition(":")
    host = host.removeprefix("ray://")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except (OSError, ValueError) as error:
        raise ConfigError(
            f"{what} {address}: no Ray cluster answers there ({type(error).__name__}: "
            f"{error}); give host:port of a head started with `ray start --head`"
        ) from None


def run_on_ray(jobs: list[Job], address: str) -> Iterator[tuple[Path, int, float]]:
    """Runs ``jobs`` as Ray tasks; yields ``(run, exit status, seconds)`` as each ends.

    Raises:
        ConfigError: from ``connect``, before any job starts.
    """
    connect(address)
    import ray

    task = ray.remote(max_retries=RETRIES, retry_exceptions=False)(_run_task)
    pending = [
        task.options(num_cpus=job.threads, name=f"{job.algo}-seed{job.seed}").remote(job)
        for job in jobs
    ]

    job_of = dict(zip(pending, jobs, strict=True))

    def results() -> Iterator[tuple[Path, int, float]]:
        waiting = list(pending)
        while waiting:
            done, waiting = ray.wait(waiting, num_returns=1)
            try:
                yield ray.get(done[0])
            except ray.exceptions.RayError:  # its node died more than RETRIES times
                yield job_of[done[0]].run, LOST, 0.0

    return results()


def _run_task(job: Job) -> tuple[Path, int, float]:
    # The run's process dies with the worker, so that a retry never races it.
    return run_one(job, die_with_parent=True)
