"""What a sweep reports: the figures of a task it tabulates, plots and maximizes (:data:`METRICS`),
``summary.json`` and ``summary.csv``, the PNG of a metric against a swept key, and the text line
of a task.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .output import atomic_files, to_jsonable, write_reports_marked
from .sweep_grid import Axis, _value_text
from .sweep_schedule import SweepLimits

SUMMARY_JSON = "summary.json"


SUMMARY_CSV = "summary.csv"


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


#: summary.csv columns after ``task`` and one column per swept key.
CSV_COLUMNS = ("status", "message", *(k for k in _RESULT_KEYS), "cells", "samples", "seconds",
               "peak_memory_mb", "out")


def write_summary(records: list[dict], axes: Sequence[Axis], out: Path, *, best: dict | None,
                  budget: SweepLimits, config: Path) -> list[dict]:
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
