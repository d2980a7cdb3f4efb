"""Running independent tasks, shared by :mod:`batch` and :mod:`sweep`: in this process, in a
pool of single-threaded worker processes, or on a ``concurrent.futures``-style executor (a Dask
cluster, :mod:`cluster`) whose health is checked while its tasks run.

:func:`run_tasks` picks the place; :func:`drive` keeps at most ``slots`` tasks running, stops
starting tasks when an admission test says so (the sweep's budgets), turns a task that failed
into its error record, and gives up the unfinished tasks with the reason when the executor's
``check`` says it is gone. Results are keyed by the caller's keys, so reports come out in input
order whatever the order the tasks finish in.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import multiprocessing
import os
from collections.abc import Callable, Hashable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

# Thread-pool sizes read by OpenMP, OpenBLAS and MKL when they are loaded.
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: Seconds between checks of a cluster's health while its tasks run (see :func:`drive`).
CHECK_SECONDS = 1.0


def process_pool(workers: int) -> cf.ProcessPoolExecutor:
    """A pool of ``workers`` worker processes; submit to it inside
    :func:`single_threaded_children` so that each worker uses one core.

    Spawned, not forked: forking a process that has started numba's or OpenMP's threads can
    deadlock the child.
    """
    return cf.ProcessPoolExecutor(max_workers=workers,
                                  mp_context=multiprocessing.get_context("spawn"),
                                  initializer=init_worker)


@contextmanager
def single_threaded_children() -> Iterator[None]:
    """Worker processes started inside this block run OpenMP and BLAS on one thread.

    These libraries read their thread count once, when loaded, and a spawned worker loads them
    before its initializer runs (it re-imports the main module, e.g. the ``mtimdp`` script):
    only the environment it starts with reaches them. A pool starts its workers in
    ``submit``, so the submitting code goes inside this block; the variables are restored on
    exit. NUMBA_NUM_THREADS is left alone: numba re-reads it and refuses a change once its
    threads run, in this process too; :func:`init_worker` sets numba's count instead.
    """
    saved = {var: os.environ.get(var) for var in _THREAD_ENV}
    os.environ.update({var: "1" for var in _THREAD_ENV})
    try:
        yield
    finally:
        for var, val in saved.items():
            if val is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = val


def init_worker() -> None:
    """Initializer of a worker process: numba on one thread (at run time, as it allows)."""
    try:
        import numba
    except ImportError:  # numba is optional; the numpy kernel has no threads of its own
        return
    numba.set_num_threads(1)


def in_worker(fn: Callable, *args: Any) -> Any:
    """``fn(*args)`` in a pool worker, which leaves on Ctrl-C."""
    try:
        return fn(*args)
    except KeyboardInterrupt:
        # Ctrl-C reaches the workers too. The run has unwound (its atomic folders are cleaned
        # up); a worker that went on would start the next queued task, so leave now.
        os._exit(130)


@contextmanager
def worker_pool(workers: int) -> Iterator[cf.ProcessPoolExecutor]:
    """A :func:`process_pool` whose workers start single-threaded; on any exception (Ctrl-C)
    the queued tasks are dropped, and the running ones stop as well (the workers get the Ctrl-C
    too, see :func:`in_worker`), so the wait is short."""
    pool = process_pool(workers)
    try:
        with single_threaded_children():
            yield pool
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


class Inline:
    """An executor that runs each task in this process when it is submitted."""

    def submit(self, fn: Any, *args: Any) -> cf.Future:
        fut: cf.Future = cf.Future()
        fut.set_result(fn(*args))
        return fut


@dataclass(frozen=True)
class Ran:
    """Where :func:`run_tasks` ran: ``workers`` processes (1: this process, 0: the caller's
    executor), ``slots`` tasks at once; ``lost``: the executor's error when it went away (the
    unfinished tasks' records carry it), else None."""

    workers: int
    slots: int
    lost: BaseException | None = None


def run_tasks(items: Sequence[tuple[Hashable, Any]], fn: Callable[[Any], dict],
              done: dict, failed: Callable[[Any, BaseException], dict], *, jobs: int = 1,
              executor: Any = None, slots: int | None = None, pool_slots: int | None = None,
              admit: Callable[[Any], str] | None = None,
              skipped: Callable[[Any, str], dict] | None = None, bar: Any = None) -> Ran:
    """Run ``fn(task)`` for every ``(key, task)`` of ``items``, filling ``done[key]``.

    On ``executor`` (``slots`` at once, default all), else in this process (``jobs`` 1 or a
    single task), else in a :func:`worker_pool` of ``min(jobs, len(items))`` workers with
    ``pool_slots`` tasks submitted at once (default all: the pool queues them). ``fn`` must
    never raise an Exception and, for the pool, be picklable. See :func:`drive` for
    ``failed``, ``admit`` and ``skipped``.
    """
    run = functools.partial(drive, done=done, failed=failed, admit=admit, skipped=skipped,
                            bar=bar)
    if executor is not None:
        n = slots or len(items)
        return Ran(0, n, run(executor, fn, items, n))
    if jobs == 1 or len(items) <= 1:
        # Not worth a pool (a worker takes a second or so to start): run in this process.
        run(Inline(), fn, items, 1)
        return Ran(1, 1)
    n = min(jobs, len(items))
    with worker_pool(n) as pool:
        run(pool, functools.partial(in_worker, fn), items, pool_slots or len(items))
    return Ran(n, n)


def drive(executor: Any, fn: Callable[[Any], dict], items: Sequence[tuple[Hashable, Any]],
          slots: int, *, done: dict, failed: Callable[[Any, BaseException], dict],
          admit: Callable[[Any], str] | None = None,
          skipped: Callable[[Any, str], dict] | None = None,
          bar: Any = None) -> BaseException | None:
    """Submit ``items`` (``(key, task)`` pairs) with at most ``slots`` tasks running; fill
    ``done`` (key -> record).

    ``admit(task)``: asked before each start; a non-empty reason stops starting tasks and
    every task not started gets ``skipped(task, reason)``. A task whose future fails gets
    ``failed(task, exc)``. An executor with a ``check(exc=None)`` method (a Dask cluster) is
    asked every :data:`CHECK_SECONDS` while the tasks run, and after a task failed: when it
    raises (the scheduler or every worker lost) the tasks not finished get ``failed(task,
    reason)`` and the reason is returned (the caller writes its summary, then raises it).
    Futures that are not ``concurrent.futures`` futures (another executor's) are waited for
    in order.
    """
    queue = list(items)
    running: dict[Any, tuple[Hashable, Any]] = {}
    check = getattr(executor, "check", None)
    update = bar.update if bar is not None else (lambda n=1: None)

    def give_up(exc: BaseException) -> BaseException:
        for key, task in [*running.values(), *queue]:
            done[key] = failed(task, exc)
            update(1)
        running.clear()
        queue.clear()
        return exc

    while queue or running:
        while queue and len(running) < slots:
            why = admit(queue[0][1]) if admit is not None else ""
            if why:
                for key, task in queue:
                    done[key] = skipped(task, why)
                    update(1)
                queue = []
                break
            try:
                fut = executor.submit(fn, queue[0][1])
            except Exception as exc:  # a closed client
                if check is None:
                    raise
                try:
                    check(exc)
                except Exception as lost:
                    return give_up(lost)
                raise
            running[fut] = queue.pop(0)
        if not running:
            break
        finished = _wait(list(running), None if check is None else CHECK_SECONDS)
        if not finished and check is not None:
            try:
                check()
            except Exception as lost:
                return give_up(lost)
        for fut in finished:
            key, task = running.pop(fut)
            try:
                done[key] = fut.result()
            except Exception as exc:  # the worker died or the executor failed
                if check is not None:
                    try:
                        check(exc)
                    except Exception as lost:
                        running[fut] = (key, task)
                        return give_up(lost)
                done[key] = failed(task, exc)
            update(1)
    return None


def _wait(futures: list, timeout: float | None) -> Sequence:
    if all(isinstance(f, cf.Future) for f in futures):
        finished, _ = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return finished
    return futures[:1]


def progress_bar(total: int, show: bool) -> Any:
    if show:
        from tqdm import tqdm

        return tqdm(total=total, desc="batch", unit="config", leave=False)
    return _NoBar()


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass
