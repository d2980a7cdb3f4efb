"""Enabled actions, decided exactly, and the sub-partition induced by the c* rule.

Action r is enabled in cell Q_i iff ``Q_i ⊆ ∪_{c in C_r} Pre(c)`` (paper, eq. contained-in-pre).
In the coordinates z = G x (module :mod:`system`) each Pre(c) is an axis-aligned box and the cell
is the zonotope ``G Q_i``. The box faces cut the zonotope's bounding box into at most
``(2m+1)^n`` elementary boxes, each inside the union (with a *first* covering box = the c* of its
points) or outside it. The cell is covered iff no uncovered elementary box meets the zonotope's
interior, and the sub-regions Q_{i,l} are the first-cover indices of the elementary boxes that do.
"Meets the interior" is exact: an open box E meets zonotope Z iff ``centre(E) - centre(Z)`` lies in
the interior of the zonotope ``E ⊕ Z``, whose facet normals are the normals of every n-1 of its
generators (the axes and the columns of G diag(half width)). Everything is vectorized over
(cell, target set) pairs; the vertex filters of docs/design.md are subsumed (their cases are decided
by the same arrays at no extra cost).

A wide (lumped) input matrix changes nothing here: its Pre sets are zonotopes, boxes in the
coordinates z = G x of :mod:`system` with G of shape K x n (K facet normals), the cell's image is
a flat zonotope in R^K, and the elementary-box argument holds verbatim as long as no box face
contains the image's affine hull: then every uncovered part of the cell with volume meets an open
elementary box. A face ``z_k = const`` contains the hull only where row k of G is zero (a
singular A or A^T; a singular A with no zero row, e.g. rank one, gives an oblique flat image,
which needs nothing more). Along such an axis the image is a point, so a Pre box holds part of
it only if its closed interval holds that point (with the numerical zero): those axes are
decided first and the union question asked in the others (:func:`_point_axes_cover`). Before
this, the degenerate axis made every elementary box thin, none counted as solid, and such pairs
were called covered with no sub-region. Where ``(2m+1)^K`` elementary boxes per pair would be
too many (``MAX_ELEMENTARY``) the pairs the vertex filters leave open are decided by LP polytope
difference instead.

Tolerance (documented): a cell counts as covered when the cell shrunk by ``SHRINK`` (1e-9) of its
width on every side is covered; comparisons use a numerical zero of ``NUM_TOL`` (1e-12) relative
to the coordinates' scale. Exact tilings (Example 1: Pre sets meeting exactly on cell borders) are
therefore accepted, and a gap thinner than ~1e-9 of a cell is ignored.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .arrays import ranges
from .pair_cover import GreedyTables, greedy_tables, pair_cover
from .partition import Grid
from .system import LinearSystem
from .target_sets import TargetSets
from .zonotope import zonotope_normals

SHRINK = 1e-9
NUM_TOL = 1e-12
#: Elementary-box tests per pair above which a union is decided by LP instead (wide lumped
#: systems with many facets, where ``(2m+1)^K`` explodes).
MAX_ELEMENTARY = 200_000
#: Elementary-box tests (or single-cell pairs) decided at once: bounds the temporaries to about
#: 200 B per test (budget.actions_estimate), ~200 MB.
CHUNK_ELEMENTS = 1_000_000


@dataclass(frozen=True, eq=False)
class EnabledActions:
    """Enabled (cell, target set) pairs with their sub-region reference cells.

    Parameters
    ----------
    choice_state : (C,) int64, cell of each choice, sorted by cell then target id.
    choice_action : (C,) int64, target-set id.
    sub_ptr : (C+1,) int64; sub-regions of choice c are ``sub_refs[sub_ptr[c]:sub_ptr[c+1]]``.
    sub_refs : (sum L,) int64, reference cell of each sub-region, increasing (c* order).
    candidates : int, (cell, target) pairs examined.
    """

    choice_state: np.ndarray
    choice_action: np.ndarray
    sub_ptr: np.ndarray
    sub_refs: np.ndarray
    candidates: int = 0

    @property
    def n_choices(self) -> int:
        return len(self.choice_state)

    @property
    def L(self) -> np.ndarray:
        """(C,) number of sub-regions L_r of each choice."""
        return np.diff(self.sub_ptr)


def enabled_actions(grid: Grid, system: LinearSystem, targets: TargetSets,
                    active: np.ndarray) -> EnabledActions:
    """Decide every enabled action of every active (non-absorbing) cell.

    Parameters
    ----------
    grid, system, targets
    active : (N,) bool, cells that get actions (not goal, not unsafe).
    """
    cells = np.flatnonzero(active)
    n = grid.ndim
    G = system.G  # (K, n): K = n for a square B, the facet count of B U for a wide one
    half_in = grid.width * (0.5 - SHRINK)
    centre = grid.centres(cells)
    z0 = centre @ G.T
    radius = np.abs(G) @ half_in
    vertices = np.array(list(itertools.product([-1.0, 1.0], repeat=n))) * half_in @ G.T
    tol = numerical_zero(float(np.abs(z0).max(initial=0.0)), radius)
    point = point_axes(radius, tol)
    normals = facet_normals(G[~point], half_in)
    support_q = np.abs(normals @ (G[~point] * half_in)).sum(axis=1)
    boxes = index_boxes(grid, system, centre, z0, radius, tol)
    tables = greedy_tables(G * half_in) if _closed_form_pairs(system) else None

    parts = []
    n_candidates = 0
    for f in range(len(targets.shapes)):
        a_lo, a_hi = anchor_box(grid, targets, f, boxes)
        for owner, anchors, _ in candidate_anchors(grid, system, targets, f, z0, radius, tol,
                                                   a_lo, a_hi):
            n_candidates += len(owner)
            parts.extend(_decide_shape(grid, system, targets, f, cells, owner, anchors, centre,
                                       z0, radius, vertices, normals, support_q, tol, point,
                                       tables))
    if not parts:
        z = np.zeros(0, np.int64)
        return EnabledActions(z, z, np.zeros(1, np.int64), z, n_candidates)
    state = np.concatenate([p[0] for p in parts])
    action = np.concatenate([p[1] for p in parts])
    m_max = max(p[2].shape[1] for p in parts)
    used = np.concatenate([_pad(p[2], m_max, False) for p in parts])
    flat = np.concatenate([_pad(p[3], m_max, -1) for p in parts])
    order = np.lexsort((action, state))
    used, flat = used[order], flat[order]
    sub_ptr = np.concatenate([[0], np.cumsum(used.sum(axis=1))]).astype(np.int64)
    return EnabledActions(choice_state=state[order], choice_action=action[order],
                          sub_ptr=sub_ptr, sub_refs=flat[used], candidates=n_candidates)


def _decide_shape(grid: Grid, system: LinearSystem, targets: TargetSets, f: int,
                  cells: np.ndarray, owner: np.ndarray, anchors: np.ndarray, centre: np.ndarray,
                  z0: np.ndarray, radius: np.ndarray, vertices: np.ndarray,
                  normals: np.ndarray, support_q: np.ndarray, tol: float,
                  point: np.ndarray, tables: GreedyTables | None = None) -> list[tuple]:
    """Decide the candidate pairs (cell ``cells[owner]``, target set of family ``f`` anchored
    at ``anchors``); returns the enabled ones as (states, target ids, used, member cells).
    ``point`` (K,) bool: the axes along which the cells' images are points
    (:func:`point_axes`); ``normals`` and ``support_q`` live in the other axes. ``tables``:
    two-cell blocks are decided by the closed-form test of :mod:`pair_cover` (None: by the
    elementary-box test)."""
    parts = []
    G, K = system.G, len(system.G)
    offs = targets.block_offsets(f)
    m = len(offs)
    closed = m == 2 and tables is not None and not point.any()
    lp, step, sub = decision_plan(m, K - int(point.sum()), grid.ndim, len(normals))
    if closed:
        step = closed_form_step(K)
    for start in range(0, len(owner), step):
        own = owner[start:start + step]
        anc = anchors[start:start + step]
        members = anc[:, None, :] + offs[None]
        flat = grid.flat_index(members)
        blo, bhi = system.pre_box(grid.lower + (members + 0.5) * grid.width)
        if m == 1:
            q0 = z0[own][:, None, :]
            ok = np.all((blo <= q0 - radius + tol) & (q0 + radius <= bhi + tol), axis=-1)
            used = ok
            enabled = ok[:, 0]
        elif closed:
            enabled, used = pair_cover(z0[own], radius, blo, bhi, tables, normals, support_q,
                                       tol)
        elif lp:
            enabled, used = _lp_cover(centre[own], grid.width, G, z0[own], radius,
                                      vertices, blo, bhi, tol)
        elif point.any():
            enabled, used = _point_axes_cover(z0[own], radius, vertices, blo, bhi, normals,
                                              support_q, tol, sub, point)
        else:
            enabled, used = _filtered_cover(z0[own], radius, vertices, blo, bhi, normals,
                                            support_q, tol, sub)
        keep = np.flatnonzero(enabled)
        if len(keep):
            parts.append((cells[own[keep]], targets.ids(f, anc[keep]), used[keep],
                          flat[keep]))
    return parts


def _closed_form_pairs(system: LinearSystem) -> bool:
    """Two-cell target sets are decided in closed form (:mod:`pair_cover`) when B is square:
    the cell's image is then a parallelotope with n generators."""
    return system.square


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


def closed_form_step(K: int) -> int:
    """Pairs per chunk of the closed-form test: a pair crosses at most 2K facets of K1, each
    with ``2K (K + 1)`` greedy steps, so a chunk holds about ``CHUNK_ELEMENTS`` of them at
    worst (8 bytes and three temporaries each)."""
    return max(1, CHUNK_ELEMENTS // (4 * K * (K + 1)))


#: Facets of its first box a pair's cell crosses, as charged by :func:`closed_form_ops`: at
#: most 2K, but a cell next to both members' Pre sets crosses one or two; with 2 the work
#: estimate is 1.5-3.3x the measured time on spacecraft and UAV 3D MTP (benchmarks/README.md,
#: "Build estimate"), with 2K it was 10-30x.
CROSSED_FACETS = 2


def closed_form_ops(K: int) -> float:
    """Elementary operations per pair of the closed-form test (for :mod:`budget`): the box
    tests plus, per crossed facet (``CROSSED_FACETS``), ``2K (K + 1)`` greedy steps of 4
    operations."""
    return 24.0 * K + CROSSED_FACETS * 2 * K * (K + 1) * 4.0


def point_axes(radius: np.ndarray, tol: float) -> np.ndarray:
    """(K,) bool: the z axes along which a cell's image ``G Q`` is a point (to the numerical
    zero): the zero rows of G, which a singular A (or A^T) gives."""
    return radius <= tol


def _point_axes_cover(z0: np.ndarray, radius: np.ndarray, vertices: np.ndarray,
                      blo: np.ndarray, bhi: np.ndarray, normals: np.ndarray,
                      support_q: np.ndarray, tol: float, sub: int,
                      point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_filtered_cover` for images that are points along the ``point`` axes.

    Along such an axis every point of the image has the same coordinate, so a Pre box holds
    part of the image only if it holds that coordinate: the closed test (with the numerical
    zero), as for single cells. Boxes that fail it are emptied, and the union question is asked
    in the other axes, where no box face contains the image's affine hull (a hull inside
    ``z_k = const`` needs row k of G to be zero), so the elementary-box argument holds there.
    With no other axis the image is one point: covered iff some box holds it.
    """
    zp, rp = z0[:, None, point], radius[point]
    holds = np.all((blo[..., point] <= zp - rp + tol) & (zp + rp <= bhi[..., point] + tol),
                   axis=-1)  # (P, m)
    keep = ~point
    if not keep.any():
        first = np.argmax(holds, axis=1)
        used = holds & (np.arange(holds.shape[1]) == first[:, None])
        return holds.any(axis=1), used
    blo = np.where(holds[..., None], blo[..., keep], np.inf)
    bhi = np.where(holds[..., None], bhi[..., keep], -np.inf)
    return _filtered_cover(z0[:, keep], radius[keep], vertices[:, keep], blo, bhi, normals,
                           support_q, tol, sub)


def facet_normals(G: np.ndarray, half_in: np.ndarray) -> np.ndarray:
    """(Kn, K) unit facet normals of ``box ⊕ G Q`` (Q the shrunk cell, half widths ``half_in``)
    for the interior test of :func:`cover_and_subregions`."""
    if len(G) == 0:  # the image is a point (A = 0): no interior test
        return np.zeros((0, 0))
    return zonotope_normals(np.hstack([np.eye(len(G)), G * half_in]))


def decision_plan(m: int, K: int, ndim: int, n_normals: int) -> tuple[bool, int, int]:
    """How pairs with an m-cell block are decided: (by LP?, pairs per chunk, pairs per
    elementary-box call). A chunk holds about ``CHUNK_ELEMENTS`` Pre-box coordinates and vertex
    tests (``m * 2^ndim`` per pair, one for a single cell); the pairs the vertex filters leave
    open go to :func:`cover_and_subregions` in pieces of about ``CHUNK_ELEMENTS`` elementary-box
    tests, ``(2m+1)^K * max(m, n_normals)`` per pair."""
    elementary = (2 * m + 1) ** K * max(m, n_normals)
    lp = m > 1 and K > ndim and elementary > MAX_ELEMENTARY  # square systems: never
    per_pair = 1 if m == 1 else m * 2 ** ndim
    sub = 1 if m == 1 or lp else max(1, CHUNK_ELEMENTS // elementary)
    return lp, max(1, CHUNK_ELEMENTS // per_pair), sub


def numerical_zero(z0_absmax: float, radius: np.ndarray) -> float:
    """The numerical zero of the tests: ``NUM_TOL`` times the scale of the z coordinates
    (``z0_absmax`` = the largest ``|G x|`` over the active cells' centres)."""
    return NUM_TOL * (1.0 + z0_absmax + float(radius.max(initial=0.0)))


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


#: Generator subsets beyond which :func:`zonotope_volume` gives up (returns inf).
MAX_VOLUME_TERMS = 200_000


def zonotope_volume(gens: np.ndarray) -> float:
    """Volume of the zonotope ``{gens @ t : |t| <= 1}`` (gens (n, p)): ``2^n`` times the sum of
    ``|det|`` over every n columns; inf when there are more than ``MAX_VOLUME_TERMS``."""
    n, p = gens.shape
    from math import comb  # noqa: PLC0415

    if comb(p, n) > MAX_VOLUME_TERMS:
        return float("inf")
    subsets = np.array(list(itertools.combinations(range(p), n)), np.int64)
    dets = np.linalg.det(np.moveaxis(gens[:, subsets], 1, 0))  # (S, n, n)
    return float(2.0 ** n * np.abs(dets).sum())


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


def keep_nearest(actions: EnabledActions, score: np.ndarray, k: int) -> EnabledActions:
    """Keep, per cell, the ``k`` choices with the lowest ``score`` (ties: lower target id).

    Parameters
    ----------
    actions : EnabledActions
    score : (C,) float, e.g. the distance of each choice's target set to the goal.
    k : int >= 1.
    """
    order = np.lexsort((actions.choice_action, score, actions.choice_state))
    state = actions.choice_state[order]
    first = np.searchsorted(state, state)  # index of the first choice of the same cell
    keep = np.sort(order[np.arange(len(order)) - first < k])
    L = actions.L[keep]
    refs = actions.sub_refs[ranges(actions.sub_ptr[keep], L)]
    return EnabledActions(choice_state=actions.choice_state[keep],
                          choice_action=actions.choice_action[keep],
                          sub_ptr=np.concatenate([[0], np.cumsum(L)]).astype(np.int64),
                          sub_refs=refs, candidates=actions.candidates)


def _filtered_cover(z0: np.ndarray, radius: np.ndarray, vertices: np.ndarray, blo: np.ndarray,
                    bhi: np.ndarray, normals: np.ndarray, support_q: np.ndarray,
                    tol: float, sub: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cover_and_subregions` behind the two cheap filters of docs/design.md: a vertex of the
    cell in no Pre set means not covered; the lowest-index Pre set covering the whole cell means
    covered with L = 1. Only the remaining pairs need the elementary-box test (``sub`` pairs at
    a time; default all)."""
    P, m, _ = blo.shape
    zv = z0[:, None, :] + vertices[None]  # (P, 2^n, n)
    in_box = np.all((zv[:, :, None] >= blo[:, None] - tol) & (zv[:, :, None] <= bhi[:, None] + tol),
                    axis=-1)  # (P, 2^n, m)
    reject = ~np.all(in_box.any(axis=2), axis=1)
    first_full = np.all((blo[:, 0] <= z0 - radius + tol) & (z0 + radius <= bhi[:, 0] + tol), -1)
    covered = first_full.copy()
    used = np.zeros((P, m), bool)
    used[first_full, 0] = True
    rest = np.flatnonzero(~reject & ~first_full)
    sub = sub or max(1, len(rest))
    for lo in range(0, len(rest), sub):  # pieces bound the elementary-box temporaries
        r = rest[lo:lo + sub]
        covered[r], used[r] = cover_and_subregions(z0[r], radius, blo[r], bhi[r], normals,
                                                   support_q, tol)
    return covered, used


def _lp_cover(xc: np.ndarray, width: np.ndarray, G: np.ndarray, z0: np.ndarray,
              radius: np.ndarray, vertices: np.ndarray, blo: np.ndarray, bhi: np.ndarray,
              tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Union containment by LP polytope difference (:mod:`geometry_check`), for the pairs the
    vertex filters of :func:`_filtered_cover` leave open; exact up to its documented tolerance.
    Slow (a few LPs per pair), used only where the elementary-box test would be too large."""
    from .geometry_check import lp_cover  # noqa: PLC0415 - it imports this module

    P, m, _ = blo.shape
    zv = z0[:, None, :] + vertices[None]
    in_box = np.all((zv[:, :, None] >= blo[:, None] - tol) & (zv[:, :, None] <= bhi[:, None] + tol),
                    axis=-1)
    reject = ~np.all(in_box.any(axis=2), axis=1)
    first_full = np.all((blo[:, 0] <= z0 - radius + tol) & (z0 + radius <= bhi[:, 0] + tol), -1)
    covered = first_full.copy()
    used = np.zeros((P, m), bool)
    used[first_full, 0] = True
    for p in np.flatnonzero(~reject & ~first_full):  # few pairs; each needs its own LPs
        covered[p], used[p] = lp_cover(xc[p] - width / 2, xc[p] + width / 2, G, blo[p], bhi[p])
    return covered, used


def cover_and_subregions(z0: np.ndarray, radius: np.ndarray, blo: np.ndarray, bhi: np.ndarray,
                         normals: np.ndarray, support_q: np.ndarray,
                         tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact union containment of zonotopes in unions of boxes, vectorized over pairs.

    Parameters
    ----------
    z0 : (P, n) zonotope centres; the zonotopes are ``z0 + Z0`` for one shared centred Z0.
    radius : (n,) half-size of Z0's bounding box.
    blo, bhi : (P, m, n) boxes, in the c* order.
    normals : (K, n) unit facet normals of ``box ⊕ Z0`` (see :func:`zonotope_normals`).
    support_q : (K,) support function of Z0 in each normal.
    tol : numerical zero.

    Returns
    -------
    covered : (P,) bool, the zonotope lies in the union of its m boxes.
    used : (P, m) bool, box j is the first cover of a part of the zonotope with volume.
    """
    P, m, n = blo.shape
    qlo, qhi = z0 - radius, z0 + radius
    bl = np.clip(blo.transpose(0, 2, 1), qlo[..., None], qhi[..., None])
    bh = np.clip(bhi.transpose(0, 2, 1), qlo[..., None], qhi[..., None])
    cuts = np.sort(np.concatenate([qlo[..., None], qhi[..., None], bl, bh], axis=-1), axis=-1)
    mids = (cuts[..., 1:] + cuts[..., :-1]) / 2  # (P, n, 2m+1)
    halfw = (cuts[..., 1:] - cuts[..., :-1]) / 2
    combos = np.array(list(itertools.product(range(2 * m + 1), repeat=n)), np.int64)  # (E, n)
    axes = np.arange(n)
    e = mids[:, axes, combos]  # (P, E, n)
    ew = halfw[:, axes, combos]
    solid = np.all(ew > tol, axis=-1)
    inside = np.all((e[:, :, None, :] > blo[:, None]) & (e[:, :, None, :] < bhi[:, None]), -1)
    first = np.where(inside.any(-1), inside.argmax(-1), m)  # (P, E); m = uncovered
    d = e - z0[:, None, :]
    reach = ew @ np.abs(normals).T + support_q  # support of E ⊕ Z0
    hits = solid & np.all(np.abs(d @ normals.T) < reach - tol, axis=-1)
    covered = ~np.any(hits & (first == m), axis=1)
    used = np.any(hits[:, :, None] & (first[:, :, None] == np.arange(m)), axis=1)
    return covered, used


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


def _pad(a: np.ndarray, width: int, fill) -> np.ndarray:
    if a.shape[1] == width:
        return a
    out = np.full((a.shape[0], width), fill, a.dtype)
    out[:, : a.shape[1]] = a
    return out
