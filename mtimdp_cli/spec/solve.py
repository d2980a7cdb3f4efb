"""One problem, one engine: every task on every iMDP is solved by :func:`solve`.

A :class:`Problem` is (iMDP, property, horizon, controller direction, nature's direction,
model): the property is a :class:`~.product.Product` (reach-avoid and reach: two layers;
safety: one; a temporal task: its automaton's layers), the horizon finite (in steps of the iMDP,
i.e. lumped steps) or infinite. In PRISM's words ``Pmaxmin=? [ !"avoid" U<=K "goal" ]`` is
(reach-avoid, K, max, min): the certified lower bound of an abstraction.

What is computed:

* finite horizon: the exact K-step values of the controller's direction, with nature
  pessimistic (``lower``) and optimistic (``upper``), and the time-dependent policy optimal for
  the requested nature; ``value`` is the requested one of the two;
* infinite horizon: interval iteration of the requested game, then an evaluation of the
  stationary policy it returns on its own, so that the bounds speak of that policy: ``lower`` /
  ``upper`` bracket both the policy's value and the optimum, and ``value`` is the end on the
  controller's safe side (the policy achieves at least ``value`` when it maximizes, at most when
  it minimizes). Reach-type tasks are least fixed points approached from below; safety is
  ``1 - `` its reach-fail dual, so its certified value comes from that game's upper sequence.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from ..horizon import Horizon
from ..imdp import IMDP
from ..partition import Grid
from .engine import CONTROLLERS, NATURES, PROB1_SWEEPS, Layered, LayerSolution
from .model import DEFAULT_TOLERANCE, Spec
from .product import Product, product_of

MODELS = ("imdp", "rmdp")


@dataclass(frozen=True, eq=False)
class Problem:
    """What to solve.

    Parameters
    ----------
    imdp : IMDP
        S states.
    product : Product
        The property's layers over the states.
    horizon : Horizon
        Steps of the iMDP (``horizon.lumped``), or infinite.
    controller : "max" | "min"
    nature : "min" (pessimistic) | "max" (optimistic)
    model : "imdp" (each choice's own row) | "rmdp" (nature also picks the sub-region row)
    tolerance, max_iterations : stopping gap and cap of interval iteration (infinite horizon).
    spec : Spec or None
        The config's task the product was made from (None for a model file's property).
    """

    imdp: IMDP
    product: Product
    horizon: Horizon
    controller: str = "max"
    nature: str = "min"
    model: str = "imdp"
    tolerance: float = DEFAULT_TOLERANCE
    max_iterations: int = 100000
    spec: Spec | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.horizon, Horizon):
            object.__setattr__(self, "horizon", Horizon(self.horizon))
        if self.model not in MODELS:
            raise ModelError(f"unknown model {self.model!r}: expected one of {', '.join(MODELS)}")
        if self.controller not in CONTROLLERS or self.nature not in NATURES:
            raise ModelError(f"unknown directions: controller {self.controller!r}, nature "
                             f"{self.nature!r} (expected max or min each)")
        if self.product.succ.shape[1] != self.imdp.n_states:
            raise ModelError(f"the property covers {self.product.succ.shape[1]} states, the "
                             f"model has {self.imdp.n_states}")

    @property
    def directions(self) -> str:
        """PRISM's operator name, e.g. ``Pmaxmin``."""
        return f"P{self.controller}{self.nature}"


def config_problem(imdp: IMDP, grid: Grid, spec: Spec, horizon: Horizon, *,
                   model: str = "imdp") -> Problem:
    """The problem of a config's task on its abstraction (cells ``0..N-1`` of ``grid``, state N
    the sink): maximize the certified (pessimistic) probability."""
    return Problem(imdp=imdp, product=product_of(imdp, grid, spec), horizon=horizon,
                   model=model, tolerance=spec.tolerance, max_iterations=spec.max_iterations,
                   spec=spec)


@dataclass(frozen=True, eq=False)
class SpecSolution:
    """Values and policy of a problem on an iMDP with S states and Q automaton layers.

    Parameters
    ----------
    problem : Problem
    lower, upper, value : (S,) float64
        From the initial automaton state (the state's label read as nature would): see the
        module docstring for what each is at a finite and an infinite horizon.
    layer_lower, layer_upper : (Q, S) float64
        ``lower`` / ``upper`` per post state ``(q, s)`` (automaton in ``q`` after reading
        ``s``'s label).
    policy : (K, Q, S) int32 (finite horizon) or int64 (stationary)
        Action label per step, automaton state and state (K = 1 and ``stationary`` for an
        infinite horizon), -1 = none.
    info : dict
        Infinite horizon: iterations, gap, converged, verified, prob0/prob1 counts.
    """

    problem: Problem
    lower: np.ndarray
    upper: np.ndarray
    value: np.ndarray
    layer_lower: np.ndarray
    layer_upper: np.ndarray
    policy: np.ndarray
    stationary: bool
    backend: str = "bundled"
    policy_source: str = "optimal"
    info: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def product(self) -> Product:
        return self.problem.product

    @property
    def spec(self) -> Spec | None:
        return self.problem.spec

    @property
    def model(self) -> str:
        return self.problem.model

    @property
    def horizon(self) -> Horizon:
        return self.problem.horizon

    def state_policy(self) -> np.ndarray:
        """(K, S) the action of each state when the run starts there: the policy of the layer
        its own label leads to from the initial automaton state (the policy of a plain
        reach-avoid solve)."""
        prod = self.product
        layer = prod.resolve(np.broadcast_to(np.arange(prod.n_layers)[:, None],
                                             (prod.n_layers, self.policy.shape[2])).copy(),
                             "min")[prod.initial]
        return np.take_along_axis(self.policy, layer[None, None, :], axis=1)[:, 0, :]


def solve(problem: Problem, *, kernel: str = "auto", progress: bool = False) -> SpecSolution:
    """Solve ``problem`` with the bundled engine (see the module docstring).

    Parameters
    ----------
    problem : Problem
    kernel : "auto", "numpy" or "numba"
    progress : show a progress bar over the steps (finite horizon)
    """
    t0 = time.perf_counter()
    p = problem
    game = Layered(p.imdp, p.product, p.model, kernel, p.controller, p.nature)
    info: dict = {}
    K = p.horizon.lumped
    if K is not None:
        sol = game.finite(K, progress=progress)
        lay_lo, lay_hi, policy, stationary = sol.lower, sol.upper, sol.policy, False
        lay_val = lay_lo if p.nature == "min" else lay_hi
        source = "optimal"
    else:
        opt = game.infinite(p.tolerance, p.max_iterations)
        ev = game.infinite(p.tolerance, p.max_iterations, policy_choice=opt.choice[0],
                           upper_start=opt.upper)
        info = {"tolerance": p.tolerance, "iterations": opt.iterations, "gap": opt.gap,
                "converged": opt.converged, "verified_upper": opt.verified,
                "prob0_states": opt.prob0, "prob1_states": opt.prob1,
                **({"prob1_skipped": "its nested fixed point passed "
                    f"{PROB1_SWEEPS} sweeps (left out: sound, slower convergence)"}
                   if game.prob1_skipped else {}),
                "policy_iterations": ev.iterations, "policy_gap": ev.gap,
                "policy_converged": ev.converged}
        lay_lo, lay_hi, lay_val = _bracket(p, opt, ev)
        policy, stationary = ev.policy, True
        source = "stationary (interval iteration), evaluated on its own"
    prod = p.product
    # The start state's label is read by nature: pessimistically for the finite horizon's
    # lower value, optimistically for its upper one; as the requested nature for the bracket
    # of an infinite horizon (both ends bound the same game).
    worst = p.nature
    lo_by, hi_by = ("min", "max") if K is not None else (worst, worst)
    pre_lo = prod.resolve(lay_lo, lo_by)[prod.initial]
    pre_hi = prod.resolve(lay_hi, hi_by)[prod.initial]
    pre_val = prod.resolve(lay_val, worst)[prod.initial]
    if K is None:
        info["largest_gap"] = float(np.max(pre_hi - pre_lo, initial=0.0))
    return SpecSolution(problem=p, lower=pre_lo, upper=np.maximum(pre_hi, pre_lo),
                        value=pre_val, layer_lower=lay_lo,
                        layer_upper=np.maximum(lay_hi, lay_lo), policy=policy,
                        stationary=stationary, policy_source=source, info=info,
                        timings={"solve": time.perf_counter() - t0})


def _bracket(p: Problem, opt: LayerSolution, ev: LayerSolution
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, value) per post state at an infinite horizon: ``[lower, upper]`` holds
    the optimum and the policy's value; ``value`` is the policy's guarantee."""
    maximize = p.controller == "max"
    if p.product.objective == "reach":
        lo, hi = (ev.lower, opt.upper) if maximize else (opt.lower, ev.upper)
    else:  # safety = 1 - reach-fail, whose controller minimizes when safety's maximizes
        lo, hi = (1.0 - ev.upper, 1.0 - opt.lower) if maximize else \
            (1.0 - opt.upper, 1.0 - ev.lower)
    return lo, hi, (lo if maximize else hi)
