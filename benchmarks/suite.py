"""The DynAbs benchmark suite: ``python -m benchmarks.suite [MODEL ...] [--simulate]``.

For every config of ``configs/dynabs/`` and both methods (STP, MTP with the interval hull), at
DynAbs's own confidence (:data:`DYNABS_BETA`, where the config ships a smaller beta), in a
fresh process each (so peak memory is the run's own):

* in-process: ``build_abstraction`` + bundled ``solve`` (cells, enabled pairs, transitions as a
  PRISM file would list them, pooled row entries, reach %, mean certified bound, build and solve
  seconds, peak RSS);
* whole-process: ``mtimdp build CONFIG --no-prism`` then ``mtimdp solve DIR`` as a user times
  them (wall seconds of the two commands, their CPU seconds, and the larger peak RSS).

``--simulate``: after the in-process build and solve (whose figures, peak RSS included, are
taken first), the closed loop of the solution at that partition, as ``mtimdp simulate`` runs it
(``SIM_STARTS`` seeded starts among the cells with an action, ``SIM_RUNS`` trajectories each,
the config's noise with a fresh seed): violated bounds, mean certified bound, mean simulated
rate of the certified event and of the every-step event, and a pooled check over all
trajectories; for MTP also of the exact sub-region (rmdp) solution. ``--only in_process`` or
``--only whole_process`` runs one of the two measurements. Every measurement records its UTC
start, the load averages then and the machine (:mod:`benchmarks.machine`).

Where results go: fresh rows into ``benchmarks/out/suite_results.json`` (this suite's own,
untracked folder; ``$MTIMDP_SUITE_OUT`` moves it) and the tables into ``benchmarks/out/suite.md``.
The stored reference, ``benchmarks/suite_results.json`` (tracked), is only read: the printed
tables are the reference with the fresh rows in place of theirs, each row marked ``stored`` or
``fresh`` with its date and load. ``--table`` prints them without measuring.
``python -m benchmarks.report --adopt-suite`` makes the fresh rows part of the reference (and
regenerates the documents' tables from it).

DynAbs's figures (its whole-process wall time and its STP enabled pairs on the same model and
partition) are not produced here: DynAbs and PRISM are built outside the repository; the
figures measured on this machine are recorded in ``benchmarks/dynabs_measured.json`` with the
command that produced each, and printed beside ours.

``MODEL`` may name the methods and carry overrides: ``uav_3d@stp``,
``spacecraft@stp:cells=11,23,5,5,3,3`` (a smaller partition), ``shuttle:shapes=0,1`` (MTP pairs
along axes 0 and 1 only).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.machine import snapshot

HERE = Path(__file__).resolve().parent
SUITE = HERE.parent / "configs" / "dynabs"
#: The stored reference results (tracked; this module only reads it).
REFERENCE = HERE / "suite_results.json"
#: The suite's own folder: fresh runs go here (untracked), never into the reference.
OUT = HERE / "out"
DYNABS = HERE / "dynabs_measured.json"
MODELS = ("robot", "building_1room", "spacecraft_1d", "uav_2d", "shuttle", "spacecraft_2d",
          "building_2room", "uav_3d", "spacecraft")
#: Per-run limit: a model that does not finish in this time is reported as the measured limit.
TIMEOUT_S = 1800
#: DynAbs's confidence parameter where the shipped config uses a smaller one (DynAbs's 0.01
#: gives alpha_union 1, a vacuous confidence, on the buildings and UAV 2D, and 0.16-0.18 on
#: shuttle and spacecraft_2D): the side-by-side figures are measured at DynAbs's settings.
DYNABS_BETA = {"building_1room": 0.01, "building_2room": 0.01, "shuttle": 0.01,
               "spacecraft_2d": 0.01, "uav_2d": 0.01}


def parse_spec(spec: str) -> tuple[str, dict]:
    """``name[@methods][:key=v1,v2;key=...]`` -> (name, overrides); keys: cells, shapes."""
    name, _, rest = spec.partition(":")
    name = name.partition("@")[0]
    over: dict = {}
    for part in filter(None, rest.split(";")):
        key, _, val = part.partition("=")
        over[key] = [int(v) for v in val.split(",")]
    return name, over


def effective_config(spec: str, tmp: Path):
    """Write the config with its overrides (and DynAbs's beta, :data:`DYNABS_BETA`) to
    ``tmp`` and return (Config, path)."""
    import yaml

    from mtimdp_cli.config import load_config

    name, over = parse_spec(spec)
    raw = yaml.safe_load((SUITE / f"{name}.yaml").read_text())
    if name in DYNABS_BETA:  # DynAbs's own confidence, not the config's sound one
        raw["confidence"]["beta"] = DYNABS_BETA[name]
    if "cells" in over:
        raw["partition"]["cells"] = over["cells"]
    if "shapes" in over:  # MTP pair shapes only along the listed axes
        n = len(raw["partition"]["cells"])
        raw["targets"]["shapes"] = [[2 if j == a else 1 for j in range(n)] for a in over["shapes"]]
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_config(path), path


def in_process(spec: str, method: str, simulate: bool = False) -> dict:
    """One build + solve inside this process (run as ``python -m benchmarks.suite --one``);
    with ``simulate``, then the closed loop of the solution (and, for MTP, of the exact
    sub-region model), after the build and solve figures (peak RSS included) are taken."""

    from benchmarks.cases import warm
    from mtimdp_cli.abstraction import build_abstraction
    from mtimdp_cli.budget import Budget
    from mtimdp_cli.spec.solve import config_problem, solve

    with tempfile.TemporaryDirectory() as tmp:
        cfg, _ = effective_config(spec, Path(tmp))
    warm()  # compile/load the numba kernels first: in-process figures are steady-state work
    t0 = time.perf_counter()
    # the suite measures DynAbs's partitions: the estimate's refusal is reported, not obeyed
    ab = build_abstraction(cfg, method, budget=Budget(None))
    t1 = time.perf_counter()
    sol = solve(config_problem(ab.imdp, ab.grid, cfg.spec, cfg.task_horizon))
    t2 = time.perf_counter()
    lower = sol.lower[: ab.grid.n_cells]
    peak = _self_peak_mb()
    res = {"cells": ab.grid.n_cells, "enabled_pairs": ab.actions.n_choices,
           "candidate_pairs": ab.actions.candidates, "transitions": ab.imdp.n_transitions,
           "pooled_entries": int(len(ab.imdp.cols)), "reach_percent":
           round(100 * float((lower > 0).mean()), 2), "mean_bound": round(float(lower.mean()), 4),
           "build_s": round(t1 - t0, 3), "solve_s": round(t2 - t1, 3),
           "stages": ab.timings, "peak_mb": round(peak, 1),
           "bytes_per_pooled_entry": round(peak * 2**20 / max(len(ab.imdp.cols), 1), 1),
           "horizon_lumped": cfg.task_horizon.lumped, "dimension": ab.grid.ndim}
    if simulate:
        res["simulation"] = {"imdp": closed_loop(ab, cfg, sol, spec)}
        if method == "mtp" and ab.imdp.has_subregions:
            t3 = time.perf_counter()
            exact = solve(config_problem(ab.imdp, ab.grid, cfg.spec, cfg.task_horizon,
                                          model="rmdp"))
            res["simulation"]["rmdp"] = {"solve_s": round(time.perf_counter() - t3, 3),
                                         **closed_loop(ab, cfg, exact, spec)}
    return res


#: Closed loop at DynAbs's partition (``--simulate``): a seeded sample of the cells with an
#: action at k = 0 (their centres), trajectories per start, as ``mtimdp simulate`` runs them.
SIM_STARTS, SIM_RUNS = 500, 1000
#: Pooled check: P(mean rate < mean bound - t) <= exp(-2 t^2 R S) when every bound holds
#: (Hoeffding over the R S independent trajectories).
POOLED_DELTA = 1e-6


def closed_loop(ab, cfg, sol, spec: str) -> dict:
    """Simulate the controller of ``sol`` (no run folder: the spacecraft's would hold 1.8e9
    transitions) with the config's noise generator and a fresh seed."""
    import numpy as np

    from mtimdp_cli.pipeline import sample_starts
    from mtimdp_cli.refinement import build_controller
    from mtimdp_cli.runs import Run
    from mtimdp_cli.simulation import default_starts, fresh_seed, noise_source, simulate

    run = Run(folder=Path(spec), imdp=ab.imdp, build=ab.summary(), config=cfg)
    ctl = build_controller(run, sol)
    seed = fresh_seed(cfg)
    starts = sample_starts(default_starts(ctl), SIM_STARTS, seed)
    r = simulate(ctl, noise_source(cfg), starts, SIM_RUNS, seed, float(cfg.simulate["delta"]))
    every = r.every_step_successes / r.runs
    slack = float(np.sqrt(np.log(1 / POOLED_DELTA) / (2 * r.runs * max(r.n_starts, 1))))
    return {"starts": r.n_starts, "runs": r.runs, "delta": r.delta,
            "violations": r.n_violations, "mean_bound": round(float(r.bound.mean()), 4),
            "mean_rate": round(float(r.rate.mean()), 4),
            "every_step_rate": round(float(every.mean()), 4),
            "min_rate_minus_bound": round(float((r.rate - r.bound).min()), 4),
            "pooled_slack": round(slack, 4),
            "pooled_ok": bool(r.rate.mean() >= r.bound.mean() - slack),
            "seconds": round(r.seconds, 2)}


def whole_process(spec: str, method: str) -> dict:
    """``mtimdp build --no-prism`` + ``mtimdp solve`` as two commands, wall time and peak RSS."""
    exe = [sys.executable, "-m", "mtimdp_cli"]
    env = {**os.environ, "PYTHONPATH": str(HERE.parent)}
    with tempfile.TemporaryDirectory() as tmp:
        _, path = effective_config(spec, Path(tmp))
        out = Path(tmp) / "run"
        times = {}
        for step, args in (("build", ["build", str(path), "--method", method, "--out", str(out),
                                      "--no-prism", "-q"]),
                           ("solve", ["solve", str(out), "--model", "imdp", "-q"])):
            t0, c0 = time.perf_counter(), _children_cpu_s()
            proc = subprocess.run(exe + args, env=env, capture_output=True, text=True,
                                  timeout=TIMEOUT_S)
            times[f"{step}_s"] = round(time.perf_counter() - t0, 3)
            times[f"{step}_cpu_s"] = round(_children_cpu_s() - c0, 3)
            if proc.returncode:
                return {"error": (proc.stderr.strip().splitlines() or ["failed"])[-1], **times}
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return {**times, "total_s": round(times["build_s"] + times["solve_s"], 3),
            "cpu_s": round(times["build_cpu_s"] + times["solve_cpu_s"], 3),
            "peak_mb": round(peak, 1)}


def _children_cpu_s() -> float:
    """User + system CPU seconds of the waited-for child processes so far (under load the
    wall time of a short command is mostly waiting for a core)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _self_peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


KINDS = ("in_process", "whole_process")


def run_one(spec: str, method: str, kinds: tuple[str, ...] = KINDS,
            simulate: bool = False) -> dict:
    """The measurements of one (model, method), each in a fresh process, with the UTC time
    and the 1-minute load average when each started (the machine is shared)."""
    res = {}
    for kind in kinds:
        args = [sys.executable, "-m", "benchmarks.suite", "--one", kind, spec, method]
        when = {**snapshot(), "load_1min": round(os.getloadavg()[0], 2)}
        try:
            proc = subprocess.run(args + (["--simulate"] if simulate else []), cwd=HERE.parent,
                                  capture_output=True, text=True, timeout=TIMEOUT_S + 60,
                                  env={**os.environ, "PYTHONPATH": str(HERE.parent)})
        except subprocess.TimeoutExpired:
            res[kind] = {"error": f"not finished within {TIMEOUT_S} s", "measured": when}
            continue
        if proc.returncode:
            res[kind] = {"error": (proc.stderr.strip().splitlines() or ["failed"])[-1]}
        else:
            res[kind] = json.loads(proc.stdout.strip().splitlines()[-1])
        res[kind]["measured"] = when
    return res


def keep_closed_loop(old: dict | None, new: dict | None) -> None:
    """Carry the closed loop of ``old`` into ``new`` when ``new`` was measured without
    ``--simulate`` and is the same model (same pairs, transitions and mean bound: the build is
    deterministic), so that ``make bench`` loses no simulated figures."""
    if old and new and "simulation" in old and "simulation" not in new and all(
            k in new and old.get(k) == new[k]
            for k in ("enabled_pairs", "transitions", "mean_bound")):
        new["simulation"] = old["simulation"]
        # the closed loop keeps the date and load of the run that simulated it
        new["simulation_measured"] = old.get("simulation_measured") or old.get("measured")


def fresh_results_path() -> Path:
    """Where this run's rows go: ``benchmarks/out/`` (the suite's own folder, untracked), or
    ``$MTIMDP_SUITE_OUT``."""
    return Path(os.environ.get("MTIMDP_SUITE_OUT") or OUT) / "suite_results.json"


def tables(fresh: dict) -> list[str]:
    """The suite table and the closed-loop table: the stored reference with this folder's
    fresh rows in place of theirs, every row marked stored or fresh with its date."""
    from benchmarks.report import closed_loop_table, read_json, suite_caption, suite_rows
    from benchmarks.report import suite_table as render

    rows = suite_rows(read_json(REFERENCE), fresh)
    return [suite_caption(rows), "", *render(rows, read_json(DYNABS)), "",
            *closed_loop_table(rows)]


def main(argv: list[str]) -> None:
    if argv[:1] == ["--one"]:
        kind, spec, method = argv[1:4]
        if kind == "in_process":
            print(json.dumps(in_process(spec, method, simulate="--simulate" in argv[4:])))
        else:
            print(json.dumps(whole_process(spec, method)))
        return
    table_only = argv == ["--table"]  # print the tables, measure nothing
    simulate = "--simulate" in argv
    kinds = KINDS
    if "--only" in argv:
        kinds = (argv[argv.index("--only") + 1],)
        argv = argv[:argv.index("--only")] + argv[argv.index("--only") + 2:]
        if kinds[0] not in KINDS:
            raise SystemExit(f"--only: expected one of {', '.join(KINDS)}, got {kinds[0]}")
    specs = [] if table_only else [a for a in argv if a != "--simulate"] or list(MODELS)
    out = fresh_results_path()
    fresh = json.loads(out.read_text()) if out.exists() else {}
    for spec in specs:
        head, _, rest = spec.partition(":")
        name, _, methods = head.partition("@")
        spec = name + (":" + rest if rest else "")
        for method in methods.split(",") if methods else ("stp", "mtp"):
            print(f"suite: {spec} {method} {' '.join(kinds)}{' (simulate)' * simulate} ...",
                  file=sys.stderr, flush=True)
            # a row holds only what this folder measured (``--only`` keeps the other kind of
            # an earlier fresh run); the stored row's closed loop is carried on adoption
            entry = fresh.get(spec, {}).get(method) or {}
            new = run_one(spec, method, kinds, simulate)
            keep_closed_loop(entry.get("in_process"), new.get("in_process"))
            entry.update(new)
            fresh.setdefault(spec, {})[method] = entry
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(fresh, indent=2) + "\n")
    text = "\n".join(tables(fresh)) + "\n"
    print(text)
    if specs:
        (out.parent / "suite.md").write_text(text)
        print(f"fresh rows: {out}; the stored reference ({REFERENCE.relative_to(HERE.parent)}) "
              "and the docs are unchanged: `python -m benchmarks.report --adopt-suite` adopts "
              "them", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
