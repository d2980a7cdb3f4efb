"""Run folders of tasks other than finite-horizon reach-avoid: solve, controller (format 2),
summary figures. ``pipeline.solve_run`` hands such runs here; the default task never comes here,
so its files stay exactly as they were."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BackendError, ModelError
from ..output import atomic_files, write_json
from .solve import SpecSolution, solve_task


def horizon_text(horizon: int | None) -> int | str:
    return "inf" if horizon is None else int(horizon)


def task_summary(sol: SpecSolution, cells: int) -> dict:
    """Figures over the partition cells (the sink excluded), as ``pipeline.summary``."""
    from ..pipeline import summary

    return {
        **summary(sol, cells), "horizon": horizon_text(sol.horizon),
        "task": sol.spec.type, "task_description": sol.spec.describe(),
        **({"interval_iteration": sol.info} if sol.info else {}),
    }


def solve_task_run(run: Any, folder: Path, *, backend: str = "bundled",
                   horizon: int | None = None, model: str | None = None,
                   prism: str | None = None, progress: bool = False) -> dict:
    """Solve a run folder's task; writes solution.json, policy.npy and controller.json (format
    version 2) at once. ``horizon`` overrides a finite config horizon."""
    from ..abstraction import grid_of
    from ..controller import CONTROLLER_FILE
    from ..pipeline import POLICY_FILE, SOLUTION_FILE

    t0 = time.perf_counter()
    cfg, imdp = run.config, run.imdp
    K = cfg.horizon if horizon is None else horizon
    model = model or ("rmdp" if imdp.has_subregions else "imdp")
    grid = grid_of(cfg)
    sol = solve_task(imdp, grid, cfg.spec, K, model=model)
    cells = grid.n_cells
    result = {**task_summary(sol, cells), "sink_state": cells}
    if backend in ("storm", "prism"):
        from .export import check_backend
        result[f"{backend}_check"] = check_backend(imdp, sol, backend, prism=prism)
        result["backend"] = backend
    elif backend != "bundled":
        raise ModelError(f"unknown backend {backend!r}")
    for key in ("name", "method", "alpha_union", "alpha_paper", "guarantee"):
        if key in run.build:
            result[key] = run.build[key]
    with atomic_files(folder) as tmp:
        np.save(tmp / POLICY_FILE, sol.policy.astype(np.int64))
        task_controller(run, sol).save(tmp / CONTROLLER_FILE)
        result["files"] = [SOLUTION_FILE, POLICY_FILE, CONTROLLER_FILE]
        result["timings"] = {**sol.timings, "total": time.perf_counter() - t0}
        extra = {}
        if sol.product.dfa is not None:
            extra = {"automaton": sol.product.dfa.to_dict(),
                     "layer_lower": sol.layer_lower, "layer_upper": sol.layer_upper}
        write_json(tmp / SOLUTION_FILE, {**result, "lower": sol.lower, "upper": sol.upper,
                                         **extra})
    return result


def task_controller(run: Any, sol: SpecSolution) -> Any:
    """The format-2 controller of a solved task (layers: the automaton's states for temporal
    tasks, else the one running layer)."""
    from ..abstraction import grid_of
    from ..controller import FORMAT_VERSION_TASK, Controller, policy_targets

    cfg, build = run.config, run.build
    grid = grid_of(cfg)
    N = grid.n_cells
    if run.imdp.n_states != N + 1:
        raise ModelError(f"{run.folder}: model has {run.imdp.n_states} states, expected "
                         f"{N} cells + 1 (sink)")
    if sol.policy is None:
        raise BackendError("the solution has no policy")
    temporal = sol.product.dfa is not None
    if temporal:
        pol = sol.policy[:, :, :N]
        # post states no automaton state leads to (e.g. "a visited" in a cell of a region
        # that resets the automaton) are never occupied: shown as 0
        occupied = sol.product.succ.any(axis=0).T[:, :N]
        layer_bound = np.where(occupied, sol.layer_lower[:, :N], 0.0)
        dfa = sol.product.dfa
        automaton = {**dfa.to_dict(), "regions": {
            k: [[b[0].tolist(), b[1].tolist()] for b in v] for k, v in cfg.spec.regions.items()
            if k in dfa.atoms}}
    else:
        pol = sol.policy[:, :1, :N]
        layer_bound = sol.lower[None, :N]
        automaton = None
    policy = pol.reshape(len(pol), -1)
    ids, members = policy_targets(run, grid, policy)
    goal = run.imdp.goal[:N]
    unsafe = run.imdp.avoid[:N] & ~goal
    return Controller(
        name=str(build.get("name", cfg.name)), method=str(build.get("method", cfg.method)),
        model=sol.model, backend=sol.backend, horizon=0 if sol.stationary else int(sol.horizon),
        domain_lower=grid.lower, domain_upper=grid.upper, cells=grid.cells, A=cfg.A, B=cfg.B,
        q=cfg.q, u_lower=cfg.u_lower, u_upper=cfg.u_upper, policy=policy, target_ids=ids,
        target_members=members, lower_bound=np.clip(sol.lower[:N], 0.0, 1.0),
        upper_bound=np.clip(sol.upper[:N], 0.0, 1.0), goal=goal, unsafe=unsafe,
        alpha_union=float(build["alpha_union"]), alpha_paper=float(build["alpha_paper"]),
        guarantee=str(build.get("guarantee", "")), format_version=FORMAT_VERSION_TASK,
        task=sol.spec.type, stationary=sol.stationary, automaton=automaton,
        layer_bound=np.clip(layer_bound, 0.0, 1.0))
