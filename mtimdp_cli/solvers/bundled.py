"""The bundled robust value iterator: finite-horizon reach-avoid on an interval model.

Semantics (DESIGN.md §2, K = horizon):

* ``V_K = 1`` on goal states, 0 elsewhere;
* for ``t = K-1 .. 0``: goal states 1, avoid states 0, states without a choice 0; a state that is
  both goal and avoid counts as goal (it is absorbing with value 1: reaching it completes the task
  before the violation matters, which is how the labelling of a terminal state is read);
* any other state ``s``: ``V_t(s) = max_c min_{p in Gamma_c} sum_j p_j V_{t+1}(j)`` (pessimistic)
  and, as a separate sequence, ``U_t(s) = max_c max_{p in Gamma_c} sum_j p_j U_{t+1}(j)``.

``Gamma_c`` is the interval set of the choice's row (``model="imdp"``; for multiple-target models
that row is the interval hull of the sub-regions), or the union of the interval sets of its
sub-region rows (``model="rmdp"``): nature first picks the sub-region, so the pessimistic value of
the choice is the minimum over its sub-region rows and the optimistic value the maximum.

Work per step is one kernel call over the distinct rows actually used (rows are pooled: many
choices share one), then gathers and ``reduceat`` reductions over sub-regions and choices. There is
no Python loop over states, choices, rows or transitions.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..arrays import ranges
from ..errors import ModelError
from ..imdp import IMDP
from .kernels import make_kernel
from .solution import NO_ACTION, Solution, check_horizon

#: Model options: the interval hull of each choice, or the exact union of its sub-region sets.
MODELS = ("imdp", "rmdp")


def solve(imdp: IMDP, horizon: int, *, model: str = "imdp", kernel: str = "auto",
          progress: bool = False) -> Solution:
    """Robust (and optimistic) finite-horizon reach-avoid value iteration.

    Parameters
    ----------
    imdp : IMDP
        The model (S states).
    horizon : int
        K >= 0, the number of steps.
    model : str
        ``"imdp"`` (each choice's own row) or ``"rmdp"`` (min over its sub-region rows; the same
        as ``"imdp"`` when the model has no sub-regions).
    kernel : str
        ``"auto"`` (numba when installed and the solve is large, else numpy; see
        :func:`.kernels.resolve_kernel`), ``"numpy"`` or ``"numba"``.
    progress : bool
        Show a progress bar over the steps on stderr.

    Returns
    -------
    Solution
        ``lower`` (S,) = V_0, ``upper`` (S,) = U_0 (never below ``lower``), ``policy`` (K, S)
        int64: the action label of the first choice (lowest index) achieving the pessimistic
        maximum at time t, ``NO_ACTION`` for goal, avoid and choice-less states.
        ``timings = {"solve": seconds}``.

    Raises
    ------
    ModelError
        Unknown ``model`` or ``kernel`` name, or a negative horizon.
    BackendError
        ``kernel="numba"`` without numba installed.

    Notes
    -----
    A state labelled both goal and avoid counts as goal (value 1). Values are capped at 1: rows
    whose lower bounds sum to slightly more than 1 (within ``FEASIBILITY_TOL``) could otherwise
    exceed it by rounding. The first call with the numba kernel compiles it (a few seconds, once;
    the result is cached on disk), and that time is included in ``timings["solve"]``.
    """
    start = time.perf_counter()
    lower, upper, policy, _ = _iterate(imdp, horizon, model, kernel, progress, keep_table=False)
    return Solution(backend="bundled", model=model, horizon=int(horizon), lower=lower,
                    upper=upper, policy=policy, policy_source="optimal",
                    timings={"solve": time.perf_counter() - start})


def value_table(imdp: IMDP, horizon: int, *, model: str = "imdp",
                kernel: str = "auto") -> np.ndarray:
    """The whole pessimistic value table of :func:`solve`.

    Parameters
    ----------
    imdp, horizon, model, kernel
        As in :func:`solve`.

    Returns
    -------
    (K+1, S) float64
        Row ``t`` is ``V_t`` (``K - t`` steps left): row 0 equals ``solve(...).lower`` and row
        K is the goal indicator.
    """
    _, _, _, table = _iterate(imdp, horizon, model, kernel, False, keep_table=True)
    return table


@dataclass(frozen=True)
class _Plan:
    """Step-independent index arrays of one solve (built once, reused every step).

    ``A`` active states (at least one choice, neither goal nor avoid) with ``Ca`` choices in total,
    ``N`` (choice, row) pairs (``N = Ca`` for ``imdp``), ``R_sel`` distinct rows evaluated.
    """

    terminal: np.ndarray  # (S,) float64: goal indicator, also the value of every inactive state
    active: np.ndarray  # (A,) int64
    counts: np.ndarray  # (A,) int64 choices per active state
    seg: np.ndarray  # (A,) int64 start of each active state's choices, in 0..Ca-1
    labels: np.ndarray  # (Ca,) int64 action label of each active choice
    gather: np.ndarray | None  # (N,) int64 position in the evaluated rows of each (choice, row)
    # pair; None when that is the identity (every pair has its own row, in order)
    sub_starts: np.ndarray | None  # (Ca,) int64 start of each choice's pairs (rmdp only)
    rows: np.ndarray  # (R_sel,) int64 rows of the pool to evaluate


def _plan(imdp: IMDP, model: str) -> _Plan:
    terminal = imdp.goal.astype(np.float64)
    n_choices = np.diff(imdp.state_ptr)
    active = np.flatnonzero((n_choices > 0) & ~imdp.goal & ~imdp.avoid)
    counts = n_choices[active]
    choices = ranges(imdp.state_ptr[active], counts)
    seg = np.cumsum(counts) - counts
    sub_starts = None
    if model == "rmdp" and imdp.sub_ptr is not None:
        n_sub = np.diff(imdp.sub_ptr)[choices]
        used = imdp.sub_rows[ranges(imdp.sub_ptr[choices], n_sub)]
        sub_starts = np.cumsum(n_sub) - n_sub
    else:
        used = imdp.choice_row[choices]
    # Only rows reachable from active choices are evaluated; rows of goal/avoid states' choices
    # (and pooled rows no choice of this model uses) cost nothing.
    if np.all(used[1:] > used[:-1]):
        # Every (choice, row) pair has its own row, in pool order: no gather needed.
        rows, gather = used, None
    else:
        rows, gather = np.unique(used, return_inverse=True)
        gather = gather.astype(np.int64).ravel()
    return _Plan(terminal=terminal, active=active, counts=counts, seg=seg,
                 labels=imdp.choice_action[choices], gather=gather, sub_starts=sub_starts,
                 rows=rows.astype(np.int64))


def _iterate(imdp: IMDP, horizon: int, model: str, kernel: str, progress: bool,
             keep_table: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Run the value iteration; returns ``(V_0, U_0, policy (K, S), table (K+1, S) or None)``."""
    if model not in MODELS:
        raise ModelError(f"unknown model {model!r}: expected one of {', '.join(MODELS)}")
    K = check_horizon(horizon)

    plan = _plan(imdp, model)
    kern = make_kernel(imdp.row_ptr, imdp.cols, imdp.lo, imdp.hi, plan.rows, kernel,
                       steps=K)
    S = imdp.n_states
    n_active_choices = len(plan.labels)
    choice_pos = np.arange(n_active_choices, dtype=np.int64)

    v = plan.terminal.copy()
    u = plan.terminal.copy()
    policy = np.full((K, S), NO_ACTION, dtype=np.int64)
    table = np.empty((K + 1, S)) if keep_table else None
    if table is not None:
        table[K] = v
    for t in _steps(K, progress):
        if len(plan.active):
            choice_lo, choice_hi = kern.evaluate(v, u)
            if plan.gather is not None:
                choice_lo = choice_lo[plan.gather]
                choice_hi = choice_hi[plan.gather]
            if plan.sub_starts is not None:
                # Nature picks the sub-region: worst row for the pessimistic value, best row for
                # the optimistic one.
                choice_lo = np.minimum.reduceat(choice_lo, plan.sub_starts)
                choice_hi = np.maximum.reduceat(choice_hi, plan.sub_starts)
            best = np.maximum.reduceat(choice_lo, plan.seg)
            best_hi = np.maximum.reduceat(choice_hi, plan.seg)
            # The maximum is one of the segment's values exactly, so == finds it; the minimum
            # position among the hits is the lowest choice index, i.e. the lowest action label.
            hit = choice_lo == np.repeat(best, plan.counts)
            first = np.minimum.reduceat(np.where(hit, choice_pos, n_active_choices), plan.seg)
            policy[t, plan.active] = plan.labels[first]
            v = plan.terminal.copy()
            u = plan.terminal.copy()
            # Rows whose lower bounds sum to slightly above 1 (allowed rounding slack) could
            # push a value a hair above 1; no distribution does, so cap there.
            v[plan.active] = np.minimum(best, 1.0)
            u[plan.active] = np.minimum(best_hi, 1.0)
        if table is not None:
            table[t] = v
    # U_t >= V_t holds exactly in real arithmetic; remove the rounding-level violations.
    return v, np.maximum(u, v), policy, table


def _steps(horizon: int, progress: bool) -> Iterable[int]:
    """Time indices K-1 .. 0, optionally with a progress bar on stderr."""
    steps = range(horizon - 1, -1, -1)
    if not progress:
        return steps
    try:
        from tqdm import tqdm
    except ImportError:
        return _plain_progress(steps, horizon)
    return tqdm(steps, total=horizon, desc="value iteration", unit="step", file=sys.stderr)


def _plain_progress(steps: range, horizon: int) -> Iterable[int]:
    for done, t in enumerate(steps, start=1):
        yield t
        print(f"\rvalue iteration: step {done}/{horizon}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
