"""PAC bounds (Theorem 1) against the paper's binomial sums, evaluated exactly."""

from __future__ import annotations

from fractions import Fraction
from math import comb

import mpmath
import numpy as np
import pytest

from mtimdp_cli.intervals import pac_bounds

mpmath.mp.dps = 60


def _binom_cdf(Z: int, k: int, p) -> mpmath.mpf:
    """sum_{i=0}^{k} C(Z,i) (1-p)^i p^(Z-i), exactly to 60 digits, summing the shorter tail."""
    p = mpmath.mpf(p)

    def term(i):
        return comb(Z, i) * (1 - p) ** i * p ** (Z - i)

    if k < 0:
        return mpmath.mpf(0)
    if k <= Z // 2:
        return mpmath.fsum(term(i) for i in range(k + 1))
    return 1 - mpmath.fsum(term(i) for i in range(k + 1, Z + 1))


def lower_sum(Z: int, k: int, p) -> mpmath.mpf:
    """The paper's equation for the lower bound: equals beta/(2Z) at the exact root."""
    return _binom_cdf(Z, k, p)


def upper_sum(Z: int, k: int, p) -> mpmath.mpf:
    """The paper's equation for the upper bound: equals beta/(2Z) at the exact root."""
    return 1 - _binom_cdf(Z, k - 1, p)


CASES = [(20000, 0, 1e-8), (20000, 1, 1e-8), (20000, 137, 1e-8), (20000, 1500, 1e-8),
         (3000, 1500, 1e-8),
         (20000, 19999, 1e-8), (20000, 20000, 1e-8), (1000, 37, 1e-3), (100, 50, 0.1),
         (20, 3, 1e-2), (5, 5, 0.5), (5, 0, 0.5)]


@pytest.mark.parametrize("Z,k,beta", CASES)
def test_bounds_solve_the_binomial_equations(Z, k, beta):
    lo, hi = (float(v[0]) for v in pac_bounds(np.array([k]), Z, beta))
    target = mpmath.mpf(beta) / (2 * Z)
    if k == Z:
        assert lo == 0.0
    else:
        s = lower_sum(Z, k, lo)
        # outward rounding: lo is at most a hair below the exact root, never above it
        assert s <= target * (1 + 1e-9)
        assert s >= target * (1 - 1e-6)
    if k == 0:
        assert hi == 1.0
    elif hi == 1.0:
        # the exact root is closer to 1 than a double can express: 1.0 is the sound rounding
        assert upper_sum(Z, k, 1 - 1e-15) > target
    else:
        s = upper_sum(Z, k, hi)
        assert s <= target * (1 + 1e-9)
        assert s >= target * (1 - 1e-6)
    assert 0 <= lo <= (Z - k) / Z <= hi <= 1


def test_closed_forms_at_the_extremes():
    Z, beta = 20000, 1e-8
    (lo0, hi0), (loZ, hiZ) = (pac_bounds(np.array([k]), Z, beta) for k in (0, Z))
    # k = 0: every sample inside -> lo solves p^Z = beta/2Z; k = Z: hi = 1 - (beta/2Z)^(1/Z)
    assert float(lo0[0]) == pytest.approx((beta / (2 * Z)) ** (1 / Z), rel=1e-11)
    assert float(hiZ[0]) == pytest.approx(1 - (beta / (2 * Z)) ** (1 / Z), rel=1e-9)
    assert float(hi0[0]) == 1.0 and float(loZ[0]) == 0.0


def test_small_case_with_exact_rationals():
    Z, k, beta = 20, 3, Fraction(1, 100)
    lo, hi = (Fraction(float(v[0])) for v in pac_bounds(np.array([k]), Z, float(beta)))
    target = beta / (2 * Z)
    s_lo = sum(comb(Z, i) * (1 - lo) ** i * lo ** (Z - i) for i in range(k + 1))
    s_hi = 1 - sum(comb(Z, i) * (1 - hi) ** i * hi ** (Z - i) for i in range(k))
    assert abs(s_lo / target - 1) < Fraction(1, 10**6) and s_lo <= target
    assert abs(s_hi / target - 1) < Fraction(1, 10**6) and s_hi <= target


def test_vectorized_and_monotone():
    Z = 500
    k = np.arange(Z + 1)
    lo, hi = pac_bounds(k, Z, 1e-6)
    assert np.all(np.diff(lo) <= 0) and np.all(np.diff(hi) <= 0)  # more outside -> lower p
    assert np.all(lo <= hi)
    with pytest.raises(ValueError):
        pac_bounds(np.array([Z + 1]), Z, 1e-6)
