"""Closed-form union containment for two-cell target sets: a parallelotope in two boxes.

In the coordinates z = G x of :mod:`system` (square B) a cell is the parallelotope
``P = z0 + M y``, ``y in [-1, 1]^n`` (``M = G diag(half width)``, the same for every cell of a
uniform grid) and the Pre sets of a pair's members are boxes K1 (the member with the lower cell
index, first in the c* order) and K2. Exact test:

    P ⊆ K1 ∪ K2  iff  for every facet of K1 whose open outer half-space H meets P,
                      the closure ``P ∩ H̄`` lies in K2,

since ``P \\ K1`` is the union of the ``P ∩ H`` and ``P ∩ H̄`` is the closure of ``P ∩ H`` (P
convex, H open and meeting it). ``P ∩ H̄`` lies in the box K2 iff its least and greatest value of
every coordinate z_l does, and each of these is a linear program over the box of y with the one
constraint ``a^T y >= beta`` (a = ±M_k for the facet, beta its offset from z0): a continuous
knapsack, solved exactly by the greedy rule. Start from the unconstrained optimum
``y0 = sign(c)``; if ``a^T y0 < beta``, flip the coordinates that conflict with the constraint
(``a_i y0_i < 0``) in increasing order of cost per gain ``|c_i| / |a_i|``, the last one
partially. As a function of the deficit ``d = beta - a^T y0`` the optimum is concave and
piecewise linear, the minimum of one affine function per greedy step. The steps, gains and costs
depend only on M, so they are tabulated once (:func:`greedy_tables`) and every pair costs
``(2n)^2 (n + 1)`` multiply-adds per facet that P crosses.

Sub-regions (the c* rule: lowest-index member whose Pre set contains x): K2 is a first cover
of a part of P with volume iff P crosses a facet of K1 (covered pairs: that part lies in K2);
K1 is iff P is not inside K2 or, when it is, P meets K1's interior, decided by the
separating-axis test of :func:`enabled_actions.cover_and_subregions` on ``K1 ∩ bbox(P)``.

Tolerance conventions as :mod:`enabled_actions`: the caller passes the shrunk cell (``SHRINK``)
and the numerical zero ``tol``; P crosses a facet when it reaches more than ``tol`` beyond it,
and a coordinate bound holds when it is violated by at most ``tol``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class GreedyTables:
    """The knapsack steps of every (facet, coordinate bound) combination of one M.

    Facets ``h = 2k`` (upper facet of axis k: ``z_k >= b``) and ``h = 2k + 1`` (lower facet:
    ``z_k <= b``); bounds ``o = 2l`` (greatest z_l) and ``o = 2l + 1`` (least z_l, as the
    greatest ``-z_l``). For each (h, o) the optimum of ``c^T y`` subject to ``a^T y >= a^T y0 + d``
    is ``min_j (value_j - rate_j (d - gain_j))`` over the steps j (padded with ``inf``).

    Parameters
    ----------
    ay0 : (2n, 2n) ``a^T y0``.
    value, rate, gain : (2n, 2n, n + 1) the steps: optimum at the step's start, cost per unit
        of gain, cumulative gain at the step's start.
    """

    ay0: np.ndarray
    value: np.ndarray
    rate: np.ndarray
    gain: np.ndarray


def greedy_tables(M: np.ndarray) -> GreedyTables:
    """Tabulate the greedy steps of the LPs ``max c^T y, a^T y >= beta, |y| <= 1`` for
    ``a`` in ``±rows of M`` and ``c`` in ``±rows of M``.

    Parameters
    ----------
    M : (n, n) the parallelotope's generators as rows of ``z - z0 = M y``.
    """
    n = M.shape[0]
    signed = np.repeat(M, 2, axis=0) * np.tile([1.0, -1.0], n)[:, None]  # (2n, n): ±M_k
    A = signed[:, None, :]  # constraint a per facet h
    C = signed[None, :, :]  # objective c per bound o
    A, C = np.broadcast_arrays(A, C)
    # Unconstrained optimum; a coordinate the objective ignores goes the constraint's way.
    y0 = np.where(C != 0, np.sign(C), np.where(A != 0, np.sign(A), 1.0))
    v0 = np.abs(C).sum(-1)
    ay0 = (A * y0).sum(-1)
    conflict = (A * y0) < 0  # flipping y_i gains 2|a_i| at a cost of 2|c_i|
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = np.where(conflict, np.abs(C) / np.abs(A), np.inf)
    order = np.argsort(ratio, axis=-1, kind="stable")
    r = np.take_along_axis(ratio, order, -1)
    g = np.take_along_axis(np.where(conflict, 2 * np.abs(A), 0.0), order, -1)
    cost = np.take_along_axis(np.where(conflict, 2 * np.abs(C), 0.0), order, -1)
    gain0 = np.concatenate([np.zeros(g.shape[:-1] + (1,)), np.cumsum(g, -1)[..., :-1]], -1)
    cost0 = np.concatenate([np.zeros(g.shape[:-1] + (1,)), np.cumsum(cost, -1)[..., :-1]], -1)
    live = np.isfinite(r)
    value = np.concatenate([v0[..., None], np.where(live, v0[..., None] - cost0, np.inf)], -1)
    rate = np.concatenate([np.zeros(v0.shape + (1,)), np.where(live, r, 0.0)], -1)
    gain = np.concatenate([np.zeros(v0.shape + (1,)), np.where(live, gain0, 0.0)], -1)
    return GreedyTables(ay0=ay0, value=value, rate=rate, gain=gain)


def knapsack_max(tables: GreedyTables, h: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """(R,) facets and (R,) offsets -> (R, 2n) optima of every coordinate bound over
    ``{y in [-1, 1]^n : a_h^T y >= beta}`` (only meaningful where that set is not empty)."""
    d = beta[:, None] - tables.ay0[h]  # (R, 2n) deficit of the unconstrained optimum
    with np.errstate(over="ignore"):  # a huge rate on a far step: -inf, not that step's value
        steps = tables.value[h] - tables.rate[h] * (d[..., None] - tables.gain[h])
    return steps.min(axis=-1)


def pair_cover(z0: np.ndarray, radius: np.ndarray, blo: np.ndarray, bhi: np.ndarray,
               tables: GreedyTables, normals: np.ndarray, support_q: np.ndarray,
               tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact containment of parallelotopes in the union of two boxes, vectorized over pairs.

    Parameters
    ----------
    z0 : (P, n) centres of the parallelotopes ``z0 + M [-1, 1]^n``.
    radius : (n,) half-size of their bounding box (``|M| 1``).
    blo, bhi : (P, 2, n) the two boxes, in the c* order.
    tables : :func:`greedy_tables` of M.
    normals, support_q : facet normals of ``box ⊕ M [-1, 1]^n`` and the support of
        ``M [-1, 1]^n`` in them (:func:`enabled_actions.zonotope_normals`).
    tol : numerical zero.

    Returns
    -------
    covered : (P,) bool; used : (P, 2) bool, as :func:`enabled_actions.cover_and_subregions`.
    """
    P, _, n = blo.shape
    qlo, qhi = z0 - radius, z0 + radius
    lo1, hi1, lo2, hi2 = blo[:, 0], bhi[:, 0], blo[:, 1], bhi[:, 1]
    # depth of P beyond each facet of K1 (h = 2k upper, 2k + 1 lower) = -beta + radius_k
    beta = np.empty((P, 2 * n))
    beta[:, 0::2] = hi1 - z0
    beta[:, 1::2] = z0 - lo1
    crosses = np.repeat(radius, 2)[None] - beta > tol  # (P, 2n)
    in_k1 = ~crosses.any(axis=1)
    in_k2 = np.all((lo2 <= qlo + tol) & (qhi <= hi2 + tol), axis=1)
    covered = in_k1 | in_k2
    # room of each coordinate bound inside K2: greatest z_l <= hi2_l, least z_l >= lo2_l
    room = np.empty((P, 2 * n))
    room[:, 0::2] = hi2 - z0
    room[:, 1::2] = z0 - lo2
    rest = np.flatnonzero(~covered)
    if len(rest):
        pair, h = np.nonzero(crosses[rest])
        pair = rest[pair]
        best = knapsack_max(tables, h, beta[pair, h])
        bad = np.any(best > room[pair] + tol, axis=1)
        failed = np.zeros(P, bool)
        failed[pair[bad]] = True
        covered[rest] = ~failed[rest]
    used = np.zeros((P, 2), bool)
    used[:, 1] = covered & ~in_k1
    used[:, 0] = covered & (in_k1 | ~in_k2)
    both = np.flatnonzero(covered & ~in_k1 & in_k2)  # P inside K2: does it meet K1's interior?
    if len(both):
        c = both
        elo = np.clip(lo1[c], qlo[c], qhi[c])
        ehi = np.clip(hi1[c], qlo[c], qhi[c])
        ew = (ehi - elo) / 2
        d = (ehi + elo) / 2 - z0[c]
        reach = ew @ np.abs(normals).T + support_q
        hit = np.all(ew > tol, axis=1) & np.all(np.abs(d @ normals.T) < reach - tol, axis=1)
        used[c, 0] = hit
    return covered, used
