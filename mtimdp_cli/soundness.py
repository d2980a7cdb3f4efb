"""Closed-form soundness check of an abstraction whose noise is Gaussian.

When the noise is ``N(mu, Sigma)`` the true transition probability of every model entry is known:
from the reference point ``c`` of a sub-region, ``P(c + w in Q_k) = P(w in Q_k - c)``, a product
of normal CDF differences when ``Sigma`` is diagonal (the Gaussian over a box otherwise). The
check compares every listed entry of every choice with the true probabilities of the sub-regions
the c* rule actually uses (``abstraction.actions``, what the controller does), so it judges the
model against the closed loop:

* a listed cell ``k``: each sub-region's ``P_l(k)`` must lie in ``[lo_k, hi_k]``;
* the outside ("sink") entry: it stands for everything the row does not list (outside the
  domain, and cells the row leaves out), so its true probability is ``1 - sum_k P_l(k)``.

A lower bound above the true probability (or an upper bound below it) means the true system is
not among the model's, and its certified bounds need not hold. PAC intervals may miss with
probability beta each; with beta = 1e-8 the sound construction shows no miss in practice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from .arrays import ranges
from .errors import MtimdpError

#: Absolute slack of the comparison (CDF differences are exact to ~1e-16 on the diagonal path).
TOL_DIAGONAL = 1e-12
#: Slack for a correlated Gaussian (numerical integration, ``abseps`` below).
TOL_CORRELATED = 1e-7


@dataclass(frozen=True)
class SoundnessReport:
    """What :func:`check_against_gaussian` found.

    ``entries`` and the ``*_violations`` counts are (choice, successor) entries, as the model's
    transitions are counted; ``rows_*`` count distinct entries of the row pool.
    """

    entries: int
    lower_violations: int
    upper_violations: int
    rows_entries: int
    rows_violations: int
    max_lower_excess: float  # largest lo - P (0 if none)
    max_upper_deficit: float  # largest P - hi (0 if none)
    tol: float
    worst: tuple  # up to 5 dicts: state, action, successor, lo, hi, true

    @property
    def ok(self) -> bool:
        return self.lower_violations == 0 and self.upper_violations == 0

    def to_dict(self) -> dict:
        return {k: (list(v) if k == "worst" else v) for k, v in self.__dict__.items()} | {
            "ok": self.ok}


def box_probability(lower: np.ndarray, upper: np.ndarray, mean: np.ndarray,
                    cov: np.ndarray) -> np.ndarray:
    """``P(lower <= w <= upper)`` for ``w ~ N(mean, cov)``.

    Parameters
    ----------
    lower, upper : (K, n) box corners.
    mean : (n,); cov : (n, n).

    Returns
    -------
    (K,) float64.
    """
    if np.allclose(cov, np.diag(np.diag(cov)), rtol=0, atol=0):
        sd = np.sqrt(np.diag(cov))
        a, b = (lower - mean) / sd, (upper - mean) / sd
        # Upper tail through the survival function: no cancellation far from the mean.
        right = a > 0
        p = np.where(right, ndtr(-a) - ndtr(-b), ndtr(b) - ndtr(a))
        return np.prod(np.maximum(p, 0.0), axis=1)
    from scipy.stats import multivariate_normal

    dist = multivariate_normal(mean, cov, allow_singular=True, abseps=1e-10, releps=1e-10)
    out = dist.cdf(upper, lower_limit=lower)
    return np.clip(np.atleast_1d(out), 0.0, 1.0)


def offset_probabilities(offsets: np.ndarray, width: np.ndarray, mean: np.ndarray,
                         cov: np.ndarray) -> np.ndarray:
    """(K, n) integer grid offsets d -> (K,) ``P(w in Q_{j+d} - c_j)`` on a uniform grid."""
    d = np.asarray(offsets, np.float64)
    return box_probability((d - 0.5) * width, (d + 0.5) * width, mean, cov)


def lumped_gaussian(mean: np.ndarray, cov: np.ndarray, A: np.ndarray,
                    T: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean (n,) and covariance (n, n) of the T-step noise ``w_T = sum_i A^(T-1-i) w_i``
    (module :mod:`lumping`) for i.i.d. ``w_i ~ N(mean, cov)``; T = 1 gives them back."""
    if T == 1:
        return mean, cov
    from .lumping import powers

    P = powers(np.asarray(A, np.float64), T - 1)  # A^0 .. A^(T-1)
    return P.sum(axis=0) @ mean, np.einsum("tij,jk,tlk->il", P, cov, P)


def check_against_gaussian(ab, worst: int = 5) -> SoundnessReport:
    """Compare every listed entry of ``ab.imdp`` with the true Gaussian probabilities.

    Parameters
    ----------
    ab : :class:`mtimdp_cli.abstraction.Abstraction` built with ``noise.generator: gaussian``
        (with ``system.lump`` T > 1: the T-step noise, Gaussian too).
    worst : how many of the worst entries to describe in the report.

    Raises
    ------
    MtimdpError
        If the build's noise is not a Gaussian given in closed form.
    """
    nz = ab.config.noise
    if nz.generator != "gaussian":
        what = "recorded samples" if nz.samples_file is not None else f"generator {nz.generator}"
        raise MtimdpError(f"{ab.config.source}: the closed-form check needs noise.generator: "
                          f"gaussian, the build uses {what}")
    mean, cov = lumped_gaussian(np.asarray(nz.params["mean"], float),
                                np.asarray(nz.params["cov"], float), ab.config.A,
                                getattr(ab.config, "lump", 1))
    diagonal = np.allclose(cov, np.diag(np.diag(cov)), rtol=0, atol=0)
    tol = TOL_DIAGONAL if diagonal else TOL_CORRELATED
    m, acts, grid = ab.imdp, ab.actions, ab.grid
    lens = m.row_lengths
    # Every (row, reference cell) the closed loop can meet: a choice's row with each of the
    # c* rule's sub-regions of that choice.
    pair_row = np.repeat(m.choice_row, acts.L)
    pairs = np.unique(np.stack([pair_row, acts.sub_refs], 1), axis=0) if len(pair_row) else \
        np.zeros((0, 2), np.int64)
    rows, refs = pairs[:, 0], pairs[:, 1]
    n_ent = lens[rows]
    entry = ranges(m.row_ptr[rows], n_ent)  # row-pool entry of each (pair, successor)
    owner = np.repeat(np.arange(len(pairs)), n_ent)
    col = m.cols[entry]
    sink = col == grid.sink
    off = grid.multi_index(np.where(sink, 0, col)) - grid.multi_index(refs)[owner]
    uniq, inv = np.unique(off[~sink], axis=0, return_inverse=True)
    p = np.zeros(len(entry))
    p[~sink] = offset_probabilities(uniq, grid.width, mean, cov)[inv.ravel()]
    listed_mass = np.bincount(owner, p, minlength=len(pairs))
    p[sink] = np.maximum(1.0 - listed_mass[owner[sink]], 0.0)
    lo_excess = m.lo[entry] - p
    hi_deficit = p - m.hi[entry]
    # Worst over the sub-regions, per row-pool entry.
    T = len(m.cols)
    worst_lo = np.full(T, -np.inf)
    worst_hi = np.full(T, -np.inf)
    np.maximum.at(worst_lo, entry, lo_excess)
    np.maximum.at(worst_hi, entry, hi_deficit)
    truth_at = np.zeros(T)
    if len(entry):
        order = np.lexsort((-lo_excess, entry))
        first = order[np.r_[True, entry[order][1:] != entry[order][:-1]]]
        truth_at[entry[first]] = p[first]
    bad_lo, bad_hi = worst_lo > tol, worst_hi > tol
    uses = np.bincount(m.choice_row, minlength=m.n_rows)  # choices per row
    per_entry = np.repeat(uses, lens)  # (T,) choice-level multiplicity of each pool entry
    checked = np.zeros(T, bool)
    checked[entry] = True
    bad = bad_lo | bad_hi
    described = []
    if bad.any():
        row_of = np.repeat(np.arange(m.n_rows), lens)
        choice_of_row = np.full(m.n_rows, -1, np.int64)
        choice_of_row[m.choice_row[::-1]] = np.arange(m.n_choices)[::-1]  # first user
        state = m.choice_state
        for e in np.argsort(-np.maximum(worst_lo, worst_hi))[:min(worst, int(bad.sum()))]:
            c = int(choice_of_row[row_of[e]])
            described.append({"state": int(state[c]), "action": int(m.choice_action[c]),
                              "successor": int(m.cols[e]), "lo": float(m.lo[e]),
                              "hi": float(m.hi[e]), "true": float(truth_at[e])})
    return SoundnessReport(
        entries=int(per_entry[checked].sum()), lower_violations=int(per_entry[bad_lo].sum()),
        upper_violations=int(per_entry[bad_hi].sum()), rows_entries=int(checked.sum()),
        rows_violations=int(bad.sum()),
        max_lower_excess=float(max(worst_lo.max(initial=0.0), 0.0)),
        max_upper_deficit=float(max(worst_hi.max(initial=0.0), 0.0)), tol=tol,
        worst=tuple(described))
