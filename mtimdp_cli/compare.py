"""STP versus MTP over several partitions, on the same noise samples (the paper's Table I).

With a ``paper:`` section in the config (:mod:`paper_mode`) every build is made twice: in the
paper's reading (methods ``stp-paper``, ``mtp-paper``; NOT covered) and in the c* reading
without it (``stp``, ``mtp``, ``mtp-rmdp``), and the table puts the paper's own values beside
them.
"""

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
from .paper_mode import TABLE_I, PaperMode
from .soundness import check_against_gaussian
from .spec.solve import config_problem, solve

#: Shown where a method enables no action at all (the paper's "--").
NONE = "--"


@dataclass(frozen=True)
class Entry:
    """One method at one partition size."""

    cells_per_axis: int
    dimension: int
    method: str  # "stp", "mtp" (interval hull), "mtp-rmdp" (exact model); "-paper": paper mode
    state_actions: int
    transitions: int  # as the paper mode counts them (default: the model's entries)
    seconds: float  # build + solve
    reach_percent: float  # share of partition cells with a positive certified lower bound
    mean_lower: float
    alpha_union: float
    alpha_paper: float
    alpha_reported: float | None = None  # the paper mode's alpha (None outside it)
    guarantee: str = "covered"
    #: With ``gaussian_check``: (choice, successor) entries whose lower bound exceeds the true
    #: Gaussian probability, and the largest excess (:mod:`soundness`; interval-hull rows only).
    lower_violations: int | None = None
    max_lower_excess: float | None = None


def compare(config: Config, methods: tuple[str, ...] = ("stp", "mtp"),
            partitions: tuple[int, ...] = (11, 15, 18, 20, 22), rmdp: bool = True,
            progress: bool = False, gaussian_check: bool = False) -> list[Entry]:
    """Build and solve every method at every partition size (cells per axis, all axes).

    The noise samples are drawn once and shared by every build, so the methods differ only in
    their target sets. For MTP both the paper's interval hull and, with ``rmdp``, the exact
    multiple-target model are solved (the second reuses the build). A config in paper mode is
    also built without it (the c* reading). ``gaussian_check`` compares every entry of every
    build with the true probabilities of its Gaussian noise (:func:`check_against_gaussian`).
    """
    samples = step_samples(config.noise, config.ndim, config.lump)
    readings = [(config, "")]
    if config.paper.active:
        readings = [(config, "-paper"), (config.replace(paper=PaperMode()), "")]
    out = []
    for cells in partitions:
        for base, suffix in readings:
            cfg = base.replace(cells=(cells,) * config.ndim)
            for method in methods:
                out += _entries(cfg, method, suffix, samples, rmdp, progress, gaussian_check)
    return out


def _entries(cfg: Config, method: str, suffix: str, samples: np.ndarray, rmdp: bool,
             progress: bool, gaussian_check: bool) -> list[Entry]:
    t0 = time.perf_counter()
    ab = build_abstraction(cfg, method, samples=samples, progress=progress)
    t_build = time.perf_counter() - t0
    checked = {}
    if gaussian_check:
        rep = check_against_gaussian(ab)
        checked = {"lower_violations": rep.lower_violations,
                   "max_lower_excess": rep.max_lower_excess}
    models = ["imdp"] + (["rmdp"] if rmdp and ab.imdp.has_subregions else [])
    out = []
    for model in models:
        t1 = time.perf_counter()
        sol = solve(config_problem(ab.imdp, ab.grid, cfg.spec, cfg.task_horizon, model=model))
        lower = sol.lower[: ab.grid.n_cells]
        out.append(Entry(
            cells_per_axis=cfg.cells[0], dimension=cfg.ndim,
            method=(method if model == "imdp" else f"{method}-rmdp") + suffix,
            state_actions=ab.actions.n_choices, transitions=ab.transitions_reported,
            seconds=round(t_build + time.perf_counter() - t1, 4),
            reach_percent=round(100 * float((lower > 0).mean()), 2),
            mean_lower=round(float(lower.mean()), 6), alpha_union=ab.alpha_union,
            alpha_paper=ab.alpha_paper,
            alpha_reported=ab.alpha_reported if cfg.paper.active else None,
            guarantee=ab.guarantee, **(checked if model == "imdp" else {})))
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
    return _with_check(entries, header, rows, [(m, m.upper()) for m in methods])


def _with_check(entries: list[Entry], header: list[str], rows: list[list[str]],
                methods: list[tuple[str, str]]) -> tuple[list[str], list[list[str]]]:
    """Append the Gaussian check's columns (when it ran) for the given (method, title)s."""
    methods = [(m, t) for m, t in methods
               if any(e.method == m and e.lower_violations is not None for e in entries)]
    if not methods:
        return header, rows
    by = {(e.cells_per_axis, e.method): e for e in entries}
    header = header + [f"{k} {t}" for m, t in methods for k in ("lo>true", "max excess")]
    keys = list(dict.fromkeys(e.cells_per_axis for e in entries))
    rows = [row + [_cell(by.get((cells, m)), k) for m, _ in methods
                   for k in ("lower_violations", "max_lower_excess")]
            for row, cells in zip(rows, keys)]
    return header, rows


def pivot_paper(entries: list[Entry]) -> tuple[list[str], list[list[str]]]:
    """Table I as the paper prints it: per partition the paper mode's transitions, reach and
    alpha beside the paper's values ("[paper]"), then the c* reading without the paper mode."""
    by = {(e.cells_per_axis, e.method): e for e in entries}
    methods = [m for m in ("stp", "mtp") if any(e.method == f"{m}-paper" for e in entries)]
    header = ["Partition"]
    for title in ("Trans", "Reach %"):
        for m in methods:
            header += [f"{title} {m.upper()}", f"{title} {m.upper()} [paper]"]
    if "mtp" in methods:
        header += ["alpha MTP", "alpha MTP [paper]"]
    sound = [m for m in ("stp", "mtp", "mtp-rmdp") if any(e.method == m for e in entries)]
    header += [f"Reach % {m.upper()} c*" for m in sound]
    if "mtp" in sound:
        header += ["Trans MTP c*", "alpha_paper MTP c*", "alpha_union MTP c*"]
    rows = []
    for cells, dim in dict.fromkeys((e.cells_per_axis, e.dimension) for e in entries):
        row = [f"{cells}^{dim}"]
        for key, col in (("transitions", 0), ("reach_percent", 1)):
            for m in methods:
                row += [_cell(by.get((cells, f"{m}-paper")), key), _paper(m, cells, dim, col)]
        if "mtp" in methods:
            row += [_cell(by.get((cells, "mtp-paper")), "alpha_reported"),
                    _paper("mtp", cells, dim, 2)]
        row += [_cell(by.get((cells, m)), "reach_percent") for m in sound]
        if "mtp" in sound:
            row += [_cell(by.get((cells, "mtp")), k)
                    for k in ("transitions", "alpha_paper", "alpha_union")]
        rows.append(row)
    checks = [(f"{m}-paper", m.upper()) for m in methods] + [(m, f"{m.upper()} c*")
                                                           for m in sound if "rmdp" not in m]
    return _with_check(entries, header, rows, checks)


def _cell(e: Entry | None, key: str) -> str:
    return NONE if e is None or e.state_actions == 0 else _fmt(getattr(e, key))


def _paper(method: str, cells: int, dim: int, col: int) -> str:
    """The paper's own Table I value ("--" where it has none)."""
    value = TABLE_I[method].get(cells) if dim == 2 else None
    return NONE if value is None or value[col] is None else _fmt(value[col])


def notes(entries: list[Entry]) -> list[str]:
    """What the columns are covered by: one line for the paper mode, one for the c* reading."""
    out = []
    for name, paper in (("paper mode", True), ("c* reading", False)):
        parts = [p for e in entries if e.method.endswith("-paper") == paper
                 for p in e.guarantee.split("; ")]
        if parts:
            out.append(f"{name}: " + "; ".join(dict.fromkeys(parts)))
    return out


def render(entries: list[Entry], fmt: str) -> str:
    """Format as ``table`` (aligned text), ``markdown``, ``csv`` or ``json``.

    With paper-mode entries the table is :func:`pivot_paper` and the text formats end with the
    guarantee notes of the paper mode ("NOT covered").
    """
    if fmt == "json":
        return json.dumps([_plain(e) for e in entries], indent=2)
    paper = any(e.method.endswith("-paper") for e in entries)
    header, rows = pivot_paper(entries) if paper else pivot(entries)
    tail = notes(entries) if paper else []
    if fmt == "csv":
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows([header] + rows)
        return buf.getvalue().rstrip("\n")
    if fmt == "markdown":
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        body = ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines + body + ([""] + tail if tail else []))
    widths = [max(len(x) for x in col) for col in zip(header, *rows)]
    table = ["  ".join(x.rjust(w) for x, w in zip(r, widths)) for r in [header] + rows]
    return "\n".join(table + tail)


def _plain(e: Entry) -> dict:
    """JSON of an entry; the paper-mode keys only where the paper mode is on."""
    d = asdict(e)
    if d["alpha_reported"] is None:
        del d["alpha_reported"], d["guarantee"]
    return {k: v for k, v in d.items() if v is not None}


def _fmt(x: float | int) -> str:
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return f"{x:.3g}" if abs(x) < 0.01 else f"{x:.4g}"
