"""Uniform box partition of the domain, cell indexing and goal/unsafe labelling.

Cells are numbered in C order (the last axis varies fastest), ``0 .. N-1``; the absorbing
"outside the domain" state is number ``N``. Reference points are the cell centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Relative volume below which a partial overlap counts as none (floating-point rounding).
OVERLAP_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Grid:
    """An axis-aligned uniform grid on the box ``[lower, upper]``.

    Parameters
    ----------
    lower, upper : (n,) float64
    cells : tuple of int, cells per axis.
    """

    lower: np.ndarray
    upper: np.ndarray
    cells: tuple[int, ...]

    @property
    def ndim(self) -> int:
        return len(self.cells)

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.cells))

    @property
    def sink(self) -> int:
        """State index of the absorbing outside state."""
        return self.n_cells

    @property
    def width(self) -> np.ndarray:
        return (self.upper - self.lower) / np.asarray(self.cells)

    @property
    def shape(self) -> np.ndarray:
        return np.asarray(self.cells, np.int64)

    def multi_index(self, flat: np.ndarray) -> np.ndarray:
        """(k,) flat cell indices -> (k, n) integer grid coordinates."""
        return np.stack(np.unravel_index(np.asarray(flat, np.int64), self.cells), axis=-1)

    def flat_index(self, multi: np.ndarray) -> np.ndarray:
        """(k, n) integer grid coordinates (inside the grid) -> (k,) flat indices."""
        multi = np.asarray(multi, np.int64)
        return np.ravel_multi_index(tuple(multi[..., a] for a in range(self.ndim)), self.cells)

    def centres(self, flat: np.ndarray | None = None) -> np.ndarray:
        """(k, n) centres (reference points) of the given cells (all cells by default)."""
        idx = self.multi_index(np.arange(self.n_cells) if flat is None else flat)
        return self.lower + (idx + 0.5) * self.width

    def locate(self, x: np.ndarray) -> np.ndarray:
        """(k, n) points -> (k,) cell index, or ``sink`` for points outside the domain.

        Cells are half-open ``[lo, hi)`` except the last one per axis, which includes ``upper``.
        Non-finite points are outside.
        """
        x = np.asarray(x, np.float64)
        finite = np.all(np.isfinite(x), axis=-1)
        rel = np.where(np.isfinite(x), (x - self.lower) / self.width, -1.0)
        coord = np.floor(rel).astype(np.int64)
        on_top = x == self.upper
        coord = np.where(on_top, coord - 1, coord)
        inside = finite & np.all((coord >= 0) & (coord < self.shape), axis=-1)
        flat = np.full(x.shape[:-1], self.sink, np.int64)
        flat[inside] = self.flat_index(coord[inside])
        return flat


def coverage_fraction(grid: Grid, boxes: np.ndarray) -> np.ndarray:
    """Fraction of each cell's volume that lies inside the union of ``boxes``.

    Exact for any number of (possibly overlapping) boxes: the grid lines and the box faces cut
    the domain into elementary boxes, each of which is inside the union or not.

    Parameters
    ----------
    grid : Grid
    boxes : (k, 2, n) lower/upper corners.

    Returns
    -------
    (N,) float64 in [0, 1].
    """
    n = grid.ndim
    if len(boxes) == 0:
        return np.zeros(grid.n_cells)
    edges, owner, length = [], [], []
    for a in range(n):
        lines = grid.lower[a] + np.arange(grid.cells[a] + 1) * grid.width[a]
        cuts = np.clip(boxes[:, :, a].ravel(), grid.lower[a], grid.upper[a])
        e = np.unique(np.concatenate([lines, cuts]))
        mid = (e[1:] + e[:-1]) / 2
        edges.append(mid)
        owner.append(np.minimum(((mid - grid.lower[a]) // grid.width[a]).astype(np.int64),
                                grid.cells[a] - 1))
        length.append(np.diff(e))
    # covered[e1, ..., en]: elementary box inside some box (tested at its midpoint)
    covered = np.zeros([len(m) for m in edges], bool)
    for b in boxes:
        inside = [(m > b[0, a]) & (m < b[1, a]) for a, m in enumerate(edges)]
        covered |= _outer_and(inside)
    vol = covered.astype(np.float64)
    for a in range(n):
        shape = [1] * n
        shape[a] = -1
        vol = vol * length[a].reshape(shape)
    # Sum elementary volumes per cell along each axis (elementary boxes are contiguous per cell).
    for a in range(n):
        starts = np.searchsorted(owner[a], np.arange(grid.cells[a]))
        vol = np.add.reduceat(vol, starts, axis=a)
    return (vol / np.prod(grid.width)).ravel()


def _outer_and(masks: list[np.ndarray]) -> np.ndarray:
    out = masks[0]
    for m in masks[1:]:
        out = np.logical_and.outer(out, m)
    return out


@dataclass(frozen=True, eq=False)
class Labels:
    """Goal/unsafe cells and what the labelling rule had to approximate."""

    goal: np.ndarray  # (N,) bool
    unsafe: np.ndarray  # (N,) bool
    goal_partial: int  # cells only partly inside G
    unsafe_partial: int
    goal_rule: str

    def warnings(self) -> list[str]:
        out = []
        if self.goal_partial and self.goal_rule == "inner":
            out.append(f"goal set is not aligned with the grid: {self.goal_partial} cells lie "
                       "partly inside it and are NOT labelled goal (sound inner approximation)")
        if self.goal_partial and self.goal_rule == "overlap":
            out.append(f"goal labelling 'overlap' (the paper's code) labels {self.goal_partial} "
                       "cells that lie only partly inside the goal set as goal: OPTIMISTIC, the "
                       "bounds are not certified for the true goal set")
        if self.unsafe_partial:
            out.append(f"unsafe set is not aligned with the grid: {self.unsafe_partial} cells "
                       "touching it are labelled unsafe (sound outer approximation)")
        return out


def label_cells(grid: Grid, goal: np.ndarray, unsafe: np.ndarray, goal_rule: str) -> Labels:
    """Label cells: goal = inside G (``inner``) or overlapping G (``overlap``); unsafe =
    overlapping S.

    A cell that is both goal and unsafe is unsafe (avoid wins: the sound choice).
    """
    g = coverage_fraction(grid, goal)
    u = coverage_fraction(grid, unsafe)
    partial_g = (g > OVERLAP_TOL) & (g < 1 - OVERLAP_TOL)
    partial_u = (u > OVERLAP_TOL) & (u < 1 - OVERLAP_TOL)
    is_unsafe = u > OVERLAP_TOL
    is_goal = (g >= 1 - OVERLAP_TOL) if goal_rule == "inner" else (g > OVERLAP_TOL)
    is_goal &= ~is_unsafe
    return Labels(goal=is_goal, unsafe=is_unsafe, goal_partial=int(partial_g.sum()),
                  unsafe_partial=int(partial_u.sum()), goal_rule=goal_rule)
