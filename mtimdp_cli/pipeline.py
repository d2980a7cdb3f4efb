"""Whole stages on run folders: solve, simulate, and build + solve + simulate.

The CLI commands are thin layers over these functions; ``batch`` runs them in parallel.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from .abstraction import build_abstraction, grid_of
from .budget import Budget, check_solve
from .config import Config, load_config
from .controller import CONTROLLER_FILE, Controller
from .errors import ConfigError, InputError, ModelError
from .horizon import Horizon
from .imdp import IMDP
from .output import atomic_files, check_replaceable, write_json
from .refinement import build_controller
from .runs import CONFIG_FILE, Run, load_run, save_build
from .simulation import default_starts, fresh_seed, noise_source, simulate, true_system
from .solvers import BACKENDS, bundled
from .solvers.solution import Solution
from .spec.solve import Problem, SpecSolution, config_problem, solve

SIMULATION_FILE = "simulation.json"
SOLUTION_FILE = "solution.json"
POLICY_FILE = "policy.npy"


def run_backend(imdp: IMDP, horizon: int, backend: str, model: str, *, prism: str | None = None,
                javamaxmem: str | None = None, progress: bool = False) -> Solution:
    """Finite-horizon reach-avoid (max, min) with the chosen backend (PRISM and Storm are
    imported only when used)."""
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


def summary(sol: Solution | SpecSolution, cells: int, is_cell: np.ndarray | None = None) -> dict:
    """Figures over the first ``cells`` states (the partition cells; the sink is excluded), or
    over the states ``is_cell`` marks (a ``.sta`` of mtimdp: intermediate states are not
    cells)."""
    lower = sol.lower[:cells] if is_cell is None else sol.lower[is_cell]
    cells = len(lower)
    horizon = sol.horizon.json() if isinstance(sol.horizon, Horizon) else sol.horizon
    return {
        "backend": sol.backend, "model": sol.model, "horizon": horizon,
        "states": int(len(sol.lower)), "cells": int(cells),
        "reach_fraction": float(np.mean(lower > 0)) if cells else 0.0,
        "mean_lower": float(lower.mean()) if cells else 0.0,
        "min_lower": float(lower.min()) if cells else 0.0,
        "max_lower": float(lower.max()) if cells else 0.0,
        "policy_source": sol.policy_source,
    }


def _eps_note(imdp: IMDP, backend: str, model: str, horizon: int) -> dict:
    if backend != "prism":
        return {}
    from .solvers.explicit import DEFAULT_EPS, explicit_model
    bound = explicit_model(imdp, model, DEFAULT_EPS).value_bound(horizon)
    return {"prism_eps": DEFAULT_EPS, "prism_eps_value_bound": bound}


def run_problem(run: Run, horizon: int | None = None, model: str | None = None) -> Problem:
    """The problem of a run folder: its config's task over its iMDP, at the build's horizon
    (``horizon``: another number of the abstraction's steps)."""
    cfg, imdp = run.config, run.imdp
    H = Horizon.read(run.build.get("horizon", cfg.task_horizon.json()),
                     run.build.get("lump", cfg.lump))
    if horizon is not None:
        H = H.with_lumped(horizon)
    model = model or ("rmdp" if imdp.has_subregions else "imdp")
    return config_problem(imdp, grid_of(cfg), cfg.spec, H, model=model)


def solve_problem_with(problem: Problem, backend: str = "bundled", *, prism: str | None = None,
                       javamaxmem: str | None = None, progress: bool = False
                       ) -> tuple[SpecSolution, dict]:
    """Solve with the bundled engine, or take the values from PRISM / Storm.

    A backend's values replace the engine's (the policy comes from the backend where it gives
    one, else from the engine); ``extra`` says where they came from and how far the two
    differ. Finite-horizon reach-avoid goes to the backend as it is; every other task as its
    exported product model (:mod:`mtimdp_cli.spec.export`).
    """
    if backend not in BACKENDS:
        raise ModelError(f"unknown backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    sol = solve(problem, progress=progress)
    if backend == "bundled":
        return sol, {}
    p = problem
    if p.product.dfa is None and p.product.objective == "reach" and not p.horizon.infinite \
            and (p.controller, p.nature) == ("max", "min") and np.array_equal(
                p.product.fail, p.imdp.avoid & ~p.imdp.goal):
        bs = run_backend(p.imdp, p.horizon.lumped, backend, p.model, prism=prism,
                         javamaxmem=javamaxmem, progress=progress)
        bs, extra = with_policy(p.imdp, bs, progress)
        policy = sol.policy.copy()
        policy[:, 0, :] = bs.policy  # the running layer: the backend's (or checked) policy
        extra.update(_eps_note(p.imdp, backend, p.model, p.horizon.lumped))
        return dataclasses.replace(sol, lower=bs.lower, upper=bs.upper, value=bs.lower,
                                   policy=policy, backend=backend,
                                   policy_source=bs.policy_source,
                                   timings={**sol.timings, **bs.timings}), extra
    from .spec.export import check_backend

    check = check_backend(p.imdp, sol, backend, prism=prism)
    values = np.asarray(check.pop("values"))
    if p.horizon.infinite:  # the backend's optimum is no bound for the engine's policy
        source = (f"{sol.policy_source}; {backend}'s optimum lies within "
                  f"{check['max_abs_diff']:.3g} of its bracket")
        return dataclasses.replace(sol, backend=backend, policy_source=source), \
            {f"{backend}_check": check}
    lower = sol.lower.copy()
    lower[:len(values)] = values
    source = (f"bundled engine (optimal for its values); {backend}'s values differ from them "
              f"by at most {check['max_abs_diff']:.3g}")
    return dataclasses.replace(sol, lower=lower, value=lower, backend=backend,
                               upper=np.maximum(sol.upper, lower), policy_source=source), \
        {f"{backend}_check": check}


def task_fields(sol: SpecSolution) -> dict:
    """What solution.json says of the task beyond a finite-horizon reach-avoid (which writes
    nothing more, as every version did)."""
    spec = sol.spec
    if spec is None or (spec.type == "reach_avoid" and not sol.stationary):
        return {}
    return {"task": spec.type, "task_description": spec.describe(),
            **({"interval_iteration": sol.info} if sol.info else {})}


def solve_run(folder: Path, *, backend: str = "bundled", horizon: int | None = None,
              model: str | None = None, prism: str | None = None,
              javamaxmem: str | None = None, progress: bool = False,
              budget: Budget | None = None) -> dict:
    """Solve a run folder's task; writes ``solution.json``, ``policy.npy`` and
    ``controller.json`` into it, all at once. Returns the summary.

    ``horizon``: steps of the abstraction (lumped steps when ``system.lump > 1``) instead of
    the build's.
    """
    t0 = time.perf_counter()
    run = load_run(folder)
    problem = run_problem(run, horizon, model)
    H = problem.horizon
    temporal = problem.product.dfa is not None
    rows, S = 1 if H.infinite else H.lumped, run.imdp.n_states
    written = problem.product.n_layers * S if temporal else S  # per step: policy.npy, controller
    check_solve(run.imdp, rows, budget or Budget.default(), f"{folder}: ", backend,
                problem.model, layers=problem.product.n_layers, written=written)
    check_disk(folder, rows * written * (8 + CONTROLLER_BYTES_PER_ENTRY) + 64 * S,
               f"policy.npy and controller.json: {rows} x {written} policy entries")
    sol, extra = solve_problem_with(problem, backend, prism=prism, javamaxmem=javamaxmem,
                                    progress=progress)
    cells = int(run.build.get("sink_state", run.imdp.n_states - 1))
    result = {**summary(sol, cells), **task_fields(sol), **extra, "sink_state": cells}
    for key in ("name", "method", "alpha_union", "alpha_paper", "suggested_beta", "guarantee",
                "paper"):
        if key in run.build:
            result[key] = run.build[key]
    result.update(H.fields())
    stamp = solve_stamp(run, result, sol)
    with atomic_files(folder) as tmp:
        # temporal tasks: (K, Q, S), one column block per automaton state; else (K, S)
        np.save(tmp / POLICY_FILE, (sol.policy if temporal else sol.state_policy()
                                    ).astype(np.int64))
        build_controller(run, sol, stamp).save(tmp / CONTROLLER_FILE)
        result["files"] = [SOLUTION_FILE, POLICY_FILE, CONTROLLER_FILE]
        result["timings"] = {**sol.timings, "total": time.perf_counter() - t0}
        layers = {"automaton": sol.product.dfa.to_dict(), "layer_lower": sol.layer_lower,
                  "layer_upper": sol.layer_upper} if temporal else {}
        write_json(tmp / SOLUTION_FILE, {**result, "lower": sol.lower, "upper": sol.upper,
                                         **layers, STAMP: stamp})
    return result


#: The key of solution.json and controller.json that ties the files of one solve together.
STAMP = "solve_stamp"
#: Bytes of controller.json per policy entry, at most (an id of up to 6 digits and a comma).
CONTROLLER_BYTES_PER_ENTRY = 7


def solve_stamp(run: Run, result: dict, sol: SpecSolution) -> str:
    """The stamp of a solve (16 hex digits): a hash of the build's model, the task, the horizon
    and the values. The same solve gives the same stamp (equal files stay equal); the
    controller.json and solution.json of one solve carry it, and :func:`load_controller`
    refuses a folder where they differ (a solve interrupted between its renames)."""
    import hashlib
    import json

    head = {k: result.get(k) for k in ("backend", "model", "horizon", "task", "sink_state")}
    h = hashlib.sha256(json.dumps([run.build.get("model_checksum"), head], sort_keys=True,
                                  default=str).encode())
    for values in (sol.lower, sol.upper):
        h.update(np.ascontiguousarray(values, np.float64).tobytes())
    return h.hexdigest()[:16]


def check_disk(folder: Path, nbytes: float, what: str) -> None:
    """Refuse, before the work, files that would not fit the free space of ``folder``'s disk."""
    from .budget import human
    from .build_run import free_space
    from .output import OutputError, short_path

    free = free_space(Path(folder))
    if nbytes > free:
        raise OutputError(short_path(folder), f"needs about {human(nbytes)} of disk ({what}), "
                          f"{human(free)} free: free some space or solve a shorter horizon")


def load_controller(folder: Path) -> Controller:
    """DIR/controller.json, with errors that name the folder or file, checked against the
    folder's other files: the target sets of ``build.json`` (its members, as the build numbered
    them) and the ``solution.json`` and ``policy.npy`` of the same solve (its stamp, the
    policy's shape)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "no such run folder")
    ctl = Controller.load(folder / CONTROLLER_FILE)
    check_controller(folder, ctl)
    return ctl


def check_controller(folder: Path, ctl: Controller) -> None:
    """Refuse a controller.json that another build or another solve wrote (see
    :func:`load_controller`); files the folder lacks are not checked."""
    from .output import read_json
    from .runs import BUILD_FILE
    from .target_sets import TargetSets

    path = folder / CONTROLLER_FILE
    sol_file = folder / SOLUTION_FILE
    if sol_file.is_file():
        stamp = read_json(sol_file)
        stamp = stamp.get(STAMP) if isinstance(stamp, dict) else None
        if stamp != ctl.solve_stamp:
            raise InputError(path, f"is not from the solve that wrote {SOLUTION_FILE} (stamps "
                             f"{ctl.solve_stamp} and {stamp}: a solve was interrupted?): run "
                             "`mtimdp solve DIR` again")
    policy_file = folder / POLICY_FILE
    if policy_file.is_file() and ctl.solve_stamp is not None:
        try:
            with open(policy_file, "rb") as fh:
                version = np.lib.format.read_magic(fh)
                shape = (np.lib.format.read_array_header_1_0 if version == (1, 0) else
                         np.lib.format.read_array_header_2_0)(fh)[0]
        except (OSError, ValueError) as exc:
            raise InputError(policy_file, f"not a policy file ({exc})") from None
        rows = 1 if ctl.stationary else ctl.horizon
        want = (rows, ctl.n_layers, ctl.n_cells + 1) if ctl.automaton is not None else \
            (rows, ctl.n_cells + 1)
        if tuple(shape) != want:
            raise InputError(policy_file, f"has shape {list(shape)}, the controller's policy "
                             f"{list(want)} (not from the same solve: run `mtimdp solve DIR` "
                             "again)")
    build = folder / BUILD_FILE
    if build.is_file() and len(ctl.target_ids):
        b = read_json(build)
        try:
            lattice = b.get("target_lattice")
            targets = TargetSets(grid=ctl.grid, shapes=tuple(tuple(s) for s in
                                                             b["target_shapes"]),
                                 lattice=tuple(lattice) if lattice and max(lattice) > 1
                                 else None)
            ok = int(ctl.target_ids.max()) < targets.count
        except (AttributeError, KeyError, TypeError, ValueError):
            raise InputError(build, "field 'target_shapes': expected the block shapes of the "
                             "build") from None
        members = targets.members(ctl.target_ids) if ok else None
        if members is None or members.shape != ctl.target_members.shape or \
                not np.array_equal(members, ctl.target_members):
            raise InputError(path, "field 'target_members': expected the member cells of "
                             f"each target set as {BUILD_FILE} numbers them")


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
    if tuple(config.cells) != tuple(controller.cells) or config.lump != controller.lump:
        raise InputError(path, f"config has cells {list(config.cells)} and lump {config.lump}, "
                         f"the controller {list(controller.cells)} and {controller.lump} (not "
                         "the config of this run)")
    return config


def simulate_run(folder: Path, starts: np.ndarray | None = None, *, all_cells: bool = False,
                 runs: int | None = None, seed: int | None = None, noise: str | None = None,
                 delta: float | None = None, progress: bool = False,
                 sample: int | str | None = None,
                 model: str | None = None) -> tuple[dict, list[str]]:
    """Closed-loop Monte Carlo check of a solved run folder; writes ``simulation.json``.

    ``sample``: ``"centres"`` or a number of starts, instead of the config's
    ``simulate.starts``. ``model``: the true system (``nominal``, ``vertex:I``, ``random``;
    default the config's ``simulate.model``).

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
    model = model or cfg.simulate.get("model", "nominal")
    check_true_model(cfg, model)
    res = simulate(ctl, source, starts, runs, seed, delta, progress=progress,
                   steps=cfg.spec.steps, system=true_system(cfg, model, seed),
                   every_step=cfg.spec.every_step)
    data = {"folder": str(folder), **res.to_dict(), "noise": source.description,
            "model": model,
            "alpha_union": ctl.alpha_union, "guarantee": ctl.guarantee,
            "status": "violations" if res.n_violations else "ok"}
    limit = cfg.expect.get("max_violations")
    if limit is not None:
        data["expect_max_violations"] = limit
    with atomic_files(folder) as tmp:
        write_json(tmp / SIMULATION_FILE, data)
    return data, warnings


def check_true_model(cfg: Config, model: str) -> None:
    """Refuse a ``simulate --model`` the run's config cannot give."""
    from .uncertainty import true_model_allowed

    allowed = true_model_allowed(model, 0 if cfg.models is None else cfg.models.n_vertices)
    if allowed:
        raise ConfigError("simulate.model", allowed, model, source=cfg.source)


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
    result["expect"] = check_expectations(cfg, out, solved, result.get("simulation"),
                                          simulated=simulate_starts)
    result["ok"] = all(e["ok"] is not False for e in result["expect"])  # skipped: not failed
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


#: Why a check that needs a simulation was not made (``expect`` entries' ``skipped``).
NOT_SIMULATED = "not simulated (simulation off)"


def check_expectations(cfg: Config, folder: Path, solved: dict,
                       simulation: dict | None, simulated: bool = True) -> list[dict]:
    """Evaluate the config's ``expect`` block against a solved (and simulated) run.

    Keys: ``min_reach_fraction``; ``min_lower_bound`` at state ``at`` (the certified bound of
    the cell containing it, at time 0); ``max_violations`` of the simulation.

    Each check has ``ok`` True or False; with ``simulated=False`` (simulation switched off)
    the checks that need a simulation (``max_violations``) are skipped instead: ``ok`` None
    and ``skipped`` says why. A run meant to be simulated that could not be (no noise to
    simulate with) still fails ``max_violations``.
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
    if "max_violations" in ex and not simulated and simulation is None:
        out.append({"check": "max_violations", "want": ex["max_violations"], "got": None,
                    "ok": None, "skipped": NOT_SIMULATED})
    elif "max_violations" in ex:
        got = None if simulation is None else simulation["violations"]
        out.append({"check": "max_violations", "want": ex["max_violations"], "got": got,
                    "ok": got is not None and got <= ex["max_violations"]})
    return out
