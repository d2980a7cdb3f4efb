"""Whole stages on run folders: solve, simulate, and build + solve + simulate.

The CLI commands are thin layers over these functions; ``batch`` runs them in parallel.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from .budget import Budget, check_solve
from .config import Config, load_config
from .controller import CONTROLLER_FILE, Controller, build_controller
from .errors import InputError, ModelError
from .imdp import IMDP
from .output import atomic_files, check_reports, marked_files, write_json
from .runs import CONFIG_FILE, load_run
from .simulation import default_starts, fresh_seed, noise_source, simulate
from .solvers import BACKENDS, bundled
from .solvers.solution import Solution

SIMULATION_FILE = "simulation.json"
SOLUTION_FILE = "solution.json"
POLICY_FILE = "policy.npy"


def run_backend(imdp: IMDP, horizon: int, backend: str, model: str, *, prism: str | None = None,
                javamaxmem: str | None = None, progress: bool = False) -> Solution:
    """Solve with the chosen backend (PRISM and Storm are imported only when used)."""
    if backend == "bundled":
        return bundled.solve(imdp, horizon, model=model, progress=progress)
    if backend == "prism":
        from .solvers.prism import solve_prism
        return solve_prism(imdp, horizon, model=model, prism=prism, javamaxmem=javamaxmem)
    if backend == "storm":
        from .solvers.storm import solve_storm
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


def summary(sol: Solution, cells: int, is_cell: np.ndarray | None = None) -> dict:
    """Figures over the first ``cells`` states (the partition cells; the sink is excluded), or
    over the states ``is_cell`` marks (a ``.sta`` of mtimdp: intermediate states are not
    cells)."""
    lower = sol.lower[:cells] if is_cell is None else sol.lower[is_cell]
    cells = len(lower)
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
    from .solvers.explicit import DEFAULT_EPS, explicit_model
    bound = explicit_model(imdp, sol.model, DEFAULT_EPS).value_bound(sol.horizon)
    return {"prism_eps": DEFAULT_EPS, "prism_eps_value_bound": bound}


def solve_run(folder: Path, *, backend: str = "bundled", horizon: int | None = None,
              model: str | None = None, prism: str | None = None,
              javamaxmem: str | None = None, progress: bool = False,
              budget: Budget | None = None) -> dict:
    """Solve a run folder; writes ``solution.json``, ``policy.npy`` and (when the controller
    module is available) ``controller.json`` into it, all at once. Returns the summary."""
    t0 = time.perf_counter()
    run = load_run(folder)
    if not run.config.spec.is_default:  # other tasks live in their own room
        from .spec.run import solve_task_run
        return solve_task_run(run, folder, backend=backend, horizon=horizon, model=model,
                              prism=prism, progress=progress)
    imdp = run.imdp
    K = int(run.build["horizon"]) if horizon is None else horizon
    model = model or ("rmdp" if imdp.has_subregions else "imdp")
    check_solve(imdp, K, budget or Budget.default(), f"{folder}: ", backend, model)
    sol = run_backend(imdp, K, backend, model, prism=prism, javamaxmem=javamaxmem,
                      progress=progress)
    sol, extra = with_policy(imdp, sol, progress)
    cells = int(run.build.get("sink_state", imdp.n_states - 1))
    result = {**summary(sol, cells), **extra, **_eps_note(imdp, sol),
              "sink_state": cells}
    for key in ("name", "method", "alpha_union", "alpha_paper", "guarantee", "paper"):
        if key in run.build:
            result[key] = run.build[key]
    lump = int(run.build.get("lump", 1))  # horizon: steps of the abstraction (lumped steps)
    result.update(lump=lump, horizon_lumped=K, horizon_steps=K * lump)
    with atomic_files(folder) as tmp:
        np.save(tmp / POLICY_FILE, sol.policy.astype(np.int64))
        written = [SOLUTION_FILE, POLICY_FILE]
        build_controller(run, sol).save(tmp / CONTROLLER_FILE)
        written.append(CONTROLLER_FILE)
        result["files"] = written
        result["timings"] = {**sol.timings, "total": time.perf_counter() - t0}
        write_json(tmp / SOLUTION_FILE, {**result, "lower": sol.lower, "upper": sol.upper})
    return result


def solve_tra(path: Path, horizon: int | None, *, backend: str = "bundled", model: str = "imdp",
              goal: str = "goal", avoid: str | None = "unsafe", out: Path | None = None,
              prism: str | None = None, javamaxmem: str | None = None,
              progress: bool = False, budget: Budget | None = None, force: bool = False) -> dict:
    """Solve a PRISM ``.tra`` file (read with :func:`read_prism`); writes ``solution.json`` and
    ``policy.npy`` into ``out`` (default ``<stem>-solution/`` beside the file), replacing files
    of those names only if mtimdp wrote them or ``force`` (checked before the work)."""
    from .solvers.prism_read import read_prism

    t0 = time.perf_counter()
    out = out or path.with_name(f"{path.stem}-solution")
    check_reports([out / SOLUTION_FILE, out / POLICY_FILE], force)
    from .solvers.prism_meta import pctl_horizon, sta_cells

    from_pctl = horizon is None
    horizon = pctl_horizon(path) if from_pctl else horizon
    pm = read_prism(path, goal_label=goal, avoid_label=avoid)
    check_solve(pm.imdp, horizon, budget or Budget.default(), f"{path}: ", backend, model)
    sol = run_backend(pm.imdp, horizon, backend, model, prism=prism, javamaxmem=javamaxmem,
                      progress=progress)
    sol, extra = with_policy(pm.imdp, sol, progress)
    is_cell = sta_cells(path, pm.imdp.n_states)
    result = {**summary(sol, pm.imdp.n_states, is_cell), **extra, **_eps_note(pm.imdp, sol),
              "horizon_from": f"{path.with_suffix('.pctl').name}" if from_pctl else "--horizon",
              "source": str(path), "goal_label": goal, "avoid_label": avoid,
              "absorbing_self_loops": pm.absorbing, "action_names": pm.action_names,
              "files": [SOLUTION_FILE, POLICY_FILE]}
    with marked_files(out) as tmp:
        np.save(tmp / POLICY_FILE, sol.policy.astype(np.int64))
        result["timings"] = {**pm.timings, **sol.timings, "total": time.perf_counter() - t0}
        write_json(tmp / SOLUTION_FILE, {**result, "lower": sol.lower, "upper": sol.upper})
    result["out"] = str(out)
    return result


def load_controller(folder: Path) -> Controller:
    """DIR/controller.json, with errors that name the folder or file."""
    if not folder.is_dir():
        raise InputError(folder, "no such run folder")
    return Controller.load(folder / CONTROLLER_FILE)


def load_run_config(folder: Path, controller: Controller) -> Config:
    """DIR/config.yaml (the noise description), checked against the controller."""
    path = folder / CONFIG_FILE
    if not path.is_file():
        raise InputError(path, "config file not found (a build folder keeps a copy of its "
                         "config)")
    config = load_config(path)
    if config.ndim != controller.ndim:
        raise InputError(path, f"config has dimension {config.ndim}, the controller "
                         f"{controller.ndim}")
    return config


def simulate_run(folder: Path, starts: np.ndarray | None = None, *, all_cells: bool = False,
                 runs: int | None = None, seed: int | None = None, noise: str | None = None,
                 delta: float | None = None, progress: bool = False,
                 sample: int | str | None = None) -> tuple[dict, list[str]]:
    """Closed-loop Monte Carlo check of a solved run folder; writes ``simulation.json``.

    ``sample``: ``"centres"`` or a number of starts, instead of the config's
    ``simulate.starts``.

    ``noise``: ``config`` or ``file:PATH``; default the config's ``simulate.noise``, else
    ``config``. Without ``starts``, the config's ``simulate.starts`` says which cell centres
    (all, or a seeded sample of them). Returns the result (as written) and warnings.
    """
    ctl = load_controller(folder)
    cfg = load_run_config(folder, ctl)
    noise = simulation_noise(cfg, noise) or "config"
    seed = fresh_seed(cfg) if seed is None else seed
    if starts is None:
        starts = default_starts(ctl, all_cells=all_cells)
        if not all_cells:
            k = cfg.simulate.get("starts", "centres") if sample is None else sample
            starts = sample_starts(starts, k, seed)
    source = noise_source(cfg, noise)
    runs = runs or int(cfg.simulate["runs"])
    delta = float(cfg.simulate["delta"]) if delta is None else delta
    warnings = list(source.warnings)
    if noise == "config" and seed == cfg.noise.seed:
        warnings.append(f"seed {seed} is the build's noise seed: the simulation replays the "
                        "training samples and is not an independent check")
    res = simulate(ctl, source, starts, runs, seed, delta, progress=progress,
                   steps=cfg.spec.steps)
    data = {"folder": str(folder), **res.to_dict(), "noise": source.description,
            "alpha_union": ctl.alpha_union, "guarantee": ctl.guarantee,
            "status": "violations" if res.n_violations else "ok"}
    limit = cfg.expect.get("max_violations")
    if limit is not None:
        data["expect_max_violations"] = limit
    with atomic_files(folder) as tmp:
        write_json(tmp / SIMULATION_FILE, data)
    return data, warnings


def run_config(config_path: Path | Config, out: Path | None = None, *,
               method: str | None = None, backend: str = "bundled", model: str | None = None,
               runs: int | None = None, simulate_starts: bool = True, progress: bool = False,
               force: bool = False, budget: Budget | None = None,
               noise: str | None = None) -> dict:
    """Build, solve and (optionally) simulate one config into a run folder.

    ``noise``: the simulation's noise (``config`` or ``file:PATH``); default the config's
    ``simulate.noise``, else its generator. A config with recorded samples and no held-out
    noise is built and solved, not simulated (``simulation_skipped`` says why).

    ``config_path`` is a YAML file or an already validated :class:`Config` (e.g. one with
    sweep overrides applied). Returns a summary: the build figures, the solution figures,
    the simulation verdict, the ``expect`` checks of the config (see
    :func:`check_expectations`) and where time went.
    """
    from .abstraction import build_abstraction
    from .output import check_replaceable
    from .runs import save_build

    t0 = time.perf_counter()
    if isinstance(config_path, Config):
        cfg, config_path = config_path, config_path.source
    else:
        cfg = load_config(config_path)
    out = Path(out) if out is not None else Path("runs") / f"{cfg.name}-{method or cfg.method}"
    check_replaceable(out, force)  # refuse before the work
    ab = build_abstraction(cfg, method, progress=progress, budget=budget)
    save_build(ab, out, force=force)
    solved = solve_run(out, backend=backend, model=model, progress=progress, budget=budget)
    result = {"config": str(config_path), "name": cfg.name, "out": str(out),
              "build": {k: v for k, v in ab.summary().items() if k != "warnings"},
              "warnings": ab.warnings(), "solve": solved}
    spec = simulation_noise(cfg, noise)
    if simulate_starts and spec is None:
        result["simulation_skipped"] = (
            "not simulated: the config records its noise as samples (noise.samples_file) and "
            "names no held-out samples to simulate with; set simulate.noise in the config or "
            "give --noise file:PATH")
    elif simulate_starts:
        sim, warnings = simulate_run(out, runs=runs, noise=spec, progress=progress)
        result["simulation"] = {k: v for k, v in sim.items() if k != "per_start"}
        result["warnings"] += warnings
    result["expect"] = check_expectations(cfg, out, solved, result.get("simulation"))
    result["ok"] = all(e["ok"] for e in result["expect"])
    result["seconds"] = round(time.perf_counter() - t0, 4)
    return result


def simulation_noise(cfg: Config, noise: str | None = None) -> str | None:
    """The noise spec a simulation of ``cfg`` uses, or None when there is none: given
    (``--noise``), else ``simulate.noise``, else the config's generator."""
    if noise is not None:
        return noise
    if cfg.simulate.get("noise") is not None:
        return str(cfg.simulate["noise"])
    return "config" if cfg.noise.generator is not None else None


def sample_starts(starts: np.ndarray, k: int | str, seed: int) -> np.ndarray:
    """``k`` of the (P, n) starts, drawn without replacement with ``seed`` (order kept), or all
    of them (``k = "centres"`` or ``k >= P``). Deterministic: same seed, same starts."""
    if isinstance(k, str) or k >= len(starts):
        return starts
    pick = np.random.default_rng([seed, 0x5EED]).choice(len(starts), size=k, replace=False)
    return starts[np.sort(pick)]


def check_expectations(cfg: Config, folder: Path, solved: dict,
                       simulation: dict | None) -> list[dict]:
    """Evaluate the config's ``expect`` block against a solved (and simulated) run.

    Keys: ``min_reach_fraction``; ``min_lower_bound`` at state ``at`` (the certified bound of
    the cell containing it, at time 0); ``max_violations`` of the simulation.
    """
    ex = cfg.expect
    out = []
    if "min_reach_fraction" in ex:
        got = solved["reach_fraction"]
        out.append({"check": "min_reach_fraction", "want": ex["min_reach_fraction"], "got": got,
                    "ok": got >= ex["min_reach_fraction"]})
    if "min_lower_bound" in ex:
        ctl = load_controller(folder)
        cell = int(ctl.grid.locate(np.asarray(ex["at"], float)[None])[0])
        got = float(ctl.lower_bound[cell]) if cell < ctl.n_cells else 0.0
        out.append({"check": "min_lower_bound", "at": list(map(float, ex["at"])),
                    "want": ex["min_lower_bound"], "got": got,
                    "ok": got >= ex["min_lower_bound"]})
    if "max_violations" in ex:
        got = None if simulation is None else simulation["violations"]
        out.append({"check": "max_violations", "want": ex["max_violations"], "got": got,
                    "ok": got is not None and got <= ex["max_violations"]})
    return out
