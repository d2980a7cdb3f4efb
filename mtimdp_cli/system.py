"""The nominal dynamics ``x+ = A x + B u + q`` with inputs in a box, and its Pre sets.

With B square and invertible (Assumption 1 of the paper), the input that steers x to c is
``u = B^-1 (c - q - A x)``, so ``Pre(c) = {x : B^-1 (c - q) - G x in U}`` with ``G = B^-1 A``.
In the coordinates ``z = G x`` every Pre set is the axis-aligned box
``[h(c) - u_upper, h(c) - u_lower]``, ``h(c) = B^-1 (c - q)``: all the geometry is done there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """Parameters: A (n, n), B (n, n) invertible, q (n,), u_lower / u_upper (n,)."""

    A: np.ndarray
    B: np.ndarray
    q: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray

    @property
    def G(self) -> np.ndarray:
        """``B^-1 A`` (n, n)."""
        return np.linalg.solve(self.B, self.A)

    def h(self, c: np.ndarray) -> np.ndarray:
        """(..., n) reference points -> (..., n) ``B^-1 (c - q)``."""
        c = np.asarray(c, np.float64)
        flat = (c - self.q).reshape(-1, c.shape[-1])
        return np.linalg.solve(self.B, flat.T).T.reshape(c.shape)

    def pre_box(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pre(c) in z = G x coordinates: lower and upper corners, each (..., n)."""
        hc = self.h(c)
        return hc - self.u_upper, hc - self.u_lower

    def input_to(self, x: np.ndarray, c: np.ndarray) -> np.ndarray:
        """u with A x + B u + q = c, for (k, n) states and (k, n) reference points."""
        rhs = np.asarray(c, np.float64) - self.q - np.asarray(x, np.float64) @ self.A.T
        return np.linalg.solve(self.B, rhs.T).T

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
