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
(cell, target set) pairs; the vertex filters of DESIGN.md are subsumed (their cases are decided
by the same arrays at no extra cost).

A wide (lumped) input matrix changes nothing here: its Pre sets are zonotopes, boxes in the
coordinates z = G x of :mod:`system` with G of shape K x n (K facet normals), the cell's image is
a flat zonotope in R^K, and the elementary-box argument holds verbatim (no box face contains the
image's affine hull because A^T is invertible, so every uncovered part of the cell with volume
meets an open elementary box). Where ``(2m+1)^K`` elementary boxes per pair would be too many
(``MAX_ELEMENTARY``) the pairs the vertex filters leave open are decided by LP polytope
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

SHRINK = 1e-9
NUM_TOL = 1e-12
#: Elementary-box tests per pair above which a union is decided by LP instead (wide lumped
#: systems with many facets, where ``(2m+1)^K`` explodes).
MAX_ELEMENTARY = 200_000
#: Elementary-box tests processed at once (bounds peak memory, ~100 MB).
CHUNK_ELEMENTS = 4_000_000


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


@dataclass(frozen=True, eq=False)
class CellImages:
    """The active cells in the Pre coordinates z = G x, shared by candidates and decisions.

    Parameters
    ----------
    cells : (C,) int64 active cells; centre : (C, n) their centres.
    z0 : (C, K) images of the centres; radius : (K,) half-size of a shrunk cell's image.
    tol : float, the numerical zero ``NUM_TOL`` times the coordinates' scale.
    idx_lo, idx_hi : (C, n) index box of the cells the forward reachable box can reach.
    """

    cells: np.ndarray
    centre: np.ndarray
    z0: np.ndarray
    radius: np.ndarray
    tol: float
    idx_lo: np.ndarray
    idx_hi: np.ndarray


def cell_images(grid: Grid, system: LinearSystem, active: np.ndarray) -> CellImages:
    """:class:`CellImages` of the active cells (``active``: (N,) bool)."""
    cells = np.flatnonzero(active)
    G = system.G  # (K, n): K = n for a square B, the facet count of B U for a wide one
    half = grid.width / 2
    half_in = grid.width * (0.5 - SHRINK)
    centre = grid.centres(cells)
    z0 = centre @ G.T
    radius = np.abs(G) @ half_in
    scale = 1.0 + float(np.abs(z0).max(initial=0.0)) + float(radius.max())
    # Candidate reference cells: centres inside the forward reachable box A Q + B U + q.
    rlo, rhi = system.reach_box(centre, np.broadcast_to(half, centre.shape))
    slack = 1e-9
    idx_lo = np.ceil((rlo - grid.lower) / grid.width - 0.5 - slack).astype(np.int64)
    idx_hi = np.floor((rhi - grid.lower) / grid.width - 0.5 + slack).astype(np.int64)
    return CellImages(cells=cells, centre=centre, z0=z0, radius=radius, tol=NUM_TOL * scale,
                      idx_lo=np.maximum(idx_lo, 0), idx_hi=np.minimum(idx_hi, grid.shape - 1))


def _all_candidates(grid: Grid, system: LinearSystem, targets: TargetSets, active: np.ndarray,
                    images: CellImages | None = None):
    """Yield (family, owner, anchors) chunks of every candidate pair (:func:`candidate_anchors`;
    single cells within :func:`_single_target_box`)."""
    im = cell_images(grid, system, active) if images is None else images
    stp_lo, stp_hi = _single_target_box(grid, system, im.z0, im.radius, im.tol, im.idx_lo,
                                        im.idx_hi)
    for f, shape in enumerate(targets.shapes):
        single = all(v == 1 for v in shape)
        lo_f, hi_f = (stp_lo, stp_hi) if single else (im.idx_lo, im.idx_hi)
        for owner, anchors in candidate_anchors(grid, system, targets, f, im.z0, im.radius,
                                                im.tol, lo_f, hi_f):
            yield f, owner, anchors


def enabled_actions(grid: Grid, system: LinearSystem, targets: TargetSets,
                    active: np.ndarray) -> EnabledActions:
    """Decide every enabled action of every active (non-absorbing) cell.

    Parameters
    ----------
    grid, system, targets
    active : (N,) bool, cells that get actions (not goal, not unsafe).
    """
    im = cell_images(grid, system, active)
    n = grid.ndim
    G = system.G
    K = G.shape[0]
    half_in = grid.width * (0.5 - SHRINK)
    normals = zonotope_normals(np.hstack([np.eye(K), G * half_in]))
    vertices = np.array(list(itertools.product([-1.0, 1.0], repeat=n))) * half_in @ G.T
    support_q = np.abs(normals @ (G * half_in)).sum(axis=1)
    tables = greedy_tables(G * half_in) if _closed_form_pairs(system) else None

    parts = []
    n_candidates = 0
    for f, owner, anchors in _all_candidates(grid, system, targets, active, im):
        n_candidates += len(owner)
        parts.extend(_decide_shape(grid, system, targets, f, im.cells, owner, anchors,
                                   im.centre, im.z0, im.radius, vertices, normals, support_q,
                                   im.tol, tables))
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
                  tables: GreedyTables | None = None) -> list[tuple]:
    """Decide the candidate pairs (cell ``cells[owner]``, target set of family ``f`` anchored
    at ``anchors``); returns the enabled ones as (states, target ids, used, member cells).
    ``tables``: the closed-form two-box test's (:mod:`pair_cover`), None to use the
    elementary-box test for pairs too."""
    parts = []
    G, K = system.G, len(system.G)
    offs = targets.block_offsets(f)
    m = len(offs)
    closed = m == 2 and tables is not None
    elementary = (2 * m + 1) ** K * max(m, len(normals))
    lp = m > 1 and K > grid.ndim and elementary > MAX_ELEMENTARY  # square systems: never
    per_pair = 1 if m == 1 or lp else PAIR_ELEMENTS * K * K if closed else elementary
    step = max(1, CHUNK_ELEMENTS // per_pair)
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
        else:
            enabled, used = _filtered_cover(z0[own], radius, vertices, blo, bhi, normals,
                                            support_q, tol)
        keep = np.flatnonzero(enabled)
        if len(keep):
            parts.append((cells[own[keep]], targets.ids(f, anc[keep]), used[keep],
                          flat[keep]))
    return parts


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


#: Greedy-step evaluations of the closed-form pair test per (pair, K^2) (chunk sizing).
PAIR_ELEMENTS = 8


def _closed_form_pairs(system: LinearSystem) -> bool:
    """Two-cell target sets are decided in closed form (:mod:`pair_cover`) when B is square:
    the cell's image is then a parallelotope with n generators."""
    return system.square


def _exact_candidates(system: LinearSystem) -> bool:
    """Candidates from the exact anchor parallelotope (square B); else the reachable box."""
    return system.square


def candidate_anchors(grid: Grid, system: LinearSystem, targets: TargetSets, f: int,
                      z0: np.ndarray, radius: np.ndarray, tol: float, idx_lo: np.ndarray,
                      idx_hi: np.ndarray):
    """Candidate target sets of family ``f`` for every cell, in chunks.

    Square B: a block can cover a cell only if the cell's image P lies in the bounding box of
    the union of the members' Pre sets (a necessary condition, and for single cells the exact
    test). With ``D = B^-1 diag(width)`` that box is ``h(anchor) + [min_j D o_j - z_upper,
    max_j D o_j - z_lower]`` (o_j the block's offsets), so the condition is
    ``D a in [lo, hi]`` for a box of the same size for every cell: the anchors a are the
    integer points of a parallelotope. They are enumerated from one template of offsets
    (:func:`_anchor_template`) around ``floor(D^-1 centre)`` and filtered exactly per cell,
    vectorized. Wide B: every anchor whose block meets the forward reachable box.

    Parameters
    ----------
    grid, system, targets, f
    z0 : (C, K) images of the cell centres; radius : (K,) half-size of the cells' images.
    tol : the numerical zero of the decisions.
    idx_lo, idx_hi : (C, n) index box of candidate member cells (forward reachable box).

    Yields
    ------
    owner : (k,) int64 index into the C cells; anchors : (k, n) int64 anchors (cell units).
    """
    s = np.asarray(targets.shapes[f], np.int64)
    t = targets.stride
    a_lo = -(-np.maximum(idx_lo - s + 1, 0) // t)  # anchors on the lattice, in lattice units
    a_hi = np.minimum(idx_hi, grid.shape - s) // t
    if not _exact_candidates(system):
        for owner, anchors in _candidate_chunks(a_lo, a_hi):
            yield owner, anchors * t
        return
    Ds = np.linalg.solve(system.B, np.diag(grid.width * t))  # z-step of one lattice step
    Do = targets.block_offsets(f) @ np.linalg.solve(system.B, np.diag(grid.width)).T
    zlo, zhi = system.z_box
    h0 = system.h(grid.lower + grid.width / 2)  # h of the cell with index 0
    lo = z0 + radius + zlo - h0 - Do.max(axis=0) - tol
    hi = z0 - radius + zhi - h0 - Do.min(axis=0) + tol
    mid = (lo + hi) / 2
    kr = (zhi - zlo - 2 * radius + Do.max(axis=0) - Do.min(axis=0)) / 2 + tol  # every cell's
    if len(lo) == 0 or np.any(kr < 0):
        return
    # Rounding of D a against h(c) of the decisions: a wider box keeps every candidate.
    kr = kr + 1e-9 * (1.0 + np.abs(mid).max() + np.abs(kr).max())
    base = np.floor(np.linalg.solve(Ds, mid.T).T).astype(np.int64)
    resid = mid - base @ Ds.T  # (C, n) centre relative to D base: D times a point of [0, 1)^n
    tmpl = _anchor_template(Ds, kr)
    if len(tmpl) == 0:
        return
    Dt = tmpl @ Ds.T
    step = max(1, CHUNK_CANDIDATES // len(tmpl))
    for start in range(0, len(z0), step):
        sl = slice(start, start + step)
        ok = np.all(np.abs(Dt[None] - resid[sl, None]) <= kr, axis=-1)  # (c, T)
        own, k = np.nonzero(ok)
        anchors = base[sl][own] + tmpl[k]
        inside = np.all((anchors >= a_lo[sl][own]) & (anchors <= a_hi[sl][own]), axis=1)
        if inside.any():
            yield own[inside] + start, anchors[inside] * t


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


def count_candidates(grid: Grid, system: LinearSystem, targets: TargetSets,
                     active: np.ndarray) -> int:
    """The number of (cell, target set) pairs :func:`enabled_actions` decides (its
    ``candidates``), without deciding them; memory bounded by the chunks."""
    return sum(len(owner) for _, owner, _ in _all_candidates(grid, system, targets, active))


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
                    tol: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cover_and_subregions` behind the two cheap filters of DESIGN.md: a vertex of the
    cell in no Pre set means not covered; the lowest-index Pre set covering the whole cell means
    covered with L = 1. Only the remaining pairs need the elementary-box test."""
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
    if len(rest):
        covered[rest], used[rest] = cover_and_subregions(z0[rest], radius, blo[rest], bhi[rest],
                                                         normals, support_q, tol)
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


def zonotope_normals(gens: np.ndarray) -> np.ndarray:
    """Unit normals of the hyperplanes spanned by every n-1 of the columns of ``gens`` (n, g).

    These include every facet normal of the zonotope the columns generate.
    """
    n = gens.shape[0]
    if n == 1:
        return np.ones((1, 1))
    out = []
    for sub in itertools.combinations(range(gens.shape[1]), n - 1):
        M = gens[:, sub]
        nu = np.array([(-1) ** i * np.linalg.det(np.delete(M, i, axis=0)) for i in range(n)])
        norm = np.linalg.norm(nu)
        if norm > 1e-12 * max(1.0, np.abs(M).max()) ** (n - 1):
            nu = nu / norm
            k = np.flatnonzero(np.abs(nu) > 1e-15)[0]
            out.append(nu * np.sign(nu[k]))
    arr = np.unique(np.round(np.array(out), 15), axis=0)
    return arr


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
