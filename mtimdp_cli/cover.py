"""The cover decision of (cell, target set) pairs: is the cell's image in the union of the
members' Pre boxes, and which of them are the first cover of a part with volume.

In the coordinates z = G x (:mod:`system`) every Pre set is an axis-aligned box and the cell's
image a zonotope; :func:`cover_and_subregions` is the exact elementary-box test (see
:mod:`enabled_actions` for the argument), :func:`_filtered_cover` puts the vertex filters in front
of it, :func:`_point_axes_cover` handles images that are points along some axes, and
:func:`_lp_cover` decides by LP polytope difference where the elementary boxes would be too many.
The chunk sizes of the decision (:func:`decision_plan`, :func:`closed_form_step`) and its work
(:func:`closed_form_ops`) are here too, for the estimate of :mod:`budget`.
"""

from __future__ import annotations

import itertools

import numpy as np

from .system import LinearSystem
from .tolerance import NUM_TOL
from .zonotope import zonotope_normals

#: Elementary-box tests per pair above which a union is decided by LP instead (wide lumped
#: systems with many facets, where ``(2m+1)^K`` explodes).
MAX_ELEMENTARY = 200_000


#: Elementary-box tests (or single-cell pairs) decided at once: bounds the temporaries to about
#: 200 B per test (budget.actions_estimate), ~200 MB.
CHUNK_ELEMENTS = 1_000_000


def _closed_form_pairs(system: LinearSystem) -> bool:
    """Two-cell target sets are decided in closed form (:mod:`pair_cover`) when B is square:
    the cell's image is then a parallelotope with n generators."""
    return system.square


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
    from .geometry_check import lp_cover  # noqa: PLC0415 - scipy.optimize, rarely needed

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
