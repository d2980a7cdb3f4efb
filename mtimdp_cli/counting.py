"""Counting what :func:`enabled_actions.enabled_actions` will examine, without examining it:
the candidate pairs per target family (exactly, by the build's own candidate generation), an
upper bound on the enabled ones, and the largest chunk; the memory and work estimate of
:mod:`budget` is built on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .candidates import (
    CHUNK_CANDIDATES,
    _candidate_chunks,
    anchor_box,
    candidate_counts,
    index_boxes,
)
from .cover import numerical_zero
from .partition import Grid
from .system import LinearSystem
from .target_sets import TargetSets
from .tolerance import SHRINK
from .zonotope import zonotope_volume

#: Cells whose candidates :func:`count_candidates` counts at once.
COUNT_CHUNK_CELLS = 1 << 18


#: Template offsets per chunk of cells up to which a square B's candidates are counted exactly
#: (:func:`candidate_counts`); beyond, the points of the anchor boxes (an upper bound).
COUNT_EXACT_MAX = 300_000_000


@dataclass(frozen=True)
class CandidateCount:
    """What :func:`enabled_actions` will examine, per target family, without examining it.

    Parameters
    ----------
    cells : int, active cells.
    pairs : (F,) int, candidate (cell, target set) pairs (= ``EnabledActions.candidates`` summed).
    per_cell_max : (F,) int, the most candidates of one cell.
    enabled_max : (F,) float, an upper bound on the enabled pairs (:func:`enabled_per_cell`,
        capped by the candidates of each cell).
    scan_max : (F,) int, the most template offsets (or box points) one chunk of the candidate
        generation holds at once (``scanned`` of :func:`candidate_anchors`).
    """

    cells: int
    pairs: tuple[int, ...]
    per_cell_max: tuple[int, ...]
    enabled_max: tuple[float, ...]
    scan_max: tuple[int, ...] = ()


def count_candidates(grid: Grid, system: LinearSystem, targets: TargetSets,
                     active: np.ndarray) -> CandidateCount:
    """Count the candidate pairs :func:`enabled_actions` generates, exactly, in chunks of
    ``COUNT_CHUNK_CELLS`` cells (memory O(chunk)): a square B's candidates by the build's own
    template query (:func:`candidate_counts`: per decoupled block, then multiplied; at most
    ``COUNT_EXACT_MAX`` offsets examined per chunk, beyond that the points of the anchor boxes,
    an upper bound), a wide B's as the points of their boxes."""
    cells = np.flatnonzero(active)
    G = system.G
    half_in = grid.width * (0.5 - SHRINK)
    radius = np.abs(G) @ half_in
    chunks = [cells[i:i + COUNT_CHUNK_CELLS] for i in range(0, len(cells), COUNT_CHUNK_CELLS)]
    zmax = 0.0
    for c in chunks:  # the tolerance needs the scale of all cells first
        zmax = max(zmax, float(np.abs(grid.centres(c) @ G.T).max(initial=0.0)))
    tol = numerical_zero(zmax, radius)
    F = len(targets.shapes)
    sizes = [int(np.prod(sh)) for sh in targets.shapes]
    t = targets.stride
    # Centre in Pre(c) up to the cover test's tolerances: (2m+2) tol for the elementary boxes
    # (thin runs of up to 2m cuts are ignored), the LP fallback's relative 1e-9 of a cell.
    m_max = max(sizes)
    spread = (2 * m_max + 2) * tol + 1e-8 * (m_max + 1) * (np.abs(G) @ grid.width)
    caps = [enabled_per_cell(grid, system, targets, f, radius, 4 * tol if sizes[f] == 1
                             else spread) for f in range(F)]
    pairs, top, kept, scan = [0] * F, [0] * F, [0.0] * F, [0] * F
    for c in chunks:
        centre = grid.centres(c)
        z0 = centre @ G.T
        boxes = index_boxes(grid, system, centre, z0, radius, tol)
        held = {}
        for f in range(F):
            a_lo, a_hi = anchor_box(grid, targets, f, boxes)
            exact = candidate_counts(grid, system, targets, f, z0, radius, tol, a_lo, a_hi,
                                     COUNT_EXACT_MAX)
            if exact is not None:
                counts = exact[0]
                scan[f] = max(scan[f], exact[1])
            else:  # a wide B, or too many to count: the points of the boxes
                counts = np.prod(np.maximum(a_hi - a_lo + 1, 0), axis=1)
                scan[f] = max(scan[f], min(int(counts.sum()),
                                           max(CHUNK_CANDIDATES, int(counts.max(initial=0)))))
            pairs[f] += int(counts.sum())
            top[f] = max(top[f], int(counts.max(initial=0)))
            if sizes[f] == 1:  # the whole cell in Pre(c): the exact single-cell test's rows
                H, lo, hi = _pre_rows(grid, system, z0, radius, 4 * tol)
                bound = lattice_count(H * t, lo, hi, a_lo, a_hi)
            else:  # some member's Pre set holds the centre: m anchors per such member
                if "centres" not in held:
                    H, lo, hi = _pre_rows(grid, system, z0, np.zeros_like(radius), spread)
                    held["centres"] = lattice_count(H, lo, hi, boxes[0], boxes[1])
                bound = sizes[f] * held["centres"]
            kept[f] += float(np.minimum(np.minimum(counts, bound), caps[f]).sum())
    return CandidateCount(cells=len(cells), pairs=tuple(pairs), per_cell_max=tuple(top),
                          enabled_max=tuple(kept), scan_max=tuple(scan))


def enabled_per_cell(grid: Grid, system: LinearSystem, targets: TargetSets, f: int,
                     radius: np.ndarray, spread: np.ndarray | float) -> float:
    """An upper bound on the target sets of family ``f`` enabled in any one cell.

    A pair (cell, block) enabled puts a point of the cell in the Pre set of a member c:
    single cells of a square B need the whole cell, i.e. c in ``q + A x + B K`` (the
    parallelotope of :func:`_single_target_box`); otherwise c lies in ``q + A x + B U`` for the
    cell's centre x. Distinct centres c have disjoint cell boxes inside ``P ⊕ W`` (W the cell
    box, P that set, enlarged by ``spread`` (K,) in the Pre coordinates), so there are at most
    ``vol(P ⊕ W) / vol(W)`` of them, and an m-cell block has m members. Returns inf where the
    volume is not computed.
    """
    m = int(np.prod(targets.shapes[f]))
    zlo, zhi = system.z_box
    hw = (system.u_upper - system.u_lower) / 2
    inflate = 1.0 + 1e-6  # rounding of h(c); far above the 1e-12 relative errors
    if system.square:
        half = (zhi - zlo) / 2 - (radius if m == 1 else 0.0) + spread
        if np.any(half < 0):
            return 0.0
        gens = system.B * (half * inflate)
    else:
        s = (zhi - zlo) / 2
        if np.any(s <= 0):
            return float("inf")
        gens = system.B * (hw * inflate * (1.0 + float(np.max(spread)) / float(s.min())))
    gens = np.hstack([gens, np.diag(grid.width / 2)])
    vol = zonotope_volume(gens)
    return m * vol / float(np.prod(grid.width))


#: Prefix points the exact lattice count of :func:`count_candidates` may enumerate per chunk of
#: cells; a component of more is bounded by its candidate box instead.
COUNT_MAX_POINTS = 20_000_000


def _pre_rows(grid: Grid, system: LinearSystem, z0: np.ndarray, radius: np.ndarray,
              spread: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The test ``h(c) in [z0 + radius + z_lo - spread, z0 - radius + z_hi + spread]`` as rows
    on the target index j (c = lower + (j + 1/2) w): ``lo <= H j <= hi``, H (K, n), lo/hi (P, K).
    ``radius`` = 0 asks for the centre in Pre(c); otherwise the whole cell."""
    H = system.normals @ np.diag(grid.width)
    h0 = system.normals @ (grid.lower + grid.width / 2 - system.q)
    zlo, zhi = system.z_box
    lo = z0 + radius + zlo - spread - h0
    hi = z0 - radius + zhi + spread - h0
    return H, lo, hi


def lattice_count(H: np.ndarray, lo: np.ndarray, hi: np.ndarray, box_lo: np.ndarray,
                  box_hi: np.ndarray) -> np.ndarray:
    """Upper bound on ``#{j integer in [box_lo_p, box_hi_p] : lo_p <= H j <= hi_p}`` per p.

    The variables split into the connected components of H (coefficients below 1e-3 of their
    row's largest are moved to the bounds as intervals over the box: a relaxation); the count is
    the product of the components' counts, each exact: its variables but one are enumerated and
    the last one's interval is counted (with a 1e-9 slack, so never below the true count).

    Parameters
    ----------
    H : (K, n); lo, hi : (P, K); box_lo, box_hi : (P, n) int64 inclusive.
    Returns (P,) float64.
    """
    K, n = H.shape
    P = len(lo)
    total = np.prod(np.maximum(box_hi - box_lo + 1, 0).astype(np.float64), axis=1)
    big = np.abs(H) >= 1e-3 * np.abs(H).max(axis=1, keepdims=True)
    if not np.all(big | (H == 0)):
        lo, hi = _relaxed(np.where(big, 0.0, H), lo, hi, box_lo.astype(np.float64),
                          box_hi.astype(np.float64))
    Hb = np.where(big, H, 0.0)
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            a = parent[a]
        return a

    for k in range(K):
        vs = np.flatnonzero(big[k])
        for v in vs[1:]:
            parent[find(int(v))] = find(int(vs[0]))
    roots = [find(v) for v in range(n)]
    count = np.ones(P)
    for r in sorted(set(roots)):
        V = np.array([v for v in range(n) if roots[v] == r])
        R = np.flatnonzero(big[:, V].any(axis=1))
        count *= _component_count(Hb[np.ix_(R, V)], lo[:, R], hi[:, R], box_lo[:, V],
                                  box_hi[:, V])
    return np.minimum(count, total)


def _relaxed(small: np.ndarray, lo: np.ndarray, hi: np.ndarray, box_lo: np.ndarray,
             box_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``lo <= Hb j + small j <= hi`` implies ``lo - max(small j) <= Hb j <= hi - min(small j)``
    with the extremes of ``small j`` over the box."""
    sp, sn = np.maximum(small, 0.0), np.minimum(small, 0.0)
    top = box_hi @ sp.T + box_lo @ sn.T  # (P, K) the largest small j over the box
    bottom = box_lo @ sp.T + box_hi @ sn.T
    return lo - top, hi - bottom


def _component_count(H: np.ndarray, lo: np.ndarray, hi: np.ndarray, box_lo: np.ndarray,
                     box_hi: np.ndarray) -> np.ndarray:
    """:func:`lattice_count` of one connected component (H (R, d), all its rows)."""
    P, d = box_lo.shape
    ext = np.maximum(box_hi - box_lo + 1, 0)
    line = int(np.argmax(ext.sum(axis=0)))
    pre = [v for v in range(d) if v != line]
    if float(np.prod(ext[:, pre].astype(np.float64), axis=1).sum()) > COUNT_MAX_POINTS:
        return np.prod(ext.astype(np.float64), axis=1)  # too many: the box itself
    a = H[:, line]
    eps = 1e-9 * (1.0 + np.abs(lo) + np.abs(hi))
    lo, hi = lo - eps, hi + eps
    out = np.zeros(P)
    for owner, pts in _candidate_chunks(box_lo[:, pre], box_hi[:, pre]):
        rest = pts @ H[:, pre].T  # (T, R)
        rlo, rhi = lo[owner] - rest, hi[owner] - rest
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = rlo / a, rhi / a
        pos, neg = a > 0, a < 0
        low = np.max(np.where(pos, t1, np.where(neg, t2, -np.inf)), axis=1)
        up = np.min(np.where(pos, t2, np.where(neg, t1, np.inf)), axis=1)
        zero = ~(pos | neg)
        ok = np.all(~zero | ((rlo <= 0) & (rhi >= 0)), axis=1)
        first = np.maximum(np.ceil(low), box_lo[owner, line])
        last = np.minimum(np.floor(up), box_hi[owner, line])
        out += np.bincount(owner, weights=np.where(ok, np.maximum(last - first + 1, 0), 0),
                           minlength=P)
    return out
