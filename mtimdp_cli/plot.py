"""Figures of a controller: certified bounds (at any step), the optimistic bound and the gap,
the labelled partition, sample trajectories, and the simulation's empirical rates against the
certified bounds.

matplotlib is an optional extra (``pip install 'mtimdp-cli[plot]'``); it is imported only when a
figure is drawn, with the non-interactive Agg backend. The format follows the file's extension
(``.png``, ``.svg``, ``.pdf``). Two-dimensional grids are drawn as they are; for n > 2 the figures
show a slice (by default through the middle cell of every axis beyond the first two; ``fixed``
chooses it) and say so in the title; n = 1 is drawn as a single row of cells. Goal and unsafe
cells are outlined on every map (green and red), and every legend sits outside the axes, so it
never covers the goal.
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
        raise MtimdpError("matplotlib is not installed: pip install 'mtimdp-cli[plot]'") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plane(controller: Controller, fixed: np.ndarray | None = None,
          names: tuple[str, ...] | None = None) -> tuple[np.ndarray, str]:
    """The cells of the plotted plane and a title suffix.

    Parameters
    ----------
    controller : Controller
    fixed : (n - 2,) float, optional
        State values of the axes beyond the first two: the slice through the cells containing
        them (default: the middle cell of each).
    names : axis names for the note (default x1, x2, ...).

    Returns
    -------
    cells : (c0, c1) int64, flat cell index of each (axis-0, axis-1) position of the plane.
    note : str, "" for n <= 2, else which slice is shown.
    """
    shape = controller.cells
    n = len(shape)
    if n == 1:
        return np.arange(shape[0])[:, None], ""
    names = names or tuple(f"x{a + 1}" for a in range(n))
    if fixed is None or n == 2:
        mid = [s // 2 for s in shape[2:]]
    else:
        g = controller.grid
        fixed = np.asarray(fixed, np.float64)
        if fixed.shape != (n - 2,) or np.any(fixed < g.lower[2:]) or np.any(fixed > g.upper[2:]):
            raise MtimdpError(f"--slice: expected {n - 2} values inside the domain for "
                              f"{', '.join(names[2:])}, got {fixed.tolist()}")
        idx = np.floor((fixed - g.lower[2:]) / g.width[2:]).astype(np.int64)
        mid = np.minimum(idx, np.array(shape[2:]) - 1).tolist()
    i0, i1 = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    multi = np.stack([i0, i1] + [np.full_like(i0, m) for m in mid], axis=-1)
    cells = controller.grid.flat_index(multi.reshape(-1, n)).reshape(i0.shape)
    if n == 2:
        return cells, ""
    centre = controller.grid.lower[2:] + (np.array(mid) + 0.5) * controller.grid.width[2:]
    where = ", ".join(f"{names[a + 2]} = {v:.4g}" for a, v in enumerate(centre))
    which = "the middle cells" if fixed is None else "the cells"
    return cells, f" (slice through {which}: {where})"


def _extent(controller: Controller) -> list[float]:
    lo, hi = controller.grid.lower, controller.grid.upper
    if controller.ndim == 1:
        return [lo[0], hi[0], 0.0, 1.0]
    return [lo[0], hi[0], lo[1], hi[1]]


@dataclass(frozen=True)
class View:
    """How a figure shows the state space: axis names (units included) and the slice."""

    names: tuple[str, ...] | None = None
    fixed: np.ndarray | None = None  # (n - 2,) values of the axes beyond the first two

    def axis(self, a: int) -> str:
        return self.names[a] if self.names else f"x{a + 1}"


def _axes_labels(ax: Any, controller: Controller, view: View = View()) -> None:
    ax.set_xlabel(view.axis(0))
    ax.set_ylabel(view.axis(1) if controller.ndim > 1 else "")
    ax.set_aspect("auto")


def _outline(ax: Any, controller: Controller, cells: np.ndarray) -> list[Any]:
    """Outline the goal (green) and unsafe (red) cells of the plane; legend handles."""
    from matplotlib.lines import Line2D

    handles = []
    if controller.ndim < 2:
        return handles
    lo, w = controller.grid.lower, controller.grid.width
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
    cells, note = plane(controller, view.fixed, view.names)
    vals = (controller.lower_bound if values is None else values)[cells]
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    # imshow's first array axis is vertical: transpose so x1 runs horizontally.
    im = ax.imshow(vals.T, origin="lower", extent=_extent(controller), vmin=0.0, vmax=1.0,
                   cmap=cmap, interpolation="nearest")
    fig.colorbar(im, ax=ax, label=label)
    ax.set_title(title + note, fontsize=9)
    _axes_labels(ax, controller, view)
    return fig, ax, _outline(ax, controller, cells)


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
    cells, note = plane(c, view.fixed, view.names)
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.2))
    handles: list[Any] = []
    for ax, vals, label, cmap in (
            (axes[0], c.upper_bound, "optimistic upper bound", "viridis"),
            (axes[1], c.upper_bound - c.lower_bound, "gap: upper - lower", "magma")):
        im = ax.imshow(vals[cells].T, origin="lower", extent=_extent(c), vmin=0.0, vmax=1.0,
                       cmap=cmap, interpolation="nearest")
        fig.colorbar(im, ax=ax, label=label)
        _axes_labels(ax, c, view)
        handles = _outline(ax, c, cells)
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

    cells, note = plane(controller, view.fixed, view.names)
    # 0 no action, 1 action at k = 0, 2 goal, 3 unsafe
    kind = np.isin(np.arange(controller.n_cells), controller.enabled_cells(0)).astype(np.int64)
    kind = np.where(controller.goal, 2, np.where(controller.unsafe, 3, kind))[cells]
    colours = ["#bdbdbd", "#ffffff", "#4daf4a", "#e41a1c"]
    names = ["no action (k = 0)", "action (k = 0)", "goal", "unsafe"]
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    ax.imshow(kind.T, origin="lower", extent=_extent(controller), vmin=-0.5, vmax=3.5,
              cmap=ListedColormap(colours), interpolation="nearest")
    lo, hi, w = controller.grid.lower, controller.grid.upper, controller.grid.width
    # Grid lines only while cells stay visible (a 200 x 200 grid would be solid black).
    if controller.cells[0] <= 60:
        ax.vlines(lo[0] + np.arange(controller.cells[0] + 1) * w[0],
                  *(_extent(controller)[2:]), colors="#888888", linewidths=0.3)
    if controller.ndim > 1 and controller.cells[1] <= 60:
        ax.hlines(lo[1] + np.arange(controller.cells[1] + 1) * w[1], lo[0], hi[0],
                  colors="#888888", linewidths=0.3)
    counts = [int(np.sum(kind == i)) for i in range(4)]
    ax.legend(handles=[Patch(facecolor=c, edgecolor="#888888", label=f"{nm} ({k})")
                       for c, nm, k in zip(colours, names, counts, strict=True)],
              loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(f"{controller.name}: partition {' x '.join(map(str, controller.cells))}" + note,
                 fontsize=9)
    _axes_labels(ax, controller, view)
    return _save(plt, fig, path)


def plot_trajectories(controller: Controller, noise_draw: NoiseDraw, starts: np.ndarray,
                      path: str | Path, seed: int, runs: int = 3, view: View = View()) -> Path:
    """Closed-loop sample trajectories on top of the bound heatmap (2-D only).

    Parameters
    ----------
    controller : Controller
    noise_draw : callable ``(rng, count) -> (count, n)``
    starts : (P, n) initial states
    path : output PNG
    seed : seed of the noise
    runs : trajectories per start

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
    starts = np.asarray(starts, np.float64)
    x0 = np.repeat(starts, runs, axis=0)
    outcome, path_xy = rollout(controller, noise_draw, x0, np.random.default_rng(seed),
                               record=True)
    fig, ax, handles = _heatmap_axes(plt, controller,
                                     f"{controller.name}: {len(x0)} closed-loop trajectories "
                                     f"(seed {seed}) over the certified lower bound",
                                     view=view)
    # One artist per outcome group: NaN rows separate the trajectories inside a single line.
    R, T, _ = path_xy.shape
    last = np.sum(~np.isnan(path_xy[:, :, 0]), axis=1) - 1  # NaN only after the end
    ends = path_xy[np.arange(R), last]
    for reached, colour, marker in ((True, "white", "o"), (False, "#ff7f00", "x")):
        sel = (outcome == GOAL) == reached
        if not sel.any():
            continue
        lines = np.concatenate([path_xy[sel], np.full((int(sel.sum()), 1, 2), np.nan)], axis=1)
        ax.plot(lines[:, :, 0].ravel(), lines[:, :, 1].ravel(), "-", color=colour,
                linewidth=0.9, alpha=0.9)
        ax.plot(ends[sel, 0], ends[sel, 1], marker, color=colour, markersize=4,
                linestyle="none")
    ax.plot(starts[:, 0], starts[:, 1], "s", color="black", markersize=4, label="start")
    ax.set_xlim(controller.grid.lower[0], controller.grid.upper[0])
    ax.set_ylim(controller.grid.lower[1], controller.grid.upper[1])
    reached = int(np.sum(outcome == GOAL))
    fails = ", ".join(f"{OUTCOMES[o]} {int(np.sum(outcome == o))}" for o in range(1, 5)
                      if np.any(outcome == o))
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="black", marker="s", linestyle="none", markersize=4,
                      label=f"start ({len(starts)}, {runs} runs each)"),
               Line2D([], [], color="white", marker="o", markeredgecolor="#555555",
                      linewidth=0.9, markersize=4,
                      label=f"reached the goal ({reached}): path, end"),
               Line2D([], [], color="#ff7f00", marker="x", linewidth=0.9, markersize=4,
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
