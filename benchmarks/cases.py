"""One benchmark case per process: ``python -m benchmarks.cases NAME`` prints one JSON object.

Running each case in a fresh interpreter makes its peak memory (ru_maxrss) its own.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config
from mtimdp_cli.noise import noise_samples
from mtimdp_cli.solvers.bundled import solve

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def build_and_solve(cfg, method: str, model: str = "imdp", samples=None) -> dict:
    t0 = time.perf_counter()
    ab = build_abstraction(cfg, method, samples=samples)
    t1 = time.perf_counter()
    sol = solve(ab.imdp, cfg.horizon, model=model)
    t2 = time.perf_counter()
    lower = sol.lower[: ab.grid.n_cells]
    return {"cells": ab.grid.n_cells, "state_actions": ab.actions.n_choices,
            "transitions": ab.imdp.n_transitions, "pooled_entries": int(len(ab.imdp.cols)),
            "build_s": round(t1 - t0, 4), "solve_s": round(t2 - t1, 4),
            "total_s": round(t2 - t0, 4), "stages": ab.timings,
            "reach_percent": round(100 * float((lower > 0).mean()), 2)}


def warm() -> None:
    """Compile/load the numba kernels so that the cases time steady-state work."""
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(11, 11))
    solve(build_abstraction(cfg, "mtp").imdp, 2, model="rmdp")


def case_di22_mtp() -> dict:
    cfg = load_config(CONFIGS / "double_integrator.yaml")
    return {"hull": build_and_solve(cfg, "mtp", "imdp"), "rmdp": build_and_solve(cfg, "mtp",
                                                                                  "rmdp"),
            "target_s": 0.5, "paper_s": 43.7}


def case_di_table() -> dict:
    cfg = load_config(CONFIGS / "double_integrator.yaml")
    samples = noise_samples(cfg.noise, cfg.ndim)
    t0 = time.perf_counter()
    rows = {str(n): build_and_solve(cfg.replace(cells=(n, n)), "mtp", samples=samples)
            for n in (11, 15, 18, 20, 22)}
    total = time.perf_counter() - t0
    return {"per_partition": rows, "total_s": round(total, 4), "target_s": 2.0,
            "paper_total_s": 7.9 + 11.2 + 28.6 + 35.1 + 43.7}


def case_example1() -> dict:
    out = build_and_solve(load_config(CONFIGS / "example1.yaml"), "mtp", "rmdp")
    out["target_s"] = 1.0
    return out


def case_di44_stp() -> dict:
    cfg = load_config(CONFIGS / "double_integrator_paper.yaml").replace(cells=(44, 44))
    out = build_and_solve(cfg, "stp")
    out.update(target_s=1.0, seed_code_s=41.8, seed_code_pairs=58124,
               seed_code_transitions=2_290_000)
    return out


def case_scale_2d() -> dict:
    cfg = load_config(CONFIGS / "example1_fine.yaml")
    out = build_and_solve(cfg, "mtp", "rmdp")
    out.update(peak_mb=round(peak_mb(), 1), target_s=60.0, target_mb=4096)
    return out


def case_scale_3d() -> dict:
    cfg = load_config(CONFIGS / "triple_integrator.yaml")
    out = {"stp": build_and_solve(cfg, "stp"), "mtp": build_and_solve(cfg, "mtp", "rmdp")}
    out.update(peak_mb=round(peak_mb(), 1), target_s=300.0, target_mb=4096)
    return out


def case_growth() -> dict:
    """Example-1 dynamics on [-12.5, 12.5]^2 (unit cells at 25x25, as in the paper), 25x25 ..
    200x200, at most 8 actions per cell; the same noise samples throughout."""
    base = load_config(CONFIGS / "example1.yaml")
    goal = np.array([[[-12.5, -12.5], [12.5, -11.5]]])
    base = base.replace(domain_lower=np.array([-12.5, -12.5]), domain_upper=np.array([12.5, 12.5]),
                        goal=goal, singletons=True, max_per_cell=8)
    samples = noise_samples(base.noise, base.ndim)
    rows = []
    for n in (25, 50, 100, 150, 200):
        t0 = time.perf_counter()
        r = build_and_solve(base.replace(cells=(n, n)), "mtp", samples=samples)
        rows.append({"cells_per_axis": n, **{k: r[k] for k in ("cells", "state_actions",
                                                              "transitions", "pooled_entries",
                                                              "build_s", "solve_s")},
                     "peak_mb": round(peak_mb(), 1), "wall_s": round(time.perf_counter() - t0, 3)})
    x = np.log([r["transitions"] for r in rows])
    slope_t = float(np.polyfit(x, np.log([r["build_s"] for r in rows]), 1)[0])
    slope_c = float(np.polyfit(np.log([r["cells"] for r in rows]),
                               np.log([r["build_s"] for r in rows]), 1)[0])
    return {"rows": rows, "build_time_vs_transitions_loglog_slope": round(slope_t, 3),
            "build_time_vs_cells_loglog_slope": round(slope_c, 3)}


def _solver_model():
    from benchmarks.bench_solver import random_model

    return random_model(states=50_000, choices=10, successors=10, seed=0)


def _status_kb(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise KeyError(key)


def case_solver_bundled() -> dict:
    import gc

    m = _solver_model()
    gc.collect()
    solve(m, 1)  # load the compiled kernels before measuring
    model_bytes = sum(getattr(m, k).nbytes for k in ("state_ptr", "choice_action", "choice_row",
                                                      "row_ptr", "cols", "lo", "hi"))
    base_kb = _status_kb("VmRSS")
    Path("/proc/self/clear_refs").write_text("5")  # reset the peak-RSS mark (Linux >= 4.0)
    t0 = time.perf_counter()
    sol = solve(m, 50)
    t = time.perf_counter() - t0
    extra = max(_status_kb("VmHWM") - base_kb, 0) * 1024
    np.save(os.environ.get("MTIMDP_BENCH_OUT", "/tmp") + "/bundled_lower.npy", sol.lower)
    T = m.n_transitions
    return {"states": m.n_states, "transitions": T, "solve_s": round(t, 3),
            "per_step_s": round(t / 50, 4), "model_bytes_per_transition": round(model_bytes / T, 1),
            "solve_extra_bytes_per_transition": round(extra / T, 1),
            "bytes_per_transition": round((model_bytes + extra) / T, 1),
            "target_bytes_per_transition": 48, "process_peak_mb": round(peak_mb(), 1)}


def case_solver_storm() -> dict:
    try:
        from mtimdp_cli.solvers.storm import solve_storm
    except ImportError as exc:  # pragma: no cover - reported, not hidden
        return {"skipped": f"storm backend unavailable: {exc}"}
    m = _solver_model()
    t0 = time.perf_counter()
    sol = solve_storm(m, 50)
    t = time.perf_counter() - t0
    out = {"solve_s": round(t, 3), "timings": sol.timings, "peak_mb": round(peak_mb(), 1)}
    ref = Path(os.environ.get("MTIMDP_BENCH_OUT", "/tmp")) / "bundled_lower.npy"
    if ref.exists():
        out["max_abs_diff_vs_bundled"] = float(np.abs(np.load(ref) - sol.lower).max())
    return out


def case_solver_prism() -> dict:
    from mtimdp_cli.solvers import prism as prism_backend

    exe = os.environ.get("MTIMDP_PRISM")
    if not exe:
        return {"skipped": "PRISM not found: set MTIMDP_PRISM to a PRISM launcher"}
    m = _solver_model()
    t0 = time.perf_counter()
    sol = prism_backend.solve_prism(m, 50, prism=exe, javamaxmem="8g")
    t = time.perf_counter() - t0
    out = {"solve_s": round(t, 3), "timings": sol.timings}
    ref = Path(os.environ.get("MTIMDP_BENCH_OUT", "/tmp")) / "bundled_lower.npy"
    if ref.exists():
        out["max_abs_diff_vs_bundled"] = float(np.abs(np.load(ref) - sol.lower).max())
    return out


from benchmarks.bench_spec import case_spec_inf  # noqa: E402,F401  (registered below)

CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}


def main(argv: list[str]) -> None:
    name = argv[0]
    if name not in CASES:
        raise SystemExit(f"unknown case {name!r}; cases: {', '.join(CASES)}")
    if not name.startswith("solver"):
        warm()
    print(json.dumps(CASES[name]()))


if __name__ == "__main__":
    main(sys.argv[1:])
