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
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import re
import shutil
import tarfile
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from . import batch, pipeline
from .budget import Budget as MemoryBudget
from .config import (
    OVERRIDE_SOURCE,
    YamlLimitError,
    apply_overrides,
    default_name,
    load_yaml,
    override_field,
    parse_config,
    read_config_file,
)
from .errors import BackendError, ConfigError, Text
from .executor import CHECK_SECONDS, Inline, run_tasks  # noqa: F401 - CHECK_SECONDS: re-exported
from .output import (
    OutputError,
    atomic_dir,
    atomic_files,
    check_replaceable,
    check_reports,
    to_jsonable,
    write_reports_marked,
)

SUMMARY_JSON = "summary.json"
SUMMARY_CSV = "summary.csv"
BEST_DIR = "best"
#: Figures of a task a sweep can tabulate, plot and maximize (all: higher is better, except
#: the sizes and seconds, which are there to be plotted).
METRICS = {
    "mean_lower": "mean certified lower bound over the cells",
    "reach_fraction": "share of cells with a positive certified bound",
    "min_lower": "smallest certified bound",
    "max_lower": "largest certified bound",
    "mean_rate": "mean simulated success rate over the simulated starts",
    "mean_bound_simulated": "mean certified bound over the simulated starts",
    "alpha_union": "confidence level of the whole abstraction",
    "state_actions": "enabled state-action pairs",
    "transitions": "transitions of the iMDP",
    "violations": "simulated starts significantly below their bound",
    "seconds": "wall time of the task",
}
_RESULT_KEYS = ("reach_fraction", "mean_lower", "min_lower", "max_lower", "mean_rate",
                "mean_bound_simulated", "alpha_union", "state_actions", "transitions",
                "violations")
_RANGE = re.compile(r"(-?\d+)\.\.(-?\d+)(?::(\d+))?")
_SIZE = re.compile(r"(\d+(?:\.\d*)?)\s*([kKmMgGtT]?)(?:i?[bB])?")


class SweepError(ConfigError):
    """A bad sweep option (``--set``, ``--plot``, ``--best``): one line, exit status 2."""


# ---------------------------------------------------------------------------------------------
# The grid


@dataclass(frozen=True)
class Axis:
    """One ``--set KEY=VALUES``: a config key and the values it takes, in order."""

    key: str
    values: tuple

    @property
    def short(self) -> str:
        """The key's last part (``cells`` for ``partition.cells``)."""
        return self.key.rsplit(".", 1)[-1]


def parse_set(text: str) -> Axis:
    """Parse ``KEY=VALUES``.

    VALUES is a YAML list ``[a, b, ...]`` (each entry one value; ``[[20, 20], [40, 40]]`` for
    per-axis lists), an integer range ``A..B`` or ``A..B:STEP`` (both ends included), or one
    YAML value. Numbers may be written ``2e4``. A number for a per-axis key stands for that
    number on every axis. Raises :class:`SweepError` naming ``--set`` and the key.
    """
    key, sep, values = text.partition("=")
    key, values = key.strip(), values.strip()
    if not sep or not key:
        raise SweepError(text, "KEY=VALUES, e.g. noise.seed=0..9 or partition.cells=[18,20,22]",
                         Text("no '='"), source=OVERRIDE_SOURCE)
    _, _, f = override_field(key)
    if not values:
        raise SweepError(key, "one value, a list [a, b, ...] or a range A..B", Text("nothing"),
                         source=OVERRIDE_SOURCE)
    if ".." in values and not values.startswith(("[", "{", "'", '"')):
        m = _RANGE.fullmatch(values)
        lo, hi, step = (int(m[1]), int(m[2]), int(m[3] or 1)) if m else (0, -1, 0)
        if not m or lo > hi or step < 1:
            raise SweepError(key, "a range A..B or A..B:STEP of integers, A <= B, STEP >= 1",
                             values, source=OVERRIDE_SOURCE)
        count = (hi - lo) // step + 1
        if count > MAX_POINTS:  # refused before a value is made
            raise SweepError(key, f"a range of at most {MAX_POINTS} values", Text(
                f"{values} ({_count(count)} values)"), source=OVERRIDE_SOURCE)
        return Axis(key, tuple(range(lo, hi + 1, step)))
    try:
        parsed = load_yaml(values)
    except yaml.YAMLError:
        raise SweepError(key, "a YAML value or list [a, b, ...]", values,
                         source=OVERRIDE_SOURCE) from None
    except YamlLimitError as exc:
        raise SweepError(key, f"a YAML value or list [a, b, ...] ({exc.allowed})",
                         Text(exc.got), source=OVERRIDE_SOURCE) from None
    if f.kind not in ("str", "token", "choice"):
        parsed = _numbers(parsed)
    if isinstance(parsed, list):
        if not parsed:
            raise SweepError(key, "at least one value", values, source=OVERRIDE_SOURCE)
        return Axis(key, tuple(parsed))
    return Axis(key, (parsed,))


def parse_sets(texts: Sequence[str]) -> list[Axis]:
    """:func:`parse_set` for every ``--set``; a key may appear once, and the grid has at most
    :data:`MAX_POINTS` points."""
    axes = [parse_set(t) for t in texts]
    seen: set[str] = set()
    for a in axes:
        if a.key in seen:
            raise SweepError(a.key, "each key in one --set (list all its values there)",
                             Text("given twice"), source=OVERRIDE_SOURCE)
        seen.add(a.key)
    check_points(axes)
    return axes


#: Most grid points of a sweep (each is validated before anything runs, then built and solved).
MAX_POINTS = 1000


def check_points(axes: Sequence[Axis]) -> None:
    """Refuse, before any point is made, a grid of more than :data:`MAX_POINTS` points."""
    count = math.prod(len(a.values) for a in axes)
    if count > MAX_POINTS:
        raise SweepError("--set", f"a grid of at most {MAX_POINTS} points", Text(
            f"{_count(count)} points = " + " x ".join(str(len(a.values)) for a in axes)),
            source="sweep")


def _count(n: int) -> str:
    return str(n) if n < 10**9 else f"{n:.3g}"


def _numbers(x: Any) -> Any:
    # YAML 1.1 reads 2e4 (no dot) as a string; on a number-valued key it means the number.
    if isinstance(x, list):
        return [_numbers(v) for v in x]
    if isinstance(x, str):
        try:
            return float(x)
        except ValueError:
            return x
    return x


def grid_points(axes: Sequence[Axis]) -> list[tuple[tuple[str, Any], ...]]:
    """Every combination of the axes' values as ``((key, value), ...)``; first axis slowest."""
    return [tuple(zip((a.key for a in axes), combo))
            for combo in itertools.product(*(a.values for a in axes))]


def point_label(point: Sequence[tuple[str, Any]], axes: Sequence[Axis]) -> str:
    """The folder name of a grid point, from its overrides: ``cells=18_count=20000_seed=0``.

    A key is shortened to its last part unless two swept keys share it (``seed`` and
    ``noise.seed``).
    """
    if not point:
        return "base"
    shorts = [a.short for a in axes]
    names = {a.key: a.short if shorts.count(a.short) == 1 else a.key for a in axes}
    text = "_".join(f"{names[k]}={_value_text(v)}" for k, v in point)
    return re.sub(r"[^A-Za-z0-9._=,+-]+", "_", text).lstrip(".") or "run"


def _value_text(v: Any) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{int(v)}" if v.is_integer() and abs(v) < 1e15 else f"{v:g}"
    if isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
        return "x".join(_value_text(x) for x in v)
    if isinstance(v, list) and v and all(
            isinstance(row, list) and all(isinstance(x, (int, float)) for x in row) for row in v):
        return ",".join(_value_text(x) for row in v for x in row)  # a matrix, row by row
    if isinstance(v, (list, dict)):
        return json.dumps(v, separators=(",", ":"))
    return str(v)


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
    def run(self) -> batch.Task:
        """The task as a run of one config (what its records are made from)."""
        return batch.Task(config=self.source, name=self.name, method=self.method, out=self.out,
                          path=self.source, folder=self.folder, backend=self.backend,
                          runs=self.runs, simulate=self.simulate)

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
        label = batch._unique(point_label(point, axes), used)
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
                                     budget=None if task.memory_checks else MemoryBudget(None))
        extra = _task_figures(result, folder)
        if scratch is not None:
            extra["archive"] = _pack(folder)
        rec = batch.run_record(bt, result, time.perf_counter() - t0)
    except Exception as exc:
        rec = batch.error_record(bt, exc, time.perf_counter() - t0)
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
    rec = batch._blank(batch.Task(config=task.source, name=task.name, method=task.method,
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


def _pack(folder: Path) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for path in sorted(folder.iterdir()):
            tar.add(path, arcname=path.name)
    return buf.getvalue()


def _unpack(data: bytes, folder: Path, force: bool = False) -> None:
    with atomic_dir(folder, force) as tmp, \
            tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        if hasattr(tarfile, "data_filter"):
            tar.extractall(tmp, filter="data")
        else:  # pragma: no cover - Python without extraction filters
            tar.extractall(tmp)  # noqa: S202 - archives we made ourselves


# ---------------------------------------------------------------------------------------------
# Running


@dataclass(frozen=True)
class Budget:
    """Limits of a sweep: wall seconds, and peak memory per task in MiB (either optional);
    ``memory_checks=False`` also switches off the memory checks of each run's stages
    (``--max-memory none``, as for ``run``)."""

    seconds: float | None = None
    memory_mb: float | None = None
    memory_checks: bool = True

    def __post_init__(self) -> None:
        for name, value, what in (("--budget", self.seconds, "seconds"),
                                  ("--max-memory", self.memory_mb, "MiB")):
            if value is not None and not (isinstance(value, (int, float)) and
                                          math.isfinite(value) and value > 0):
                raise SweepError(name, f"a finite number of {what} > 0", value, source="sweep")

    def __bool__(self) -> bool:
        return self.seconds is not None or self.memory_mb is not None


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
                for s in (*batch.STATUSES, "skipped")}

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
              budget: Budget = Budget(), plots: Sequence[tuple[str, str]] = (),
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
    budget : Budget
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
    # Refuse before the work: OUT must be a folder, and no run folder may replace foreign data.
    if out.exists() and not out.is_dir():
        raise OutputError(out, "exists and is not a folder")
    for t in tasks:
        check_replaceable(t.folder, force)
    if best is not None:
        check_replaceable(out / BEST_DIR, force)
    check_reports([out / SUMMARY_JSON, out / SUMMARY_CSV,
                   *(out / f"{m}-vs-{k}.png" for m, k in plots)], force)
    order = sorted(tasks, key=lambda t: (*t.size, t.index)) if best or budget else list(tasks)
    done: dict[int, dict] = {}
    bar = batch._progress_bar(len(tasks), progress)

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
    chosen = None
    if best is not None:
        i = best_index(records, best)
        if i is not None:
            src = Path(tasks[i].folder)
            with atomic_dir(out / BEST_DIR, force) as tmp:
                shutil.copytree(src, tmp, dirs_exist_ok=True)
            chosen = {"metric": best, "value": records[i][best], "task": records[i]["task"],
                      "params": records[i]["params"], "from": records[i]["out"],
                      "out": str(out / BEST_DIR)}
    written = write_summary(records, axes, out, best=chosen, budget=budget, config=config)
    pngs = [plot_sweep(records, m, k, out / f"{m}-vs-{k}.png") for m, k in plots]
    if lost is not None:  # the cluster went away: its reason, once the finished work is kept
        kept = sum(r["status"] in ("passed", "failed") for r in written)
        raise BackendError(f"{batch.one_line(lost)}; {kept} of {len(written)} tasks finished, "
                           f"summary -> {out / SUMMARY_JSON}") from None
    return SweepResult(records=written, axes=list(axes), out=out, best=chosen, plots=pngs,
                       seconds=time.perf_counter() - t0, where=label)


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


def parse_memory(text: str) -> float | None:
    """``4G``, ``500M``, ``2.5GiB``, ``800`` (MiB) as MiB; ``none`` (or ``off``): None, no
    limit (as ``--max-memory none`` of the other commands)."""
    if text.strip().lower() in ("none", "off"):
        return None
    m = _SIZE.fullmatch(text.strip())
    if not m or float(m[1]) <= 0:
        raise SweepError("--max-memory", "a size such as 500M, 4G or 2.5GiB (plain: MiB), or "
                         "none",
                         text, source="sweep")
    scale = {"": 1, "k": 2**-10, "m": 1, "g": 2**10, "t": 2**20}[m[2].lower()]
    return float(m[1]) * scale


def _check_metric(option: str, metric: str) -> None:
    if metric not in METRICS:
        raise SweepError(metric, "a metric (one of " + ", ".join(METRICS) + ")",
                         Text("unknown metric"), source=option)


_Inline = Inline  # the name tests and callers knew


def _failed_record(task: SweepTask, exc: BaseException) -> dict:
    """The record of a task whose worker died, or that the lost cluster did not finish."""
    return _sweep_record(task, batch.error_record(task.run, exc, None), {})


def predict(task: SweepTask, finished: Sequence[SweepTask], records: dict[int, dict],
            key: str) -> float | None:
    """The predicted seconds or peak MiB (``key``) of ``task`` from finished tasks.

    Linear in the number of cells, through the two largest finished sizes (slope at least
    0), or proportional to it from one size; None before any task has finished.
    """
    pts: dict[int, float] = {}
    for t in finished:
        v = records[t.index].get(key)
        if v is not None and records[t.index]["status"] != "skipped":
            pts[t.cells] = max(pts.get(t.cells, 0.0), float(v))
    if not pts:
        return None
    sizes = sorted(pts)
    big = sizes[-1]
    if task.cells <= big:
        return pts[big] if task.cells == big else max(v for s, v in pts.items()
                                                        if s >= task.cells)
    if len(sizes) == 1:
        return pts[big] * task.cells / big
    small = sizes[-2]
    slope = max(0.0, (pts[big] - pts[small]) / (big - small))
    return pts[big] + slope * (task.cells - big)


def _over_budget(task: SweepTask, finished: list[SweepTask], records: dict[int, dict],
                 budget: Budget, elapsed: float) -> str:
    if budget.seconds is not None:
        if elapsed >= budget.seconds:
            return f"not started: the time budget of {budget.seconds:g} s was spent"
        t = predict(task, finished, records, "seconds")
        if t is not None and elapsed + t > budget.seconds:
            return (f"not started: predicted to take {t:.3g} s, {budget.seconds - elapsed:.3g} s "
                    "of the time budget left")
    if budget.memory_mb is not None:
        m = predict(task, finished, records, "peak_memory_mb")
        if m is not None and m > budget.memory_mb:
            return (f"not started: predicted peak memory {m:.0f} MiB, over the budget of "
                    f"{budget.memory_mb:.0f} MiB")
    return ""


def best_index(records: Sequence[dict], metric: str) -> int | None:
    """The record with the largest ``metric`` among the tasks that ran; ties go to the
    smaller setting (fewer cells, then fewer samples), then to grid order."""
    ran = [i for i, r in enumerate(records)
           if r["status"] in ("passed", "failed") and r.get(metric) is not None]
    if not ran:
        return None
    return min(ran, key=lambda i: (-records[i][metric], records[i]["cells"],
                                   records[i]["samples"], i))


# ---------------------------------------------------------------------------------------------
# Reports

#: summary.csv columns after ``task`` and one column per swept key.
CSV_COLUMNS = ("status", "message", *(k for k in _RESULT_KEYS), "cells", "samples", "seconds",
               "peak_memory_mb", "out")


def write_summary(records: list[dict], axes: Sequence[Axis], out: Path, *, best: dict | None,
                  budget: Budget, config: Path) -> list[dict]:
    """Write ``summary.json`` (grid, budget, best, records) and ``summary.csv`` atomically."""
    data = {"config": str(config), "axes": [{"key": a.key, "values": list(a.values)}
                                            for a in axes],
            "budget": {"seconds": budget.seconds, "memory_mb": budget.memory_mb},
            "best": best, "tasks": records}
    write_reports_marked(out, {SUMMARY_JSON: json.dumps(to_jsonable(data), indent=2) + "\n",
                               SUMMARY_CSV: summary_csv(records, axes)})
    return records


def summary_csv(records: Sequence[dict], axes: Sequence[Axis]) -> str:
    """One row per task: ``task``, the swept keys, then :data:`CSV_COLUMNS`."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["task", *(a.key for a in axes), *CSV_COLUMNS])
    for r in records:
        params = [_value_text(r["params"][a.key]) for a in axes]
        w.writerow([r["task"], *params, *("" if r.get(c) is None else r[c] for c in CSV_COLUMNS)])
    return buf.getvalue()


def plot_sweep(records: Sequence[dict], metric: str, key: str, path: Path) -> Path:
    """A PNG of ``metric`` against the swept ``key``.

    One line per combination of the other swept keys; keys named ``seed`` are averaged over
    instead (the line is the mean, the band the range, the dots the single runs).
    """
    from .plot import PNG_METADATA, _pyplot

    plt = _pyplot()
    ran = [r for r in records if r.get(metric) is not None]
    others = sorted({k for r in records for k in r["params"] if k != key})
    group_keys = [k for k in others if k.rsplit(".", 1)[-1] != "seed"]
    xs_all = [r["params"][key] for r in ran]
    numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs_all)
    cats = list(dict.fromkeys(_value_text(x) for x in xs_all))

    def xpos(v: Any) -> float:
        return float(v) if numeric else float(cats.index(_value_text(v)))

    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=100)
    groups: dict[tuple, list[dict]] = {}
    for r in ran:
        groups.setdefault(tuple(_value_text(r["params"][k]) for k in group_keys), []).append(r)
    for g, rows in groups.items():
        by_x: dict[float, list[float]] = {}
        for r in rows:
            by_x.setdefault(xpos(r["params"][key]), []).append(float(r[metric]))
        xs = sorted(by_x)
        means = [sum(by_x[x]) / len(by_x[x]) for x in xs]
        name = ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in zip(group_keys, g)) or metric
        (line,) = ax.plot(xs, means, marker="o", label=name)
        if any(len(v) > 1 for v in by_x.values()):
            ax.fill_between(xs, [min(by_x[x]) for x in xs], [max(by_x[x]) for x in xs],
                            color=line.get_color(), alpha=0.2)
            ax.scatter([x for x in xs for _ in by_x[x]], [v for x in xs for v in by_x[x]],
                       color=line.get_color(), s=8)
    if numeric and xs_all and min(xs_all) > 0 and max(xs_all) / min(xs_all) >= 100:
        ax.set_xscale("log")
    if not numeric:
        ax.set_xticks(range(len(cats)), cats)
    ax.set_xlabel(key)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric} against {key}", fontsize=10)
    ax.grid(True, alpha=0.3)
    if len(groups) > 1:
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_files(path.parent) as tmp:
        fig.savefig(tmp / path.name, metadata=PNG_METADATA)
    plt.close(fig)
    return path


def record_line(r: dict, metric: str | None = None) -> str:
    """One line of the sweep's text report."""
    def num(key: str) -> str:
        return "-" if r.get(key) is None else f"{r[key]:.4f}"

    shown = f"  {metric} {num(metric)}" if metric and metric not in ("mean_lower",) else ""
    return (f"{r['task']}  {r['status'].upper():<7}  mean_lower {num('mean_lower')}  reach "
            f"{num('reach_fraction')}{shown}  {r['seconds'] or 0:7.2f} s  {r['message']}").rstrip()

