"""PNG figures of a controller: certified bounds, the labelled partition, sample trajectories.

matplotlib is an optional extra (``pip install 'mtimdp-cli[plot]'``); it is imported only when a
figure is drawn, with the non-interactive Agg backend. Two-dimensional grids are drawn as they are;
for n > 2 the figures show the slice through the middle cell of every axis beyond the first two
(and say so in the title); n = 1 is drawn as a single row of cells.
"""

from __future__ import annotations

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


def plane(controller: Controller) -> tuple[np.ndarray, str]:
    """The cells of the plotted plane and a title suffix.

    Returns
    -------
    cells : (c0, c1) int64, flat cell index of each (axis-0, axis-1) position of the plane.
    note : str, "" for n <= 2, else which slice is shown.
    """
    shape = controller.cells
    n = len(shape)
    if n == 1:
        return np.arange(shape[0])[:, None], ""
    mid = [s // 2 for s in shape[2:]]
    i0, i1 = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    multi = np.stack([i0, i1] + [np.full_like(i0, m) for m in mid], axis=-1)
    cells = controller.grid.flat_index(multi.reshape(-1, n)).reshape(i0.shape)
    if n == 2:
        return cells, ""
    centre = controller.grid.lower[2:] + (np.array(mid) + 0.5) * controller.grid.width[2:]
    where = ", ".join(f"x{a + 3} = {v:.4g}" for a, v in enumerate(centre))
    return cells, f" (slice through the middle cells: {where})"


def _extent(controller: Controller) -> list[float]:
    lo, hi = controller.grid.lower, controller.grid.upper
    if controller.ndim == 1:
        return [lo[0], hi[0], 0.0, 1.0]
    return [lo[0], hi[0], lo[1], hi[1]]


def _axes_labels(ax: Any, controller: Controller) -> None:
    ax.set_xlabel("x1")
    ax.set_ylabel("x2" if controller.ndim > 1 else "")
    ax.set_aspect("auto")


def _heatmap_axes(plt: Any, controller: Controller, title: str,
                  bound: np.ndarray | None = None) -> tuple[Any, Any]:
    cells, note = plane(controller)
    values = (controller.lower_bound if bound is None else bound)[cells]
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    # imshow's first array axis is vertical: transpose so x1 runs horizontally.
    im = ax.imshow(values.T, origin="lower", extent=_extent(controller), vmin=0.0, vmax=1.0,
                   cmap="viridis", interpolation="nearest")
    fig.colorbar(im, ax=ax, label="certified lower bound")
    ax.set_title(title + note, fontsize=9)
    _axes_labels(ax, controller)
    return fig, ax


def _save(plt: Any, fig: Any, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=110, metadata=PNG_METADATA, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_heatmap(controller: Controller, path: str | Path) -> Path:
    """Certified lower bound per cell (time 0).

    Parameters
    ----------
    controller : Controller
    path : output PNG.

    Returns
    -------
    Path of the written file.
    """
    plt = _pyplot()
    c = controller
    fig, _ = _heatmap_axes(plt, c, f"{c.name}: certified lower bound ({c.method.upper()}, "
                           f"{c.model}, K = {c.horizon}, alpha_union = {c.alpha_union:.2g})")
    return _save(plt, fig, path)


def plot_layer_heatmaps(controller: Controller, folder: str | Path) -> list[Path]:
    """Temporal tasks: one heatmap per automaton state q (``heatmap_q<i>.png``), the certified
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
        fig, _ = _heatmap_axes(plt, c, f"{c.name}: certified value in automaton state {name}"
                               f"{tag} ({c.task}, {c.model})", bound=c.layer_bound[i])
        out.append(_save(plt, fig, Path(folder) / f"heatmap_q{i}.png"))
    return out


def plot_partition(controller: Controller, path: str | Path) -> Path:
    """The partition: goal, unsafe, cells with an action at k = 0, cells without one.

    Returns
    -------
    Path of the written file.
    """
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cells, note = plane(controller)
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
    _axes_labels(ax, controller)
    return _save(plt, fig, path)


def plot_trajectories(controller: Controller, noise_draw: NoiseDraw, starts: np.ndarray,
                      path: str | Path, seed: int, runs: int = 3) -> Path:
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
    roll = rollout
    if controller.format_version > 1:  # other tasks: the automaton is tracked there
        from .spec.closed_loop import task_rollout
        roll = task_rollout(None)
    outcome, path_xy = roll(controller, noise_draw, x0, np.random.default_rng(seed),
                            record=True)
    fig, ax = _heatmap_axes(plt, controller,
                            f"{controller.name}: {len(x0)} closed-loop trajectories "
                            f"(seed {seed}) over the certified lower bound")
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
    ax.text(0.01, 0.01, f"white: reached goal ({reached}); orange: failed ({fails or 0})",
            transform=ax.transAxes, fontsize=7, color="black",
            bbox={"facecolor": "white", "alpha": 0.7, "linewidth": 0})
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
