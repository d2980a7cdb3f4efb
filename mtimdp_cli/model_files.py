"""Solving a model file: a PRISM explicit model (``.tra`` + ``.lab`` [+ ``.sta``]) or a Storm
DRN, for a property in PRISM's syntax, through the one engine.

A property ``P<controller><nature>=? [ path ]`` becomes a :class:`~.spec.solve.Problem` over
the file's iMDP: ``phi1 U phi2`` (``F phi`` is ``true U phi``) is the reach-avoid product with
goal ``phi2`` and avoid ``!phi1 & !phi2``; ``G phi`` the safety product with unsafe ``!phi``;
a step bound is the finite horizon. A state without a choice (a deadlock, or a sure self-loop
read as one) stays where it is forever, as PRISM and Storm read it.

Unbounded properties on models with zero lower bounds, which PRISM and Storm refuse (``lower
bound of 0``, ``requires graph-preservation``), are answered by interval iteration after the
graph precomputation, soundly: ``value`` is the end of the bracket on the controller's side.

The shorthand of earlier versions (goal and avoid labels, a horizon K, or the ``U<=K`` of the
``.pctl`` beside the file) is the property ``Pmaxmin=? [ !"avoid" U<=K "goal" ]``; with it the
PRISM and Storm backends solve the file themselves.

A property with ``--backend storm`` (:func:`solve_property_storm`): Storm checks the same
problem (:func:`~.solvers.storm.check_problem`: labels ``goal`` / ``avoid`` from our own
evaluation of the state formulas, ``Pmax`` / ``Pmin`` with robust or cooperative resolution,
``G`` as ``1 - F`` with both directions flipped), and solution.json's ``values``,
``value_initial``, ``lower`` / ``upper`` are Storm's; the policy is the engine's (Storm gives no
scheduler for bounded properties), and ``storm_check`` records Storm's property text and its
largest difference from the engine's values. An unbounded property on a model with zero lower
bounds is refused before any work (Storm requires graph preservation). PRISM's check of a
property is not supported (a one-line error).

The reach fraction of a model file (:func:`file_reach`) reads PRISM's floor for a zero lower
bound as 0: ``mtimdp build`` exports a zero lower bound as ``min(1e-12, hi, slack / n0)``
(PRISM rejects 0), so a lower bound in ``(0, 1e-12]`` that equals 1e-12, or its upper bound,
or sits in a row whose lower bounds sum to 1 (the raise used the slack) is a floor. A state
counts as reached when its lower bound is positive in the model with the floors at 0, so that a
run folder and its exported ``.tra`` give the same reach fraction. A file does not say which
bounds were raised: a genuine bound of one of these forms is read as 0 too, which can only
lower the count of a robust value (its interval set grows); genuine tiny bounds of other forms
(PAC bounds of 1e-17 occur) are kept. The values themselves (``values``, ``lower``,
``upper``) stay the file's. States whose lower bound exceeds ``reach_threshold`` = K x the
largest sum of floors in one row (the most the floors move any value in K steps, see
:mod:`~.solvers.explicit`) are reached whatever the floors; only the states between 0 and it
are re-decided, by one more solve with the floors at 0 (for an unbounded property, where no
such bound exists, every state with a positive lower bound is).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from .budget import Budget, check_solve
from .errors import BackendError, InputError, option
from .horizon import Horizon
from .output import check_reports, marked_files, write_json
from .pipeline import POLICY_FILE, SOLUTION_FILE, run_backend, summary, with_policy
from .solvers.explicit import DEFAULT_EPS
from .solvers.foreign import ForeignModel, read_model
from .solvers.prism_meta import pctl_horizon, sta_cells
from .spec.model import DEFAULT_TOLERANCE
from .spec.pctl import TRUE, Label, Not, Property, evaluate, parse_property, read_properties
from .spec.product import reach_avoid_product, safety_product
from .spec.solve import Problem, SpecSolution, solve

#: PRISM's floor for a zero lower bound, read as 0 by :func:`file_reach` (module docstring).
REACH_FLOOR = DEFAULT_EPS
#: policy_source with --backend storm: why the policy is the engine's.
STORM_NO_SCHEDULER = "Storm gives no scheduler for bounded properties"
STORM_SCHEDULER_UNUSED = "Storm's scheduler is not read"


def property_problem(fm: ForeignModel, prop: Property, *, horizon: int | None = None,
                     tolerance: float = DEFAULT_TOLERANCE,
                     max_iterations: int = 100000) -> Problem:
    """The problem of ``prop`` on the file's model (``horizon`` replaces the property's step
    bound)."""
    S = fm.imdp.n_states

    def states(f) -> np.ndarray:
        return evaluate(f, fm.labels, fm.variables, S)

    if prop.kind == "globally":
        product = safety_product(~states(prop.left), stuck="absorb")
    else:
        goal = states(prop.right)
        product = reach_avoid_product(goal, ~states(prop.left) & ~goal, stuck="absorb")
    bound = prop.bound if horizon is None else horizon
    return Problem(imdp=fm.imdp, product=product, horizon=Horizon(bound),
                   controller=prop.controller, nature=prop.nature, model="imdp",
                   tolerance=tolerance, max_iterations=max_iterations)


def shorthand_property(goal: str, avoid: str | None, horizon: int) -> Property:
    """``Pmaxmin=? [ !"avoid" U<=K "goal" ]`` (``F<=K`` without an avoid label)."""
    text = f'Pmaxmin=? [ F<={horizon} "{goal}" ]' if avoid is None else \
        f'Pmaxmin=? [ !"{avoid}" U<={horizon} "{goal}" ]'
    return Property(text=text, controller="max", nature="min", kind="until",
                    left=TRUE if avoid is None else Not(Label(avoid)), right=Label(goal),
                    bound=horizon, operator="maxmin")


def properties_of(text: str) -> list[Property]:
    """``text`` as one property, or the properties of the file it names."""
    path = Path(text)
    if text.strip().endswith(("]", "];")) or not path.suffix or not path.exists():
        return [parse_property(text)]
    return read_properties(path)


def solve_property(fm: ForeignModel, prop: Property, *, horizon: int | None = None,
                   progress: bool = False, tolerance: float = DEFAULT_TOLERANCE
                   ) -> tuple[SpecSolution, dict]:
    """Solve one property; returns the solution and its solution.json fields."""
    problem = property_problem(fm, prop, horizon=horizon, tolerance=tolerance)
    sol = solve(problem, progress=progress)
    fields = {"property": prop.text, "directions": problem.directions,
              "path": prop.kind, "bound": problem.horizon.json(), **_initial(fm, sol.value),
              "policy_source": sol.policy_source,
              **({"interval_iteration": sol.info} if sol.info else {})}
    return sol, fields


def solve_property_storm(fm: ForeignModel, prop: Property, *, horizon: int | None = None,
                         progress: bool = False, tolerance: float = DEFAULT_TOLERANCE
                         ) -> tuple[SpecSolution, dict]:
    """Storm's values of one property, the engine's policy; returns the solution (values,
    ``lower`` / ``upper`` from Storm, ``backend="storm"``) and its solution.json fields, with
    ``storm_check``: Storm's property text and its largest difference from the engine.

    Storm runs first, so that what it refuses (an unbounded property on a model with zero lower
    bounds) is refused before the engine's work.
    """
    from .solvers.storm import check_problem

    problem = property_problem(fm, prop, horizon=horizon, tolerance=tolerance)
    sc = check_problem(problem)
    sol = solve(problem, progress=progress)
    finite = problem.horizon.lumped is not None
    why = STORM_NO_SCHEDULER if finite else STORM_SCHEDULER_UNUSED
    source = f"bundled engine ({sol.policy_source}); {why}"
    ssol = dataclasses.replace(sol, lower=sc.lower, upper=sc.upper, value=sc.value,
                               backend="storm", policy_source=source,
                               timings={**sol.timings, "storm": sc.timings})
    fields = {"property": prop.text, "directions": problem.directions, "path": prop.kind,
              "bound": problem.horizon.json(), **_initial(fm, sc.value),
              "policy_source": source,
              "storm_check": sc.summary(sol.value, sol.lower, sol.upper, finite),
              **({"interval_iteration": sol.info} if sol.info else {})}
    return ssol, fields


def _check_property_backend(backend: str) -> None:
    """Refuse, before any work, a backend that cannot check a model file's property."""
    if backend == "prism":
        raise BackendError("PRISM's IMDP check of a model file's property is not supported: "
                           f"use {option('bundled')} or {option('storm')}")
    if backend == "storm":
        from .solvers.storm import import_stormpy
        import_stormpy()
    elif backend != "bundled":
        raise BackendError(f"unknown backend {backend!r} for a model file's property")


def solve_file(path: Path, *, prop: str | None = None, horizon: int | None = None,
               goal: str = "goal", avoid: str | None = "unsafe", backend: str = "bundled",
               out: Path | None = None, prism: str | None = None, javamaxmem: str | None = None,
               progress: bool = False, budget: Budget | None = None,
               force: bool = False, tolerance: float | None = None) -> dict:
    """Solve a model file; writes ``solution.json`` and ``policy.npy`` into ``out`` (default
    ``<stem>-solution/`` beside the file), replacing files of those names only if mtimdp wrote
    them or ``force`` (checked before the work).

    Parameters
    ----------
    prop : str or None
        A property (or a ``.props`` / ``.pctl`` file of them: each is solved, the first one's
        figures and policy at the top level, every one under ``properties``); None: the
        shorthand ``goal`` / ``avoid`` labels within ``horizon`` steps (default the ``U<=K`` of
        the ``.pctl`` beside the file).
    horizon : int or None
        Replaces the property's step bound.
    tolerance : float or None
        Stopping gap of interval iteration (unbounded properties; default 1e-6).
    """
    t0 = time.perf_counter()
    out = out or path.with_name(f"{path.stem}-solution")
    check_reports([out / SOLUTION_FILE, out / POLICY_FILE], force)
    props = None if prop is None else properties_of(prop)
    if props is not None and backend != "bundled":
        _check_property_backend(backend)
    if props is None and horizon is None:
        horizon_from = path.with_suffix(".pctl").name
        horizon = pctl_horizon(path)
    else:
        horizon_from = "--horizon" if horizon is not None else "property"
    fm = read_model(path, budget=budget or Budget.default())
    S = fm.imdp.n_states
    if props is None:
        labels_file = path.with_suffix(".lab") if path.suffix == ".tra" else path
        for role, want in (("goal", goal), ("avoid", avoid)):
            if want is not None and want not in fm.labels:
                raise InputError(labels_file, f"no label {want!r} for the {role} states; labels "
                                 "in this file: " + ", ".join(fm.labels))
        props = [shorthand_property(goal, avoid, horizon)]
        horizon_override = None
    else:
        horizon_override = horizon
    budget = budget or Budget.default()
    is_cell = sta_cells(path, S) if path.suffix == ".tra" else None

    def reach(p: Property, lower: np.ndarray) -> dict:
        return file_reach(fm, p, lower, is_cell, horizon=horizon_override,
                          tolerance=tolerance or DEFAULT_TOLERANCE, progress=progress)

    results, sols = [], []
    t_solve = time.perf_counter()
    for p in props:
        K = p.bound if horizon_override is None else horizon_override
        check_solve(fm.imdp, 1 if K is None else K, budget, f"{path}: ", backend, "imdp")
        if backend == "storm" and prop is not None:
            ssol, fields = solve_property_storm(fm, p, horizon=horizon_override,
                                                progress=progress,
                                                tolerance=tolerance or DEFAULT_TOLERANCE)
            sols.append((ssol.lower, ssol.upper, ssol.state_policy()))
            results.append({**summary(ssol, S, is_cell), **reach(p, ssol.lower), **fields,
                            "values": ssol.value})
            continue
        if backend != "bundled":
            labelled = _labelled(fm, goal, avoid)
            bs = run_backend(labelled, K, backend, "imdp", prism=prism, javamaxmem=javamaxmem,
                             progress=progress)
            bs, extra = with_policy(labelled, bs, progress)
            sols.append((bs.lower, bs.upper, bs.policy))
            results.append({**summary(bs, S, is_cell), **reach(p, bs.lower), **extra,
                            "property": p.text,
                            "directions": "Pmaxmin", "bound": K, **_initial(fm, bs.lower),
                            "values": bs.lower})
            continue
        sol, fields = solve_property(fm, p, horizon=horizon_override, progress=progress,
                                     tolerance=tolerance or DEFAULT_TOLERANCE)
        policy = sol.state_policy()
        sols.append((sol.lower, sol.upper, policy))
        results.append({**summary(sol, S, is_cell), **reach(p, sol.lower), **fields,
                        "values": sol.value})
    solve_s = time.perf_counter() - t_solve  # every property: solver and reach counts
    first = results[0]
    result = {**{k: v for k, v in first.items() if k != "values"},
              "horizon_from": horizon_from, "source": str(path), "model_kind": fm.kind,
              "goal_label": goal if prop is None else None,
              "avoid_label": avoid if prop is None else None,
              "absorbing_self_loops": fm.absorbing, "action_names": fm.action_names,
              "files": [SOLUTION_FILE, POLICY_FILE]}
    if len(results) > 1:
        result["properties"] = [{k: r[k] for k in ("property", "directions", "bound",
                                                   "value_initial", "storm_check") if k in r}
                                for r in results]
    lower, upper, policy = sols[0]
    with marked_files(out) as tmp:
        np.save(tmp / POLICY_FILE, np.asarray(policy, np.int64))
        result["timings"] = {**fm.timings, "solve": solve_s, "total": time.perf_counter() - t0}
        write_json(tmp / SOLUTION_FILE, {**result, "values": first["values"], "lower": lower,
                                         "upper": upper,
                                         **({"property_values": [r["values"] for r in results]}
                                            if len(results) > 1 else {})})
    result["out"] = str(out)
    return result


def file_reach(fm: ForeignModel, prop: Property, lower: np.ndarray,
               is_cell: np.ndarray | None = None, *, horizon: int | None = None,
               tolerance: float = DEFAULT_TOLERANCE, progress: bool = False) -> dict:
    """The reach fraction of a model file's solution, PRISM's floors for a zero lower bound
    read as 0 (:func:`floor_entries`, module docstring): ``reach_fraction`` over the states of
    :func:`~.pipeline.summary` (``is_cell``, else all), ``reach_threshold`` (None: unbounded
    property), ``reach_floor`` and ``reach_fraction_as_written`` (``lower > 0`` on the file's
    bounds as they are). A file without such bounds keeps ``lower > 0`` (threshold 0)."""
    m = fm.imdp
    low = lower[:m.n_states] if is_cell is None else lower[is_cell]
    written = float(np.mean(low > 0)) if len(low) else 0.0
    floor = floor_entries(m)
    out = {"reach_fraction": written, "reach_threshold": 0.0, "reach_floor": REACH_FLOOR,
           "reach_fraction_as_written": written}
    if not floor.any() or not len(low):
        return out
    row = np.repeat(np.arange(m.n_rows), np.diff(m.row_ptr))
    raised = float(np.bincount(row, weights=np.where(floor, m.lo, 0.0),
                               minlength=m.n_rows).max())
    steps = prop.bound if horizon is None else horizon
    threshold = None if steps is None else float(steps) * raised
    reached = low > (np.inf if threshold is None else threshold)
    unsure = (low > 0) & ~reached
    if unsure.any():
        exact = dataclasses.replace(fm, imdp=dataclasses.replace(m, lo=np.where(floor, 0.0, m.lo)))
        again = solve(property_problem(exact, prop, horizon=horizon, tolerance=tolerance),
                      progress=progress).lower
        again = again[:m.n_states] if is_cell is None else again[is_cell]
        reached |= unsure & (again > 0)
    out.update(reach_fraction=float(np.mean(reached)), reach_threshold=threshold)
    return out


def floor_entries(m) -> np.ndarray:
    """The entries of ``m`` (an IMDP) whose lower bound looks like PRISM's floor for 0:
    ``0 < lo <= REACH_FLOOR`` and ``lo == REACH_FLOOR``, ``lo == hi``, or the row's lower bounds
    summing to 1 (the forms of ``min(eps, hi, slack / n0)``)."""
    row = np.repeat(np.arange(m.n_rows), np.diff(m.row_ptr))
    full = np.bincount(row, weights=m.lo, minlength=m.n_rows) >= 1.0 - 1e-12
    return (m.lo > 0) & (m.lo <= REACH_FLOOR) & (
        (m.lo == REACH_FLOOR) | (m.lo == m.hi) | full[row])


def _initial(fm: ForeignModel, values: np.ndarray) -> dict:
    """The (first) initial state and its value, as PRISM prints it (None without one)."""
    init = np.flatnonzero(fm.initial)
    return {"initial_state": int(init[0]) if len(init) else None,
            "value_initial": float(values[init[0]]) if len(init) else None}


def _labelled(fm: ForeignModel, goal: str, avoid: str | None):
    """The file's iMDP with ``goal`` / ``avoid`` as its reach-avoid labels (for PRISM and
    Storm, which take the model with its labels)."""
    S = fm.imdp.n_states
    g = fm.labels[goal]
    a = fm.labels[avoid] if avoid is not None else np.zeros(S, bool)
    return dataclasses.replace(fm.imdp, goal=g, avoid=a)
