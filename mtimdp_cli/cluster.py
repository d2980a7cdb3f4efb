"""Dask clusters as executors for :func:`mtimdp_cli.batch.run_batch` and
:func:`mtimdp_cli.sweep.run_sweep`.

Dask (``pip install 'mtimdp-cli[dask]'``) is imported only here, and only when a cluster is
asked for: the other commands start without it.
"""

from __future__ import annotations

import logging
import os
import socket
import struct
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from .errors import BackendError

#: Seconds to wait for a scheduler (its first reply) before giving up with a one-line error;
#: the environment variable ``MTIMDP_CONNECT_TIMEOUT`` overrides it.
CONNECT_TIMEOUT = 10
#: Seconds without any worker (none joined, or every worker lost) after which the tasks still
#: waiting are given up: :data:`CONNECT_TIMEOUT` times this.
WORKER_WAIT_FACTOR = 6
#: A Dask message starts with its length in bytes (8 bytes, little endian); a scheduler's
#: handshake is a few hundred bytes: a peer claiming more (or nothing) is not a scheduler.
_MAX_HANDSHAKE = 1 << 20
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


def connect_timeout() -> float:
    """:data:`CONNECT_TIMEOUT`, or the seconds in ``MTIMDP_CONNECT_TIMEOUT``."""
    text = os.environ.get("MTIMDP_CONNECT_TIMEOUT", "").strip()
    if not text:
        return float(CONNECT_TIMEOUT)
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0 or value != value or value == float("inf"):
        raise BackendError(f"MTIMDP_CONNECT_TIMEOUT: expected a positive number of seconds, "
                           f"got {text!r}")
    return value


def _host_port(scheduler: str) -> tuple[str, int] | None:
    """(host, port) of a ``tcp://`` (or bare ``HOST:PORT``) address, None for other comms."""
    text = scheduler.strip()
    if "://" in text:
        proto, _, text = text.partition("://")
        if proto != "tcp":
            return None
    text = text.rstrip("/")
    if text.startswith("["):
        host, _, rest = text[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else "8786"
    elif text.count(":") == 1:
        host, port = text.split(":")
    elif ":" not in text:
        host, port = text, "8786"
    else:
        return None
    try:
        return host, int(port)
    except ValueError:
        return None


def probe_scheduler(scheduler: str, timeout: float) -> None:
    """Refuse, in one line, a peer at ``scheduler`` that does not answer as a Dask scheduler
    within ``timeout`` seconds (a silent server, an HTTP server): a scheduler speaks first, its
    handshake's length. Nothing is sent and nothing is allocated by the peer's claim."""
    hp = _host_port(scheduler)
    if hp is None:
        return
    deadline = time.monotonic() + timeout
    try:
        sock = socket.create_connection(hp, timeout=timeout)
    except OSError as exc:
        raise BackendError(f"--scheduler {scheduler}: cannot connect "
                           f"({' '.join(str(exc).split()) or type(exc).__name__})") from None
    try:
        head = b""
        while len(head) < 8:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            sock.settimeout(left)
            chunk = sock.recv(8 - len(head))
            if not chunk:
                raise BackendError(f"--scheduler {scheduler}: the peer closed the connection "
                                   "without a Dask handshake (not a Dask scheduler?)")
            head += chunk
    except TimeoutError:
        raise BackendError(f"--scheduler {scheduler}: no Dask handshake within {timeout:g} s "
                           "(not a Dask scheduler?)") from None
    except OSError as exc:
        raise BackendError(f"--scheduler {scheduler}: cannot connect "
                           f"({' '.join(str(exc).split()) or type(exc).__name__})") from None
    finally:
        sock.close()
    (nbytes,) = struct.unpack("<Q", head)
    if not 0 < nbytes <= _MAX_HANDSHAKE:
        raise BackendError(f"--scheduler {scheduler}: the peer does not speak Dask (its first "
                           f"bytes are {head!r}): not a Dask scheduler")


class _DaskExecutor:
    """``client.get_executor()`` and :meth:`check`: raise :class:`BackendError` when the
    scheduler is lost or no worker has been there for ``wait`` seconds (the driver of batch and
    sweep, :func:`mtimdp_cli.executor.drive`, calls it while it waits, and gives up the tasks
    still running)."""

    def __init__(self, client: Any, address: str, wait: float) -> None:
        self.client, self.address, self.wait = client, address, wait
        self._inner = client.get_executor()
        self._none_since: float | None = None

    def submit(self, fn: Any, *args: Any) -> Any:
        return self._inner.submit(fn, *args)

    def check(self, exc: BaseException | None = None) -> None:
        """Raise :class:`BackendError` if the cluster is gone; ``exc``: a task's failure (a
        cancelled task or a closed comm means the scheduler is gone)."""
        import concurrent.futures as cf

        if exc is not None and (isinstance(exc, (cf.CancelledError, OSError))
                                or type(exc).__name__ in ("CancelledError", "CommClosedError")):
            raise BackendError(f"lost the Dask scheduler at {self.address} "
                               f"({type(exc).__name__})")
        if self.client.status not in ("running", "connecting", "newly-created"):
            raise BackendError(f"lost the Dask scheduler at {self.address}")
        comm = getattr(self.client, "scheduler_comm", None)
        if comm is not None and getattr(comm, "comm", None) is not None and comm.comm.closed():
            raise BackendError(f"lost the Dask scheduler at {self.address}")
        try:
            workers = self.client.scheduler_info().get("workers", {})
        except Exception:
            workers = {}
        if workers:
            self._none_since = None
            return
        now = time.monotonic()
        if self._none_since is None:
            self._none_since = now
        elif now - self._none_since > self.wait:
            raise BackendError(f"no workers at {self.address} after {self.wait:g} s "
                               "(every worker lost)")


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
    timeout = connect_timeout()
    # A lost scheduler is reported once, as one line, by batch or sweep: not by the client's logs
    # (a traceback per reconnection attempt).
    # tornado.application logs the cancelled futures of a lost scheduler's callbacks.
    quiet = [logging.getLogger(n) for n in ("distributed.client", "distributed.comm",
                                            "distributed.core", "distributed.batched",
                                            "tornado.application")]
    levels = [q.level for q in quiet]
    for q in quiet:
        q.setLevel(logging.CRITICAL)
    try:
        if scheduler is None:
            local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                 dashboard_address=":0", env={"NUMBA_NUM_THREADS": "1"},
                                 silence_logs=logging.ERROR)
            client = Client(local)
        else:
            probe_scheduler(scheduler, timeout)
            try:
                client = Client(scheduler, timeout=timeout)
            except Exception as exc:  # comm, deserialization or time-out: one line
                raise BackendError(f"--scheduler {scheduler}: cannot connect "
                                   f"({type(exc).__name__}: {_short(exc)})") from None
        try:
            address = str(client.scheduler.address)
            _check_workers(client, __version__, timeout * WORKER_WAIT_FACTOR, address)
            nthreads = client.nthreads()
            yield Cluster(executor=_DaskExecutor(client, address, timeout * WORKER_WAIT_FACTOR),
                          slots=max(1, sum(nthreads.values())), address=address)
        finally:
            try:
                client.close(timeout=timeout)
            except Exception:  # a lost scheduler: nothing left to close
                pass
    finally:
        if local is not None:
            local.close()
        for q, level in zip(quiet, levels):
            q.setLevel(level)


def _short(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 200 else text[:197] + "..."


def _check_workers(client: Any, version: str, wait: float = CONNECT_TIMEOUT * 6,
                   address: str = "the scheduler") -> None:
    if not client.nthreads():
        try:
            client.wait_for_workers(1, timeout=wait)
        except Exception:  # TimeoutError("60: 1") and the like
            raise BackendError(f"no workers at {address} after {wait:g} s") from None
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
