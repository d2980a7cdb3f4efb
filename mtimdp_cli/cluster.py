"""Dask clusters as executors for :func:`mtimdp_cli.batch.run_batch` and
:func:`mtimdp_cli.sweep.run_sweep`.

Dask (``pip install 'mtimdp-cli[dask]'``) is imported only here, and only when a cluster is
asked for: the other commands start without it.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from .errors import BackendError

#: Seconds to wait for a scheduler before giving up with a one-line error.
CONNECT_TIMEOUT = 10
INSTALL_HINT = "pip install 'mtimdp-cli[dask]'"


@dataclass(frozen=True)
class Cluster:
    """A connected Dask client, as the batch and sweep runners use it.

    Attributes
    ----------
    executor : concurrent.futures.Executor
        ``client.get_executor()``: ``submit`` returns ``concurrent.futures.Future`` objects.
    slots : int
        Worker threads in the cluster (tasks that run at once).
    address : str
        The scheduler's address (for reports).
    """

    executor: Any
    slots: int
    address: str


def worker_version() -> str:
    """mtimdp-cli's version, as a worker sees it (run there to check its installation)."""
    from . import __version__

    return __version__


@contextmanager
def dask_cluster(scheduler: str | None = None, workers: int = 2) -> Iterator[Cluster]:
    """Connect to ``scheduler`` (``tcp://HOST:PORT``) or start a local cluster of ``workers``
    single-threaded worker processes; close the client (and a local cluster) on exit.

    Every worker must import the same mtimdp-cli version as this process; a worker that
    cannot is reported here, once, rather than as one error per task. A local cluster's
    workers run numba, OpenMP and BLAS on one thread each (one core per worker).
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise BackendError(f"a Dask cluster needs dask and distributed: {INSTALL_HINT}") from None
    from . import __version__

    local = None
    try:
        if scheduler is None:
            local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                 dashboard_address=":0", env={"NUMBA_NUM_THREADS": "1"},
                                 silence_logs=logging.ERROR)
            client = Client(local)
        else:
            try:
                client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, ValueError, TypeError) as exc:
                raise BackendError(f"--scheduler {scheduler}: cannot connect "
                                   f"({' '.join(str(exc).split()) or type(exc).__name__})"
                                   ) from None
        try:
            _check_workers(client, __version__)
            nthreads = client.nthreads()
            yield Cluster(executor=client.get_executor(), slots=max(1, sum(nthreads.values())),
                          address=str(client.scheduler.address))
        finally:
            client.close()
    finally:
        if local is not None:
            local.close()


def _check_workers(client: Any, version: str) -> None:
    if not client.nthreads():
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT * 6)
    try:
        seen = client.run(worker_version)
    except Exception as exc:  # a worker without mtimdp-cli cannot unpickle the probe
        raise BackendError(f"the cluster's workers cannot run mtimdp-cli ({type(exc).__name__}: "
                           f"{' '.join(str(exc).split())}); install mtimdp-cli {version} on "
                           "every worker") from None
    other = {w: v for w, v in seen.items() if v != version}
    if other:
        w, v = sorted(other.items())[0]
        raise BackendError(f"worker {w} runs mtimdp-cli {v}, this process {version}: install "
                           "the same version on every worker")
