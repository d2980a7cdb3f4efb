"""``mtimdp batch``."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import MtimdpError as UsageFailure
from .cluster import cluster_options, executor_for
from .group import (
    budget_of,
    cli,
    common_options,
    emit,
    force_option,
    memory_option,
    noise_option,
    pipeline_options,
    show_progress,
    warn,
)


@cli.command()
@click.argument("configs", nargs=-1, required=True, metavar="CONFIG...",
                type=click.Path(path_type=Path))
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes, one core each (on a 2-core machine: --jobs 2). "
                   "1 runs the configs one after another in this process.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default=Path("runs/batch"), show_default=True,
              help="Batch folder: run folders, summary.json, summary.csv.")
@click.option("--junit", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="JUnit XML report (default: OUT/junit.xml).")
@cluster_options
@pipeline_options
@noise_option
@force_option
@memory_option
@common_options
def batch(configs: tuple[Path, ...], jobs: int, out: Path, junit: Path | None,
          scheduler: str | None, local_dask: bool, method: str | None, backend: str,
          runs: int | None, no_simulate: bool, noise: str | None, force: bool,
          max_memory: str | None, quiet: bool, as_json: bool) -> None:
    """Run every CONFIG (build, solve, simulate) and check its expect block: for CI.

    Each config runs into OUT/<name>-<method>/. Writes OUT/summary.json, OUT/summary.csv and a
    JUnit report. Exit status 0 when every config ran and met its expect block, 1 when any
    missed it or could not run, 2 for bad usage. With --scheduler or --dask the configs run on
    a Dask cluster whose workers share this machine's file system (config and run folders).
    """
    from ..batch import case_names, run_batch

    for path in configs:  # a missing file is bad usage, not a failed config
        if not path.exists():
            raise UsageFailure(f"{path}: config file not found")
    budget = budget_of(max_memory) if max_memory else None
    with executor_for(scheduler, local_dask, jobs) as cluster:
        r = run_batch(list(configs), out, jobs, method=method, backend=backend, runs=runs,
                      simulate=not no_simulate, progress=show_progress(quiet, as_json),
                      junit=junit, force=force, budget=budget, noise=noise,
                      executor=cluster.executor if cluster else None)
    warn([f"{x['name']}: {w}" for x in r.records for w in x["warnings"]], quiet or as_json)
    names = case_names(r.records)
    width = max(map(len, names))
    lines, bad = [], []
    for x, name in zip(r.records, names):
        reach = "-" if x["reach_fraction"] is None else f"{x['reach_fraction']:.3f}"
        lines.append(f"{name:<{width}}  {x['status'].upper():<6}  reach {reach:>5}  "
                     f"{x['seconds']:7.2f} s  {x['message']}".rstrip())
        if x["status"] != "passed":
            bad.append(lines[-1])
    c = r.counts
    lines.append(f"{len(r.records)} configs: {c['passed']} passed, {c['failed']} failed, "
                 f"{c['error']} errors in {r.seconds:.1f} s "
                 f"({f'Dask {cluster.address}' if cluster else f'jobs {r.jobs}'}) -> "
                 f"{r.out / 'summary.json'}, {r.junit}")
    emit(r.to_dict(), as_json, "\n".join(lines), quiet)
    if quiet and not as_json and not r.ok:  # quiet: only what went wrong, on stderr
        click.echo("\n".join(bad + lines[-1:]), err=True)
    if not r.ok:
        click.get_current_context().exit(1)
