"""Parameter sweeps: a grid of config overrides, one run folder per grid point, one table.

``--set partition.cells=[18,20,22] --set noise.seed=0..9`` is the Cartesian product of its
axes (the first ``--set`` varies slowest). Every grid point is validated before anything
runs; each becomes a :class:`SweepTask` carrying its whole effective config, so that a
worker needs neither the config file nor the caller's working directory. Tasks run in this
process, in worker processes (``jobs``) or on any ``concurrent.futures``-style executor (a
Dask cluster, :mod:`mtimdp_cli.cluster`); records come back in grid order whatever the order
the tasks finish in, and a task's figures do not depend on where it ran.

With a time or memory budget the grid runs coarse to fine (fewest cells first, then fewest
noise samples) and a task is not started when its predicted time or memory, extrapolated from
the finished ones, would pass the budget. :func:`best_index` picks the setting that maximizes
a metric; :func:`run_sweep` copies its run folder to ``OUT/best``.

The parts have modules of their own: the grid (:mod:`sweep_grid`), the budgets and the best
setting (:mod:`sweep_schedule`), shipping run folders (:mod:`shipping`), the reports and plots
(:mod:`sweep_report`), where tasks run (:mod:`executor`) and their records (:mod:`records`).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import pipeline
from .budget import Budget as MemoryBudget
from .config import apply_overrides, default_name, parse_config, read_config_file
from .errors import BackendError, ConfigError, Text
from .executor import CHECK_SECONDS, Inline, progress_bar, run_tasks
from .output import OutputError, atomic_dir, check_replaceable, check_reports, to_jsonable
from .records import STATUSES, Task, blank_record, error_record, one_line, run_record, unique_label
from .shipping import _pack, _unpack
from .sweep_grid import (
    MAX_POINTS,
    Axis,
    SweepError,
    _count,
    _numbers,
    _value_text,
    check_points,
    grid_points,
    parse_set,
    parse_sets,
    point_label,
)
from .sweep_report import (
    _RESULT_KEYS,
    CSV_COLUMNS,
    METRICS,
    SUMMARY_CSV,
    SUMMARY_JSON,
    plot_sweep,
    record_line,
    summary_csv,
    write_summary,
)
from .sweep_schedule import SweepLimits, _over_budget, best_index, parse_memory, predict

# The grid (sweep_grid), the budgets (sweep_schedule), shipping run folders (shipping) and the
# reports (sweep_report) have modules of their own; their names are re-exported here.
__all__ = [
    "BEST_DIR", "CHECK_SECONDS", "CSV_COLUMNS", "MAX_POINTS", "METRICS", "SUMMARY_CSV",
    "SUMMARY_JSON", "Axis", "SweepError", "SweepLimits", "SweepResult", "SweepTask", "best_index",
    "check_options", "check_points", "grid_points", "parse_memory", "parse_plot", "parse_set",
    "parse_sets", "plan_sweep", "plot_sweep", "point_label", "predict", "record_line",
    "run_sweep", "run_sweep_task", "skipped_record", "summary_csv", "write_summary",
    "_count", "_numbers", "_over_budget", "_pack", "_unpack", "_value_text",
]

BEST_DIR = "best"


# ---------------------------------------------------------------------------------------------
# Tasks


@dataclass(frozen=True)
class SweepTask:
    """One grid point, with everything a worker needs as plain picklable values.

    ``raw`` is the effective config (overrides applied, validated by the caller);
    ``source`` and ``base_dir`` are the config file and its folder (for messages and relative
    ``samples_file`` paths). ``folder`` is absolute (a worker with another working directory
    finds it on a shared file system); with ``ship`` the worker runs in a temporary folder of
    its own and returns the run folder in the record instead.
    """

    index: int
    label: str
    params: tuple[tuple[str, Any], ...]
    raw: dict
    source: str
    base_dir: str
    default_name: str
    name: str
    method: str
    out: str
    folder: str
    cells: int
    samples: int
    backend: str = "bundled"
    runs: int | None = None
    simulate: bool = True
    ship: bool = False
    force: bool = False
    memory_checks: bool = True  # False: the run's stage memory checks off (--max-memory none)

    @property
    def run(self) -> Task:
        """The task as a run of one config (what its records are made from)."""
        return Task(config=self.source, name=self.name, method=self.method, out=self.out,
                    path=self.source, folder=self.folder, backend=self.backend, runs=self.runs,
                    simulate=self.simulate,
                    budget=None if self.memory_checks else MemoryBudget(None))

    @property
    def size(self) -> tuple[int, int]:
        """Estimated size, for the coarse-to-fine order: cells, then noise samples."""
        return (self.cells, self.samples)


def plan_sweep(config: Path, axes: Sequence[Axis], out: Path, *, method: str | None = None,
               backend: str = "bundled", runs: int | None = None, simulate: bool = True,
               ship: bool = False, force: bool = False,
               memory_checks: bool = True) -> list[SweepTask]:
    """A validated :class:`SweepTask` per grid point, in grid order.

    Raises :class:`ConfigError` for the config or for the first grid point whose config does
    not validate (the message names the overrides), before anything runs.
    """
    config = Path(config)
    raw = read_config_file(config)
    points = grid_points(axes)
    used: set[str] = set()
    tasks = []
    for i, point in enumerate(points):
        eff = apply_overrides(raw, point)
        source = str(config)
        try:
            cfg = parse_config(eff, source=source, base_dir=config.parent,
                               default_name=default_name(config))
        except ConfigError as exc:
            if not point:
                raise
            where = " ".join(f"{k}={_value_text(v)}" for k, v in point)
            raise ConfigError(exc.key, exc.allowed, exc.received,
                              source=f"{source} with --set {where}") from None
        label = unique_label(point_label(point, axes), used)
        folder = Path(out) / label
        tasks.append(SweepTask(
            index=i, label=label, params=tuple(point), raw=eff, source=source,
            base_dir=str(config.parent.resolve()), default_name=default_name(config),
            name=cfg.name,
            method=method or cfg.method, out=str(folder), folder=str(folder.resolve()),
            cells=math.prod(cfg.cells), samples=cfg.noise.count, backend=backend, runs=runs,
            simulate=simulate, ship=ship, force=force, memory_checks=memory_checks))
    return tasks


def run_sweep_task(task: SweepTask) -> dict:
    """Run one grid point (in a worker or here) and return its record; never raises an
    Exception. With ``task.ship`` the record carries the run folder as a tar archive
    (``"archive"``, bytes), which :func:`run_sweep` unpacks at ``task.folder``."""
    t0 = time.perf_counter()
    bt = task.run
    scratch = Path(tempfile.mkdtemp(prefix="mtimdp-sweep-")) if task.ship else None
    folder = scratch / task.label if scratch is not None else Path(task.folder)
    extra: dict[str, Any] = {}
    try:
        cfg = parse_config(task.raw, source=task.source, base_dir=Path(task.base_dir),
                           default_name=task.default_name)
        result = pipeline.run_config(cfg, folder, method=task.method, backend=task.backend,
                                     runs=task.runs, simulate_starts=task.simulate,
                                     force=task.force,
                                     budget=bt.budget)
        extra = _task_figures(result, folder)
        if scratch is not None:
            extra["archive"] = _pack(folder)
        rec = run_record(bt, result, time.perf_counter() - t0)
    except Exception as exc:
        rec = error_record(bt, exc, time.perf_counter() - t0)
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    return _sweep_record(task, rec, extra)


def _task_figures(result: dict, folder: Path) -> dict:
    s = result["solve"]
    out = {"min_lower": s["min_lower"], "max_lower": s["max_lower"]}
    sim = folder / pipeline.SIMULATION_FILE
    if "simulation" in result and sim.is_file():
        per = json.loads(sim.read_text())["per_start"]
        if per:
            out["mean_rate"] = sum(p["rate"] for p in per) / len(per)
            out["mean_bound_simulated"] = sum(p["bound"] for p in per) / len(per)
    return out


def _sweep_record(task: SweepTask, rec: dict, extra: dict) -> dict:
    # Every record has every key, in one order, whatever happened to its task.
    out = {"task": task.label, "params": {k: v for k, v in task.params},
           "cells": task.cells, "samples": task.samples}
    out.update({k: rec[k] for k in ("config", "name", "method", "out", "status", "message",
                                    "error_type")})
    out.update({k: extra.get(k, rec.get(k)) for k in _RESULT_KEYS})
    out.update(expect=rec["expect"], warnings=rec["warnings"], traceback=rec["traceback"],
               seconds=rec["seconds"], peak_memory_mb=_peak_memory_mb())
    if "archive" in extra:
        out["archive"] = extra["archive"]
    return to_jsonable(out)


def skipped_record(task: SweepTask, why: str) -> dict:
    """The record of a task not started (budget)."""
    rec = blank_record(Task(config=task.source, name=task.name, method=task.method,
                                  out="", path=task.source, folder=""), 0.0)
    rec.update(status="skipped", message=why)
    out = _sweep_record(task, rec, {})
    out["peak_memory_mb"] = None
    return out


def _peak_memory_mb() -> float | None:
    """Peak resident memory of this process so far (an upper bound of the task's peak)."""
    try:
        import resource
    except ImportError:  # not on Windows
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # Linux reports KiB, macOS bytes.
    return round(peak / (2**20 if os.uname().sysname == "Darwin" else 2**10), 1)


# ---------------------------------------------------------------------------------------------
# Running


@dataclass(frozen=True)
class SweepResult:
    """The outcome of :func:`run_sweep`: records in grid order, the best one, where things
    went."""

    records: list[dict]
    axes: list[Axis]
    out: Path
    seconds: float
    where: str
    best: dict | None = None
    plots: list[Path] = field(default_factory=list)

    @property
    def counts(self) -> dict[str, int]:
        return {s: sum(r["status"] == s for r in self.records)
                for s in (*STATUSES, "skipped")}

    @property
    def ok(self) -> bool:
        """Every task that was started ran and met its ``expect`` block."""
        return all(r["status"] in ("passed", "skipped") for r in self.records)

    def to_dict(self) -> dict:
        return {"ok": self.ok, "tasks": len(self.records), **self.counts, "where": self.where,
                "seconds": round(self.seconds, 4), "out": str(self.out),
                "summary": str(self.out / SUMMARY_JSON), "best": self.best,
                "plots": [str(p) for p in self.plots], "runs": self.records}


def run_sweep(config: Path, axes: Sequence[Axis], out: Path, jobs: int = 1, *,
              method: str | None = None, backend: str = "bundled", runs: int | None = None,
              simulate: bool = True, executor: Any = None, slots: int | None = None,
              where: str | None = None, ship: bool = False, best: str | None = None,
              budget: SweepLimits = SweepLimits(), plots: Sequence[tuple[str, str]] = (),  # noqa: B008
              progress: bool = False, force: bool = False) -> SweepResult:
    """Run every grid point of ``axes`` over ``config``; write the summary, plots and best.

    Parameters
    ----------
    config : Path
        The base YAML config.
    axes : sequence of Axis
        From :func:`parse_sets`; none gives one task, the config itself.
    out : Path
        Receives ``OUT/<label>/`` run folders, ``summary.json``, ``summary.csv``, one PNG per
        plot and, with ``best``, ``OUT/best/`` (a copy of the best run folder).
    jobs : int
        Worker processes (one core each, as in :func:`mtimdp_cli.batch.run_batch`); 1 runs
        the tasks in this process.
    executor, slots, where
        Run the tasks on this ``concurrent.futures``-style executor instead (``jobs`` is
        ignored); ``slots`` tasks at once (default: all; with a budget: one), ``where`` names
        it in the report.
    ship : bool
        Workers run in a temporary folder of their own and return the run folder with the
        record (for a cluster without a shared file system); the caller writes it at
        ``OUT/<label>/``.
    best : str, optional
        A :data:`METRICS` name: the record maximizing it is reported and its folder copied to
        ``OUT/best``; the grid then runs coarse to fine.
    budget : SweepLimits
        Time and memory budgets (coarse to fine, see :func:`predict`).
    plots : sequence of (metric, key)
        One PNG each: the metric against a swept key.
    force : bool
        Replace folders in ``out`` that are not run folders of mtimdp (else such a task's
        record is an error, as in :func:`mtimdp_cli.batch.run_batch`).
    """
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, got {jobs}")
    check_options(axes, best, plots)
    t0 = time.perf_counter()
    out = Path(out)
    tasks = plan_sweep(config, axes, out, method=method, backend=backend, runs=runs,
                       simulate=simulate, ship=ship, force=force,
                       memory_checks=budget.memory_checks)
    _check_outputs(out, tasks, best, plots, force)
    order = sorted(tasks, key=lambda t: (*t.size, t.index)) if best or budget else list(tasks)
    done: dict[int, dict] = {}
    bar = progress_bar(len(tasks), progress)

    def admit(task: SweepTask) -> str:
        return _over_budget(task, [t for t in order if t.index in done], done, budget,
                            time.perf_counter() - t0)

    try:
        ran = run_tasks([(t.index, t) for t in order], run_sweep_task, done, _failed_record,
                        jobs=jobs, executor=executor, slots=slots or (1 if budget else None),
                        pool_slots=jobs, admit=admit, skipped=skipped_record, bar=bar)
    finally:
        bar.close()
    lost = ran.lost
    label = (where or "executor") if ran.workers == 0 else "this process" \
        if ran.workers == 1 else f"{ran.workers} worker processes"
    records = [done[t.index] for t in tasks]
    for task, rec in zip(tasks, records):
        archive = rec.pop("archive", None)
        if archive is not None:
            _unpack(archive, Path(task.folder), task.force)
    chosen = _copy_best(records, tasks, best, out, force) if best is not None else None
    written = write_summary(records, axes, out, best=chosen, budget=budget, config=config)
    pngs = [plot_sweep(records, m, k, out / f"{m}-vs-{k}.png") for m, k in plots]
    if lost is not None:  # the cluster went away: its reason, once the finished work is kept
        kept = sum(r["status"] in ("passed", "failed") for r in written)
        raise BackendError(f"{one_line(lost)}; {kept} of {len(written)} tasks finished, "
                           f"summary -> {out / SUMMARY_JSON}") from None
    return SweepResult(records=written, axes=list(axes), out=out, best=chosen, plots=pngs,
                       seconds=time.perf_counter() - t0, where=label)


def _check_outputs(out: Path, tasks: Sequence[SweepTask], best: str | None,
                   plots: Sequence[tuple[str, str]], force: bool) -> None:
    """Refuse before the work: OUT must be a folder, and no run folder, best folder or report
    may replace foreign data."""
    if out.exists() and not out.is_dir():
        raise OutputError(out, "exists and is not a folder")
    for t in tasks:
        check_replaceable(t.folder, force)
    if best is not None:
        check_replaceable(out / BEST_DIR, force)
    check_reports([out / SUMMARY_JSON, out / SUMMARY_CSV,
                   *(out / f"{m}-vs-{k}.png" for m, k in plots)], force)


def _copy_best(records: list[dict], tasks: Sequence[SweepTask], best: str, out: Path,
               force: bool) -> dict | None:
    """Copy the run folder of the record maximizing ``best`` to ``OUT/best``; what the summary
    says of it (None when no task ran)."""
    i = best_index(records, best)
    if i is None:
        return None
    with atomic_dir(out / BEST_DIR, force) as tmp:
        shutil.copytree(Path(tasks[i].folder), tmp, dirs_exist_ok=True)
    return {"metric": best, "value": records[i][best], "task": records[i]["task"],
            "params": records[i]["params"], "from": records[i]["out"], "out": str(out / BEST_DIR)}


def check_options(axes: Sequence[Axis], best: str | None,
                  plots: Sequence[tuple[str, str]]) -> None:
    """Raise :class:`SweepError` for an unknown metric or a plot against an unswept key, and
    when matplotlib is missing for a plot (before anything runs)."""
    check_points(axes)
    keys = [a.key for a in axes]
    for metric, key in plots:
        _check_metric("--plot", metric)
        if key not in keys:
            raise SweepError(f"{metric}:{key}", "METRIC:KEY with KEY one of the --set keys ("
                             + (", ".join(keys) or "none given") + ")", Text(f"key {key}"),
                             source="--plot")
    if best is not None:
        _check_metric("--best", best)
    if plots:
        from .plot import _pyplot

        _pyplot()


def parse_plot(text: str) -> tuple[str, str]:
    """``METRIC:KEY`` as a pair."""
    metric, sep, key = text.partition(":")
    if not sep or not metric or not key:
        raise SweepError(text, "METRIC:KEY, e.g. mean_lower:noise.count", Text("no ':'"),
                         source="--plot")
    return metric.strip(), key.strip()


def _check_metric(option: str, metric: str) -> None:
    if metric not in METRICS:
        raise SweepError(metric, "a metric (one of " + ", ".join(METRICS) + ")",
                         Text("unknown metric"), source=option)


_Inline = Inline  # the name tests and callers knew


def _failed_record(task: SweepTask, exc: BaseException) -> dict:
    """The record of a task whose worker died, or that the lost cluster did not finish."""
    return _sweep_record(task, error_record(task.run, exc, None), {})
