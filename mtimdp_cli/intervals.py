"""PAC transition intervals from noise samples (Theorem 1 of the paper; Badings et al. 2022).

For the reference point c of cell j and a successor cell k, the event is ``w ∈ Q_k - c``. On a
uniform grid with centred reference points it depends only on the integer offset ``k - j``, so one
histogram of the samples over grid offsets gives every count.

Unseen cells (docs/design.md §2): with the sound ``window`` rule a window W of offsets is fixed
before counting (from the config, or from a pilot split that is not used for counting); every
offset in W gets its own interval, seen or not, and everything else — an offset outside W or a
successor outside the domain — is one "elsewhere" event per reference point, sent to the absorbing
value-0 sink. The paper's ``drop`` rule lists only offsets that received a sample (and the outside
state); the true transition function may then lie outside the model.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .arrays import prefix_sums, ranges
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
    groups : (R,) int64 mean-set group of each row (:mod:`uncertainty`), or None: every mean is
        its reference point. Rows are sorted by (ref, group).
    """

    refs: np.ndarray
    row_ptr: np.ndarray
    cols: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    events: int
    groups: np.ndarray | None = None

    def row_of(self, refs: np.ndarray, groups: np.ndarray | None = None) -> np.ndarray:
        """Row index of each (reference cell, group) pair (groups ignored without groups)."""
        if self.groups is None:
            return np.searchsorted(self.refs, refs)
        G = int(self.groups.max(initial=0)) + 1
        return np.searchsorted(self.refs * G + self.groups, np.asarray(refs) * G + groups)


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


def robust_rows(grid: Grid, oc: OffsetCounts, counted: np.ndarray, refs: np.ndarray,
                groups: np.ndarray, mean_lo: np.ndarray, mean_hi: np.ndarray,
                beta: float) -> ReferenceRows:
    """Interval rows that hold for every successor mean in a box around the reference point.

    The successor is ``m + w`` with ``m - c`` anywhere in the box ``[mean_lo[g], mean_hi[g]]``
    of the row's group g (cell widths). Landing in cell ``j + d`` then has probability at least
    that of the *eroded* event ``w + M ⊂ C_{j+d}`` and at most that of the *dilated* event
    ``(w + M) ∩ C_{j+d} ≠ ∅``; leaving the listed region R at most that of "some mean leaves R"
    and at least that of "every mean leaves R". R is the noise window shifted by the group's
    box (``[lo + floor(mean_lo), hi + ceil(mean_hi)]`` per axis), clipped to the grid. Each is
    a fixed event (the boxes come from the config, the window from it or the pilot split, not
    from the counted samples), counted on the samples and bounded by :func:`pac_bounds`. Per axis
    a sample's box ``z + [lo, hi]`` meets the cells ``floor(z + lo + 1/2) .. floor(z + hi +
    1/2)`` (half-open cells), so with ``lo = hi = 0`` every count is :func:`reference_rows`'s,
    bit for bit.

    Parameters
    ----------
    grid, oc : the partition and the noise offset window (rule "window" only).
    counted : (Z, n) the counting samples (the pilot split removed).
    refs, groups : (R,) reference cell and group of each row, distinct pairs sorted by
        (ref, group).
    mean_lo, mean_hi : (G, n) the groups' boxes in cell widths.
    beta : confidence parameter per event.
    """
    if oc.rule != "window":
        raise ValueError("intervals robust to a set of means need the window rule")
    refs, groups = np.asarray(refs, np.int64), np.asarray(groups, np.int64)
    z = np.asarray(counted, np.float64) / grid.width
    parts, per_row, events = [], np.zeros(len(refs), np.int64), 0
    for g in range(len(mean_lo)):  # few groups; everything inside is vectorized
        rows_g = np.flatnonzero(groups == g)
        if not len(rows_g):
            continue
        window = np.stack([oc.window[:, 0] + np.floor(mean_lo[g]).astype(np.int64),
                           oc.window[:, 1] + np.ceil(mean_hi[g]).astype(np.int64)], 1)
        part = _group_rows(grid, z, refs[rows_g], window, mean_lo[g], mean_hi[g], beta)
        per_row[rows_g] = part[0]
        parts.append((rows_g, part))
        events += part[4]
    row_ptr = np.concatenate([[0], np.cumsum(per_row)]).astype(np.int64)
    T = int(row_ptr[-1])
    cols, lo, hi = np.empty(T, np.int64), np.empty(T), np.empty(T)
    for rows_g, (lens, c, a, b, _) in parts:  # each group's entries into its rows' places
        at = ranges(row_ptr[rows_g], lens)
        cols[at], lo[at], hi[at] = c, a, b
    return ReferenceRows(refs=refs, row_ptr=row_ptr, cols=cols, lo=lo, hi=hi, events=events,
                         groups=groups)


def _group_rows(grid: Grid, z: np.ndarray, refs: np.ndarray, window: np.ndarray,
                mean_lo: np.ndarray, mean_hi: np.ndarray, beta: float):
    """The rows of one group's reference cells (increasing): per-row lengths, then cols, lo,
    hi of all its entries (sink last in each row) and the events they used."""
    Z, n = z.shape
    win_lo, win_hi = window[:, 0], window[:, 1]
    size = win_hi - win_lo + 1
    first = np.floor(z + mean_lo + 0.5).astype(np.int64)
    last = np.floor(z + mean_hi + 0.5).astype(np.int64)
    tup, cnt = _row_counts(np.concatenate([first, last], 1))
    a, b = tup[:, :n], tup[:, n:]
    eroded = _eroded_histogram(a, b, cnt, win_lo, size)
    dilated = _box_histogram(np.maximum(a, win_lo), np.minimum(b, win_hi), cnt, win_lo, size)
    J = grid.multi_index(refs)
    clip = np.concatenate([np.maximum(win_lo, -J), np.minimum(win_hi, grid.shape - 1 - J)], 1)
    uc, inv = np.unique(clip, axis=0, return_inverse=True)
    s_all, s_some = _clip_counts(a, b, cnt, uc[:, :n], uc[:, n:])
    stay_all, stay_some = s_all[inv.ravel()], s_some[inv.ravel()]
    axes = [np.arange(lo, hi + 1) for lo, hi in window]
    D = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, n)
    strides = np.array([int(np.prod(grid.cells[k + 1:])) for k in range(n)], np.int64)
    succ = J[:, None, :] + D[None, :, :]
    listed = np.all((succ >= 0) & (succ < grid.shape), axis=-1)  # (R_g, W_g)
    lo_d = pac_bounds(Z - eroded, Z, beta)[0]
    hi_d = pac_bounds(Z - dilated, Z, beta)[1]
    lens = listed.sum(axis=1) + 1
    ptr = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
    T = int(ptr[-1])
    cols, lo, hi = np.empty(T, np.int64), np.empty(T), np.empty(T)
    sink = ptr[1:] - 1
    body = np.ones(T, bool)
    body[sink] = False
    r_idx, w_idx = np.nonzero(listed)
    cols[body] = refs[r_idx] + D[w_idx] @ strides
    lo[body], hi[body] = lo_d[w_idx], hi_d[w_idx]
    cols[sink] = grid.sink
    lo[sink] = pac_bounds(stay_some, Z, beta)[0]  # every mean leaves R: outside it, stay_some
    hi[sink] = pac_bounds(stay_all, Z, beta)[1]  # some mean leaves R: outside it, stay_all
    # Union bound: an offset used by a row is one event when the box is a point (eroded =
    # dilated), two when the eroded cell can hold a sample, else one (dilated); the sink's
    # events are one per clipping of the window (two unless the box is a point).
    width = mean_hi - mean_lo
    point = not width.any()
    per_offset = 1 if point else 2 if np.all(width < 1) else 1
    events = int(listed.any(axis=0).sum()) * per_offset + len(uc) * (1 if point else 2)
    return lens, cols, lo, hi, events


def _row_counts(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct rows of a small-integer (V, k) array and how often each occurs (a mixed-radix
    key and a 1-d unique: ``np.unique(axis=0)`` sorts row views, ~50x slower)."""
    base = rows.min(axis=0)
    span = rows.max(axis=0) - base + 1
    if float(np.prod(span.astype(np.float64))) >= 2.0 ** 62:
        return np.unique(rows, axis=0, return_counts=True)
    key = np.ravel_multi_index(tuple((rows - base).T), tuple(span))
    uk, cnt = np.unique(key, return_counts=True)
    return np.stack(np.unravel_index(uk, tuple(span)), 1) + base, cnt


def _eroded_histogram(a: np.ndarray, b: np.ndarray, cnt: np.ndarray, win_lo: np.ndarray,
                      size: np.ndarray) -> np.ndarray:
    """(W,) samples whose box lies in one cell of the window (``a == b`` per axis)."""
    one = np.all(a == b, axis=1) & np.all((a >= win_lo) & (a < win_lo + size), axis=1)
    flat = np.ravel_multi_index(tuple((a[one] - win_lo).T), tuple(size))
    return np.bincount(flat, weights=cnt[one], minlength=int(np.prod(size))).astype(np.int64)


def _box_histogram(a: np.ndarray, b: np.ndarray, cnt: np.ndarray, win_lo: np.ndarray,
                   size: np.ndarray) -> np.ndarray:
    """(W,) for each window offset, the samples whose cell box ``a..b`` contains it: +-1 at the
    2^n corners of each box (inclusion-exclusion), then a running sum along every axis."""
    ok = np.all(a <= b, axis=1)
    a, b, cnt = a[ok] - win_lo, b[ok] - win_lo, cnt[ok].astype(np.int64)
    ext = tuple(size + 1)
    diff = np.zeros(int(np.prod(ext)), np.int64)
    for corner in itertools.product((0, 1), repeat=len(size)):
        upper = np.array(corner, bool)
        idx = np.where(upper, b + 1, a)
        sign = -1 if upper.sum() % 2 else 1
        diff += sign * np.bincount(np.ravel_multi_index(tuple(idx.T), ext), weights=cnt,
                                   minlength=diff.size).astype(np.int64)
    out = prefix_sums(diff.reshape(ext))
    return out[tuple(slice(0, s) for s in size)].ravel()


#: Entries of the (clips x sample boxes x axes) comparison done at once.
CLIP_BLOCK = 4_000_000


def _clip_counts(a: np.ndarray, b: np.ndarray, cnt: np.ndarray, c_lo: np.ndarray,
                 c_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each region ``c_lo..c_hi`` (U, n): samples whose box ``a..b`` lies inside it, and
    samples whose box meets it."""
    U, (V, n) = len(c_lo), a.shape
    inside = np.zeros(U, np.int64)
    meets = np.zeros(U, np.int64)
    step = max(1, CLIP_BLOCK // max(1, U * n))
    for s in range(0, V, step):
        aa, bb, cc = a[s:s + step], b[s:s + step], cnt[s:s + step]
        inn = np.all((c_lo[:, None] <= aa[None]) & (bb[None] <= c_hi[:, None]), axis=2)
        met = np.all((aa[None] <= c_hi[:, None]) & (bb[None] >= c_lo[:, None]), axis=2)
        inside += inn @ cc
        meets += met @ cc
    return inside, meets
