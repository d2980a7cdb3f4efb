"""Certifying every time step of a lumped abstraction (``spec.every_step``).

A lumped step is T time steps; by default the certificate reads the state at the lumped times
only. Under the action that steers cell s onto reference point c, the state t steps in
(0 < t < T) is ``mu_t(x) + W_t``: ``mu_t`` is affine in the start x (the feedback is fixed by
x and c) and ``W_t = sum_{i<t} A^(t-1-i) w_i`` is the partial sum of the per-step noise that
makes up the lumped sample. So "some intermediate state leaves the domain or enters an unsafe
cell" is, for every x of the cell at once, contained in the fixed event "for some t, the box
``W_t + mu_t(cell)`` leaves the domain or meets an unsafe cell", counted on the same lumped
samples. Its PAC upper bound f moves to the sink: every cell's lower bound drops by f, the
sink's upper bound grows by f (sound: the successor is "x_T's cell without an intermediate
failure, else the sink").

Boxes are rounded outward to 1/16 of a cell. A box whose neighbourhood of ``CAP`` cells (the
offset window's reach, fixed before counting) is inside the domain and free of unsafe cells
uses the event "some |W_t| exceeds CAP cells" instead (a superset), shared by all of them: the
union bound pays one event for the interior and one per distinct boundary box.
"""

from __future__ import annotations

import itertools

import numpy as np

from .arrays import prefix_sums, ranges
from .intervals import ReferenceRows, pac_bounds
from .lumping import powers
from .partition import Grid
from .system import LinearSystem

QUANTUM = 16
#: (boxes x samples) tested at once.
BLOCK = 1_000_000


def partial_sums(samples: np.ndarray, A: np.ndarray, T: int) -> np.ndarray:
    """(Z, n) per-step samples -> (Z // T, T - 1, n): ``W_t`` of each lumped sample, in the
    order of :func:`lumping.lumped_samples` (group g is samples gT .. gT + T - 1)."""
    Z, n = samples.shape
    groups = samples[: (Z // T) * T].reshape(Z // T, T, n)
    P = powers(np.asarray(A, np.float64), T)
    out = np.zeros((Z // T, T - 1, n))
    for t in range(1, T):  # W_t = sum_{i<t} A^(t-1-i) w_i
        out[:, t - 1] = np.einsum("tij,gtj->gi", P[t - 1::-1][:t], groups[:, :t])
    return out


def intermediate_boxes(grid: Grid, A: np.ndarray, B: np.ndarray, q: np.ndarray,
                       lumped: LinearSystem, cells: np.ndarray, refs: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Boxes of ``mu_t`` over the cell, t = 1 .. T-1: (P, T-1, n) lower and upper.

    With a square B_T the inputs ``v = B_T^-1 (c - q_T - A^T x)`` are affine in x, so
    ``mu_t(x) = A^t x + P_t v + q_t`` (P_t: the first t per-step input columns) is affine too and
    its box over the cell is exact; with a wide B_T the inputs are bounded by U^T instead.
    """
    n, m = B.shape
    T = lumped.B.shape[1] // m
    Pw = powers(np.asarray(A, np.float64), T)
    xc = grid.centres(cells)
    half = grid.width / 2
    c = grid.centres(refs)
    lo = np.empty((len(cells), T - 1, n))
    hi = np.empty_like(lo)
    for t in range(1, T):
        Pt = np.zeros((n, T * m))
        for i in range(t):  # u_i enters x_t through A^(t-1-i) B
            Pt[:, i * m:(i + 1) * m] = Pw[t - 1 - i] @ B
        q_t = Pw[:t].sum(axis=0) @ q
        if lumped.square:
            K = np.linalg.solve(lumped.B.T, Pt.T).T  # P_t B_T^-1
            F = Pw[t] - K @ lumped.A
            mid = xc @ F.T + (c - lumped.q) @ K.T + q_t
            rad = np.abs(F) @ half
        else:
            uc = (lumped.u_lower + lumped.u_upper) / 2
            ur = (lumped.u_upper - lumped.u_lower) / 2
            mid = xc @ Pw[t].T + Pt @ uc + q_t
            rad = np.abs(Pw[t]) @ half + np.abs(Pt) @ ur
        lo[:, t - 1], hi[:, t - 1] = mid - rad, mid + rad
    return lo, hi


def failure_bounds(grid: Grid, unsafe: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                   W: np.ndarray, cap: int, beta: float) -> tuple[np.ndarray, int]:
    """PAC upper bounds of an intermediate failure per box set, and the events they used.

    Parameters
    ----------
    grid, unsafe : the partition and its (N,) unsafe cells.
    lo, hi : (P, T-1, n) the ``mu_t`` boxes (state units).
    W : (Z, T-1, n) the partial noise sums of the counting samples.
    cap : cells; beta : confidence parameter per event.

    Returns
    -------
    (P,) upper bounds, events.
    """
    Z = len(W)
    shape = grid.shape
    # cell coordinates from the domain's lower corner, rounded outward
    a = np.floor((lo - grid.lower) / grid.width * QUANTUM) / QUANTUM
    b = np.ceil((hi - grid.lower) / grid.width * QUANTUM) / QUANTUM
    sat = _summed_area(unsafe.reshape(tuple(shape)))
    reach_lo = np.floor(a - cap).astype(np.int64)
    reach_hi = np.floor(b + cap).astype(np.int64)
    inside = np.all((reach_lo >= 0) & (reach_hi < shape), axis=(1, 2))
    near = np.any(_box_count(sat, np.clip(reach_lo, 0, shape - 1),
                             np.clip(reach_hi, 0, shape - 1)) > 0, axis=1)
    clear = inside & ~near
    out = np.zeros(len(lo))
    events = 0
    z = W / grid.width  # (Z, T-1, n) in cells
    if clear.any():
        far = np.any(np.abs(z) > cap, axis=(1, 2)).sum()
        out[clear] = pac_bounds(np.array([Z - far]), Z, beta)[1][0]
        events += 1
    edge = np.flatnonzero(~clear)
    if len(edge):
        key = np.concatenate([a[edge].reshape(len(edge), -1), b[edge].reshape(len(edge), -1),
                              near[edge, None]], 1)
        uk, inv = np.unique(key, axis=0, return_inverse=True)
        half = (uk.shape[1] - 1) // 2
        ua = uk[:, :half].reshape(-1, *a.shape[1:])
        ub = uk[:, half:2 * half].reshape(-1, *a.shape[1:])
        uk_near = uk[:, -1] > 0
        fails = np.empty(len(uk), np.int64)
        step = max(1, BLOCK // max(1, Z * z.shape[1]))
        for s in range(0, len(uk), step):
            sl = slice(s, s + step)
            fails[sl] = _failures(sat, shape, z, ua[sl], ub[sl], uk_near[sl])
        out[edge] = pac_bounds(Z - fails, Z, beta)[1][inv.ravel()]
        events += len(uk)
    return out, events


def _failures(sat: np.ndarray, shape: np.ndarray, z: np.ndarray, a: np.ndarray,
              b: np.ndarray, near: np.ndarray) -> np.ndarray:
    """(K,) samples (of z (Z, T-1, n)) for which some ``z_t + [a_t, b_t]`` leaves the grid or
    meets an unsafe cell (boxes (K, T-1, n) in cell coordinates; ``near`` (K,): the box's
    neighbourhood holds unsafe cells, else only leaving the grid is tested)."""
    lo = z[None] + a[:, None]  # (K, Z, T-1, n)
    hi = z[None] + b[:, None]
    fail = np.any((lo < 0) | (hi >= shape), axis=3)  # floor(lo) < 0 or floor(hi) >= shape
    check = ~fail & near[:, None, None]
    if check.any():  # count the unsafe cells in the boxes still inside the grid
        first = np.floor(lo[check]).astype(np.int64)
        last = np.floor(hi[check]).astype(np.int64)
        fail[check] = _box_count(sat, first, last) > 0
    return np.any(fail, axis=2).sum(axis=1)


def _summed_area(mask: np.ndarray) -> np.ndarray:
    """Summed-area table with a zero border: ``S[i] = sum of mask[< i]`` per axis."""
    S = prefix_sums(mask.astype(np.int64))
    return np.pad(S, [(1, 0)] * S.ndim)


def _box_count(sat: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Cells of the mask in the index boxes ``first .. last`` (..., n), inclusive."""
    n = first.shape[-1]
    total = np.zeros(first.shape[:-1], np.int64)
    for corner in itertools.product((0, 1), repeat=n):
        up = np.array(corner, bool)
        idx = np.where(up, last + 1, first)
        sign = 1 if (n - up.sum()) % 2 == 0 else -1
        total += sign * sat[tuple(np.moveaxis(idx, -1, 0))]
    return total


def with_failures(rows: ReferenceRows, sub_row: np.ndarray, fail: np.ndarray,
                  events: int) -> tuple[ReferenceRows, np.ndarray]:
    """Rows with each sub-region's failure bound moved to the sink: one row per distinct
    (row, bound); returns the new rows (sorted by that pair) and each sub-region's row."""
    key = np.stack([sub_row.astype(np.float64), fail], 1)
    uk, inv = np.unique(key, axis=0, return_inverse=True)
    base = uk[:, 0].astype(np.int64)
    f = uk[:, 1]
    lens = np.diff(rows.row_ptr)[base]
    row_ptr = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
    entry = ranges(rows.row_ptr[base], lens)
    owner = np.repeat(np.arange(len(base)), lens)
    lo, hi = rows.lo[entry].copy(), rows.hi[entry].copy()
    sink = np.zeros(len(entry), bool)
    sink[row_ptr[1:] - 1] = True  # the sink is every row's last entry
    lo[~sink] = np.maximum(lo[~sink] - f[owner[~sink]], 0.0)
    hi[sink] = np.minimum(hi[sink] + f[owner[sink]], 1.0)
    groups = None if rows.groups is None else rows.groups[base]
    new = ReferenceRows(refs=rows.refs[base], row_ptr=row_ptr, cols=rows.cols[entry], lo=lo,
                        hi=hi, events=rows.events + events, groups=groups)
    return new, inv.ravel()
