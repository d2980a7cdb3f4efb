"""T-step lumping of an under-actuated system (docs/design.md §5).

Over T steps of ``x+ = A x + B u + q + w`` (B of shape n x m, any m >= 1)::

    x_{k+T} = A^T x_k + B_T v + q_T + w_T,    B_T = [A^(T-1) B, ..., A B, B],
    v = (u_k, ..., u_{k+T-1}) in U^T,          q_T = sum_i A^i q,
    w_T = sum_i A^(T-1-i) w_{k+i}.

The abstraction is built on this lumped model (``system.LinearSystem`` with A^T, B_T, q_T and
the box U^T), so a lumped step is T time steps and the certificate speaks of the state at the
lumped times 0, T, 2T, ...; what happens in between is checked by simulation only.

Noise: the per-step samples are assumed i.i.d. (the paper's assumption); grouping them into
DISJOINT consecutive blocks of T gives ``floor(Z / T)`` i.i.d. samples of w_T. A generator
draws ``count`` lumped samples, each from T fresh per-step draws.
"""

from __future__ import annotations

import numpy as np

from .system import LinearSystem

#: B_T counts as full row rank when its n-th singular value is above this fraction of its
#: largest (the same threshold as the invertibility check of a square B).
RANK_RTOL = 1e-12
#: Longest lump accepted (configs and controller files), per state axis: T <= MAX_LUMP_PER_AXIS n.
#: auto never needs more than n; B_T has T m columns and every cover test of a build grows with
#: them (the double integrator builds in seconds at T = 4, in a minute at T = 5).
MAX_LUMP_PER_AXIS = 2


def powers(A: np.ndarray, T: int) -> np.ndarray:
    """(T+1, n, n) ``A^0, A^1, ..., A^T``."""
    out = np.empty((T + 1,) + A.shape)
    out[0] = np.eye(len(A))
    for i in range(1, T + 1):
        out[i] = out[i - 1] @ A
    return out


def lumped_matrices(A: np.ndarray, B: np.ndarray, q: np.ndarray,
                    T: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A^T`` (n, n), ``B_T = [A^(T-1) B, ..., A B, B]`` (n, T m) and ``q_T`` (n,)."""
    P = powers(np.asarray(A, np.float64), T)
    B_T = np.hstack([P[T - 1 - i] @ B for i in range(T)])
    q_T = P[:T].sum(axis=0) @ q
    return P[T], B_T, q_T


def row_rank(M: np.ndarray) -> int:
    """Numerical row rank of M (n, p): singular values above ``RANK_RTOL`` of the largest."""
    s = np.linalg.svd(np.atleast_2d(M), compute_uv=False)
    return int(np.sum(s > RANK_RTOL * s.max(initial=0.0))) if s.size and s.max() > 0 else 0


def auto_lump(A: np.ndarray, B: np.ndarray) -> int | None:
    """The smallest T <= n with ``rank B_T = n``, or None (the pair (A, B) is not
    controllable)."""
    n = len(A)
    for T in range(1, n + 1):
        if row_rank(lumped_matrices(A, B, np.zeros(n), T)[1]) == n:
            return T
    return None


def lumped_system(A: np.ndarray, B: np.ndarray, q: np.ndarray, u_lower: np.ndarray,
                  u_upper: np.ndarray, T: int) -> LinearSystem:
    """The T-step model as a :class:`LinearSystem` (inputs ``v`` in the box ``U^T``)."""
    A_T, B_T, q_T = lumped_matrices(A, B, q, T)
    return LinearSystem(A=A_T, B=B_T, q=q_T, u_lower=np.tile(u_lower, T),
                        u_upper=np.tile(u_upper, T))


def lumped_samples(samples: np.ndarray, A: np.ndarray, T: int) -> np.ndarray:
    """w_T from per-step samples: disjoint consecutive groups of T, vectorized.

    Parameters
    ----------
    samples : (Z, n) per-step noise samples, in recorded order.
    A : (n, n)
    T : int >= 1

    Returns
    -------
    (floor(Z / T), n): group g gives ``sum_i A^(T-1-i) w_{gT+i}``; a remainder of fewer than
    T samples is not used.
    """
    samples = np.asarray(samples, np.float64)
    if T == 1:
        return samples
    Z, n = samples.shape
    groups = samples[: (Z // T) * T].reshape(Z // T, T, n)
    weights = powers(A, T - 1)[::-1]  # weights[i] = A^(T-1-i)
    return np.einsum("tij,gtj->gi", weights, groups)


def split_inputs(v: np.ndarray, T: int) -> np.ndarray:
    """(P, T m) lumped inputs -> (P, T, m) per-step inputs ``u_k, ..., u_{k+T-1}``."""
    return v.reshape(len(v), T, -1)
