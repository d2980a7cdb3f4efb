"""Sets of successor means: a model known only up to a convex set (docs/design.md §8).

The controller acts on the nominal model (``system.A``, ``B``, ``q``); the true one is any
``(A, B, q)`` in the convex hull of the vertex models ``system.models``, plus a bounded term
``eta`` in the box ``system.q_uncertain`` at every step. Under the action that steers a cell
onto reference point c, the successor's mean is then not c but some m in a set M; this module
gives an outer box of ``M - c`` per (cell, reference point), which :mod:`intervals` turns into
PAC bounds that hold for every m in it at once.

Why vertices are enough: for a fixed state x and input u the mean ``A x + B u + q`` is affine in
the model, so over the hull it lies in the hull of the vertex means; over T lumped steps the
T-step map is multilinear in the per-step models, so the true one lies in the hull of the
``V^T`` lumped *sequences* of vertex models (any per-step choice, a superset that also covers a
model that changes between steps).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .partition import Grid
from .system import LinearSystem, feasible_inputs

#: Most lumped vertex sequences (V^T) a build enumerates.
MAX_SEQUENCES = 4096
#: Mean-set boxes are rounded outward to multiples of ``width / QUANTUM`` per axis (coarser,
#: by doubling, until at most ``MAX_GROUPS`` distinct boxes remain): one histogram per box.
QUANTUM = 16
MAX_GROUPS = 256
#: Relative outward widening of every computed box before rounding (float error of the
#: products; in cell widths).
BOX_SLACK = 1e-9


@dataclass(frozen=True, eq=False)
class ModelSet:
    """The per-step models the truth may be.

    Parameters
    ----------
    A : (V, n, n), B : (V, n, m), q : (V, n) vertex models (the nominal one when the config
        gives none but a ``q_uncertain`` box).
    eta_lower, eta_upper : (n,) the box of the additive term (zeros without ``q_uncertain``).
    """

    A: np.ndarray
    B: np.ndarray
    q: np.ndarray
    eta_lower: np.ndarray
    eta_upper: np.ndarray

    @property
    def n_vertices(self) -> int:
        return len(self.A)

    def to_raw(self) -> dict:
        """The ``system`` keys that give this set back (every vertex written out in full)."""
        return {"models": [{"A": a.tolist(), "B": b.tolist(), "q": c.tolist()}
                           for a, b, c in zip(self.A, self.B, self.q)],
                "q_uncertain": {"lower": self.eta_lower.tolist(),
                                "upper": self.eta_upper.tolist()}}

    def member(self, weights: np.ndarray, eta: np.ndarray, u_lower: np.ndarray,
               u_upper: np.ndarray) -> LinearSystem:
        """The per-step system ``sum_i weights_i (A_i, B_i, q_i)`` with ``q + eta``."""
        w = np.asarray(weights, np.float64)
        return LinearSystem(A=np.tensordot(w, self.A, 1), B=np.tensordot(w, self.B, 1),
                            q=w @ self.q + np.asarray(eta, np.float64),
                            u_lower=u_lower, u_upper=u_upper)

    def vertex(self, i: int, u_lower: np.ndarray, u_upper: np.ndarray) -> LinearSystem:
        """Vertex model i, with eta at the corner of the box given by the bits of i (axis a
        takes the upper end when bit a of i is set): a deterministic corner per vertex."""
        n = self.A.shape[1]
        bits = (i >> np.arange(n)) & 1
        eta = np.where(bits == 1, self.eta_upper, self.eta_lower)
        return self.member(np.eye(self.n_vertices)[i], eta, u_lower, u_upper)

    def random_member(self, rng: np.random.Generator, u_lower: np.ndarray,
                      u_upper: np.ndarray) -> LinearSystem:
        """A model drawn uniformly from the simplex of vertex weights, eta uniform in its box."""
        w = rng.dirichlet(np.ones(self.n_vertices))
        eta = rng.uniform(self.eta_lower, self.eta_upper)
        return self.member(w, eta, u_lower, u_upper)


def true_model_allowed(model: str, vertices: int) -> str | None:
    """None if ``model`` (``simulate.model``, ``simulate --model``) names a true system of a
    set of ``vertices`` vertex models (0: no model set), else what is allowed."""
    if model == "nominal" or (vertices and (model == "random" or (
            model.startswith("vertex:") and model[7:].isdigit()
            and int(model[7:]) < vertices))):
        return None
    if not vertices:
        return "nominal (the config has no system.models or system.q_uncertain)"
    return f"nominal, random or vertex:0 .. vertex:{vertices - 1} (one per system.models entry)"


def lumped_vertices(models: ModelSet, T: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                        np.ndarray]:
    """The T-step vertex sequences: ``(A_s, B_s, q_s, R_s)`` with shapes (S, n, n), (S, n, T m),
    (S, n), (S, T, n, n); ``R_s[t]`` maps the step-t additive term eta_t to x_T (so the eta
    contribution of sequence s is ``sum_t R_s[t] eta_t``). Column block t of ``B_s`` belongs to
    ``u_t`` (the order of :func:`lumping.lumped_matrices`)."""
    V, n = models.n_vertices, models.A.shape[1]
    if V ** T > MAX_SEQUENCES:
        raise ValueError(f"{V} vertex models over {T} lumped steps give {V ** T} sequences, "
                         f"more than {MAX_SEQUENCES}")
    seqs = np.array(list(itertools.product(range(V), repeat=T)), np.int64).reshape(-1, T)
    S = len(seqs)
    A_s = np.broadcast_to(np.eye(n), (S, n, n)).copy()
    R = np.empty((S, T, n, n))
    q_s = np.zeros((S, n))
    Bcols = []
    for t in range(T):  # x_{t+1} = A_t x_t + B_t u_t + q_t + eta_t: T small matrix products
        At = models.A[seqs[:, t]]
        A_s = At @ A_s
        q_s = np.einsum("sij,sj->si", At, q_s) + models.q[seqs[:, t]]
        Bcols = [At @ b for b in Bcols] + [models.B[seqs[:, t]]]
        R[:, :t] = At[:, None] @ R[:, :t]
        R[:, t] = np.eye(n)
    return A_s, np.concatenate(Bcols, axis=2), q_s, R


def mean_boxes(grid: Grid, nominal: LinearSystem, models: ModelSet | None, T: int,
               cells: np.ndarray, refs: np.ndarray,
               target_half: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Outer box of ``m - c`` over the cell, the model set and the controller's input.

    Parameters
    ----------
    grid : Grid
    nominal : the (lumped) nominal system the controller inverts.
    models : the per-step model set (None: the nominal model is exact); T : the lump.
    cells, refs : (P,) the cell and the reference cell (c = its centre) of each sub-region.
    target_half : (n,) half widths of the target box the nominal mean is steered into
        (:mod:`target_boxes`), or None: onto c itself.

    Returns
    -------
    lo, hi : (P, n), in state units.

    The nominal controller puts the nominal mean exactly on c: ``c = A0 x + B0 u + q0``. For
    vertex sequence s the mean is ``A_s x + B_s u + q_s + sum_t R_s[t] eta_t``, so ``m - c =
    (A_s - A0) x + (B_s - B0) u + (q_s - q0) + ...``. With a square B0 the input is affine in x,
    ``u = B0^-1 (c - q0 - A0 x)``, and the box over the cell is exact for each s; with a wide B0
    u is bounded by the box U instead (sound, looser). With a target box the nominal mean is
    anywhere in the target box that the cell can reach, and the input in the range that reaches
    it (:func:`_target_means`).
    """
    A0, B0, q0 = nominal.A, nominal.B, nominal.q
    if models is None:
        models = ModelSet(A=A0[None], B=B0[None], q=q0[None], eta_lower=np.zeros(len(A0)),
                          eta_upper=np.zeros(len(A0)))
    A_s, B_s, q_s, R = lumped_vertices(models, T)
    aimed = target_half is None  # the nominal mean is c: the input is affine in x
    xc = grid.centres(cells)
    half = np.broadcast_to(grid.width / 2, xc.shape)
    c = grid.centres(refs)
    e_mid = (models.eta_lower + models.eta_upper) / 2
    e_rad = (models.eta_upper - models.eta_lower) / 2
    u_lo = np.broadcast_to(nominal.u_lower, (len(xc), len(nominal.u_lower)))
    u_hi = np.broadcast_to(nominal.u_upper, u_lo.shape)
    if not aimed:
        nom_lo, nom_hi, u_lo, u_hi = _target_means(nominal, xc, half, c, target_half)
    lo = np.full(xc.shape, np.inf)
    hi = np.full(xc.shape, -np.inf)
    for s in range(len(A_s)):  # few sequences; vectorized over the sub-regions
        dB = B_s[s] - B0
        eta_mid = sum(R[s, t] @ e_mid for t in range(T))
        eta_rad = sum(np.abs(R[s, t]) @ e_rad for t in range(T))
        if aimed and nominal.square:
            N = np.linalg.solve(B0.T, dB.T).T  # dB B0^-1
            M = A_s[s] - A0 - N @ A0
            mid = xc @ M.T + (c - q0) @ N.T + (q_s[s] - q0) + eta_mid
            rad = half @ np.abs(M).T + eta_rad
        else:
            uc, ur = (u_lo + u_hi) / 2, (u_hi - u_lo) / 2
            M = A_s[s] - A0
            mid = xc @ M.T + uc @ dB.T + (q_s[s] - q0) + eta_mid
            rad = half @ np.abs(M).T + ur @ np.abs(dB).T + eta_rad
        np.minimum(lo, mid - rad, out=lo)
        np.maximum(hi, mid + rad, out=hi)
    if not aimed:  # plus where the nominal mean can be
        lo, hi = lo + nom_lo, hi + nom_hi
    return lo, hi


def _target_means(nominal: LinearSystem, xc: np.ndarray, half: np.ndarray, c: np.ndarray,
                  target_half: np.ndarray) -> tuple[np.ndarray, ...]:
    """Target boxes (one input): where the nominal mean ``A x + b u + q`` can be, relative to
    c, and which inputs the controller can use, for x anywhere in the cell.

    The mean is in the target box and in the box of ``A Q + q + b U``: their intersection, per
    axis (along an axis the input does not move, that is the cell's own spread, often far less
    than the box). The input satisfies ``b_i u in [c_i - h_i - (A x + q)_i, c_i + h_i -
    (A x + q)_i]`` on every axis with ``b_i != 0``, hence lies in the intersection over those
    axes of these intervals widened over the cell, and in U.

    Returns
    -------
    lo, hi : (P, n) the mean's box minus c; u_lo, u_hi : (P, 1) the inputs' range.
    """
    b = nominal.B[:, 0]
    r_mid = xc @ nominal.A.T + nominal.q
    r_rad = half @ np.abs(nominal.A).T
    ul, uh = nominal.u_lower[0], nominal.u_upper[0]
    reach_lo = r_mid - r_rad + np.minimum(b * ul, b * uh)
    reach_hi = r_mid + r_rad + np.maximum(b * ul, b * uh)
    lo = np.maximum(c - target_half, reach_lo) - c
    hi = np.minimum(c + target_half, reach_hi) - c
    # the inputs for some x of the cell: those of the cell's centre into the box widened by
    # the cell's spread
    u_lo, u_hi = feasible_inputs(nominal, xc, c, target_half + r_rad)
    return lo, hi, u_lo[:, None], np.maximum(u_hi, u_lo)[:, None]


@dataclass(frozen=True, eq=False)
class MeanGroups:
    """Sub-regions grouped by their rounded mean-set box.

    Parameters
    ----------
    lo, hi : (G, n) float64, the boxes of ``m - c`` in cell widths (multiples of
        ``1 / quantum``), lo <= 0 <= hi not required.
    of : (P,) int64, group of each sub-region.
    quantum : int, the rounding unit is ``width / quantum``.
    """

    lo: np.ndarray
    hi: np.ndarray
    of: np.ndarray
    quantum: int

    @property
    def count(self) -> int:
        return len(self.lo)

    @property
    def exact(self) -> bool:
        """Every mean is the reference point itself (today's construction)."""
        return bool(np.all(self.lo == 0) and np.all(self.hi == 0))


def group_boxes(lo: np.ndarray, hi: np.ndarray, width: np.ndarray,
                max_groups: int = MAX_GROUPS, refs: np.ndarray | None = None,
                max_pairs: int | None = None) -> MeanGroups:
    """Round the (P, n) boxes of ``m - c`` (state units) outward to a lattice of cell fractions
    and group equal ones. The lattice starts at ``width / QUANTUM`` and is coarsened by halving
    ``quantum`` until at most ``max_groups`` boxes remain and, given the sub-regions' reference
    cells ``refs``, at most ``max_pairs`` distinct (reference cell, box) rows. If even whole
    cells give too many rows, every sub-region takes the hull of the boxes of its reference
    cell (one row per reference cell, as without a mean set). Coarser boxes and hulls are still
    outer ones.
    """
    lo_c = np.asarray(lo) / width
    hi_c = np.asarray(hi) / width
    slack = BOX_SLACK * (1 + np.maximum(np.abs(lo_c), np.abs(hi_c)))
    lo_c, hi_c = lo_c - slack, hi_c + slack
    out = _rounded(lo_c, hi_c, max_groups, refs, max_pairs)
    if out is None:  # one box per reference cell: the hull of its sub-regions' boxes
        _, inv = np.unique(refs, return_inverse=True)
        inv = inv.ravel()
        h_lo = np.full((inv.max() + 1, lo_c.shape[1]), np.inf)
        h_hi = np.full_like(h_lo, -np.inf)
        np.minimum.at(h_lo, inv, lo_c)
        np.maximum.at(h_hi, inv, hi_c)
        out = _rounded(h_lo[inv], h_hi[inv], max_groups, None, None)
    return out


def _rounded(lo_c: np.ndarray, hi_c: np.ndarray, max_groups: int, refs: np.ndarray | None,
             max_pairs: int | None) -> MeanGroups | None:
    """:func:`group_boxes` on a lattice: None when whole cells still give too many rows."""
    quantum = QUANTUM
    n = lo_c.shape[1] if lo_c.ndim == 2 else 0
    while True:
        key = np.concatenate([np.floor(lo_c * quantum), np.ceil(hi_c * quantum)], axis=1)
        uniq, of = np.unique(key.astype(np.int64), axis=0, return_inverse=True)
        pairs_ok = refs is None or max_pairs is None or \
            len(np.unique(np.asarray(refs) * len(uniq) + of.ravel())) <= max_pairs
        if len(uniq) <= max_groups and pairs_ok:
            break
        if quantum == 1:
            if not pairs_ok:
                return None
            break
        quantum //= 2
    return MeanGroups(lo=uniq[:, :n] / quantum, hi=uniq[:, n:] / quantum,
                      of=of.ravel().astype(np.int64), quantum=quantum)


def exact_groups(count: int, n: int) -> MeanGroups:
    """One group, M = {c}: the paper's construction."""
    return MeanGroups(lo=np.zeros((1, n)), hi=np.zeros((1, n)), of=np.zeros(count, np.int64),
                      quantum=QUANTUM)
