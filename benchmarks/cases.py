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


# ---------------------------------------------------------------------------------------------
# Whole-process cases: the commands as a user runs them (benchmarks/whole.py)
# ---------------------------------------------------------------------------------------------

def _out_dir(name: str) -> Path:
    d = Path(os.environ.get("MTIMDP_BENCH_OUT", "/tmp")) / name
    d.mkdir(parents=True, exist_ok=True)
    return d


def case_startup() -> dict:
    from benchmarks.whole import MTIMDP, best_of, child_env, load_note

    env = child_env()
    out = {"load": load_note(), "target_s": 0.3}
    for what in ("--version", "--help"):
        r = best_of(5, MTIMDP + [what], env=env)
        out[what.strip("-")] = {"wall_s": r["wall_s"], "runs": r["runs"], "peak_mb": r["peak_mb"]}
    r = best_of(5, [sys.executable, "-c", "pass"], env=env)
    out["python_itself_s"] = r["wall_s"]
    return out


def _cli_build_solve(config: Path, out: Path, runs: int, prism: bool = True) -> dict:
    """Best of ``runs`` whole-process ``mtimdp build`` + ``mtimdp solve`` (JSON output)."""
    from benchmarks.whole import MTIMDP, child_env, timed

    env = child_env()
    best = None
    for _ in range(runs):
        b = timed(MTIMDP + ["build", str(config), "--out", str(out), "--force", "--json"]
                  + ([] if prism else ["--no-prism"]), env=env)
        s = timed(MTIMDP + ["solve", str(out), "--json"], env=env)
        for r in (b, s):
            if r["rc"] != 0:
                raise RuntimeError(r["stderr"].strip()[-500:])
        bj, sj = json.loads(b["stdout"]), json.loads(s["stdout"])
        row = {"build_wall_s": b["wall_s"], "solve_wall_s": s["wall_s"],
               "whole_s": round(b["wall_s"] + s["wall_s"], 3),
               "cpu_s": round(b["cpu_s"] + s["cpu_s"], 3), "state_actions": bj["state_actions"],
               "in_process_build_s": round(bj["timings"]["total"], 4),
               "in_process_solve_s": round(sj["timings"]["total"], 4),
               "peak_mb": max(b["peak_mb"], s["peak_mb"]), "prism_export": prism}
        row["in_process_s"] = round(row["in_process_build_s"] + row["in_process_solve_s"], 4)
        if best is None or row["whole_s"] < best["whole_s"]:
            best = row
    return best


def case_cli() -> dict:
    """Whole-process build + solve of the in-process cases (the same configs)."""
    import yaml

    from benchmarks.whole import MTIMDP, best_of, child_env, load_note

    out_root = _out_dir("cli")
    di44 = yaml.safe_load((CONFIGS / "double_integrator_paper.yaml").read_text())
    di44["partition"]["cells"] = [44, 44]
    di44["method"] = "stp"
    di44.pop("paper", None)  # the paper mode's MTP reading does not apply to STP
    di44_path = out_root / "double_integrator_paper_44_stp.yaml"
    di44_path.write_text(yaml.safe_dump(di44, sort_keys=False))
    res = {"load_before": load_note(),
           "di22_mtp": {**_cli_build_solve(CONFIGS / "double_integrator.yaml",
                                           out_root / "di22", 3), "target_s": 1.0},
           "di44_stp": {**_cli_build_solve(di44_path, out_root / "di44", 3), "target_s": 1.5},
           "example1": _cli_build_solve(CONFIGS / "example1.yaml", out_root / "ex1", 3),
           "scale_2d": _cli_build_solve(CONFIGS / "example1_fine.yaml", out_root / "fine", 1,
                                        prism=False),
           "scale_3d": _cli_build_solve(CONFIGS / "triple_integrator.yaml", out_root / "tri", 1,
                                        prism=False)}
    r = best_of(3, MTIMDP + ["compare", "mtp", str(CONFIGS / "double_integrator.yaml"),
                             "--no-rmdp", "--format", "json"], env=child_env())
    res["di_table"] = {"whole_s": r["wall_s"], "peak_mb": r["peak_mb"]}
    res["load_after"] = load_note()
    return res


def case_numba_cache() -> dict:
    """The numba kernel in a first process (empty cache: compiles) and a second (loads)."""
    import tempfile

    from benchmarks.whole import child_env, timed

    cache = tempfile.mkdtemp(prefix="numba-cache-")
    code = ("import json, time\nfrom benchmarks.bench_solver import random_model\n"
            "from mtimdp_cli.solvers.bundled import solve\n"
            "m = random_model(states=20_000, choices=10, successors=10, seed=1)\n"
            "t = time.perf_counter(); solve(m, 1, kernel='numba')\n"
            "print(json.dumps({'first_solve_s': time.perf_counter() - t}))")
    env = child_env(NUMBA_CACHE_DIR=cache)
    out = {}
    for run in ("first_process", "second_process"):
        r = timed([sys.executable, "-c", code], env=env)
        if r["rc"] != 0:
            raise RuntimeError(r["stderr"].strip()[-500:])
        out[run] = {"wall_s": r["wall_s"], **json.loads(r["stdout"].strip().splitlines()[-1])}
    out["cache_files"] = sum(1 for _ in Path(cache).rglob("*.nbc"))
    return out


def _prism_exe() -> str | None:
    exe = os.environ.get("MTIMDP_PRISM")
    if exe:
        return exe
    return "/opt/prism/bin/prism" if Path("/opt/prism/bin/prism").exists() else None


def case_like_for_like() -> dict:
    """One exported model (50k states, 5M transitions, K = 50) solved by mtimdp, Storm and
    PRISM, each as one whole process, with the solver-only time each tool reports."""
    from benchmarks.whole import (
        MTIMDP,
        best_of,
        child_env,
        load_note,
        prism_check_seconds,
        prism_import_seconds,
        timed,
    )
    from mtimdp_cli.solvers.prism_export import export_prism
    from mtimdp_cli.solvers.storm import export_drn

    K = 50
    d = _out_dir("like_for_like")
    m = _solver_model()
    exp = export_prism(m, d, "big", K, force=True)  # our scratch folder
    drn = export_drn(m, d / "big.drn", K, force=True)
    del m
    res: dict = {"load_before": load_note(), "states": exp.states,
                 "transitions": exp.transitions, "tra_mb": round(exp.tra.stat().st_size / 1e6)}
    # Best of two: the first may load numba's cache cold from disk.
    r = best_of(2, MTIMDP + ["solve", str(exp.tra), "-K", str(K), "--out", str(d / "sol"),
                             "--force", "--json"], env=child_env())
    t = json.loads(r["stdout"])["timings"]
    lower = np.array(json.loads((d / "sol" / "solution.json").read_text())["lower"])
    res["mtimdp"] = {"whole_s": r["wall_s"], "peak_mb": r["peak_mb"], "parse_s": t["parse"],
                     "model_s": t["model"], "solver_s": t["solve"],
                     "parse_transitions_per_s": round(exp.transitions / t["parse"]),
                     "what": "lower and upper bounds and policy, one pass"}
    r = timed([sys.executable, "-m", "benchmarks.storm_drn", str(drn), str(K)], env=child_env())
    if r["rc"] == 0:
        j = json.loads(r["stdout"].strip().splitlines()[-1])
        res["storm"] = {"whole_s": r["wall_s"], "peak_mb": r["peak_mb"],
                        "parse_s": round(j["parse_s"], 3), "solver_s": round(j["check_s"], 3),
                        "mean_lower_diff": abs(j["mean_lower"] - float(lower.mean())),
                        "what": "robust + cooperative check of the DRN of the same model"}
    else:
        res["storm"] = {"skipped": r["stderr"].strip().splitlines()[-1:]}
    exe = _prism_exe()
    if exe:
        vec = d / "prism_lower.txt"
        r = timed([exe, "-importmodel", "big.tra,sta,lab", "-ex", "-pf", exp.property,
                   "-exportvector", str(vec), "-javamaxmem", "8g"], cwd=d)
        log = r["stdout"] + r["stderr"]
        ok = r["rc"] == 0 and "Error" not in log
        res["prism"] = {"whole_s": r["wall_s"], "peak_mb": r["peak_mb"],
                        "parse_s": prism_import_seconds(log),
                        "solver_s": prism_check_seconds(log),
                        "what": "Pmaxmin (lower bound only) on the same .tra"} if ok else \
            {"error": log.strip().splitlines()[-3:]}
        if ok and vec.exists():
            res["prism"]["max_abs_diff_vs_mtimdp"] = float(np.abs(
                np.loadtxt(vec)[: len(lower)] - lower).max())
    else:
        res["prism"] = {"skipped": "PRISM not found: set MTIMDP_PRISM"}
    res["dynabs"] = {"skipped": "reads no model file: see the dynabs_di case (DynAbs side by side)"}
    res["load_after"] = load_note()
    return res

def case_unbounded() -> dict:
    """Unbounded ``Pmaxmin=? [ !"unsafe" U "goal" ]`` on the solver cases' random model:
    mtimdp's interval iteration on the exported ``.tra`` (whose zero lower bounds PRISM's
    format raises to 1e-12, so it is graph-preserving) and Storm on two DRNs: the exact model
    (zero lower bounds: Storm refuses) and the graph-preserving copy read back from the
    ``.tra`` (like for like), each one whole process."""
    from benchmarks.whole import MTIMDP, child_env, load_note, timed
    from mtimdp_cli.solvers.prism_export import export_prism
    from mtimdp_cli.solvers.prism_read import read_prism
    from mtimdp_cli.solvers.storm import export_drn

    d = _out_dir("unbounded")
    # 5,000 states (500k transitions) by default: at the 5M-transition size mtimdp's interval
    # iteration did not finish within 25 minutes; MTIMDP_UNBOUNDED_STATES=50000 runs it
    states = int(os.environ.get("MTIMDP_UNBOUNDED_STATES", "5000"))
    from benchmarks.bench_solver import random_model

    m = random_model(states=states, choices=10, successors=10, seed=0)
    exp = export_prism(m, d, "big", 1, force=True)
    exact = export_drn(m, d / "exact.drn", 1, force=True)
    zeros = int(np.sum(m.lo == 0))
    del m
    preserving = export_drn(read_prism(exp.tra).imdp, d / "preserving.drn", 1, force=True)
    res: dict = {"load_before": load_note(), "states": exp.states,
                 "transitions": exp.transitions, "zero_lower_bounds_exact": zeros}
    r = timed(MTIMDP + ["solve", str(exp.tra), "--property", 'Pmaxmin=? [ !"unsafe" U "goal" ]',
                        "--out", str(d / "sol"), "--force", "--json"], env=child_env())
    if r["rc"] == 0:
        out = json.loads(r["stdout"])
        it = out["interval_iteration"]
        values = np.array(json.loads((d / "sol" / "solution.json").read_text())["values"])
        res["mtimdp"] = {"whole_s": r["wall_s"], "peak_mb": r["peak_mb"],
                         "solver_s": out["timings"].get("total"),
                         "iterations": it["iterations"], "policy_iterations":
                         it["policy_iterations"], "gap": it["gap"], "verified_upper":
                         it["verified_upper"], "mean_value": float(values.mean()),
                         "what": "interval iteration to 1e-6 + the stationary policy's own"}
    else:
        res["mtimdp"] = {"error": r["stderr"].strip().splitlines()[-1:]}
    for key, drn in (("storm_exact", exact), ("storm_preserving", preserving)):
        r = timed([sys.executable, "-m", "benchmarks.storm_drn", str(drn), "inf"],
                  env=child_env())
        if r["rc"] == 0:
            j = json.loads(r["stdout"].strip().splitlines()[-1])
            res[key] = {"whole_s": r["wall_s"], "peak_mb": r["peak_mb"],
                        "solver_s": round(j["check_s"], 3), "mean_value": j["mean_lower"]}
        else:
            res[key] = {"refused": (r["stderr"].strip().splitlines() or ["?"])[-1][:300]}
    res["load_after"] = load_note()
    return res


def _paper_di_stp(cells: int, folder: Path) -> Path:
    """``configs/double_integrator_paper.yaml`` at ``cells`` x ``cells``, STP, without its
    ``paper:`` section (the model DynAbs builds; ``benchmarks/dynabs/paper_di_models.py``)."""
    import yaml

    raw = yaml.safe_load((CONFIGS / "double_integrator_paper.yaml").read_text())
    raw["partition"]["cells"] = [cells, cells]
    raw["method"] = "stp"
    raw.pop("paper", None)
    path = folder / f"double_integrator_paper_{cells}_stp.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def case_dynabs_di() -> dict:
    """DynAbs and mtimdp on the paper's double integrator (22x22 and 44x44 STP, 20000 samples,
    beta 1e-8, K = 5), each a whole process: DynAbs's ``RunFile.py`` (abstraction, PRISM) and
    ``mtimdp build`` + ``mtimdp solve`` (PRISM export included). Needs ``MTIMDP_DYNABS`` (a
    DynAbs checkout with its venv in ``.venv``, the model file of ``benchmarks/dynabs/`` in its
    ``models/``) and PRISM (``MTIMDP_PRISM``)."""
    from benchmarks.whole import load_note, timed

    home = Path(os.environ.get("MTIMDP_DYNABS", "/nonexistent"))
    python = home / ".venv" / "bin" / "python"
    ours = Path(__file__).resolve().parent / "dynabs" / "paper_di_models.py"
    theirs = home / "models" / ours.name
    exe = _prism_exe()
    if not python.exists() or exe is None:
        return {"skipped": "set MTIMDP_DYNABS to a DynAbs checkout with .venv, and MTIMDP_PRISM"}
    if not theirs.exists() or theirs.read_bytes() != ours.read_bytes():
        return {"skipped": f"copy {ours} to {theirs.parent}/"}
    d = _out_dir("dynabs_di")
    res: dict = {"load_before": load_note()}
    for cells in (22, 44):
        t0 = time.time()
        r = timed([python, "RunFile.py", "--model_file", ours.stem, "--model",
                   f"double_integrator_{cells}", "--timebound", "5", "--noise_samples", "20000",
                   "--confidence", "1e-8", "--prism_executable", exe], cwd=home)
        tra = [p for p in (home / "output").glob(f"Ab_double_integrator_{cells}_*/*/*.tra")
               if p.stat().st_mtime >= t0]
        row = {"dynabs": {"wall_s": r["wall_s"], "cpu_s": r["cpu_s"], "peak_mb": r["peak_mb"],
                          "rc": r["rc"], "pairs": _dynabs_pairs(tra[0]) if tra else None}}
        row["mtimdp"] = _cli_build_solve(_paper_di_stp(cells, d), d / f"di{cells}", 3)
        res[f"{cells}x{cells}"] = row
    res["load_after"] = load_note()
    return res


def _dynabs_pairs(tra: Path) -> int:
    """Enabled (state, choice) pairs of a DynAbs .tra: its choices labelled ``a_*``."""
    pairs = set()
    with tra.open() as fh:
        next(fh)
        for line in fh:
            f = line.split()
            if len(f) >= 5 and f[-1].startswith("a_"):
                pairs.add((f[0], f[1]))
    return len(pairs)


def case_npz_200() -> dict:
    """abstraction.npz at 200x200: build, save, load (read + verify + checks), each in one
    fresh process with numpy's huge-page advice off (as the mtimdp command sets it) and on."""
    from benchmarks.whole import child_env, load_note, timed

    d = _out_dir("npz_200")
    res: dict = {"load_before": load_note()}
    for key, value in (("advice_off", "0"), ("advice_on", "1")):
        r = timed([sys.executable, "-m", "benchmarks.npz_io", str(d / "abstraction.npz")],
                  env=child_env(NUMPY_MADVISE_HUGEPAGE=value))
        res[key] = json.loads(r["stdout"].strip().splitlines()[-1]) if r["rc"] == 0 else \
            {"error": r["stderr"].strip().splitlines()[-3:]}
    (d / "abstraction.npz").unlink(missing_ok=True)
    res["load_after"] = load_note()
    return res


def case_parse_sizes() -> dict:
    """Reading a .tra (read_prism, whole process) by the compiled pass and by the numpy
    tokenizer at four sizes, and the compiled pass's first process (empty numba cache)."""
    import tempfile

    from benchmarks.bench_solver import random_model
    from benchmarks.whole import best_of, child_env, load_note
    from mtimdp_cli.solvers.prism_export import export_prism

    d = _out_dir("parse_sizes")
    code = ("import json, sys, time\nt0 = time.perf_counter()\n"
            "from mtimdp_cli.solvers import prism_fast, prism_read\n"
            "prism_fast.MIN_BYTES = int(sys.argv[2])\n"
            "m = prism_read.read_prism(sys.argv[1])\n"
            "print(json.dumps({'in_process_s': time.perf_counter() - t0, **m.timings}))")
    res: dict = {"load_before": load_note(), "min_bytes": None, "rows": []}
    from mtimdp_cli.solvers import prism_fast

    res["min_bytes"] = prism_fast.MIN_BYTES
    for states in (200, 800, 3200, 12800):
        exp = export_prism(random_model(states=states, choices=10, successors=10, seed=0), d,
                           f"m{states}", 10, force=True)
        row = {"transitions": exp.transitions, "tra_mb": round(exp.tra.stat().st_size / 1e6, 2)}
        for key, size in (("compiled", 0), ("numpy", 1 << 62)):
            r = best_of(2, [sys.executable, "-c", code, str(exp.tra), str(size)],
                        env=child_env())
            t = json.loads(r["stdout"].strip().splitlines()[-1])
            row[key] = {"whole_s": r["wall_s"], "parse_s": round(t["parse"], 3),
                        "model_s": round(t["model"], 3)}
        res["rows"].append(row)
    with tempfile.TemporaryDirectory() as cache:
        r = best_of(1, [sys.executable, "-c", code, str(exp.tra), "0"],
                    env=child_env(NUMBA_CACHE_DIR=cache))
        res["compiled_first_process_s"] = r["wall_s"]
    res["load_after"] = load_note()
    return res


def case_estimate() -> dict:
    """The build's memory and work estimate against the enabled-action stage it estimates, on
    the cases of ``benchmarks/estimate.py`` (``DEFAULT``)."""
    from benchmarks.estimate import DEFAULT, measure

    return {"rows": [measure(c) for c in DEFAULT]}


from benchmarks.bench_spec import case_spec_inf  # noqa: E402,F401  (registered below)

CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}
#: Cases that time child processes (no in-process warm-up of their own).
WHOLE_PROCESS = {"startup", "cli", "numba_cache", "like_for_like", "npz_200", "parse_sizes",
                 "dynabs_di", "unbounded"}


def main(argv: list[str]) -> None:
    name = argv[0]
    if name not in CASES:
        raise SystemExit(f"unknown case {name!r}; cases: {', '.join(CASES)}")
    if not name.startswith("solver") and name not in WHOLE_PROCESS:
        warm()
    print(json.dumps(CASES[name]()))


if __name__ == "__main__":
    main(sys.argv[1:])
