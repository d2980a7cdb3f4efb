"""Policy -> controller: the refinement of a solved run into :class:`~.controller.Controller`.

One builder for every task. A finite-horizon reach-avoid controller is written in format 1
(as every version wrote it); any other task adds its fields (format 2): the task, a stationary
policy for an infinite horizon, the automaton of a temporal task and the certified value per
automaton state and cell. Lumped runs keep the per-step A, B, q, U and ``lump``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .abstraction import grid_of
from .controller import FORMAT_VERSION, FORMAT_VERSION_TASK, Controller, policy_targets
from .errors import BackendError, ModelError
from .spec.solve import SpecSolution


def build_controller(run: Any, sol: SpecSolution, stamp: str | None = None) -> Controller:
    """The controller of a solved run.

    Parameters
    ----------
    run : runs.Run
        From :func:`runs.load_run` (its iMDP, build.json summary and config).
    sol : SpecSolution
        A solution of the run's problem; states ``0..N-1`` are the cells, state ``N`` (the
        sink) is dropped.
    stamp : str, optional
        The solve's stamp (:attr:`Controller.solve_stamp`).

    Raises
    ------
    BackendError
        The solution has no policy.
    ModelError
        The solution, the model and build.json do not describe the same abstraction.
    """
    cfg, build = run.config, run.build
    grid = grid_of(cfg)
    N = grid.n_cells
    S = run.imdp.n_states
    if sol.policy is None:
        raise BackendError(f"the {sol.backend} solution has no policy ({sol.policy_source})")
    if S != N + 1 or build.get("cells", N) != N or \
            list(build.get("cells_per_axis", grid.cells)) != list(grid.cells):
        raise ModelError(f"{run.folder}: model has {S} states, build.json {build.get('cells')} "
                         f"cells, config {N} cells: expected cells + 1 (sink) states")
    if sol.policy.shape[2] != S or np.shape(sol.lower) != (S,):
        raise ModelError(f"solution shapes policy {np.shape(sol.policy)}, lower "
                         f"{np.shape(sol.lower)} do not fit {S} states")
    prod = sol.product
    spec = sol.spec
    task = spec.type if spec is not None else "reach_avoid"
    temporal = prod.dfa is not None
    automaton = None
    if temporal:
        policy = sol.policy[:, :, :N].reshape(len(sol.policy), -1)
        # post states no automaton state leads to (e.g. "a visited" in a cell of a region
        # that resets the automaton) are never occupied: shown as 0
        occupied = prod.succ.any(axis=0).T[:, :N]
        layer_bound = np.where(occupied, sol.layer_lower[:, :N], 0.0)
        automaton = {**prod.dfa.to_dict(), "regions": {
            k: [[b[0].tolist(), b[1].tolist()] for b in v] for k, v in spec.regions.items()
            if k in prod.dfa.atoms}}
    else:
        policy = sol.state_policy()[:, :N]
        layer_bound = sol.lower[None, :N]
    plain = task == "reach_avoid" and not sol.stationary and not temporal
    ids, members = policy_targets(run, grid, policy)
    goal = run.imdp.goal[:N]
    # A cell labelled both is absorbing with value 1 in the solver (goal wins there).
    unsafe = run.imdp.avoid[:N] & ~goal
    K = sol.horizon.lumped
    return Controller(
        name=str(build.get("name", cfg.name)), method=str(build.get("method", cfg.method)),
        model=sol.model, backend=sol.backend, horizon=0 if K is None else int(K),
        domain_lower=grid.lower, domain_upper=grid.upper, cells=grid.cells, A=cfg.A, B=cfg.B,
        q=cfg.q, u_lower=cfg.u_lower, u_upper=cfg.u_upper, policy=policy, target_ids=ids,
        target_members=members, lower_bound=np.clip(sol.lower[:N], 0.0, 1.0),
        upper_bound=np.clip(sol.upper[:N], 0.0, 1.0), goal=goal, unsafe=unsafe,
        alpha_union=float(build["alpha_union"]), alpha_paper=float(build["alpha_paper"]),
        guarantee=str(build.get("guarantee", "")), lump=cfg.lump,
        format_version=FORMAT_VERSION if plain else FORMAT_VERSION_TASK,
        task=task, stationary=sol.stationary, automaton=automaton,
        layer_bound=None if plain else np.clip(layer_bound, 0.0, 1.0), solve_stamp=stamp,
        target_size=cfg.target_size)
