"""--scheduler / --dask: where `batch` and `sweep` run their tasks."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import click

from .group import UserError


def cluster_options(f: Callable) -> Callable:
    """--scheduler ADDRESS and --dask, shared by `batch` and `sweep`."""
    for option in reversed([
        click.option("--scheduler", metavar="ADDRESS", default=None,
                     help="Run the tasks on an existing Dask cluster, e.g. "
                          "tcp://10.0.0.5:8786 (its workers need mtimdp-cli and, unless "
                          "--return-files, the file system of this machine)."),
        click.option("--dask", "local_dask", is_flag=True,
                     help="Run the tasks on a local Dask cluster of --jobs single-threaded "
                          "worker processes."),
    ]):
        f = option(f)
    return f


@contextmanager
def executor_for(scheduler: str | None, local_dask: bool, jobs: int) -> Iterator[Any]:
    """None (run here / in a process pool), or a connected
    :class:`mtimdp_cli.cluster.Cluster`."""
    if scheduler is not None and local_dask:
        raise UserError("give --scheduler ADDRESS or --dask, not both")
    if scheduler is None and not local_dask:
        yield None
        return
    from ..cluster import dask_cluster

    with dask_cluster(scheduler, jobs) as cluster:
        yield cluster
