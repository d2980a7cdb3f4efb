"""Independent, slow reference for the union-containment geometry (cross-checks only).

* 2-D: shapely polygons — area of ``cell \\ ∪ Pre(c)``.
* n-D: polytope difference with LP feasibility (scipy/HiGHS): the cell is split against each
  Pre set's half-spaces; a piece survives while its Chebyshev ball has positive radius.

Both work in x-space on the same shrunk cell as :mod:`enabled_actions`, so they decide the same
question by different means. For a wide (lumped) input matrix the Pre sets come from the images
of the input box's vertices (shapely hulls in 2-D, qhull facets in n-D), independent of the facet
normals the fast path uses. :func:`lp_cover` is also the fast path's exact fallback for wide
systems whose elementary-box test would be too large. Used by the tests and by
``mtimdp build --verify-geometry``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from .tolerance import NUM_TOL, SHRINK

#: A piece thinner than this (relative to the cell width) counts as empty.
RADIUS_TOL = 1e-9


def pre_halfspaces(G: np.ndarray, zlo: np.ndarray, zhi: np.ndarray) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """H-representation ``{x : H x <= r}`` of ``{x : zlo <= G x <= zhi}``."""
    return np.vstack([G, -G]), np.concatenate([zhi, -zlo])


def box_halfspaces(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = len(lo)
    return np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([hi, -lo])


def chebyshev_radius(H: np.ndarray, r: np.ndarray) -> float:
    """Radius of the largest ball inside ``{x : H x <= r}`` (0 if empty)."""
    n = H.shape[1]
    norms = np.linalg.norm(H, axis=1)
    res = linprog(np.r_[np.zeros(n), -1.0], A_ub=np.c_[H, norms], b_ub=r,
                  bounds=[(None, None)] * n + [(0, None)], method="highs")
    return float(res.x[-1]) if res.status == 0 else 0.0


def uncovered_pieces(H0: np.ndarray, r0: np.ndarray, pres: list[tuple[np.ndarray, np.ndarray]],
                     tol: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Polytope difference ``P0 \\ ∪ pres`` as a list of full-dimensional pieces."""
    pieces = [(H0, r0)]
    for Hp, rp in pres:
        nxt = []
        for H, r in pieces:
            if chebyshev_radius(np.vstack([H, Hp]), np.r_[r, rp]) <= tol:
                nxt.append((H, r))  # the Pre set misses this piece
                continue
            # Split off, for each half-space of the Pre set, the part violating it and
            # satisfying all previous ones: a disjoint cover of piece \ Pre.
            for k in range(len(rp)):
                Hk = np.vstack([H, -Hp[k:k + 1], Hp[:k]])
                rk = np.r_[r, -rp[k], rp[:k]]
                if chebyshev_radius(Hk, rk) > tol:
                    nxt.append((Hk, rk))
        pieces = nxt
        if not pieces:
            break
    return pieces


def reference_cover(cell_lo: np.ndarray, cell_hi: np.ndarray, G: np.ndarray,
                    zlo: np.ndarray, zhi: np.ndarray) -> tuple[bool, np.ndarray]:
    """Is the (shrunk) cell covered by the Pre boxes, and which boxes are first covers?

    Parameters
    ----------
    cell_lo, cell_hi : (n,) the cell.
    G : (n, n) ``B^-1 A``.
    zlo, zhi : (m, n) Pre sets in z = G x coordinates, in c* order.

    Returns
    -------
    covered : bool; used : (m,) bool.
    """
    w = cell_hi - cell_lo
    lo, hi = cell_lo + SHRINK * w, cell_hi - SHRINK * w
    if len(lo) == 2 and _invertible(G):
        return _shapely_cover(lo, hi, G, zlo, zhi)
    return lp_cover(cell_lo, cell_hi, G, zlo, zhi)


def _invertible(M: np.ndarray) -> bool:
    s = np.linalg.svd(M, compute_uv=False)
    return M.shape[0] == M.shape[1] and s.min() > 1e-12 * s.max()


def lp_cover(cell_lo: np.ndarray, cell_hi: np.ndarray, G: np.ndarray, zlo: np.ndarray,
             zhi: np.ndarray) -> tuple[bool, np.ndarray]:
    """:func:`reference_cover` by LP polytope difference in any dimension, for Pre sets
    ``{x : zlo_j <= G x <= zhi_j}`` with G of shape (K, n), K >= n (wide systems too)."""
    w = cell_hi - cell_lo
    lo, hi = cell_lo + SHRINK * w, cell_hi - SHRINK * w
    pres = [_constant_rows(*pre_halfspaces(G, a, b)) for a, b in zip(zlo, zhi)]
    return _lp_pieces(lo, hi, pres, RADIUS_TOL * float(w.min()))


def _constant_rows(H: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-spaces ``H x <= r`` with the zero rows of H (a singular A) decided: ``0 <= r`` holds
    everywhere or nowhere (closed, to 1e-9 relative), so such a row is dropped, or the set is
    empty (returned as one infeasible row). Splitting on a zero row would call the whole piece
    uncovered when ``r = 0`` (the set's face contains the flat image)."""
    zero = np.abs(H).max(axis=1) <= 1e-12 * max(1.0, float(np.abs(H).max(initial=0.0)))
    if not zero.any():
        return H, r
    if np.any(r[zero] < -1e-9 * (1.0 + np.abs(r[zero]))):
        return np.zeros((1, H.shape[1])), np.array([-1.0])
    return H[~zero], r[~zero]


def reference_cover_vertices(cell_lo: np.ndarray, cell_hi: np.ndarray,
                             pre_vertices: list[np.ndarray]) -> tuple[bool, np.ndarray]:
    """:func:`reference_cover` with each Pre set given by points whose convex hull it is
    (independent of any facet computation): shapely in 2-D, qhull facets + LP in n-D."""
    w = cell_hi - cell_lo
    lo, hi = cell_lo + SHRINK * w, cell_hi - SHRINK * w
    if len(lo) == 2:
        from shapely.geometry import MultiPoint

        return _shapely_polys(lo, hi, [MultiPoint(v).convex_hull for v in pre_vertices])
    from scipy.spatial import ConvexHull

    pres = []
    for v in pre_vertices:
        eq = ConvexHull(v).equations  # rows (normal, offset): normal . x + offset <= 0 inside
        pres.append((eq[:, :-1], -eq[:, -1]))
    return _lp_pieces(lo, hi, pres, RADIUS_TOL * float(w.min()))


def pre_vertices(system, c: np.ndarray) -> np.ndarray:
    """(2^p, n) points whose hull is Pre(c) = A^-1 (c - q - B U): the images of U's vertices.

    Parameters
    ----------
    system : system.LinearSystem (A invertible)
    c : (n,) reference point.
    """
    p = len(system.u_lower)
    corners = np.array(np.meshgrid(*[[0, 1]] * p, indexing="ij")).reshape(p, -1).T
    v = np.where(corners == 1, system.u_upper, system.u_lower)
    return np.linalg.solve(system.A, (c - system.q - v @ system.B.T).T).T


def _lp_pieces(lo, hi, pres, tol) -> tuple[bool, np.ndarray]:
    H0, r0 = box_halfspaces(lo, hi)
    covered = not uncovered_pieces(H0, r0, pres, tol)
    used = np.zeros(len(pres), bool)
    for k, (Hk, rk) in enumerate(pres):
        start = (np.vstack([H0, Hk]), np.r_[r0, rk])
        if chebyshev_radius(*start) > tol:
            used[k] = bool(uncovered_pieces(*start, pres[:k], tol))
    return covered, used


def _shapely_cover(lo, hi, G, zlo, zhi) -> tuple[bool, np.ndarray]:
    from shapely.geometry import Polygon

    Ginv = np.linalg.inv(G)
    polys = []
    for a, b in zip(zlo, zhi):
        corners = np.array([[a[0], a[1]], [b[0], a[1]], [b[0], b[1]], [a[0], b[1]]])
        polys.append(Polygon(corners @ Ginv.T))
    return _shapely_polys(lo, hi, polys)


def _shapely_polys(lo, hi, polys) -> tuple[bool, np.ndarray]:
    import shapely
    from shapely.geometry import box

    cell = box(lo[0], lo[1], hi[0], hi[1])
    rest = cell.difference(shapely.union_all(polys)) if polys else cell
    # Up to rounding: a piece counts when it holds a disk of radius NUM_TOL times the cell's
    # width (an area test missed 1e-6-wide slivers along an edge, which the build does not).
    tol = NUM_TOL * float(np.min(hi - lo))
    covered = rest.is_empty or rest.buffer(-tol).is_empty
    used = np.zeros(len(polys), bool)
    for k, p in enumerate(polys):
        part = cell.intersection(p)
        if k:
            part = part.difference(shapely.union_all(polys[:k]))
        used[k] = not part.is_empty and not part.buffer(-tol).is_empty
    return covered, used


def verify_actions(grid, system, targets, actions, cells: np.ndarray,
                   target_ids: np.ndarray) -> list[str]:
    """Re-decide the given (cell, target) pairs with the reference; list every disagreement.

    Parameters
    ----------
    grid, system, targets : as for :func:`enabled_actions.enabled_actions`.
    actions : EnabledActions to check.
    cells, target_ids : (P,) the pairs to re-decide.
    """
    key = {(int(s), int(a)): actions.sub_refs[actions.sub_ptr[i]:actions.sub_ptr[i + 1]]
           for i, (s, a) in enumerate(zip(actions.choice_state, actions.choice_action))}
    members = targets.members(target_ids)
    G = system.G
    problems = []
    for cell, tid, mem in zip(cells, target_ids, members):  # reference: slow by design
        mem = mem[mem >= 0]
        centre = grid.centres(np.array([cell]))[0]
        lo, hi = centre - grid.width / 2, centre + grid.width / 2
        if system.square or not _invertible(system.A):  # no vertex images without A^-1
            zlo, zhi = system.pre_box(grid.centres(mem))
            covered, used = reference_cover(lo, hi, G, zlo, zhi)
        else:  # wide (lumped) B: Pre sets from the images of U's vertices, no facet normals
            covered, used = reference_cover_vertices(
                lo, hi, [pre_vertices(system, c) for c in grid.centres(mem)])
        got = key.get((int(cell), int(tid)))
        if covered != (got is not None):
            problems.append(f"cell {cell}, target {tid}: reference says covered={covered}")
        elif covered and not np.array_equal(np.sort(got), np.sort(mem[used])):
            problems.append(f"cell {cell}, target {tid}: sub-regions {got.tolist()} vs "
                            f"reference {mem[used].tolist()}")
    return problems


def verify_sample(ab, count: int, seed: int = 0) -> list[str]:
    """Re-decide ``count`` enabled choices and ``count`` random (cell, target) pairs of a build
    with the reference geometry; returns the disagreements (empty: none).

    Parameters
    ----------
    ab : Abstraction
    count : int, pairs of each kind.
    seed : int, for the sample.
    """
    rng = np.random.default_rng(seed)
    acts = ab.actions
    active = np.flatnonzero(~(ab.labels.goal | ab.labels.unsafe))
    pick = rng.choice(acts.n_choices, size=min(count, acts.n_choices), replace=False) \
        if acts.n_choices else np.zeros(0, np.int64)
    cells = np.concatenate([acts.choice_state[pick], rng.choice(active, size=count)])
    tids = np.concatenate([acts.choice_action[pick], rng.integers(0, ab.targets.count, count)])
    return verify_actions(ab.grid, ab.system, ab.targets, acts, cells, tids)
