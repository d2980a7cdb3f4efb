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
    K = G.shape[0]
    half = grid.width / 2
    half_in = grid.width * (0.5 - SHRINK)
    centre = grid.centres(cells)
    z0 = centre @ G.T
    radius = np.abs(G) @ half_in
    normals = zonotope_normals(np.hstack([np.eye(K), G * half_in]))
    vertices = np.array(list(itertools.product([-1.0, 1.0], repeat=n))) * half_in @ G.T
    support_q = np.abs(normals @ (G * half_in)).sum(axis=1)
    scale = 1.0 + float(np.abs(z0).max(initial=0.0)) + float(radius.max())
    tol = NUM_TOL * scale

    # Candidate reference cells: centres inside the forward reachable box A Q + B U + q.
    rlo, rhi = system.reach_box(centre, np.broadcast_to(half, centre.shape))
    slack = 1e-9
    idx_lo = np.ceil((rlo - grid.lower) / grid.width - 0.5 - slack).astype(np.int64)
    idx_hi = np.floor((rhi - grid.lower) / grid.width - 0.5 + slack).astype(np.int64)
    idx_lo = np.maximum(idx_lo, 0)
    idx_hi = np.minimum(idx_hi, grid.shape - 1)

    parts = []
    n_candidates = 0
    for f, shape in enumerate(targets.shapes):
        s = np.asarray(shape, np.int64)
        t = targets.stride
        a_lo = -(-np.maximum(idx_lo - s + 1, 0) // t)  # anchors on the lattice, in lattice units
        a_hi = np.minimum(idx_hi, grid.shape - s) // t
        owner, anchors = box_points(a_lo, a_hi)
        anchors = anchors * t
        n_candidates += len(owner)
        offs = targets.block_offsets(f)
        m = len(offs)
        elementary = (2 * m + 1) ** K * max(m, len(normals))
        lp = m > 1 and K > n and elementary > MAX_ELEMENTARY  # square systems: never
        per_pair = 1 if m == 1 or lp else elementary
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
