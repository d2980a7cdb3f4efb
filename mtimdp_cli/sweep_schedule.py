"""The budgets of a sweep: a wall-time and a peak-memory limit per task, a task not started when
its time or memory, extrapolated from the finished ones (:func:`predict`), would pass them; and
the choice of the best setting (:func:`best_index`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from .sweep_grid import SweepError


class SweepTask(Protocol):
    """What the budgets read of a task (:class:`mtimdp_cli.sweep.SweepTask`)."""

    index: int
    cells: int

_SIZE = re.compile(r"(\d+(?:\.\d*)?)\s*([kKmMgGtT]?)(?:i?[bB])?")


@dataclass(frozen=True)
class SweepLimits:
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
                 budget: SweepLimits, elapsed: float) -> str:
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
