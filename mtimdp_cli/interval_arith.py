"""Interval arithmetic with outward rounding, vectorized over numpy arrays.

An :class:`Interval` holds arrays ``lo <= hi`` of one shape; every operation returns an interval
that contains the exact result for every pair of real numbers in its arguments. Exact IEEE
operations (+, -, *, /) are rounded to nearest, so each end moves one ulp outward
(``np.nextafter``); the library functions (sin, cos, exp, log, tanh, sqrt, powers) are not
correctly rounded by the C library, so their ends move ``LIBM_ULPS`` ulps outward. Extrema of
sin and cos inside an interval are found from a widened test, so a maximum near an end is never
missed.

Why not a library: ``mpmath.iv`` is exact but works on one Python object at a time (a
40 000-cell partition takes minutes), ``pyinterval`` (crlibm) is scalar and unmaintained, and
python-flint's arb balls are a compiled dependency without numpy vectorization. The tests check
this module against mpmath's multi-precision values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Ulps added outward to the result of a library function (glibc documents at most 1-2 ulp of
#: error for these; 4 is a margin).
LIBM_ULPS = 4
_TWO_PI = 2 * np.pi


def _down(x: np.ndarray, ulps: int = 1) -> np.ndarray:
    for _ in range(ulps):
        x = np.nextafter(x, -np.inf)
    return x


def _up(x: np.ndarray, ulps: int = 1) -> np.ndarray:
    for _ in range(ulps):
        x = np.nextafter(x, np.inf)
    return x


@dataclass(frozen=True, eq=False)
class Interval:
    """Arrays ``lo`` and ``hi`` of one shape, ``lo <= hi`` (NaN-free)."""

    lo: np.ndarray
    hi: np.ndarray

    @staticmethod
    def point(x) -> Interval:
        x = np.asarray(x, np.float64)
        return Interval(x, x)

    def __add__(self, o: Interval) -> Interval:
        return Interval(_down(self.lo + o.lo), _up(self.hi + o.hi))

    def __sub__(self, o: Interval) -> Interval:
        return Interval(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __mul__(self, o: Interval) -> Interval:
        p = np.stack(np.broadcast_arrays(self.lo * o.lo, self.lo * o.hi, self.hi * o.lo,
                                         self.hi * o.hi))
        # 0 * inf is NaN: a zero factor gives 0 whatever the other (the ends are finite here)
        p = np.where(np.isnan(p), 0.0, p)
        return Interval(_down(p.min(axis=0)), _up(p.max(axis=0)))

    def __truediv__(self, o: Interval) -> Interval:
        if np.any((o.lo <= 0) & (o.hi >= 0)):
            raise ZeroDivisionError("division by an interval that contains 0")
        inv = Interval(_down(1.0 / o.hi), _up(1.0 / o.lo))
        return self * inv

    def power(self, k: int) -> Interval:
        """``x ** k`` for an integer k >= 0 (even powers are not the product of factors: the
        dependency would widen ``[-1, 1] ** 2`` to ``[-1, 1]``)."""
        if k == 0:
            return Interval(np.ones_like(self.lo), np.ones_like(self.hi))
        a, b = self.lo ** k, self.hi ** k
        if k % 2:
            lo, hi = a, b
        else:
            lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(a, b))
            hi = np.maximum(a, b)
        out_lo = _down(lo, LIBM_ULPS)
        if k % 2 == 0:
            out_lo = np.maximum(out_lo, 0.0)
        return Interval(out_lo, _up(hi, LIBM_ULPS))

    def _monotone(self, fn, lo_ok: float | None = None, name: str = "") -> Interval:
        if lo_ok is not None and np.any(self.lo < lo_ok):
            raise ValueError(f"{name} of an interval that reaches below {lo_ok:g}")
        with np.errstate(over="ignore", divide="ignore"):
            return Interval(_down(fn(self.lo), LIBM_ULPS), _up(fn(self.hi), LIBM_ULPS))

    def exp(self) -> Interval:
        out = self._monotone(np.exp)
        return Interval(np.maximum(out.lo, 0.0), out.hi)

    def log(self) -> Interval:
        if np.any(self.lo <= 0):
            raise ValueError("log of an interval that reaches 0 or below")
        return self._monotone(np.log)

    def sqrt(self) -> Interval:
        out = self._monotone(np.sqrt, 0.0, "sqrt")
        return Interval(np.maximum(out.lo, 0.0), out.hi)

    def tanh(self) -> Interval:
        out = self._monotone(np.tanh)
        return Interval(np.maximum(out.lo, -1.0), np.minimum(out.hi, 1.0))

    def abs(self) -> Interval:
        lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0,
                      np.minimum(np.abs(self.lo), np.abs(self.hi)))
        return Interval(lo, np.maximum(np.abs(self.lo), np.abs(self.hi)))

    def sin(self) -> Interval:
        return self._periodic(np.sin, np.pi / 2)

    def cos(self) -> Interval:
        return self._periodic(np.cos, 0.0)

    def _periodic(self, fn, peak: float) -> Interval:
        """sin or cos: the ends' values, with 1 (-1) where a maximum (minimum) at
        ``peak + 2 k pi`` (``peak + pi + 2 k pi``) may lie inside. The test widens the interval
        by a relative 1e-12 so that the rounding of ``pi`` never hides an extremum."""
        a, b = fn(self.lo), fn(self.hi)
        lo = _down(np.minimum(a, b), LIBM_ULPS)
        hi = _up(np.maximum(a, b), LIBM_ULPS)
        pad = 1e-12 * (1.0 + np.maximum(np.abs(self.lo), np.abs(self.hi)))
        wide = self.hi - self.lo + 2 * pad >= _TWO_PI
        has_max = wide | (np.floor((self.hi + pad - peak) / _TWO_PI)
                          > np.floor((self.lo - pad - peak) / _TWO_PI))
        has_min = wide | (np.floor((self.hi + pad - peak - np.pi) / _TWO_PI)
                          > np.floor((self.lo - pad - peak - np.pi) / _TWO_PI))
        return Interval(np.where(has_min, -1.0, np.maximum(lo, -1.0)),
                        np.where(has_max, 1.0, np.minimum(hi, 1.0)))
