"""PAC transition intervals from noise samples (Theorem 1 of the paper; Badings et al. 2022).

For the reference point c of cell j and a successor cell k, the event is ``w ∈ Q_k - c``. On a
uniform grid with centred reference points it depends only on the integer offset ``k - j``, so one
histogram of the samples over grid offsets gives every count.

Unseen cells (docs/design.md §2): with the sound ``window`` rule a window W of offsets is fixed before
counting (from the config, or from a pilot split that is not used for counting); every offset in
W gets its own interval, seen or not, and everything else — an offset outside W or a successor
outside the domain — is one "elsewhere" event per reference point, sent to the absorbing
value-0 sink. The paper's ``drop`` rule lists only offsets that received a sample (and the outside
state); the true transition function may then lie outside the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .partition import Grid

#: Relative outward rounding of every bound, so float error never makes an interval too tight.
OUTWARD = 1e-12


def pac_bounds(k_out: np.ndarray, Z: int, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided PAC interval of the probability of an event, from samples.

    Parameters
    ----------
    k_out : (...,) int, number of the Z samples OUTSIDE the event.
    Z : int, number of samples.
    beta : float, confidence parameter: the interval holds with probability >= 1 - beta.

    Returns
    -------
    lo, hi : (...,) float64.
        ``lo = 0`` if k = Z, else the solution of ``beta/(2Z) = sum_{i<=k} C(Z,i)(1-p)^i p^(Z-i)``,
        i.e. ``Beta.ppf(beta/(2Z); Z-k, k+1)``; ``hi = 1`` if k = 0, else the solution of
        ``beta/(2Z) = 1 - sum_{i<=k-1} C(Z,i)(1-p)^i p^(Z-i)``, computed as
        ``1 - Beta.ppf(beta/(2Z); k, Z-k+1)`` (the same quantity, without cancellation).
    """
    from scipy.special import betaincinv  # ~0.25 s to import: only where a build needs it

    k = np.asarray(k_out, np.int64)
    if np.any((k < 0) | (k > Z)):
        raise ValueError("k_out must lie in 0..Z")
    a = beta / (2 * Z)
    kin = Z - k
    lo = np.where(k == Z, 0.0, betaincinv(np.maximum(kin, 1), k + 1, a))
    hi = np.where(k == 0, 1.0, 1.0 - betaincinv(np.maximum(k, 1), kin + 1, a))
    lo = np.maximum(lo * (1 - OUTWARD), 0.0)
    hi = np.minimum(hi * (1 + OUTWARD), 1.0)
    return lo, hi


@dataclass(frozen=True, eq=False)
class OffsetCounts:
    """Histogram of the counting samples over the offset window.

    Parameters
    ----------
    window : (n, 2) int64, offsets ``d`` with ``window[:, 0] <= d <= window[:, 1]``.
    counts : int64 array of shape ``window[:, 1] - window[:, 0] + 1``.
    Z : samples used for counting (the pilot split is not).
    pilot : samples set aside to choose the window (0 if none).
    rule : "window" (sound) or "drop" (paper).
    outside_window : counting samples whose offset lies outside the window.
    """

    window: np.ndarray
    counts: np.ndarray
    Z: int
    pilot: int
    rule: str
    outside_window: int

    @property
    def offsets(self) -> np.ndarray:
        """(|W|, n) offsets of the window, C order (matches ``counts.ravel()``)."""
        axes = [np.arange(lo, hi + 1) for lo, hi in self.window]
        return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(axes))


def sample_offsets(samples: np.ndarray, grid: Grid) -> np.ndarray:
    """(Z, n) noise samples -> (Z, n) integer grid offsets: w ∈ Q_{j+d} - c_j."""
    return np.floor(samples / grid.width + 0.5).astype(np.int64)


def offset_counts(samples: np.ndarray, grid: Grid, rule: str, window: np.ndarray | None,
                  pilot: int, margin: int) -> OffsetCounts:
    """Count samples per grid offset under the chosen unseen-cell rule.

    With ``rule="window"`` and no ``window``, the first ``pilot`` samples choose it (their offset
    range, widened by ``margin`` cells) and are then discarded, so the window is independent of
    the counting samples and the PAC bounds keep their meaning.
    """
    off = sample_offsets(samples, grid)
    used_pilot = 0
    if rule == "drop":
        win = np.stack([off.min(axis=0), off.max(axis=0)], axis=1)
    elif window is not None:
        win = np.asarray(window, np.int64)
    else:
        used_pilot = pilot
        p = off[:pilot]
        win = np.stack([p.min(axis=0) - margin, p.max(axis=0) + margin], axis=1)
        off = off[pilot:]
    size = win[:, 1] - win[:, 0] + 1
    rel = off - win[:, 0]
    inside = np.all((rel >= 0) & (rel < size), axis=1)
    flat = np.ravel_multi_index(tuple(rel[inside].T), tuple(size))
    counts = np.bincount(flat, minlength=int(np.prod(size))).reshape(tuple(size))
    return OffsetCounts(window=win, counts=counts, Z=len(off), pilot=used_pilot, rule=rule,
                        outside_window=int((~inside).sum()))


@dataclass(frozen=True, eq=False)
class ReferenceRows:
    """Successor intervals of each reference point (one CSR row each, sink last).

    Parameters
    ----------
    refs : (R,) cell of each reference point (row r belongs to refs[r]).
    row_ptr : (R+1,) int64; cols, lo, hi : (T,) — successors strictly increasing, sink last.
    events : int, distinct events behind all intervals (for the union-bound confidence).
    """

    refs: np.ndarray
    row_ptr: np.ndarray
    cols: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    events: int


def reference_rows(grid: Grid, oc: OffsetCounts, refs: np.ndarray, beta: float) -> ReferenceRows:
    """Interval rows of the given reference cells, fully vectorized.

    Parameters
    ----------
    grid : Grid
    oc : OffsetCounts
    refs : (R,) distinct reference cells.
    beta : confidence parameter per interval.
    """
    refs = np.asarray(refs, np.int64)
    J = grid.multi_index(refs)  # (R, n)
    D = oc.offsets  # (W, n)
    cnt = oc.counts.ravel()
    strides = np.array([int(np.prod(grid.cells[a + 1:])) for a in range(grid.ndim)], np.int64)
    # A successor j + d exists iff it is inside the grid on every axis.
    succ_axis = J[:, None, :] + D[None, :, :]
    inside = np.all((succ_axis >= 0) & (succ_axis < grid.shape), axis=-1)  # (R, W)
    listed = inside & (cnt > 0) if oc.rule == "drop" else inside
    count_in = inside.astype(np.int64) @ cnt  # samples landing in a grid cell of the window
    lo_d, hi_d = pac_bounds(oc.Z - cnt, oc.Z, beta)
    lo_e, hi_e = pac_bounds(count_in, oc.Z, beta)  # "elsewhere": outside X or outside W
    cols_full = refs[:, None] + (D @ strides)[None, :]
    per_row = listed.sum(axis=1) + 1
    row_ptr = np.concatenate([[0], np.cumsum(per_row)]).astype(np.int64)
    T = int(row_ptr[-1])
    cols = np.empty(T, np.int64)
    lo = np.empty(T)
    hi = np.empty(T)
    sink_pos = row_ptr[1:] - 1
    body = np.ones(T, bool)
    body[sink_pos] = False
    r_idx, w_idx = np.nonzero(listed)  # row-major: rows in order, successors increasing
    cols[body] = cols_full[r_idx, w_idx]
    lo[body], hi[body] = lo_d[w_idx], hi_d[w_idx]
    cols[sink_pos], lo[sink_pos], hi[sink_pos] = grid.sink, lo_e, hi_e
    # Union-bound bookkeeping: offset events are shared by translation; an elsewhere event is
    # fixed by which window offsets stay inside the grid (its per-axis clipping).
    offset_events = int(listed.any(axis=0).sum())
    clip = np.concatenate([np.maximum(oc.window[:, 0], -J), np.minimum(oc.window[:, 1],
                                                                        grid.shape - 1 - J)], 1)
    else_events = len(np.unique(clip, axis=0)) if len(refs) else 0
    return ReferenceRows(refs=refs, row_ptr=row_ptr, cols=cols, lo=lo, hi=hi,
                         events=offset_events + else_events)
