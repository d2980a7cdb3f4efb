"""Figures of a controller: certified bounds (at any step), the optimistic bound and the gap,
the labelled partition, sample trajectories, and the simulation's empirical rates against the
certified bounds.

matplotlib is an optional extra (``pip install 'mtimdp-cli[plot]'``); it is imported only when a
figure is drawn, with the non-interactive Agg backend. The format follows the file's extension
(``.png``, ``.svg``, ``.pdf``). Two-dimensional grids are drawn as they are; for n > 2 the figures
show two axes (x1 and x2 unless :attr:`View.axes` chooses others) and a slice through the others
(by default through their middle cells; ``fixed`` chooses it), and say so in the title; n = 1 is
drawn as a single row of cells. Goal and unsafe cells are outlined on every map (green and red),
the regions of a temporal task are drawn as dashed boxes with their names, and every legend sits
outside the axes, so it never covers the goal.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .controller import Controller
from .errors import MtimdpError
from .simulation import GOAL, OUTCOMES, NoiseDraw, rollout

#: PNG metadata without the matplotlib version/timestamp, so reruns give comparable files.
PNG_METADATA = {"Software": None}


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError:
        raise MtimdpError("matplotlib is not installed: `make plot` in a clone of the repository "
                          "(into its editable .venv), or pip install 'mtimdp-cli[plot]'") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def check_axes(axes: tuple[int, int] | None, n: int) -> tuple[int, int]:
    """The two plotted axes, 0-based (default the first two, ``(0, 0)`` for n = 1).

    Raises
    ------
    MtimdpError
        Not two distinct axes in ``0 .. n-1`` (the message counts from 1, as ``--axes``).
    """
    if n == 1 and axes is None:
        return 0, 0
    if axes is None:
        return 0, 1
    a = tuple(int(i) for i in axes)
    if len(a) != 2 or a[0] == a[1] or min(a) < 0 or max(a) >= n:
        raise MtimdpError(f"--axes: expected two distinct axes in 1..{n}, got "
                          f"{','.join(str(i + 1) for i in a)}")
    return a[0], a[1]


def parse_axes(text: str, n: int) -> tuple[int, int]:
    """``--axes "1,3"`` (1-based) -> ``(0, 2)``; a one-line :class:`MtimdpError` otherwise."""
    parts = text.split(",")
    try:
        a = tuple(int(p) - 1 for p in parts)
    except ValueError:
        a = ()
    if len(a) != 2 or a[0] == a[1] or min(a) < 0 or max(a) >= n:
        raise MtimdpError(f"--axes {text!r}: expected two distinct axes in 1..{n} (the state "
                          "dimension), e.g. 1,3")
    return a[0], a[1]


def plane(controller: Controller, fixed: np.ndarray | None = None,
          names: tuple[str, ...] | None = None,
          axes: tuple[int, int] | None = None) -> tuple[np.ndarray, str]:
    """The cells of the plotted plane and a title suffix.

    Parameters
    ----------
    controller : Controller
    fixed : (n - 2,) float, optional
        State values of the axes not shown (in increasing order): the slice through the cells
        containing them (default: the middle cell of each).
    names : axis names for the note (default x1, x2, ...).
    axes : (a0, a1) int, optional
        The shown axes, 0-based (default ``(0, 1)``); see :func:`check_axes`.

    Returns
    -------
    cells : (c0, c1) int64, flat cell index of each (axis-a0, axis-a1) position of the plane.
    note : str, "" for n <= 2, else which slice is shown.
    """
    shape = controller.cells
    n = len(shape)
    if n == 1:
        return np.arange(shape[0])[:, None], ""
    names = names or tuple(f"x{a + 1}" for a in range(n))
    a0, a1 = check_axes(axes, n)
    rest = [a for a in range(n) if a not in (a0, a1)]
    g = controller.grid
    if fixed is None or n == 2:
        mid = [shape[a] // 2 for a in rest]
    else:
        fixed = np.asarray(fixed, np.float64)
        if fixed.shape != (n - 2,) or np.any(fixed < g.lower[rest]) or \
                np.any(fixed > g.upper[rest]):
            raise MtimdpError(f"--slice: expected {n - 2} values inside the domain for "
                              f"{', '.join(names[a] for a in rest)}, got {fixed.tolist()}")
        idx = np.floor((fixed - g.lower[rest]) / g.width[rest]).astype(np.int64)
        mid = np.minimum(idx, np.array([shape[a] for a in rest]) - 1).tolist()
    i0, i1 = np.meshgrid(np.arange(shape[a0]), np.arange(shape[a1]), indexing="ij")
    multi = np.zeros(i0.shape + (n,), np.int64)
    multi[..., a0], multi[..., a1] = i0, i1
    for a, m in zip(rest, mid, strict=True):
        multi[..., a] = m
    cells = g.flat_index(multi.reshape(-1, n)).reshape(i0.shape)
    if n == 2:
        return cells, ""
    centre = g.lower[rest] + (np.array(mid) + 0.5) * g.width[rest]
    where = ", ".join(f"{names[a]} = {v:.4g}" for a, v in zip(rest, centre, strict=True))
    which = "the middle cells" if fixed is None else "the cells"
    return cells, f" (slice through {which}: {where})"


def _extent(controller: Controller, axes: tuple[int, int] = (0, 1)) -> list[float]:
    lo, hi = controller.grid.lower, controller.grid.upper
    if controller.ndim == 1:
        return [lo[0], hi[0], 0.0, 1.0]
    a0, a1 = axes
    return [lo[a0], hi[a0], lo[a1], hi[a1]]


@dataclass(frozen=True)
class View:
    """How a figure shows the state space: axis names (units included), the two shown axes
    and the slice through the others."""

    names: tuple[str, ...] | None = None
    fixed: np.ndarray | None = None  # (n - 2,) values of the axes not shown, in order
    axes: tuple[int, int] | None = None  # the shown axes, 0-based (default the first two)

    def axis(self, a: int) -> str:
        return self.names[a] if self.names else f"x{a + 1}"

    def shown(self, n: int) -> tuple[int, int]:
        return check_axes(self.axes, n)


def _axes_labels(ax: Any, controller: Controller, view: View = View()) -> None:
    a0, a1 = view.shown(controller.ndim)
    ax.set_xlabel(view.axis(a0))
    ax.set_ylabel(view.axis(a1) if controller.ndim > 1 else "")
    ax.set_aspect("auto")


#: Colours of a temporal task's regions (dashed boxes drawn over a black stroke, so they stand
#: out on both ends of the colour maps and on the partition's white and grey).
REGION_COLOURS = ("#ff2bd6", "#00e5ff", "#ff9100", "#b2ff59", "#ffffff", "#ffd600")


def _regions(ax: Any, controller: Controller, cells: np.ndarray,
             view: View = View()) -> list[Any]:
    """Draw the regions of a temporal task (``automaton["regions"]``) as dashed boxes with
    their names: for n > 2 the boxes that meet the slice's cells. Returns legend handles."""
    aut = controller.automaton
    if not aut or not aut.get("regions"):
        return []
    from matplotlib import patheffects
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    g, n = controller.grid, controller.ndim
    a0, a1 = view.shown(n)
    rest = [a for a in range(n) if a not in (a0, a1)]
    where = g.multi_index(cells.ravel()[:1])[0]  # the slice's cell on the other axes
    s_lo = g.lower + where * g.width
    s_hi = s_lo + g.width
    y_lo, y_hi = (g.lower[a1], g.upper[a1]) if n > 1 else (0.0, 1.0)
    stroke = [patheffects.Stroke(linewidth=3.4, foreground="black"), patheffects.Normal()]
    handles = []
    for i, (name, boxes) in enumerate(aut["regions"].items()):
        colour = REGION_COLOURS[i % len(REGION_COLOURS)]
        drawn = False
        for lo, hi in boxes:
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            if any(lo[a] >= s_hi[a] or hi[a] <= s_lo[a] for a in rest):
                continue  # misses the slice
            x0, x1 = max(lo[a0], g.lower[a0]), min(hi[a0], g.upper[a0])
            y0, y1 = (max(lo[a1], y_lo), min(hi[a1], y_hi)) if n > 1 else (y_lo, y_hi)
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor=colour,
                                   linewidth=1.8, linestyle=(0, (4, 2)), path_effects=stroke,
                                   zorder=4))
            ax.annotate(name, (x0, y1), xytext=(4, -4), textcoords="offset points",
                        ha="left", va="top", fontsize=9, fontweight="bold", color="black",
                        zorder=5, annotation_clip=True,
                        bbox={"boxstyle": "round,pad=0.2", "facecolor": "white",
                              "edgecolor": colour, "linewidth": 1.5, "alpha": 0.9})
            drawn = True
        if drawn:
            handles.append(Line2D([], [], color=colour, linewidth=1.8, linestyle=(0, (4, 2)),
                                  path_effects=stroke, label=f"region {name}"))
    return handles


def _outline(ax: Any, controller: Controller, cells: np.ndarray,
             axes: tuple[int, int] = (0, 1)) -> list[Any]:
    """Outline the goal (green) and unsafe (red) cells of the plane; legend handles."""
    from matplotlib.lines import Line2D

    handles = []
    if controller.ndim < 2:
        return handles
    lo, w = controller.grid.lower[list(axes)], controller.grid.width[list(axes)]
    c0, c1 = cells.shape
    # The contour of a 0/1 mask (padded by one cell of zeros) runs halfway between samples;
    # sampling each cell r x r times puts it within w / (2r) of the cell borders, with corners
    # cut by that much only.
    r = int(max(2, min(8, 1600 // max(c0, c1))))
    xs = lo[0] + (np.arange(-r, (c0 + 1) * r) + 0.5) * w[0] / r
    ys = lo[1] + (np.arange(-r, (c1 + 1) * r) + 0.5) * w[1] / r
    limits = ax.get_xlim(), ax.get_ylim()
    for mask, colour, name in ((controller.goal, "#00c853", "goal cells (outline)"),
                               (controller.unsafe, "#d50000", "unsafe cells (outline)")):
        m = mask[cells]
        if m.any():
            fine = np.pad(np.kron(m.astype(float), np.ones((r, r))), r)
            ax.contour(xs, ys, fine.T, levels=[0.5], colors=[colour], linewidths=1.6)
            handles.append(Line2D([], [], color=colour, linewidth=1.6, label=name))
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    return handles


def _legend_below(ax: Any, handles: list[Any]) -> None:
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12),
                  ncol=min(3, len(handles)), fontsize=7, frameon=False)


def _heatmap_axes(plt: Any, controller: Controller, title: str, values: np.ndarray | None = None,
                  label: str = "certified lower bound", view: View = View(),
                  cmap: str = "viridis") -> tuple[Any, Any, list[Any]]:
    cells, note = plane(controller, view.fixed, view.names, view.axes)
    axes = view.shown(controller.ndim)
    vals = (controller.lower_bound if values is None else values)[cells]
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    # imshow's first array axis is vertical: transpose so x1 runs horizontally.
    im = ax.imshow(vals.T, origin="lower", extent=_extent(controller, axes), vmin=0.0, vmax=1.0,
                   cmap=cmap, interpolation="nearest")
    fig.colorbar(im, ax=ax, label=label)
    ax.set_title(title + note, fontsize=9)
    _axes_labels(ax, controller, view)
    return fig, ax, (_outline(ax, controller, cells, axes)
                     + _regions(ax, controller, cells, view))


FORMATS = ("png", "svg", "pdf")


def _save(plt: Any, fig: Any, path: Path) -> Path:
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    if fmt not in FORMATS:
        plt.close(fig)
        raise MtimdpError(f"{path}: figure format must be one of {', '.join(FORMATS)} (by the "
                          "file's extension)")
    path.parent.mkdir(parents=True, exist_ok=True)
    # No tool versions or dates in the files: reruns give comparable figures.
    meta = {"png": PNG_METADATA, "svg": {"Date": None},
            "pdf": {"Creator": None, "Producer": None, "CreationDate": None}}[fmt]
    fig.savefig(path, format=fmt, dpi=110, metadata=meta, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_heatmap(controller: Controller, path: str | Path, *, values: np.ndarray | None = None,
                 k: int = 0, view: View = View()) -> Path:
    """Certified lower bound per cell at step ``k`` (default 0), goal and unsafe outlined.

    Parameters
    ----------
    controller : Controller
    path : output file (.png, .svg or .pdf).
    values : (N,) float, optional
        The bounds at step ``k`` (``controller.lower_bound`` is step 0).
    k : int, the step shown (for the title).
    view : axis names and slice.

    Returns
    -------
    Path of the written file.
    """
    plt = _pyplot()
    c = controller
    fig, ax, handles = _heatmap_axes(
        plt, c, f"{c.name}: certified lower bound at step k = {k} ({c.method.upper()}, "
        f"{c.model}, K = {c.horizon}, alpha_union = {c.alpha_union:.2g})", values, view=view)
    _legend_below(ax, handles)
    return _save(plt, fig, path)


def plot_gap(controller: Controller, path: str | Path, *, view: View = View()) -> Path:
    """Two maps: the optimistic (upper) bound and the gap upper - lower, per cell at step 0.

    A large gap marks cells where the abstraction is coarse (more samples or cells help).
    """
    plt = _pyplot()
    c = controller
    cells, note = plane(c, view.fixed, view.names, view.axes)
    shown = view.shown(c.ndim)
    # constrained layout: the left colorbar's label keeps clear of the right panel
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.2), layout="constrained")
    handles: list[Any] = []
    for ax, vals, label, cmap in (
            (axes[0], c.upper_bound, "optimistic upper bound", "viridis"),
            (axes[1], c.upper_bound - c.lower_bound, "gap: upper - lower", "magma")):
        im = ax.imshow(vals[cells].T, origin="lower", extent=_extent(c, shown), vmin=0.0,
                       vmax=1.0, cmap=cmap, interpolation="nearest")
        fig.colorbar(im, ax=ax, label=label)
        _axes_labels(ax, c, view)
        handles = _outline(ax, c, cells, shown) + _regions(ax, c, cells, view)
    axes[0].set_title(f"{c.name}: optimistic bound (K = {c.horizon})" + note, fontsize=9)
    gap = float(np.max(c.upper_bound - c.lower_bound, initial=0.0))
    axes[1].set_title(f"gap to the certified bound (max {gap:.3g})", fontsize=9)
    _legend_below(axes[0], handles)
    return _save(plt, fig, path)


def plot_empirical(simulation: dict, path: str | Path) -> Path:
    """Empirical success rate (with its confidence interval) against the certified bound of
    every simulated start (``simulation.json``): a sound bound keeps every point on or above
    the diagonal up to its interval; violations are drawn red."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    per = simulation.get("per_start") or []
    bound = np.array([s["bound"] for s in per], float)
    rate = np.array([s["rate"] for s in per], float)
    ci = np.array([s["ci"] for s in per], float).reshape(-1, 2)
    bad = np.array([s["violation"] for s in per], bool)
    fig, ax = plt.subplots(figsize=(5.6, 5.6))
    ax.plot([0, 1], [0, 1], "--", color="#555555", linewidth=1)
    for sel, colour in ((~bad, "#1f77b4"), (bad, "#d50000")):
        if sel.any():
            err = [rate[sel] - ci[sel, 0], ci[sel, 1] - rate[sel]]
            ax.errorbar(bound[sel], rate[sel], yerr=err, fmt="o", color=colour, markersize=3,
                        elinewidth=0.6, capsize=0)
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("certified lower bound of the start's cell")
    ax.set_ylabel(f"empirical success rate ({simulation.get('runs', '?')} runs)")
    ax.set_title(f"{len(per)} starts: empirical vs certified ({int(bad.sum())} violations, "
                 f"delta = {simulation.get('delta', float('nan')):g})", fontsize=9)
    handles = [Line2D([], [], color="#555555", linestyle="--", label="rate = bound"),
               Line2D([], [], color="#1f77b4", marker="o", linestyle="none", markersize=4,
                      label="start: rate with its Clopper-Pearson interval"),
               Line2D([], [], color="#d50000", marker="o", linestyle="none", markersize=4,
                      label="violation: whole interval below the bound")]
    _legend_below(ax, handles)
    return _save(plt, fig, path)


def plot_layer_heatmaps(controller: Controller, folder: str | Path, fmt: str = "png",
                        view: View = View()) -> list[Path]:
    """Temporal tasks: one heatmap per automaton state q (``heatmap_q<i>.FMT``), the certified
    value of each cell when the automaton is in q after reading the cell's label.

    Returns
    -------
    list of Path (empty without an automaton).
    """
    if controller.automaton is None or controller.layer_bound is None:
        return []
    plt = _pyplot()
    c, aut = controller, controller.automaton
    out = []
    for i, name in enumerate(aut["states"]):
        tag = " (accepting)" if aut["accepting"][i] else ""
        fig, ax, handles = _heatmap_axes(
            plt, c, f"{c.name}: certified value in automaton state {name}{tag} ({c.task}, "
            f"{c.model})", c.layer_bound[i], view=view)
        _legend_below(ax, handles)
        out.append(_save(plt, fig, Path(folder) / f"heatmap_q{i}.{fmt}"))
    return out


def plot_partition(controller: Controller, path: str | Path, *, view: View = View()) -> Path:
    """The partition: goal, unsafe, cells with an action at k = 0, cells without one.

    Returns
    -------
    Path of the written file.
    """
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cells, note = plane(controller, view.fixed, view.names, view.axes)
    a0, a1 = view.shown(controller.ndim)
    # 0 no action, 1 action at k = 0, 2 goal, 3 unsafe
    kind = np.isin(np.arange(controller.n_cells), controller.enabled_cells(0)).astype(np.int64)
    kind = np.where(controller.goal, 2, np.where(controller.unsafe, 3, kind))[cells]
    colours = ["#bdbdbd", "#ffffff", "#4daf4a", "#e41a1c"]
    names = ["no action (k = 0)", "action (k = 0)", "goal", "unsafe"]
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    extent = _extent(controller, (a0, a1))
    ax.imshow(kind.T, origin="lower", extent=extent, vmin=-0.5, vmax=3.5,
              cmap=ListedColormap(colours), interpolation="nearest")
    lo, hi, w = controller.grid.lower, controller.grid.upper, controller.grid.width
    # Grid lines only while cells stay visible (a 200 x 200 grid would be solid black).
    if controller.cells[a0] <= 60:
        ax.vlines(lo[a0] + np.arange(controller.cells[a0] + 1) * w[a0],
                  *extent[2:], colors="#888888", linewidths=0.3)
    if controller.ndim > 1 and controller.cells[a1] <= 60:
        ax.hlines(lo[a1] + np.arange(controller.cells[a1] + 1) * w[a1], lo[a0], hi[a0],
                  colors="#888888", linewidths=0.3)
    counts = [int(np.sum(kind == i)) for i in range(4)]
    # goal and unsafe only when the task has such cells (a temporal or safety task may not)
    has = [True, True, bool(controller.goal.any()), bool(controller.unsafe.any())]
    ax.legend(handles=[Patch(facecolor=c, edgecolor="#888888", label=f"{nm} ({k})")
                       for c, nm, k, h in zip(colours, names, counts, has, strict=True) if h]
              + _regions(ax, controller, cells, view),
              loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(f"{controller.name}: partition {' x '.join(map(str, controller.cells))}" + note,
                 fontsize=9)
    _axes_labels(ax, controller, view)
    return _save(plt, fig, path)


def plot_trajectories(controller: Controller, noise_draw: NoiseDraw, starts: np.ndarray,
                      path: str | Path, seed: int, runs: int = 3, view: View = View(),
                      system=None) -> Path:
    """Closed-loop sample trajectories on top of the bound heatmap (2-D only).

    Parameters
    ----------
    controller : Controller
    noise_draw : callable ``(rng, count) -> (count, n)``
    starts : (P, n) initial states
    path : output PNG
    seed : seed of the noise
    runs : trajectories per start
    system : the true per-step system (:func:`simulation.true_system`; default the nominal)

    Returns
    -------
    Path of the written file.

    Raises
    ------
    MtimdpError
        The state is not two-dimensional.
    """
    if controller.ndim != 2:
        raise MtimdpError(f"trajectory plots need a 2-D state, this controller has "
                          f"{controller.ndim} dimensions")
    plt = _pyplot()
    from matplotlib import patheffects

    a0, a1 = view.shown(2)
    starts = np.asarray(starts, np.float64)
    x0 = np.repeat(starts, runs, axis=0)
    outcome, path_xy = rollout(controller, noise_draw, x0, np.random.default_rng(seed),
                               record=True, system=system)
    fig, ax, handles = _heatmap_axes(plt, controller,
                                     f"{controller.name}: {len(x0)} closed-loop trajectories "
                                     f"(seed {seed}) over the certified lower bound",
                                     view=view)
    # One artist per outcome group: NaN rows separate the trajectories inside a single line.
    # Every path has a black stroke under its colour, markers a contrasting edge: they stay
    # visible on both ends of the colour map (dark purple and yellow).
    stroke = [patheffects.Stroke(linewidth=2.6, foreground="black"), patheffects.Normal()]
    R, T, _ = path_xy.shape
    last = np.sum(~np.isnan(path_xy[:, :, 0]), axis=1) - 1  # NaN only after the end
    ends = path_xy[np.arange(R), last]
    for reached, colour, marker in ((True, "white", "o"), (False, "#ff7f00", "X")):
        sel = (outcome == GOAL) == reached
        if not sel.any():
            continue
        lines = np.concatenate([path_xy[sel], np.full((int(sel.sum()), 1, 2), np.nan)], axis=1)
        ax.plot(lines[:, :, a0].ravel(), lines[:, :, a1].ravel(), "-", color=colour,
                linewidth=1.0, path_effects=stroke, zorder=6)
        ax.plot(ends[sel, a0], ends[sel, a1], marker, color=colour, markersize=6,
                markeredgecolor="black", markeredgewidth=0.8, linestyle="none", zorder=7)
    ax.plot(starts[:, a0], starts[:, a1], "s", color="black", markeredgecolor="white",
            markeredgewidth=0.8, markersize=5, label="start", zorder=7)
    ax.set_xlim(controller.grid.lower[a0], controller.grid.upper[a0])
    ax.set_ylim(controller.grid.lower[a1], controller.grid.upper[a1])
    reached = int(np.sum(outcome == GOAL))
    fails = ", ".join(f"{OUTCOMES[o]} {int(np.sum(outcome == o))}" for o in range(1, 5)
                      if np.any(outcome == o))
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="black", marker="s", markeredgecolor="white",
                      linestyle="none", markersize=5,
                      label=f"start ({len(starts)}, {runs} runs each)"),
               Line2D([], [], color="white", marker="o", markeredgecolor="black",
                      linewidth=1.0, markersize=6, path_effects=stroke,
                      label=f"reached the goal ({reached}): path, end"),
               Line2D([], [], color="#ff7f00", marker="X", markeredgecolor="black",
                      linewidth=1.0, markersize=6, path_effects=stroke,
                      label=f"failed ({fails or 0}): path, end")] + handles
    _legend_below(ax, handles)
    return _save(plt, fig, path)


def trajectory_starts(controller: Controller, count: int = 6) -> np.ndarray:
    """A few spread-out default starts: centres of cells with an action at k = 0 and a positive
    bound, picked at evenly spaced ranks of the bound (lowest to highest).

    Returns
    -------
    (P, n) float64, P <= count (0 when no cell qualifies).
    """
    cells = controller.enabled_cells(0) if controller.horizon or controller.stationary else \
        np.zeros(0, np.int64)
    cells = cells[controller.lower_bound[cells] > 0]
    if not len(cells):
        return np.zeros((0, controller.ndim))
    order = cells[np.argsort(controller.lower_bound[cells], kind="stable")]
    pick = np.unique(np.linspace(0, len(order) - 1, min(count, len(order))).round().astype(int))
    return controller.grid.centres(order[pick])
