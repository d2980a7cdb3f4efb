"""The bundled solver's reach-avoid entry point: finite-horizon reach-avoid on an interval model,
through the one engine (:func:`mtimdp_cli.spec.solve.solve`).

Semantics (K = horizon):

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

This is the engine's reach-avoid product (two layers, of which only the running one iterates):
per step one kernel call over the distinct pooled rows the choices use, then gathers and
``reduceat`` reductions; no Python loop over states, choices, rows or transitions.
"""

from __future__ import annotations

import time

import numpy as np

from ..horizon import Horizon
from ..imdp import IMDP
from ..spec.engine import Layered
from ..spec.product import reach_avoid_product
from ..spec.solve import MODELS, Problem
from ..spec.solve import solve as solve_problem
from .solution import Solution, check_horizon

__all__ = ["MODELS", "solve", "value_table"]


def solve(imdp: IMDP, horizon: int, *, model: str = "imdp", kernel: str = "auto",
          progress: bool = False) -> Solution:
    """Robust (and optimistic) finite-horizon reach-avoid value iteration.

    Parameters
    ----------
    imdp : IMDP
        The model (S states) with its goal / avoid labels.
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
    Values are capped at 1: rows whose lower bounds sum to slightly more than 1 (within
    ``FEASIBILITY_TOL``) could otherwise exceed it by rounding. The first call with the numba
    kernel compiles it (a few seconds, once; the result is cached on disk), and that time is
    included in ``timings["solve"]``.
    """
    start = time.perf_counter()
    sol = solve_problem(_problem(imdp, horizon, model), kernel=kernel, progress=progress)
    return Solution(backend="bundled", model=model, horizon=int(horizon), lower=sol.lower,
                    upper=sol.upper, policy=sol.state_policy().astype(np.int64),
                    policy_source="optimal", timings={"solve": time.perf_counter() - start})


def value_table(imdp: IMDP, horizon: int, *, model: str = "imdp",
                kernel: str = "auto") -> np.ndarray:
    """The whole pessimistic value table of :func:`solve`.

    Returns
    -------
    (K+1, S) float64
        Row ``t`` is ``V_t`` (``K - t`` steps left): row 0 equals ``solve(...).lower`` and row
        K is the goal indicator.
    """
    p = _problem(imdp, horizon, model)
    table = Layered(imdp, p.product, model, kernel).finite(p.horizon.lumped,
                                                          keep_table=True).table
    return np.stack([p.product.resolve(t)[p.product.initial] for t in table])


def _problem(imdp: IMDP, horizon: int, model: str) -> Problem:
    return Problem(imdp=imdp, product=reach_avoid_product(imdp.goal, imdp.avoid),
                   horizon=Horizon(check_horizon(horizon)), model=model)
