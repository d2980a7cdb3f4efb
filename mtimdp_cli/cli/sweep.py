"""``mtimdp sweep``."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import click

from .cluster import cluster_options, executor_for
from .group import (
    cli,
    common_options,
    emit,
    force_option,
    pipeline_options,
    show_progress,
    warn,
)


@cli.command()
@click.argument("config", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUES",
              help="A swept config key: a list (partition.cells=[18,20,22], "
                   "noise.count=[2e4,2e5]), a range (noise.seed=0..9, A..B:STEP) or one value. "
                   "Repeat for a grid; a number for a per-axis key means every axis.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default=Path("runs/sweep"), show_default=True,
              help="Sweep folder: one run folder per grid point, summary.json, summary.csv.")
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes, one core each (with --dask: local Dask workers).")
@cluster_options
@click.option("--return-files", "ship", is_flag=True,
              help="Workers send each run folder back with its result (a cluster without a "
                   "shared file system).")
@click.option("--plot", "plots", multiple=True, metavar="METRIC:KEY",
              help="A PNG of METRIC against a swept KEY, e.g. mean_lower:noise.count.")
@click.option("--best", metavar="METRIC", default=None,
              help="Run coarse to fine and copy the run maximizing METRIC (e.g. mean_lower) "
                   "to OUT/best.")
@click.option("--budget", type=click.FloatRange(min=0, min_open=True), default=None,
              metavar="SECONDS", help="Start no task predicted to end after this many seconds.")
@click.option("--max-memory", default=None, metavar="SIZE",
              help="Start no task predicted to need more memory, e.g. 4G or 500M; 'none': "
                   "no limit, and no memory checks in the runs either (as for run).")
@pipeline_options
@force_option
@common_options
def sweep(config: Path, sets: tuple[str, ...], out: Path, jobs: int, scheduler: str | None,
          local_dask: bool, ship: bool, plots: tuple[str, ...], best: str | None,
          budget: float | None, max_memory: str | None, method: str | None, backend: str,
          runs: int | None, no_simulate: bool, force: bool, quiet: bool,
          as_json: bool) -> None:
    """Run CONFIG over a grid of --set overrides; tabulate, plot and pick the best.

    Every grid point is validated before anything runs and runs into OUT/<overrides>/ (e.g.
    OUT/cells=20_seed=3/). Writes OUT/summary.json and OUT/summary.csv (one row per grid point:
    the swept values, certified figures, simulated success, seconds), and OUT/METRIC-vs-KEY.png
    per --plot. Metrics: mean_lower, reach_fraction, min_lower, max_lower, mean_rate,
    mean_bound_simulated, alpha_union, state_actions, transitions, violations, seconds. Exit
    status 0 when every task that ran passed its expect block, 1 otherwise, 2 for bad usage.

    \b
    Examples:
      mtimdp sweep configs/example1.yaml --set noise.count=[2e4,2e5,2e6] \\
          --plot mean_lower:noise.count
      mtimdp sweep configs/double_integrator.yaml --set noise.seed=0..9 --jobs 2
      mtimdp sweep configs/rotation.yaml --set partition.cells=[20,30,40,50] \\
          --best mean_lower --budget 120
      mtimdp sweep CONFIG --set noise.seed=0..99 --scheduler tcp://HOST:8786
    """
    from .. import sweep as sw

    axes = sw.parse_sets(sets)
    plot_pairs = [sw.parse_plot(p) for p in plots]
    memory = None if max_memory is None else sw.parse_memory(max_memory)
    limits = sw.SweepLimits(budget, memory, memory_checks=max_memory is None or memory is not None)
    sw.check_options(axes, best, plot_pairs)
    with executor_for(scheduler, local_dask, jobs) as cluster:
        r = sw.run_sweep(config, axes, out, jobs, method=method, backend=backend, runs=runs,
                         simulate=not no_simulate, ship=ship, best=best, budget=limits,
                         plots=plot_pairs, progress=show_progress(quiet, as_json), force=force,
                         executor=cluster.executor if cluster else None,
                         slots=cluster.slots if cluster and limits else None,
                         where=f"Dask {cluster.address}" if cluster else None)
    seen = Counter(w for x in r.records for w in x["warnings"])
    warn([f"{w} ({k} of {len(r.records)} tasks)" for w, k in seen.items()], quiet or as_json)
    lines = [sw.record_line(x, best) for x in r.records]
    c = r.counts
    lines.append(f"{len(r.records)} tasks: {c['passed']} passed, {c['failed']} failed, "
                 f"{c['error']} errors, {c['skipped']} skipped in {r.seconds:.1f} s "
                 f"({r.where}) -> {r.out / sw.SUMMARY_JSON}")
    lines += [f"plot: {p}" for p in r.plots]
    if best is not None:
        b = r.best
        lines.append("best: no task ran" if b is None else
                     f"best {best}: {b['value']:.4f} at {b['task']} -> {b['out']}")
    emit(r.to_dict(), as_json, "\n".join(lines), quiet)
    if quiet and not as_json and not r.ok:  # quiet: only what went wrong, on stderr
        bad = [line for x, line in zip(r.records, lines) if x["status"] in ("failed", "error")]
        click.echo("\n".join(bad + [lines[len(r.records)]]), err=True)
    if not r.ok:
        click.get_current_context().exit(1)
