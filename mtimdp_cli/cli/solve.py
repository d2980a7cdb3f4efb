"""``mtimdp solve``: certified bounds and a policy for a run folder or a PRISM ``.tra`` file.

The helpers below do the work (and are what the tests call); the click command only reads the
options and prints the summary.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import time
from pathlib import Path

import click
import numpy as np

from ..errors import ModelError
from ..imdp import IMDP
from ..output import atomic_files, write_json
from ..runs import load_run
from ..solvers import bundled
from ..solvers.solution import Solution
from .main import cli, common_options, emit, warn

SOLUTION_FILE = "solution.json"
POLICY_FILE = "policy.npy"
CONTROLLER_FILE = "controller.json"
BACKENDS = ("bundled", "prism", "storm")


def run_backend(imdp: IMDP, horizon: int, backend: str, model: str, *, prism: str | None = None,
                javamaxmem: str | None = None, progress: bool = False) -> Solution:
    """Solve with the chosen backend (PRISM and Storm are imported only when used)."""
    if backend == "bundled":
        return bundled.solve(imdp, horizon, model=model, progress=progress)
    if backend == "prism":
        from ..solvers.prism import solve_prism
        return solve_prism(imdp, horizon, model=model, prism=prism, javamaxmem=javamaxmem)
    if backend == "storm":
        from ..solvers.storm import solve_storm
        return solve_storm(imdp, horizon, model=model)
    raise ModelError(f"unknown backend {backend!r}: expected one of {', '.join(BACKENDS)}")


def with_policy(imdp: IMDP, sol: Solution, progress: bool = False) -> tuple[Solution, dict]:
    """The solution with a policy: a backend without one (Storm) gets the bundled solver's,
    whose values are compared with the backend's. Returns ``(solution, extra summary keys)``."""
    if sol.policy is not None:
        return sol, {}
    t0 = time.perf_counter()
    ref = bundled.solve(imdp, sol.horizon, model=sol.model, progress=progress)
    diff = float(np.max(np.abs(ref.lower - sol.lower), initial=0.0))
    source = (f"bundled solver ({sol.backend}: {sol.policy_source}); its values differ from "
              f"{sol.backend}'s by at most {diff:.3g}")
    timings = {**sol.timings, "policy (bundled)": time.perf_counter() - t0}
    return (dataclasses.replace(sol, policy=ref.policy, policy_source=source, timings=timings),
            {"policy_check_max_abs_diff": diff})


def summary(sol: Solution, cells: int) -> dict:
    """Figures over the first ``cells`` states (the partition cells; the sink is excluded)."""
    lower = sol.lower[:cells]
    return {
        "backend": sol.backend, "model": sol.model, "horizon": sol.horizon,
        "states": int(len(sol.lower)), "cells": int(cells),
        "reach_fraction": float(np.mean(lower > 0)) if cells else 0.0,
        "mean_lower": float(lower.mean()) if cells else 0.0,
        "min_lower": float(lower.min()) if cells else 0.0,
        "max_lower": float(lower.max()) if cells else 0.0,
        "policy_source": sol.policy_source,
    }


def _eps_note(imdp: IMDP, sol: Solution) -> dict:
    if sol.backend != "prism":
        return {}
    from ..solvers.prism import DEFAULT_EPS, explicit_model
    bound = explicit_model(imdp, sol.model, DEFAULT_EPS).value_bound(sol.horizon)
    return {"prism_eps": DEFAULT_EPS, "prism_eps_value_bound": bound}


def solve_run(folder: Path, *, backend: str = "bundled", horizon: int | None = None,
              model: str | None = None, prism: str | None = None,
              javamaxmem: str | None = None, progress: bool = False) -> dict:
    """Solve a run folder; writes ``solution.json``, ``policy.npy`` and (when the controller
    module is available) ``controller.json`` into it, all at once. Returns the summary."""
    t0 = time.perf_counter()
    run = load_run(folder)
    imdp = run.imdp
    K = int(run.build["horizon"]) if horizon is None else horizon
    model = model or ("rmdp" if imdp.has_subregions else "imdp")
    sol = run_backend(imdp, K, backend, model, prism=prism, javamaxmem=javamaxmem,
                      progress=progress)
    sol, extra = with_policy(imdp, sol, progress)
    cells = int(run.build.get("sink_state", imdp.n_states - 1))
    result = {**summary(sol, cells), **extra, **_eps_note(imdp, sol),
              "sink_state": cells}
    for key in ("name", "method", "alpha_union", "alpha_paper", "guarantee"):
        if key in run.build:
            result[key] = run.build[key]
    with atomic_files(folder) as tmp:
        np.save(tmp / POLICY_FILE, sol.policy.astype(np.int64))
        written = [SOLUTION_FILE, POLICY_FILE]
        controller = _controller_module()
        if controller is not None:
            controller.build_controller(run, sol).save(tmp / CONTROLLER_FILE)
            written.append(CONTROLLER_FILE)
        result["files"] = written
        result["timings"] = {**sol.timings, "total": time.perf_counter() - t0}
        write_json(tmp / SOLUTION_FILE, {**result, "lower": sol.lower, "upper": sol.upper})
    return result


def _controller_module():
    """``mtimdp_cli.controller`` if it provides ``build_controller`` (else no controller)."""
    if importlib.util.find_spec("mtimdp_cli.controller") is None:
        return None
    from .. import controller
    return controller if hasattr(controller, "build_controller") else None


def solve_tra(path: Path, horizon: int, *, backend: str = "bundled", model: str = "imdp",
              goal: str = "goal", avoid: str | None = "unsafe", out: Path | None = None,
              prism: str | None = None, javamaxmem: str | None = None,
              progress: bool = False) -> dict:
    """Solve a PRISM ``.tra`` file (read with :func:`read_prism`); writes ``solution.json`` and
    ``policy.npy`` into ``out`` (default ``<stem>-solution/`` beside the file)."""
    from ..solvers.prism import read_prism

    t0 = time.perf_counter()
    pm = read_prism(path, goal_label=goal, avoid_label=avoid)
    sol = run_backend(pm.imdp, horizon, backend, model, prism=prism, javamaxmem=javamaxmem,
                      progress=progress)
    sol, extra = with_policy(pm.imdp, sol, progress)
    out = out or path.with_name(f"{path.stem}-solution")
    out.mkdir(parents=True, exist_ok=True)
    result = {**summary(sol, pm.imdp.n_states), **extra, **_eps_note(pm.imdp, sol),
              "source": str(path), "goal_label": goal, "avoid_label": avoid,
              "absorbing_self_loops": pm.absorbing, "action_names": pm.action_names,
              "files": [SOLUTION_FILE, POLICY_FILE]}
    with atomic_files(out) as tmp:
        np.save(tmp / POLICY_FILE, sol.policy.astype(np.int64))
        result["timings"] = {**pm.timings, **sol.timings, "total": time.perf_counter() - t0}
        write_json(tmp / SOLUTION_FILE, {**result, "lower": sol.lower, "upper": sol.upper})
    result["out"] = str(out)
    return result


@cli.command()
@click.argument("target", type=click.Path(exists=True, path_type=Path))
@click.option("--backend", type=click.Choice(BACKENDS), default="bundled", show_default=True,
              help="bundled value iteration, real PRISM, or Storm (stormpy).")
@click.option("--horizon", "-K", type=click.IntRange(min=0), default=None,
              help="Steps K (default: the build's horizon; required for a .tra file).")
@click.option("--model", type=click.Choice(["rmdp", "imdp"]), default=None,
              help="rmdp: exact multiple-target model (default when the model has "
                   "sub-regions); imdp: the interval hull (the paper's model).")
@click.option("--prism", "prism", default=None, metavar="PATH",
              help="PRISM executable (default: $MTIMDP_PRISM, then `prism` on PATH).")
@click.option("--javamaxmem", default=None, metavar="SIZE", help="PRISM's -javamaxmem, e.g. 4g.")
@click.option("--goal", default=None, help="Goal label of a .tra file's .lab (default goal).")
@click.option("--avoid", default=None,
              help="Label to avoid in a .tra file's .lab (default unsafe; 'none': nothing).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Result folder for a .tra file (default: <stem>-solution/ beside it).")
@common_options
def solve(target: Path, backend: str, horizon: int | None, model: str | None, prism: str | None,
          javamaxmem: str | None, goal: str | None, avoid: str | None, out: Path | None,
          quiet: bool, as_json: bool) -> None:
    """Certified lower bounds (and optimistic upper values) and a policy for TARGET.

    TARGET is a run folder from `mtimdp build` (writes solution.json, policy.npy and
    controller.json into it) or a PRISM explicit model NAME.tra with NAME.lab beside it.
    """
    progress = not (quiet or as_json)
    if target.is_dir():  # a run folder (load_run says so if it is not one)
        if goal or avoid or out:
            warn(["--goal, --avoid and --out apply to .tra files only: ignored"], quiet)
        r = solve_run(target, backend=backend, horizon=horizon, model=model, prism=prism,
                      javamaxmem=javamaxmem, progress=progress)
        where, what = target, f"{r.get('name', target)} ({r.get('method', '?')})"
    else:
        if horizon is None:
            raise click.UsageError("--horizon is required when TARGET is a .tra file")
        r = solve_tra(target, horizon, backend=backend, model=model or "imdp",
                      goal=goal or "goal", avoid=None if avoid == "none" else (avoid or "unsafe"),
                      out=out, prism=prism, javamaxmem=javamaxmem, progress=progress)
        where, what = Path(r["out"]), target.name
    emit(r, as_json,
         f"solved {what}: {r['model']} model, K = {r['horizon']}, backend {r['backend']}\n"
         f"reach fraction {r['reach_fraction']:.3f} of {r['cells']} cells; lower bound mean "
         f"{r['mean_lower']:.4f}, min {r['min_lower']:.4f}, max {r['max_lower']:.4f}\n"
         f"policy: {r['policy_source']}\n"
         f"time: {r['timings']['total']:.3f} s -> {where}/{', '.join(r['files'])}")
