"""Solve a run's task with the bundled engine: finite horizon exactly, infinite horizon by
interval iteration plus an evaluation of the stationary policy it returns.

What is certified (lower bounds for the system, with the abstraction's confidence):

* finite horizon: the exact pessimistic K-step value of the product (time-dependent policy);
* infinite horizon, reach-type tasks: the *lower* sequence of interval iteration for the chosen
  stationary policy (evaluated on its own, so the bound is the policy's, not the optimum's:
  a greedy policy may loop where the optimum does not);
* infinite horizon, safety: ``1 - U`` with ``U`` the upper sequence of the policy's reach-fail
  probability.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..imdp import IMDP
from ..partition import Grid
from .engine import Layered, LayerSolution
from .model import Spec
from .product import Product, product_of


@dataclass(frozen=True, eq=False)
class SpecSolution:
    """Values and policy of a task on an iMDP with S states and Q automaton layers.

    Parameters
    ----------
    backend, model : str
    horizon : int or None (infinite)
    lower, upper : (S,) float64
        From the initial automaton state (the start cell's label read adversarially):
        ``lower`` is certified for ``policy``; ``upper``: finite horizon the optimistic value,
        infinite horizon an upper bound on the best certifiable (robust) value.
    layer_lower, layer_upper : (Q, S) float64
        The same per post state ``(q, s)`` (automaton in ``q`` after reading ``s``'s label).
    policy : (K, Q, S) int64
        Action label per step, automaton state and cell (K = 1 and ``stationary`` for infinite
        horizon), -1 = none.
    info : dict
        iterations, gap, converged, verified, prob0/prob1 counts (infinite horizon).
    """

    backend: str
    model: str
    horizon: int | None
    lower: np.ndarray
    upper: np.ndarray
    layer_lower: np.ndarray
    layer_upper: np.ndarray
    policy: np.ndarray
    stationary: bool
    spec: Spec
    product: Product
    policy_source: str = "optimal"
    info: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)


def solve_task(imdp: IMDP, grid: Grid, spec: Spec, horizon: int | None, *, model: str = "imdp",
               kernel: str = "auto") -> SpecSolution:
    """Solve ``spec`` on ``imdp`` (states ``0..N-1`` the cells of ``grid``, state N the sink).

    Parameters
    ----------
    imdp : IMDP
    grid : Grid
    spec : Spec
    horizon : K, or None for ``horizon: inf``.
    model : "imdp" or "rmdp".
    kernel : "auto", "numpy" or "numba".
    """
    t0 = time.perf_counter()
    prod = product_of(imdp, grid, spec)
    game = Layered(imdp, prod, model, kernel)
    info: dict = {}
    if horizon is not None:
        sol = game.finite(horizon)
        lay_lo, lay_hi, policy, stationary = sol.lower, sol.upper, sol.policy, False
        lo_worst, hi_worst = "min", "max"
        source = "optimal"
    else:
        opt = game.infinite(spec.tolerance, spec.max_iterations)
        ev = game.infinite(spec.tolerance, spec.max_iterations, policy_choice=opt.choice[0],
                           upper_start=opt.upper)
        info = {"tolerance": spec.tolerance, "iterations": opt.iterations, "gap": opt.gap,
                "converged": opt.converged, "verified_upper": opt.verified,
                "prob0_states": opt.prob0, "prob1_states": opt.prob1,
                "policy_iterations": ev.iterations, "policy_gap": ev.gap,
                "policy_converged": ev.converged}
        lay_lo, lay_hi = _certified(prod, opt, ev)
        policy, stationary = ev.policy, True
        lo_worst = hi_worst = "min" if prod.objective == "reach" else "min"
        source = "stationary (interval iteration), evaluated on its own"
    pre_lo = prod.resolve(lay_lo, lo_worst)[prod.initial]
    pre_hi = prod.resolve(lay_hi, hi_worst)[prod.initial]
    if horizon is None:
        info["largest_gap"] = float(np.max(pre_hi - pre_lo, initial=0.0))
    return SpecSolution(backend="bundled", model=model, horizon=horizon, lower=pre_lo,
                        upper=np.maximum(pre_hi, pre_lo), layer_lower=lay_lo,
                        layer_upper=np.maximum(lay_hi, lay_lo), policy=policy,
                        stationary=stationary, spec=spec, product=prod, policy_source=source,
                        info=info, timings={"solve": time.perf_counter() - t0})


def _certified(prod: Product, opt: LayerSolution, ev: LayerSolution
               ) -> tuple[np.ndarray, np.ndarray]:
    """(certified lower for the policy, upper bound on the optimum), per post state."""
    if prod.objective == "reach":
        return ev.lower, opt.upper
    # safety = 1 - reach-fail: the policy's upper reach-fail bound certifies; the optimum's
    # lower reach-fail bound bounds what any policy can certify
    return 1.0 - ev.upper, 1.0 - opt.lower
