"""Candidate generation: the (cell, target set) pairs the cover decision examines.

The index boxes of the targets a cell can reach (:func:`index_boxes`, :func:`anchor_box`) and,
for a square B, the exact necessary condition on a block's anchor (:func:`candidate_anchors`,
enumerated from one template of offsets per decoupled block); :func:`candidate_counts` counts
them without the product of the blocks, for :mod:`counting`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrays import ranges
from .partition import Grid
from .system import LinearSystem
from .target_sets import TargetSets
from .zonotope import zonotope_normals


def _exact_candidates(system: LinearSystem) -> bool:
    """Candidates from the exact anchor parallelotope (square B); else the reachable box."""
    return system.square


def candidate_anchors(grid: Grid, system: LinearSystem, targets: TargetSets, f: int,
                      z0: np.ndarray, radius: np.ndarray, tol: float, a_lo: np.ndarray,
                      a_hi: np.ndarray):
    """Candidate target sets of family ``f`` for every cell, in chunks: the anchors of
    :func:`anchor_box` (lattice units ``a_lo``, ``a_hi``), and for a square B only those that
    pass the exact necessary condition below.

    A block can cover a cell only if the cell's image P lies in the bounding box of the union
    of the members' Pre sets. With ``D = B^-1 diag(width)`` that box is ``h(anchor) +
    [min_j D o_j - z_upper, max_j D o_j - z_lower]`` (o_j the block's offsets), so the
    condition is ``D a in [lo, hi]`` for a box of the same size for every cell: the anchors a
    are the integer points of a parallelotope. They are enumerated from one template of offsets
    (:func:`_anchor_template`) around ``floor(D^-1 centre)`` and filtered exactly per cell
    (:func:`_template_query`), instead of enumerating the parallelotope's bounding box (30x more
    on UAV 3D). When D is block diagonal (decoupled axes) the condition and the anchor box are
    conjunctions over the blocks, so a cell's anchors are the product of its anchors per block,
    each found with its own small template (:func:`_block_lists`). For a single cell (one
    offset) the condition is the whole test of :func:`_decide_shape` (up to its rounding slack),
    so its candidates are about the enabled pairs.

    Parameters
    ----------
    grid, system, targets, f
    z0 : (C, K) images of the cell centres; radius : (K,) half-size of the cells' images.
    tol : the numerical zero of the decisions.
    a_lo, a_hi : (C, n) int64 anchor boxes in lattice units.

    Yields
    ------
    owner : (k,) int64 index into the C cells; anchors : (k, n) int64 anchors (cell units);
    scanned : int, the most template offsets (or box points) the chunk held at once, for the
        memory estimate of :mod:`budget`. Owners come in no particular order.
    """
    t = targets.stride
    if not _exact_candidates(system):
        for owner, anchors in _candidate_chunks(a_lo, a_hi):
            yield owner, anchors * t, len(owner)
        return
    query = _anchor_query(grid, system, targets, f, z0, radius, tol)
    if query is None:
        return
    Ds, kr, base, resid, comps = query
    if len(comps) == 1:
        tmpl = _anchor_template(Ds, kr)
        if len(tmpl):
            for own, anchors, scanned in _one_block(_Groups.of(tmpl @ Ds.T, kr, resid), tmpl,
                                                    base, a_lo, a_hi):
                yield own, anchors * t, scanned
        return
    lists, held = _block_lists(Ds, kr, base, resid, comps, a_lo, a_hi)
    cnt = np.prod(np.array([x[4] for x in lists]), axis=0)
    for s0, s1 in _spans(cnt):
        own, local = _product_index(cnt[s0:s1])
        own += s0
        anchors = base[own]
        for V, tmpl, rows, ptr, counts in reversed(lists):  # mixed radix, the last fastest
            c = counts[own]
            anchors[:, V] += tmpl[rows[ptr[own] + local % c]]
            local //= c
        yield own, anchors * t, max(held, len(own))


def candidate_counts(grid: Grid, system: LinearSystem, targets: TargetSets, f: int,
                     z0: np.ndarray, radius: np.ndarray, tol: float, a_lo: np.ndarray,
                     a_hi: np.ndarray, limit: float) -> tuple[np.ndarray, int] | None:
    """(C,) candidates of each cell that :func:`candidate_anchors` yields, and the most offsets
    one of its chunks holds, without the product of the blocks; None when finding them would
    examine more than ``limit`` template offsets (or B is wide: the box count is exact)."""
    if not _exact_candidates(system):
        return None
    query = _anchor_query(grid, system, targets, f, z0, radius, tol)
    if query is None:
        return np.zeros(len(z0), np.int64), 0
    Ds, kr, base, resid, comps = query
    templates = [_anchor_template(Ds[np.ix_(R, V)], kr[R]) for R, V in comps]
    if any(len(tm) == 0 for tm in templates):
        return np.zeros(len(z0), np.int64), 0
    groups = [_Groups.of(tm @ Ds[np.ix_(R, V)].T, kr[R], resid[:, R])
              for tm, (R, V) in zip(templates, comps)]
    if sum(g.cost for g in groups) > limit:
        return None
    if len(comps) == 1:
        counts, held = np.zeros(len(z0), np.int64), 0
        for own, _, scanned in _one_block(groups[0], templates[0], base, a_lo, a_hi):
            counts += np.bincount(own, minlength=len(z0))
            held = max(held, scanned)
        return counts, held
    lists, held = _block_lists(Ds, kr, base, resid, comps, a_lo, a_hi, templates, groups)
    cnt = np.prod(np.array([x[4] for x in lists]), axis=0)
    return cnt, max(held, min(int(cnt.sum()), max(CHUNK_CANDIDATES, int(cnt.max(initial=0)))))


def _anchor_query(grid: Grid, system: LinearSystem, targets: TargetSets, f: int,
                  z0: np.ndarray, radius: np.ndarray, tol: float):
    """The condition ``|Ds (a - base) - resid| <= kr`` of :func:`candidate_anchors` (square B):
    ``(Ds, kr, base, resid, blocks)``, or None when no cell can have a candidate."""
    t = targets.stride
    offs = targets.block_offsets(f)
    D = np.linalg.solve(system.B, np.diag(grid.width))
    Ds = D * t  # z-step of one lattice step
    Do = offs @ D.T
    zlo, zhi = system.z_box
    h0 = system.h(grid.lower + grid.width / 2)  # h of the cell with index 0
    lo = z0 + radius + zlo - h0 - Do.max(axis=0) - tol
    hi = z0 - radius + zhi - h0 - Do.min(axis=0) + tol
    mid = (lo + hi) / 2
    kr = (zhi - zlo - 2 * radius + Do.max(axis=0) - Do.min(axis=0)) / 2 + tol  # every cell's
    if len(lo) == 0 or np.any(kr < 0):
        return None
    # Rounding of D a against h(c) of the decisions: a wider box keeps every candidate.
    kr = kr + 1e-9 * (1.0 + np.abs(mid).max() + np.abs(kr).max())
    base = np.floor(np.linalg.solve(Ds, mid.T).T).astype(np.int64)
    resid = mid - base @ Ds.T  # (C, n) centre relative to D base: D times a point of [0, 1)^n
    return Ds, kr, base, resid, _components(Ds)


def _one_block(groups: _Groups, tmpl: np.ndarray, base: np.ndarray, a_lo: np.ndarray,
               a_hi: np.ndarray):
    """The anchors ``base + tmpl_k`` of :func:`_template_query` inside the anchor boxes: yields
    (owner, anchors in lattice units, scanned)."""
    for own, k, scanned in _template_query(groups):
        anchors = base[own] + tmpl[k]
        inside = np.all((anchors >= a_lo[own]) & (anchors <= a_hi[own]), axis=1)
        yield own[inside], anchors[inside], scanned


def _block_lists(Ds: np.ndarray, kr: np.ndarray, base: np.ndarray, resid: np.ndarray,
                 comps: list, a_lo: np.ndarray, a_hi: np.ndarray, templates=None, groups=None):
    """Per block (rows R, columns V) of a block-diagonal Ds, every cell's anchor offsets on the
    block's axes: a list of ``(V, tmpl, rows, ptr, counts)`` (cell p's offsets are
    ``tmpl[rows[ptr_p:ptr_p + counts_p]]``) and the most offsets held at once."""
    lists, held = [], 0
    C = len(resid)
    for b, (R, V) in enumerate(comps):
        Db = Ds[np.ix_(R, V)]
        tmpl = _anchor_template(Db, kr[R]) if templates is None else templates[b]
        if len(tmpl) == 0:
            z = np.zeros(C, np.int64)
            lists.append((V, np.zeros((1, len(V)), np.int64), z, z, z))
            continue
        g = _Groups.of(tmpl @ Db.T, kr[R], resid[:, R]) if groups is None else groups[b]
        owner, rows = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        sub = (base[:, V], a_lo[:, V], a_hi[:, V])
        for own, k, scanned in _template_query(g):
            anchors = sub[0][own] + tmpl[k]
            inside = np.all((anchors >= sub[1][own]) & (anchors <= sub[2][own]), axis=1)
            owner.append(own[inside])
            rows.append(k[inside])
            held = max(held, scanned)
        owner, rows = np.concatenate(owner), np.concatenate(rows)
        counts = np.bincount(owner, minlength=C)
        lists.append((V, tmpl, rows[np.argsort(owner, kind="stable")],
                      np.concatenate([[0], np.cumsum(counts)[:-1]]), counts))
        held = max(held, 2 * sum(len(x[2]) for x in lists))
    return lists, held


def _components(Ds: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The blocks of a (permuted) block-diagonal square matrix: (rows, columns) of each
    connected component of its nonzero pattern (exact zeros only), in order of first column."""
    n = Ds.shape[1]
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            a = parent[a]
        return a

    for row in Ds != 0:
        cols = np.flatnonzero(row)
        for v in cols[1:]:
            parent[find(int(v))] = find(int(cols[0]))
    roots = [find(v) for v in range(n)]
    out = []
    for r in dict.fromkeys(roots):
        V = np.array([v for v in range(n) if roots[v] == r])
        R = np.flatnonzero((Ds[:, V] != 0).any(axis=1))
        out.append((R, V))
    if any(len(R) != len(V) for R, V in out):  # not square blocks (a zero row or column)
        return [(np.arange(len(Ds)), np.arange(n))]
    return out


def _product_index(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(owner, local index) of ``counts`` consecutive ranges: ``repeat(arange, counts)`` and
    ``0 .. counts_p - 1`` within each."""
    owner = np.repeat(np.arange(len(counts)), counts)
    local = np.arange(len(owner), dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, local


#: Query boxes of cells whose residues agree to this share of the query half-width ``kr`` on
#: every axis are merged into one scan of the template (:func:`_template_query`).
GROUP_SHARE = 1 / 8


@dataclass(frozen=True, eq=False)
class _Groups:
    """The cells of :func:`_template_query` in groups of nearly equal residues.

    Parameters
    ----------
    Dt : (T, n) template offsets in z units, sorted by axis ``key``; order : (T,) their rows
        in the template; kr : (n,); resid : (C, n).
    group : (C,) group of each cell; by_group : (C,) cells in group order; gstart, gend : (G,)
        each group's slice of by_group.
    qlo, qhi : (G, n) the union query box of each group (widened by the rounding slack);
    first, runs : (G,) its run in the template sorted by ``key``.
    cost : int, offsets the query examines at most (group runs, then each cell its group's).
    """

    Dt: np.ndarray
    order: np.ndarray
    key: int
    kr: np.ndarray
    resid: np.ndarray
    group: np.ndarray
    by_group: np.ndarray
    gstart: np.ndarray
    gend: np.ndarray
    qlo: np.ndarray
    qhi: np.ndarray
    first: np.ndarray
    runs: np.ndarray
    cost: int

    @classmethod
    def of(cls, Dt: np.ndarray, kr: np.ndarray, resid: np.ndarray) -> _Groups:
        C = len(resid)
        span = Dt.max(axis=0) - Dt.min(axis=0)
        key = int(np.argmin(kr / np.maximum(span, 1e-300)))
        order = np.argsort(Dt[:, key], kind="stable")
        Dt = Dt[order]
        cell_box = np.floor(resid / (GROUP_SHARE * kr)).astype(np.int64)
        _, group = np.unique(cell_box, axis=0, return_inverse=True)
        group = group.reshape(-1)
        by_group = np.argsort(group, kind="stable")
        gstart = np.flatnonzero(np.concatenate([[True], np.diff(group[by_group]) != 0]))
        gend = np.append(gstart[1:], C)
        rs = resid[by_group]
        slack = 1e-9 * (1.0 + np.abs(Dt).max() + np.abs(resid).max() + kr.max())
        qlo = np.minimum.reduceat(rs, gstart, axis=0) - kr - slack
        qhi = np.maximum.reduceat(rs, gstart, axis=0) + kr + slack
        dk = np.ascontiguousarray(Dt[:, key])
        first = np.searchsorted(dk, qlo[:, key], side="left")
        runs = np.searchsorted(dk, qhi[:, key], side="right") - first
        cost = int(runs.sum() + (runs * (gend - gstart)).sum())
        return cls(Dt, order, key, kr, resid, group, by_group, gstart, gend, qlo, qhi, first,
                   runs, cost)


def _template_query(g: _Groups):
    """Every (cell p, template row k) with ``|Dt_k - resid_p| <= kr`` (all axes), in chunks.

    A plain scan reads, per cell, the run of the template sorted by its most selective axis and
    tests the others: ~1e8 offsets per family on UAV 3D for ~1e6 kept. Here cells whose residues
    fall in one box of side ``GROUP_SHARE * kr`` (on lattice systems they take few values) share
    ONE scan with the union of their query boxes (widened by a rounding slack, so it only ever
    keeps more), and each cell then tests only its group's kept offsets, with the exact test
    above: the pairs are exactly those of the plain scan, at about the cost of the kept ones.
    Every chunk examines at most ``CHUNK_CANDIDATES`` offsets (or one group's or cell's, if it
    alone has more).

    Yields
    ------
    own : (k,) int64 cells; k : (k,) int64 template rows; scanned : int, the most offsets the
    chunk held at once.
    """
    Dt, kr, resid, runs = g.Dt, g.kr, g.resid, g.runs
    for g0, g1 in _spans(runs):
        gown = np.repeat(np.arange(g0, g1), runs[g0:g1])
        k = ranges(g.first[g0:g1], runs[g0:g1])
        ok = np.all((Dt[k] >= g.qlo[gown]) & (Dt[k] <= g.qhi[gown]), axis=1)
        scan_groups = len(k)
        glen = np.bincount(gown[ok] - g0, minlength=g1 - g0)
        gk = k[ok]
        del gown, k, ok
        gptr = np.concatenate([[0], np.cumsum(glen)[:-1]])
        cells = g.by_group[g.gstart[g0]:g.gend[g1 - 1]]  # the cells of these groups
        local = g.group[cells] - g0  # their group among these (group ids are 0..G-1)
        cnt = glen[local]
        for s, e in _spans(cnt):
            own = np.repeat(cells[s:e], cnt[s:e])
            kk = gk[ranges(gptr[local[s:e]], cnt[s:e])]
            d = Dt[kk]
            d -= resid[own]
            np.abs(d, out=d)
            keep = np.all(d <= kr, axis=1)
            scanned = max(scan_groups, len(kk))
            del d
            yield own[keep], g.order[kk[keep]], scanned


def _spans(sizes: np.ndarray):
    """Consecutive ``(start, end)`` slices of ``sizes`` summing to at most ``CHUNK_CANDIDATES``
    (or one item, if it alone has more)."""
    cum = np.concatenate([[0], np.cumsum(sizes)])
    start, N = 0, len(sizes)
    while start < N:
        end = int(np.searchsorted(cum, cum[start] + CHUNK_CANDIDATES, side="right")) - 1
        end = min(max(end, start + 1), N)
        yield start, end
        start = end


def _anchor_template(Ds: np.ndarray, kr: np.ndarray) -> np.ndarray:
    """(T, n) integer offsets t with ``|Ds (t - f)| <= kr`` for some f in [0, 1]^n.

    That is ``Ds t`` in the zonotope ``[-kr, kr] ⊕ Ds [0, 1]^n``, tested exactly by its facet
    normals (:func:`zonotope_normals`) on the integer points of its bounding box in t.
    """
    n = len(kr)
    arad = np.abs(np.linalg.inv(Ds)) @ kr
    _, pts = box_points(np.ceil(-arad - 1e-9)[None].astype(np.int64),
                        np.floor(arad + 1 + 1e-9)[None].astype(np.int64))
    gens = np.hstack([np.diag(np.maximum(kr, 1e-300)), Ds / 2])
    nu = zonotope_normals(gens)
    centre = Ds @ np.full(n, 0.5)
    support = np.abs(nu @ gens).sum(axis=1)
    slack = 1e-9 * (1.0 + support.max())
    ok = np.ones(len(pts), bool)
    for start in range(0, len(pts), 100_000):  # bounded temporaries
        d = (pts[start:start + 100_000] @ Ds.T - centre) @ nu.T
        ok[start:start + 100_000] = np.all(np.abs(d) <= support + slack, axis=1)
    return pts[ok]


def index_boxes(grid: Grid, system: LinearSystem, centre: np.ndarray, z0: np.ndarray,
                radius: np.ndarray, tol: float) -> tuple[np.ndarray, ...]:
    """(P, n) int64 index boxes of the candidate targets of each cell: the cells whose centres
    lie in the forward reachable box ``A Q + B U + q`` (``idx_lo, idx_hi``, for blocks of more
    than one cell) and the tighter :func:`_single_target_box` (``stp_lo, stp_hi``, for single
    cells). Shared by the build and the estimate of :mod:`budget`, so both count the same
    candidates."""
    rlo, rhi = system.reach_box(centre, grid.width[None] / 2)  # (1, n): the same for all
    slack = 1e-9
    idx_lo = np.ceil((rlo - grid.lower) / grid.width - 0.5 - slack).astype(np.int64)
    idx_hi = np.floor((rhi - grid.lower) / grid.width - 0.5 + slack).astype(np.int64)
    idx_lo = np.maximum(idx_lo, 0)
    idx_hi = np.minimum(idx_hi, grid.shape - 1)
    stp_lo, stp_hi = _single_target_box(grid, system, z0, radius, tol, idx_lo, idx_hi)
    return idx_lo, idx_hi, stp_lo, stp_hi


def anchor_box(grid: Grid, targets: TargetSets, f: int,
               boxes: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(P, n) inclusive boxes of the candidate anchors of family ``f``, in lattice units (an
    empty box has ``hi < lo`` on some axis): the blocks of shape s with a member in the index box
    of :func:`index_boxes` (single cells: the single-target box)."""
    idx_lo, idx_hi, stp_lo, stp_hi = boxes
    s = np.asarray(targets.shapes[f], np.int64)
    t = targets.stride
    lo_f, hi_f = (stp_lo, stp_hi) if np.all(s == 1) else (idx_lo, idx_hi)
    a_lo = -(-np.maximum(lo_f - s + 1, 0) // t)  # anchors on the lattice, in lattice units
    a_hi = np.minimum(hi_f, grid.shape - s) // t
    return a_lo, a_hi


#: Candidate (cell, anchor) pairs materialized at once (bounds memory on 6-D grids).
CHUNK_CANDIDATES = 4_000_000


def _candidate_chunks(a_lo: np.ndarray, a_hi: np.ndarray):
    """:func:`box_points` of the per-cell anchor boxes, in chunks of consecutive cells with at
    most ``CHUNK_CANDIDATES`` points each (or one cell, if it alone has more). Owners index the
    full cell list, so the chunks concatenate to ``box_points(a_lo, a_hi)``."""
    counts = np.prod(np.maximum(a_hi - a_lo + 1, 0), axis=1)
    cum = np.concatenate([[0], np.cumsum(counts)])
    start, N = 0, len(counts)
    while start < N:
        end = int(np.searchsorted(cum, cum[start] + CHUNK_CANDIDATES, side="right")) - 1
        end = min(max(end, start + 1), N)
        owner, pts = box_points(a_lo[start:end], a_hi[start:end])
        if len(owner):
            yield owner + start, pts
        start = end


def _single_target_box(grid: Grid, system: LinearSystem, z0: np.ndarray, radius: np.ndarray,
                       tol: float, idx_lo: np.ndarray, idx_hi: np.ndarray):
    """Index boxes that contain every single-cell target enabled in each cell.

    Square B: the cell lies in Pre(c) iff ``h(c) = B^-1 (c - q)`` lies in the box
    ``K = [z0 + r + u_lo - tol, z0 - r + u_hi + tol]`` (the test of :func:`_decide_shape`), so c
    lies in ``q + B K``, whose bounding box is far smaller than the forward reachable box on
    sheared (lumped) systems. Wide B: the reachable box itself. Only a candidate filter: every
    pair in it is still decided exactly.
    """
    if not system.square:
        return idx_lo, idx_hi
    zlo, zhi = system.z_box
    kc = z0 + (zlo + zhi) / 2
    kr = (zhi - zlo) / 2 - radius + tol  # (n,): the same for every cell
    if np.any(kr < 0):  # no cell fits into any Pre set
        return idx_lo, idx_lo - 1
    mid = kc @ system.B.T + system.q
    rad = np.abs(system.B) @ kr
    slack = 1e-7  # in cells: rounding of c = q + B h(c)
    lo = np.ceil((mid - rad - grid.lower) / grid.width - 0.5 - slack).astype(np.int64)
    hi = np.floor((mid + rad - grid.lower) / grid.width - 0.5 + slack).astype(np.int64)
    return np.maximum(lo, idx_lo), np.minimum(hi, idx_hi)


def box_points(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All integer points of the boxes ``[lo_p, hi_p]`` (inclusive), vectorized.

    Parameters
    ----------
    lo, hi : (P, n) int64.

    Returns
    -------
    owner : (T,) int64, the box of each point; points : (T, n) int64, in C order per box.
    """
    ext = np.maximum(hi - lo + 1, 0)
    counts = np.prod(ext, axis=1)
    owner = np.repeat(np.arange(len(lo)), counts)
    local = np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(np.cumsum(counts) - counts,
                                                                      counts)
    pts = np.empty((len(owner), lo.shape[1]), np.int64)
    e = ext[owner]
    for a in range(lo.shape[1] - 1, -1, -1):  # mixed-radix decode, last axis fastest
        pts[:, a] = lo[owner, a] + local % e[:, a]
        local = local // e[:, a]
    return owner, pts
