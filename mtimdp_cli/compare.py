"""STP versus MTP over several partitions, on the same noise samples (the paper's Table I)."""

from __future__ import annotations

import csv
import io
import json
import time
from dataclasses import asdict, dataclass

import numpy as np

from .abstraction import build_abstraction
from .config import Config
from .noise import step_samples
from .solvers.bundled import solve

#: Shown where a method enables no action at all (the paper's "--").
NONE = "--"


@dataclass(frozen=True)
class Entry:
    """One method at one partition size."""

    cells_per_axis: int
    dimension: int
    method: str  # "stp", "mtp" (interval hull: the paper) or "mtp-rmdp" (exact model)
    state_actions: int
    transitions: int
    seconds: float  # build + solve
    reach_percent: float  # share of partition cells with a positive certified lower bound
    mean_lower: float
    alpha_union: float
    alpha_paper: float


def compare(config: Config, methods: tuple[str, ...] = ("stp", "mtp"),
            partitions: tuple[int, ...] = (11, 15, 18, 20, 22), rmdp: bool = True,
            progress: bool = False) -> list[Entry]:
    """Build and solve every method at every partition size (cells per axis, all axes).

    The noise samples are drawn once and shared by every build, so the methods differ only in
    their target sets. For MTP both the paper's interval hull and, with ``rmdp``, the exact
    multiple-target model are solved (the second reuses the build).
    """
    samples = step_samples(config.noise, config.ndim, config.lump)
    out = []
    for cells in partitions:
        cfg = config.replace(cells=(cells,) * config.ndim)
        for method in methods:
            t0 = time.perf_counter()
            ab = build_abstraction(cfg, method, samples=samples, progress=progress)
            t_build = time.perf_counter() - t0
            models = ["imdp"] + (["rmdp"] if rmdp and ab.imdp.has_subregions else [])
            for model in models:
                t1 = time.perf_counter()
                sol = solve(ab.imdp, cfg.lumped_horizon, model=model)
                lower = sol.lower[: ab.grid.n_cells]
                out.append(Entry(
                    cells_per_axis=cells, dimension=cfg.ndim,
                    method=method if model == "imdp" else f"{method}-rmdp",
                    state_actions=ab.actions.n_choices, transitions=ab.imdp.n_transitions,
                    seconds=round(t_build + time.perf_counter() - t1, 4),
                    reach_percent=round(100 * float((lower > 0).mean()), 2),
                    mean_lower=round(float(lower.mean()), 6), alpha_union=ab.alpha_union,
                    alpha_paper=ab.alpha_paper))
    return out


COLUMNS = [("transitions", "Transitions"), ("seconds", "Time [s]"), ("reach_percent", "Reach [%]"),
           ("mean_lower", "Mean lower bound")]


def pivot(entries: list[Entry]) -> tuple[list[str], list[list[str]]]:
    """One row per partition; per quantity one column per method; "--" without actions."""
    methods = list(dict.fromkeys(e.method for e in entries))
    by = {(e.cells_per_axis, e.method): e for e in entries}
    header = ["Partition"] + [f"{title} {m.upper()}" for key, title in COLUMNS
                              for m in methods if not (key == "transitions" and "rmdp" in m)]
    alpha_m = [m for m in methods if m.startswith("mtp") and "rmdp" not in m] or methods[-1:]
    header += [f"alpha_union {alpha_m[0].upper()}", f"alpha_paper {alpha_m[0].upper()}"]
    rows = []
    for cells, dim in dict.fromkeys((e.cells_per_axis, e.dimension) for e in entries):
        row = [f"{cells}^{dim}"]
        for key, _ in COLUMNS:
            for m in methods:
                if key == "transitions" and "rmdp" in m:
                    continue
                e = by.get((cells, m))
                row.append(NONE if e is None or e.state_actions == 0 else _fmt(getattr(e, key)))
        e = by.get((cells, alpha_m[0]))
        row += [_fmt(e.alpha_union), _fmt(e.alpha_paper)] if e and e.state_actions else \
            [NONE, NONE]
        rows.append(row)
    return header, rows


def render(entries: list[Entry], fmt: str) -> str:
    """Format as ``table`` (aligned text), ``markdown``, ``csv`` or ``json``."""
    if fmt == "json":
        return json.dumps([asdict(e) for e in entries], indent=2)
    header, rows = pivot(entries)
    if fmt == "csv":
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows([header] + rows)
        return buf.getvalue().rstrip("\n")
    if fmt == "markdown":
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])
    widths = [max(len(x) for x in col) for col in zip(header, *rows)]
    return "\n".join("  ".join(x.rjust(w) for x, w in zip(r, widths)) for r in [header] + rows)


def _fmt(x: float | int) -> str:
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return f"{x:.3g}" if abs(x) < 0.01 else f"{x:.4g}"

