"""One run of one config as a task, and its record: what :mod:`batch` and :mod:`sweep` run and
report.

A :class:`Task` carries everything a worker needs as plain picklable values;
:func:`run_task` runs it (:func:`mtimdp_cli.pipeline.run_config`) and never raises an
Exception: a config that cannot be run is recorded with a one-line message
(:func:`error_record`), one that ran as "passed" or "failed" by its ``expect`` block
(:func:`run_record`). Every record has every key, in one order.
"""

from __future__ import annotations

import re
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import pipeline
from .budget import Budget
from .errors import MtimdpError
from .output import to_jsonable

STATUSES = ("passed", "failed", "error")


@dataclass(frozen=True)
class Task:
    """One config to run: everything a worker needs, as plain picklable values.

    ``config`` and ``out`` are recorded as the caller gave them; the worker opens ``path`` and
    writes ``folder``, both absolute so that a worker with another working directory (a cluster
    node on a shared file system) finds them.
    """

    config: str
    name: str
    method: str
    out: str
    path: str
    folder: str
    backend: str = "bundled"
    runs: int | None = None
    simulate: bool = True
    force: bool = False
    budget: Budget | None = None
    noise: str | None = None


def run_task(task: Task) -> dict:
    """Run one config (in a worker or here) and return its record; never raises an Exception.

    Errors are caught here, in the worker, because library exceptions do not all survive the
    trip back (``ConfigError`` cannot be unpickled: its constructor takes other arguments than
    its message).
    """
    t0 = time.perf_counter()
    try:
        result = pipeline.run_config(Path(task.path), Path(task.folder), method=task.method,
                                     backend=task.backend, runs=task.runs,
                                     simulate_starts=task.simulate, progress=False,
                                     force=task.force, budget=task.budget, noise=task.noise)
    except Exception as exc:
        return error_record(task, exc, time.perf_counter() - t0)
    return run_record(task, result, time.perf_counter() - t0)


def blank_record(task: Task, seconds: float) -> dict:
    # Every record has every key, in this order: summary.json rows line up, csv columns exist.
    return {"config": task.config, "name": task.name, "method": task.method or None,
            "out": task.out or None, "status": "error", "message": "", "error_type": None,
            "reach_fraction": None, "mean_lower": None, "alpha_union": None, "guarantee": None,
            "state_actions": None, "transitions": None, "violations": None, "expect": [],
            "warnings": [], "traceback": None, "seconds": round(seconds, 4)}


def run_record(task: Task, result: dict, seconds: float) -> dict:
    """The record of a config that ran: "passed" or "failed" (a missed ``expect`` check)."""
    rec = blank_record(task, seconds)
    b, s = result["build"], result["solve"]
    failed = [e for e in result["expect"] if e["ok"] is False]
    skipped = [e for e in result["expect"] if e["ok"] is None]  # a note, not a failure
    rec.update(status="failed" if failed else "passed",
               message="; ".join(check_text(e) for e in failed + skipped),
               reach_fraction=s["reach_fraction"], mean_lower=s["mean_lower"],
               alpha_union=b["alpha_union"], guarantee=b["guarantee"],
               state_actions=b["state_actions"],
               transitions=b["transitions"],
               violations=result["simulation"]["violations"] if "simulation" in result else None,
               expect=result["expect"],
               warnings=result["warnings"] + ([result["simulation_skipped"]]
                                              if "simulation_skipped" in result else []))
    return to_jsonable(rec)


def error_record(task: Task, exc: BaseException, seconds: float | None) -> dict:
    """The record of a config that raised: one-line message; a traceback if it is a bug.

    A :class:`MtimdpError` (bad config, infeasible model, missing tool) is the user's to fix
    and its message says what to do; anything else also names its type and keeps the traceback
    for the report.
    """
    rec = blank_record(task, seconds or 0.0)
    text = one_line(exc)
    known = isinstance(exc, MtimdpError)
    rec.update(message=text if known else f"{type(exc).__name__}: {text}",
               error_type=_type_name(exc),
               traceback=None if known else "".join(traceback.format_exception(exc)))
    return rec


def one_line(exc: BaseException) -> str:
    """The exception's message on one line (its lines joined by `` | ``), or its type; a
    library error names its remedies as the ``batch`` / ``sweep`` commands' reports do, by
    the command line's flags."""
    text = exc.cli_message() if isinstance(exc, MtimdpError) else str(exc)
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return " | ".join(lines) or type(exc).__name__


def check_text(e: dict) -> str:
    """``expect CHECK [at X]: want W, got G`` for one expect check (``..., skipped: WHY`` for
    one that was not made)."""
    at = f" at {e['at']}" if "at" in e else ""
    if e.get("skipped"):
        return f"expect {e['check']}{at}: want {_num(e['want'])}, skipped: {e['skipped']}"
    got = "nothing (not simulated)" if e["got"] is None else _num(e["got"])
    return f"expect {e['check']}{at}: want {_num(e['want'])}, got {got}"


def verdict(e: dict) -> str:
    """``ok``, ``FAILED`` or ``skipped`` (a check that needs a simulation, simulation off)."""
    return "skipped" if e["ok"] is None else "ok" if e["ok"] else "FAILED"


def _num(x: Any) -> str:
    return f"{x:.6g}" if isinstance(x, float) else str(x)


def _type_name(exc: BaseException) -> str:
    t = type(exc)
    return t.__qualname__ if t.__module__ == "builtins" else f"{t.__module__}.{t.__qualname__}"


def safe_name(name: str) -> str:
    """A config name as a folder name: no separators, no leading dot."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip(".") or "run"


def unique_label(label: str, used: set[str]) -> str:
    # Compared case-folded: on macOS and Windows "DI-mtp" and "di-mtp" are one folder.
    name, k = label, 2
    while name.casefold() in used:
        name, k = f"{label}-{k}", k + 1
    used.add(name.casefold())
    return name
