"""The product model of a task as an explicit iMDP, its property, and the Storm / PRISM check.

States of the exported model: the reachable post states ``(q, s)`` of the compact product (an
automaton state and a cell that chooses), one state per (automaton state, cell) whose label is
uncertain (nature picks the next automaton state: one choice whose successors are the possible
post states with interval ``[0, 1]`` each), and three absorbing states: ``accept`` (labelled
``goal``), ``fail`` (labelled ``unsafe``: fail cells, dead automaton states) and ``stuck`` (a cell
without a choice: it moves to ``fail`` in the next step, so a bounded safety property still
holds when the last step lands there, as in the bundled solver). Successors of a row that land
on the same model state are merged, ``[sum lo, sum hi]``: the projection of an interval set onto
groups of successors is exactly that interval set, so the model's distributions are the same.

Properties (robust uncertainty resolution: nature against the controller): reach-type tasks
``Pmax=? [ F "goal" ]`` (``F<=K``); safety ``1 - Pmin=? [ F "unsafe" ]`` (``F<=K``; Storm
parses no bounded ``G``, and ``Pmax [G !unsafe] = 1 - Pmin [F unsafe]``). Finite horizons need
every label certain (one model step per system step). Storm computes unbounded properties on
interval models only when no lower bound is 0 ("graph-preserving"), so the unbounded cross-checks
run on such models; bounded ones take any model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BackendError, option
from ..imdp import IMDP, from_entries
from .engine import Layered
from .product import Product
from .solve import SpecSolution

ACCEPT, FAIL, STUCK = 0, 1, 2  # the absorbing states come first


@dataclass(frozen=True, eq=False)
class ProductModel:
    """``imdp``: the explicit product; ``initial`` (S,) model state of each cell's start
    (automaton ``initial`` reading the cell's label); ``pairs`` (P, 2) the (q, s) of each post
    state (model states ``3 .. 3+P-1``); ``uncertain_states`` nature's label states."""

    imdp: IMDP
    initial: np.ndarray
    pairs: np.ndarray
    uncertain_states: int
    objective: str

    def property_text(self, horizon: int | None) -> str:
        bound = "" if horizon is None else f"<={int(horizon)}"
        if self.objective == "safety":  # Storm parses no bounded G: 1 - this is the value
            return f'Pmin=? [ F{bound} "unsafe" ]'
        return f'Pmax=? [ F{bound} "goal" ]'


def product_model(imdp: IMDP, prod: Product, active: np.ndarray) -> ProductModel:
    """Build the reachable part of the product (see the module docstring).

    Parameters
    ----------
    imdp : the cell-level model (S states); each choice's own row (``model="imdp"``).
    prod : the task's product.
    active : (S,) bool, cells that choose (have a choice and are not ``fail``).
    """
    S = imdp.n_states
    live = prod.live
    post_num: dict[int, int] = {}  # post key q*S+s of a choosing state -> its number
    pre_num: dict[int, int] = {}  # pre key q*S+s with an uncertain label -> its number
    todo: list[int] = []

    def post_state(q: int, s: int) -> int:
        if prod.fail[s]:
            return FAIL
        if prod.accept[q]:
            return ACCEPT
        if prod.objective == "reach" and not live[q]:
            return FAIL
        if not active[s]:
            return STUCK
        k = q * S + s
        if k not in post_num:
            post_num[k] = len(post_num)
            todo.append(k)
        return -1 - post_num[k]  # numbered later, after the absorbing states

    def pre_state(q: int, s: int) -> int:
        if prod.fail[s]:
            return FAIL
        nxt = np.flatnonzero(prod.succ[q, s])
        if len(nxt) == 1:
            return post_state(int(nxt[0]), s)
        k = q * S + s
        if k not in pre_num:
            pre_num[k] = len(pre_num)
            for q2 in nxt:  # discover the label choices' post states
                post_state(int(q2), s)
        return -1 - (1 << 40) - pre_num[k]

    initial = [pre_state(prod.initial, s) for s in range(S)]
    rows: list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray]] = []
    i = 0
    while i < len(todo):  # breadth first: todo grows while it is read
        k = todo[i]
        q, s = divmod(k, S)
        for c in range(imdp.state_ptr[s], imdp.state_ptr[s + 1]):
            r = imdp.choice_row[c]
            e = slice(imdp.row_ptr[r], imdp.row_ptr[r + 1])
            tgt = np.array([pre_state(q, int(j)) for j in imdp.cols[e]], np.int64)
            rows.append((-1 - post_num[k], int(imdp.choice_action[c]), tgt, imdp.lo[e],
                         imdp.hi[e]))
        i += 1
    P, U = len(post_num), len(pre_num)
    for k, j in pre_num.items():
        q, s = divmod(k, S)
        cand = np.array([post_state(int(q2), s) for q2 in np.flatnonzero(prod.succ[q, s])])
        rows.append((-1 - (1 << 40) - j, 0, cand, np.zeros(len(cand)), np.ones(len(cand))))

    def number(code: np.ndarray) -> np.ndarray:
        code = np.asarray(code, np.int64)
        out = code.copy()
        post = (code < 0) & (code > -1 - (1 << 40))
        out[post] = 3 + (-1 - code[post])
        pre = code <= -1 - (1 << 40)
        out[pre] = 3 + P + (-1 - (1 << 40) - code[pre])
        return out

    one = np.ones(1)
    rows = [(ACCEPT, 0, np.array([ACCEPT]), one, one), (FAIL, 0, np.array([FAIL]), one, one),
            (STUCK, 0, np.array([FAIL]), one, one)] + rows
    n_model = 3 + P + U
    states = number(np.array([r[0] for r in rows]))
    order = np.lexsort((np.array([r[1] for r in rows]), states))
    cs, ca, ec, col, lo, hi = [], [], [], [], [], []
    for n, i in enumerate(order):
        _, action, tgt, low, high = rows[i]
        uniq, inv = np.unique(number(tgt), return_inverse=True)
        cs.append(states[i])
        ca.append(action)
        ec.append(np.full(len(uniq), n))
        col.append(uniq)
        lo.append(np.minimum(np.bincount(inv, low, minlength=len(uniq)), 1.0))
        hi.append(np.minimum(np.bincount(inv, high, minlength=len(uniq)), 1.0))
    goal = np.zeros(n_model, bool)
    goal[ACCEPT] = True
    avoid = np.zeros(n_model, bool)
    avoid[FAIL] = True
    model = from_entries(n_model, np.array(cs), np.array(ca), np.concatenate(ec),
                         np.concatenate(col), np.concatenate(lo), np.concatenate(hi), goal,
                         avoid)
    pairs = np.array([divmod(k, S) for k in post_num], np.int64).reshape(-1, 2)
    return ProductModel(imdp=model, initial=number(np.array(initial)), pairs=pairs,
                        uncertain_states=U, objective=prod.objective)


def storm_values(pm: ProductModel, horizon: int | None, precision: float = 1e-12) -> np.ndarray:
    """Storm's robust values of the model's states for :meth:`ProductModel.property_text`."""
    from ..solvers.explicit import explicit_model
    from ..solvers.storm import import_stormpy, storm_model

    stormpy = import_stormpy()
    if horizon is not None and pm.uncertain_states:
        raise BackendError("a finite-horizon task with uncertain labels has no one-step-per-"
                           "system-step product for Storm: align the regions with the grid")
    zero = int(np.sum(pm.imdp.lo == 0))
    if horizon is None and zero:
        raise BackendError(f"Storm checks unbounded properties of interval models only when no "
                           f"lower bound is 0 (graph-preserving); this product has {zero}: "
                           "use the bundled solver, whose interval iteration handles them")
    ex = explicit_model(pm.imdp, "imdp", eps=0.0)
    sm, _ = storm_model(ex)
    prop = stormpy.parse_properties(pm.property_text(horizon))[0]
    env = stormpy.Environment()
    mm = env.solver().min_max()  # references into env (pybind)
    mm.precision = stormpy.Rational(precision)
    mm.relative_termination_criterion = False
    try:
        res = stormpy.model_checking(
            sm, prop, environment=env,
            uncertainty_resolution_mode=stormpy.UncertaintyResolutionMode.ROBUST)
    except RuntimeError as exc:
        raise BackendError(f"Storm failed: {exc}") from None
    vals = np.asarray(res.get_value_vector(), np.float64)[: pm.imdp.n_states]
    return 1.0 - vals if pm.objective == "safety" else vals


def check_backend(imdp: IMDP, sol: SpecSolution, backend: str, prism: str | None = None
                  ) -> dict:
    """Check the bundled values of a solved task against Storm or PRISM on the exported product.

    Returns a summary: the property, the model size and the largest difference from the
    bundled optimum (infinite horizon: from its interval ``[lower, upper]``).
    """
    if backend not in ("storm", "prism"):
        raise BackendError(f"unknown backend {backend!r} for checking a task")
    if sol.model == "rmdp" and imdp.has_subregions:
        raise BackendError("the Storm check of a task uses the interval hull: solve with "
                           + option("model_imdp"))
    p = sol.problem
    if (p.controller, p.nature) != ("max", "min"):
        raise BackendError(f"the {backend} check of a task covers the certified value "
                           f"(Pmaxmin), not {p.directions}: use the bundled solver")
    K = p.horizon.lumped
    game = Layered(imdp, sol.product, "imdp")
    pm = product_model(imdp, sol.product, game.active)
    vals = (storm_values(pm, K) if backend == "storm" else
            prism_values(pm, K, prism=prism))[pm.initial]
    N = len(sol.lower) - 1
    if K is None:  # the optimum's bracket (the returned policy is only checked to lie in it)
        lo, hi = sol.lower, sol.upper
        diff = np.maximum(np.maximum(lo - vals, vals - hi), 0.0)[:N]
    else:
        diff = np.abs(vals - sol.lower)[:N]
    prop = pm.property_text(K) if backend == "storm" else prism_property(pm, K)
    return {"property": prop, "model_states": pm.imdp.n_states,
            "model_choices": pm.imdp.n_choices, "uncertain_label_states": pm.uncertain_states,
            "max_abs_diff": float(diff.max(initial=0.0)), "values": vals[:N]}


def prism_property(pm: ProductModel, horizon: int | None) -> str:
    """PRISM's IMDP property for the task: ``Pmaxmin=? [ F "goal" ]`` (reach-type) or
    ``Pminmax=? [ F "unsafe" ]`` (safety, value ``1 -`` it); ``F<=K`` for a finite horizon."""
    bound = "" if horizon is None else f"<={int(horizon)}"
    if pm.objective == "safety":
        return f'Pminmax=? [ F{bound} "unsafe" ]'
    return f'Pmaxmin=? [ F{bound} "goal" ]'


def prism_values(pm: ProductModel, horizon: int | None, prism: str | None = None,
                 workdir: str | None = None) -> np.ndarray:
    """Real PRISM's robust values of the model's states for :func:`prism_property`.

    PRISM rejects zero lower bounds; the export raises them to ``eps = 1e-12``, which moves a
    K-step value by at most ``K x`` the largest raise of a row (``solvers.explicit``) but can
    change an unbounded value arbitrarily (it removes nature's end components), so unbounded
    checks need a model without zero lower bounds (as Storm's).
    """
    import subprocess
    import tempfile
    from pathlib import Path

    from ..solvers.prism import _check_prism_output, _read_vector, find_prism
    from ..solvers.prism_export import export_prism

    exe = find_prism(prism)
    zero = int(np.sum(pm.imdp.lo == 0))
    if horizon is None and zero:
        raise BackendError(f"PRISM (which rejects zero lower bounds) can check an unbounded task "
                           f"only without them; this product has {zero}: use the bundled "
                           "solver")
    if horizon is not None and pm.uncertain_states:
        raise BackendError("a finite-horizon task with uncertain labels has no one-step-per-"
                           "system-step product for PRISM: align the regions with the grid")
    with tempfile.TemporaryDirectory(prefix="mtimdp-prism-", dir=workdir) as tmp:
        wd = Path(tmp)
        exp = export_prism(pm.imdp, wd, "model", horizon or 0, model="imdp")
        (wd / "task.props").write_text(prism_property(pm, horizon) + "\n")
        vec = wd / "values.txt"
        cmd = [exe, "-importmodel", "model.tra,sta,lab", "-ex", "-epsilon", "1e-12", "-absolute",
               "task.props", "-exportvector",
               vec.name]
        try:
            proc = subprocess.run(cmd, cwd=wd, capture_output=True, text=True, check=False)
        except OSError as exc:
            raise BackendError(f"could not run PRISM ({exe}): {exc}") from None
        _check_prism_output(proc, exe, [vec], None)
        vals = _read_vector(vec, exp.states)[: pm.imdp.n_states]
    return 1.0 - vals if pm.objective == "safety" else vals
