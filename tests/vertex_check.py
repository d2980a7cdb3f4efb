"""Pairs that are plainly not enabled, decided from the system's matrices alone (for tests only).

A (cell, target set) pair is enabled only if every point of the cell (shrunk by ``SHRINK``, as
the build decides) lies in some ``Pre(c)``, c a member of the set; for a square B, x lies in
Pre(c) iff ``u = B^-1 (c - q - A x)`` lies in U. A cell vertex whose input leaves U by more
than ``margin`` of U's width for every member is therefore a proof that the pair is not
enabled, computed from A, B, q and U directly (no Pre boxes, no z coordinates, none of the
build's code; for a wide B the test is ``c - q - A x`` in the zonotope B U, whose facets
qhull finds from the images of U's vertices). The slow references of
:mod:`mtimdp_cli.geometry_check` (shapely, LP polytope difference) are then needed only for the
other pairs: the covered ones and the uncovered ones whose vertices are all covered (holes,
tunnels), which are the cases that need a real set test.
"""

from __future__ import annotations

import itertools

import numpy as np

from mtimdp_cli.enabled_actions import SHRINK


def clearly_uncovered(grid, system, targets, cells: np.ndarray, tids: np.ndarray,
                      margin: float = 1e-6) -> np.ndarray:
    """(P,) bool: some vertex of the shrunk cell is outside every member's Pre set by more than
    ``margin`` (relative to U's width on an input axis for a square B, to the size of B U for a
    wide one)."""
    n = grid.ndim
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=n)))  # (V, n)
    half = grid.width * (0.5 - SHRINK)
    x = grid.centres(cells)[:, None, :] + signs * half  # (P, V, n)
    members = targets.members(tids)  # (P, m), -1 padded
    c = grid.centres(np.where(members >= 0, members, 0))  # (P, m, n)
    # what B u must be: c - q - A x, for every (pair, vertex, member): (P, V, m, n)
    rhs = c[:, None, :, :] - system.q - (x @ system.A.T)[:, :, None, :]
    if system.square and np.linalg.cond(system.B) > 1e9:  # no inverse to trust: flag nothing
        return np.zeros(len(cells), bool)
    if system.square:  # u = B^-1 (c - q - A x) in U
        u = np.linalg.solve(system.B, rhs[..., None])[..., 0]
        width = system.u_upper - system.u_lower
        leave = np.maximum(system.u_lower - u, u - system.u_upper) / width  # > 0: outside U
    else:  # rhs in the zonotope B U: its facets from qhull on the images of U's vertices
        leave = _outside_hull(system, rhs)
    miss = leave.max(axis=-1) > margin  # (P, V, m): the vertex is outside this Pre set
    miss |= (members < 0)[:, None, :]  # padding is no member
    return miss.all(axis=-1).any(axis=-1)


def _outside_hull(system, points: np.ndarray) -> np.ndarray:
    """(..., F) signed distances of ``points`` (..., n) past the facets of B U, over its size;
    all -inf (nothing flagged, the reference decides every pair) when B U is flat (B of lower
    rank, or a zero-width input) and has no facets of full dimension."""
    from scipy.spatial import ConvexHull, QhullError

    p = system.B.shape[1]
    corners = system.u_lower + (system.u_upper - system.u_lower) * np.array(
        list(itertools.product([0.0, 1.0], repeat=p)))
    image = corners @ system.B.T
    s = np.linalg.svd(image - image.mean(axis=0), compute_uv=False)
    if s.min() <= 1e-9 * s.max():
        return np.full(points.shape[:-1] + (1,), -np.inf)
    try:
        hull = ConvexHull(image)
    except QhullError:
        return np.full(points.shape[:-1] + (1,), -np.inf)
    normals, offsets = hull.equations[:, :-1], hull.equations[:, -1]  # unit normals
    size = float(np.abs(image - image.mean(axis=0)).max())
    return (points @ normals.T + offsets) / size


def check_and_drop_uncovered(grid, system, targets, actions, cells: np.ndarray,
                             tids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Assert that no plainly uncovered pair is enabled; return the other pairs."""
    out = clearly_uncovered(grid, system, targets, cells, tids)
    enabled = actions.choice_state * targets.count + actions.choice_action
    wrong = np.isin((cells * targets.count + tids)[out], enabled)
    assert not wrong.any(), list(zip(cells[out][wrong], tids[out][wrong]))[:10]
    return cells[~out], tids[~out]
