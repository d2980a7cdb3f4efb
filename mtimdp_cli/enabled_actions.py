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
import sys
import types
from dataclasses import dataclass

import numpy as np

# The decision's parts live in modules of their own: zonotope geometry (zonotope), the tolerance
# (tolerance), candidate generation (candidates), the cover test (cover) and the counting for the
# budget (counting). Their names are re-exported here (F401): callers and tests import them from
# this module.
from . import candidates, counting, cover, tolerance, zonotope
from .arrays import ranges
from .candidates import (  # noqa: F401
    CHUNK_CANDIDATES,
    GROUP_SHARE,
    _anchor_query,
    _anchor_template,
    _block_lists,
    _candidate_chunks,
    _components,
    _exact_candidates,
    _Groups,
    _one_block,
    _product_index,
    _single_target_box,
    _spans,
    _template_query,
    anchor_box,
    box_points,
    candidate_anchors,
    candidate_counts,
    index_boxes,
)
from .counting import (  # noqa: F401
    COUNT_CHUNK_CELLS,
    COUNT_EXACT_MAX,
    COUNT_MAX_POINTS,
    CandidateCount,
    _component_count,
    _pre_rows,
    _relaxed,
    count_candidates,
    enabled_per_cell,
    lattice_count,
)
from .cover import (  # noqa: F401
    CHUNK_ELEMENTS,
    CROSSED_FACETS,
    MAX_ELEMENTARY,
    _closed_form_pairs,
    _filtered_cover,
    _lp_cover,
    _point_axes_cover,
    closed_form_ops,
    closed_form_step,
    cover_and_subregions,
    decision_plan,
    facet_normals,
    numerical_zero,
    point_axes,
)
from .pair_cover import GreedyTables, greedy_tables, pair_cover
from .partition import Grid
from .system import LinearSystem
from .target_sets import TargetSets
from .tolerance import NUM_TOL, SHRINK  # noqa: F401
from .zonotope import MAX_VOLUME_TERMS, zonotope_normals, zonotope_volume  # noqa: F401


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


def _pad(a: np.ndarray, width: int, fill) -> np.ndarray:
    if a.shape[1] == width:
        return a
    out = np.full((a.shape[0], width), fill, a.dtype)
    out[:, : a.shape[1]] = a
    return out


class _Reexports(types.ModuleType):
    """Setting a re-exported name here (``monkeypatch.setattr(enabled_actions, ...)``) sets it in
    the modules that hold it too, so the code that moved to them sees it as it did here."""

    def __setattr__(self, name: str, value) -> None:
        for home in (candidates, counting, cover, tolerance, zonotope):
            if name in vars(home):
                setattr(home, name, value)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Reexports
