"""The nominal dynamics ``x+ = A x + B u + q`` with inputs in a box, and its Pre sets.

``Pre(c) = {x : exists u in U, A x + B u + q = c} = {x : c - q - A x in B U}``. All the geometry
is done in coordinates ``z = G x`` in which every Pre set is an axis-aligned box
``[h(c) - z_hi, h(c) - z_lo]`` with ``(z_lo, z_hi) = z_box``:

* B square and invertible (Assumption 1 of the paper; also a lumped B_T that is square):
  ``G = B^-1 A``, ``h(c) = B^-1 (c - q)`` and the z-box of the inputs is U itself, so
  ``u = h(c) - G x`` is the input that steers x to c.
* B wide (n x p, p > n, full row rank; a lumped B_T of an under-actuated system): ``B U`` is a
  zonotope. With N (K x n) the unit facet normals of its generators ``B diag(halfwidth of U)``
  and ``s`` its support in them, ``B U = {y : |N (y - B u_c)| <= s}``, so ``G = N A`` (K x n),
  ``h(c) = N (c - q)`` and the z-box is ``N B u_c -+ s``. The cell's image ``G Q`` is then a
  flat zonotope in R^K; the exact cover test of :mod:`enabled_actions` handles that unchanged.
  The input is no longer unique: :meth:`LinearSystem.input_to` documents the choice.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

#: Slack (relative to the half width) within which a least-norm input counts as inside U.
INSIDE_RTOL = 1e-12
#: Points per block LP of the wide-B input rule.
LP_BLOCK = 2000


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """Parameters: A (n, n), B (n, p) of full row rank n (p >= n), q (n,), u_lower / u_upper
    (p,)."""

    A: np.ndarray
    B: np.ndarray
    q: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray

    @property
    def square(self) -> bool:
        return self.B.shape[0] == self.B.shape[1]

    @cached_property
    def normals(self) -> np.ndarray:
        """(K, n) the rows N of the Pre coordinates (``B^-1`` when B is square)."""
        if self.square:
            return np.linalg.inv(self.B)
        from .zonotope import zonotope_normals  # noqa: PLC0415

        # Facet directions do not depend on the generators' lengths: unit columns keep the
        # degeneracy threshold of zonotope_normals scale-free (a dropped facet would make Pre
        # sets too large); zero columns generate nothing.
        gens = self.B * ((self.u_upper - self.u_lower) / 2)
        length = np.linalg.norm(gens, axis=0)
        return zonotope_normals(gens[:, length > 0] / length[length > 0])

    @cached_property
    def G(self) -> np.ndarray:
        """(K, n) the Pre coordinates ``z = G x``: ``B^-1 A`` when B is square, else ``N A``."""
        if self.square:
            return np.linalg.solve(self.B, self.A)
        return self.normals @ self.A

    @cached_property
    def z_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(K,) lower and upper corners of the image of U in z coordinates (U when square)."""
        if self.square:
            return self.u_lower, self.u_upper
        N = self.normals
        uc, hw = (self.u_lower + self.u_upper) / 2, (self.u_upper - self.u_lower) / 2
        mid = N @ (self.B @ uc)
        s = np.abs(N @ self.B) @ hw
        return mid - s, mid + s

    def h(self, c: np.ndarray) -> np.ndarray:
        """(..., n) reference points -> (..., K) ``B^-1 (c - q)`` (square) or ``N (c - q)``."""
        c = np.asarray(c, np.float64)
        flat = (c - self.q).reshape(-1, c.shape[-1])
        if self.square:
            return np.linalg.solve(self.B, flat.T).T.reshape(c.shape)
        return (flat @ self.normals.T).reshape(c.shape[:-1] + (len(self.normals),))

    def pre_box(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pre(c) in z = G x coordinates: lower and upper corners, each (..., K)."""
        hc = self.h(c)
        zlo, zhi = self.z_box
        return hc - zhi, hc - zlo

    def input_to(self, x: np.ndarray, c: np.ndarray) -> np.ndarray:
        """An input u with ``A x + B u + q = c``, for (P, n) states and (P, n) targets.

        Square B: the unique ``B^-1 (c - q - A x)``. Wide B (the documented choice): among the
        solutions, the one closest to the centre u_c of U in the norm scaled by U's half widths
        h, ``u = u_c + D (B D)^+ (c - q - A x - B u_c)`` with ``D = diag(h)``; when that lies
        outside U (the target is reachable only with a large input) the solution with the
        smallest scaled max-norm ``max_i |u_i - u_c,i| / h_i`` instead, from one block LP
        (HiGHS) over those points. Either lies in U whenever x is in Pre(c); otherwise the
        LP's answer is the least violation, for the caller to clip. Returns (P, p).
        """
        rhs = np.asarray(c, np.float64) - self.q - np.asarray(x, np.float64) @ self.A.T
        if self.square:
            return np.linalg.solve(self.B, rhs.T).T
        uc, hw = (self.u_lower + self.u_upper) / 2, (self.u_upper - self.u_lower) / 2
        BD = self.B * hw
        u = uc + (rhs - self.B @ uc) @ np.linalg.pinv(BD).T * hw
        out = np.flatnonzero(np.any(np.abs(u - uc) > hw * (1 + INSIDE_RTOL), axis=1))
        for lo in range(0, len(out), LP_BLOCK):
            idx = out[lo:lo + LP_BLOCK]
            u[idx] = _min_max_inputs(self.B, uc, hw, rhs[idx])
        return u

    def step(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | float = 0.0) -> np.ndarray:
        """Next state(s) ``A x + B u + q + w``."""
        return x @ self.A.T + u @ self.B.T + self.q + w

    def reach_box(self, centre: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box of ``A Q + B U + q`` for boxes Q = centre +- half, (k, n) each."""
        uc = (self.u_lower + self.u_upper) / 2
        ur = (self.u_upper - self.u_lower) / 2
        mid = centre @ self.A.T + self.B @ uc + self.q
        rad = half @ np.abs(self.A).T + np.abs(self.B) @ ur
        return mid - rad, mid + rad


def _min_max_inputs(B: np.ndarray, uc: np.ndarray, hw: np.ndarray,
                    rhs: np.ndarray) -> np.ndarray:
    """For each row r of ``rhs`` (P, n): argmin over u with ``B u = r`` of
    ``max_i |u_i - uc_i| / hw_i``, as one block-diagonal LP in (u_1..u_P, t_1..t_P)."""
    from scipy import sparse  # noqa: PLC0415 - only wide systems need it
    from scipy.optimize import linprog  # noqa: PLC0415

    P, (n, p) = len(rhs), B.shape
    eye = sparse.identity(P, format="csr")
    a_eq = sparse.hstack([sparse.kron(eye, sparse.csr_matrix(B)), sparse.csr_matrix((n * P, P))])
    col = sparse.kron(eye, sparse.csr_matrix(hw[:, None]))
    ident = sparse.identity(p * P, format="csr")
    a_ub = sparse.vstack([sparse.hstack([ident, -col]), sparse.hstack([-ident, -col])])
    b_ub = np.concatenate([np.tile(uc, P), -np.tile(uc, P)])
    cost = np.r_[np.zeros(p * P), np.ones(P)]
    bounds = [(None, None)] * (p * P) + [(0, None)] * P
    res = linprog(cost, A_ub=a_ub.tocsr(), b_ub=b_ub, A_eq=a_eq.tocsr(), b_eq=rhs.ravel(),
                  bounds=bounds, method="highs")
    if res.status != 0:  # pragma: no cover - always feasible: B has full row rank, t is free
        raise AssertionError(f"input LP failed: {res.message}")
    return res.x[: p * P].reshape(P, p)


def feasible_inputs(system: LinearSystem, x: np.ndarray, c: np.ndarray,
                    half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The interval of inputs u in U with ``A x + b u + q`` in ``c +- half`` (one input).

    Parameters
    ----------
    system : one-input system (B of shape (n, 1)).
    x, c : (..., n) states and box centres; half : (n,) half widths.

    Returns
    -------
    lo, hi : (...,) the interval's ends (``lo > hi``: no such input).
    """
    b = system.B[:, 0]
    r = np.asarray(x, np.float64) @ system.A.T + system.q
    lo_box, hi_box = c - half - r, c + half - r  # b u must lie in [lo_box, hi_box] per axis
    lo = np.full(r.shape[:-1], system.u_lower[0])
    hi = np.full(r.shape[:-1], system.u_upper[0])
    for i in range(len(b)):  # n axes
        if b[i] == 0:
            bad = (lo_box[..., i] > 0) | (hi_box[..., i] < 0)
            lo = np.where(bad, np.inf, lo)
            continue
        a1, a2 = lo_box[..., i] / b[i], hi_box[..., i] / b[i]
        lo = np.maximum(lo, np.minimum(a1, a2))
        hi = np.minimum(hi, np.maximum(a1, a2))
    return lo, hi
