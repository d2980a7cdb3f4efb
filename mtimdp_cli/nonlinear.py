"""Nonlinear drift ``x+ = f(x) + B u + q + w`` (``system.f``), abstracted around a linear part.

The controller and the enabled actions use the linear model ``A x + B u + q`` (``system.A``: the
part of f the feedback cancels, e.g. a linearization); the rest, ``r(x) = f(x) - A x``, moves
the successor's mean away from the reference point. Over a cell Q the mean is therefore in
``c + r(Q)``, and a validated enclosure of ``r(Q)`` is the cell's set of means
(:mod:`uncertainty`, :mod:`intervals`). The enclosure is the intersection of two sound ones
(:mod:`interval_arith`, outward rounded): the natural one (r evaluated on intervals) and the
centred form ``r(x_c) + (J_f(Q) - A) (Q - x_c)``, which keeps the terms A cancels exactly from
widening the box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .expressions import Expr, enclose, enclose_with_gradient, evaluate, linear_residual
from .interval_arith import Interval


@dataclass(frozen=True, eq=False)
class Drift:
    """The n parsed expressions of ``system.f`` (and their texts, for files)."""

    texts: tuple[str, ...]
    exprs: tuple[Expr, ...]
    constants: tuple[tuple[str, float], ...] = ()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """f at states (..., n)."""
        x = np.asarray(x, np.float64)
        return np.stack([evaluate(e, x) for e in self.exprs], axis=-1)


def residual_boxes(drift: Drift, A: np.ndarray, lo: np.ndarray, hi: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Enclosures of ``f(x) - A x`` over the boxes ``lo .. hi`` (P, n): (P, n) lower and upper.

    Raises ValueError (or ZeroDivisionError) where f is not defined on a whole box.
    """
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    mid = (lo + hi) / 2
    rad = Interval(-(hi - mid), hi - mid)
    r_lo, r_hi = np.empty(lo.shape), np.empty(lo.shape)
    for i, e in enumerate(drift.exprs):
        natural = enclose(linear_residual(e, A[i]), lo, hi)
        at_mid = enclose(linear_residual(e, A[i]), mid, mid)
        _, grads = enclose_with_gradient(e, lo, hi)
        centred = at_mid
        for j, g in enumerate(grads):
            a = Interval.point(np.full(len(lo), -A[i, j]))
            slope = a if g is None else g + a
            centred = centred + slope * Interval(rad.lo[:, j], rad.hi[:, j])
        r_lo[:, i] = np.maximum(natural.lo, centred.lo)
        r_hi[:, i] = np.minimum(natural.hi, centred.hi)
    return r_lo, r_hi


@dataclass(frozen=True, eq=False)
class NonlinearSystem:
    """The true per-step system ``f(x) + B u + q + w`` a simulation runs."""

    drift: Drift
    B: np.ndarray
    q: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray

    def step(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | float = 0.0) -> np.ndarray:
        return self.drift(x) + u @ self.B.T + self.q + w
