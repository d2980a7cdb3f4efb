"""Benchmark cases of the task solver (``mtimdp_cli.spec``), registered in ``cases.py``.

``spec_inf``: infinite-horizon reach-avoid on the 44x44 double integrator (STP, sound defaults of
``configs/double_integrator_inf.yaml``) by interval iteration to 1e-6, and a temporal task with a
3-state automaton ("visit a, then b") on the same abstraction. Solve time only (the build is the
same for both), after one warm-up solve (numba kernels compiled / loaded from the cache).
"""

from __future__ import annotations

import time
from pathlib import Path

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def case_spec_inf() -> dict:
    import copy

    import yaml

    from mtimdp_cli.abstraction import build_abstraction
    from mtimdp_cli.config import parse_config
    from mtimdp_cli.horizon import Horizon
    from mtimdp_cli.spec.solve import config_problem, solve

    raw = yaml.safe_load((CONFIGS / "double_integrator_inf.yaml").read_text())
    raw["partition"]["cells"] = [44, 44]
    cfg = parse_config(raw)
    t0 = time.perf_counter()
    ab = build_abstraction(cfg, "stp")
    build_s = time.perf_counter() - t0
    seq = copy.deepcopy(raw)
    del seq["goal"]
    seq["spec"] = {"type": "temporal", "tolerance": 1.0e-6,
                   "regions": {"a": [{"lower": [-8, -2], "upper": [-4, 2]}],
                               "b": [{"lower": [-2, -2], "upper": [2, 2]}]},
                   "ltlf": "F (a & F b)"}
    seq_cfg = parse_config(seq)
    solve(config_problem(ab.imdp, ab.grid, cfg.spec, Horizon(None)))  # warm-up

    def timed(c):
        best = None
        for _ in range(3):  # best of 3: the machine is shared
            t = time.perf_counter()
            sol = solve(config_problem(ab.imdp, ab.grid, c.spec, Horizon(None)))
            dt = time.perf_counter() - t
            best = dt if best is None or dt < best else best
        return sol, best

    plain, t_plain = timed(cfg)
    dfa, t_dfa = timed(seq_cfg)
    return {"cells": ab.grid.n_cells, "state_actions": ab.actions.n_choices,
            "transitions": ab.imdp.n_transitions, "build_s": round(build_s, 4),
            "plain": {"solve_s": round(t_plain, 4), **_info(plain)},
            "dfa": {"solve_s": round(t_dfa, 4), "automaton_states": dfa.product.n_layers,
                    **_info(dfa)},
            "dfa_over_plain": round(t_dfa / t_plain, 3), "target_plain_s": 2.0,
            "target_ratio": 3.0}


def _info(sol) -> dict:
    i = sol.info
    return {"iterations": i["iterations"], "gap": i["gap"], "converged": i["converged"],
            "policy_iterations": i["policy_iterations"],
            "mean_lower": round(float(sol.lower[:-1].mean()), 6)}
