"""Tasks on a lumped system: DynAbs's robot (double integrator, one input, ``lump: 2``) with a
temporal task (configs/dynabs/robot_sequence.yaml) and a safety task
(configs/dynabs/robot_safety.yaml).

Checked against things the lumped pipeline does not compute itself: the equivalent fully
actuated config written by hand (A^2, [A B, B], U x U, the lumped noise as a samples file made
here from the same per-step draws), a closed loop run here on the true per-step system, and the
horizon-inf values against every finite one.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import parse_config, read_config_file
from mtimdp_cli.controller import Controller, Status
from mtimdp_cli.horizon import Horizon
from mtimdp_cli.noise import step_samples
from mtimdp_cli.pipeline import run_config, simulate_run
from mtimdp_cli.spec.solve import config_problem, solve

from .conftest import CONFIGS

SEQ = CONFIGS / "dynabs" / "robot_sequence.yaml"
SAF = CONFIGS / "dynabs" / "robot_safety.yaml"
NAMES = {"sequence": SEQ, "safety": SAF}
T = 2  # the robot's lump
K_LUMPED = 12  # horizon: 24 time steps
A = np.array([[1.0, 1.0], [0.0, 1.0]])  # DynAbs's robot, tau = 1
B = np.array([[0.5], [1.0]])
U = 5.0  # |u| <= 5


def load(path, **changes):
    raw = read_config_file(path)
    raw.update(changes)
    return parse_config(raw, source=str(path), base_dir=path.parent)


def model_of(imdp) -> str:
    return "rmdp" if imdp.has_subregions else "imdp"


def solve_task(ab, spec, horizon: Horizon):
    return solve(config_problem(ab.imdp, ab.grid, spec, horizon, model=model_of(ab.imdp)))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Both shipped configs through build + solve + simulate, once."""
    out = {}
    for name, path in NAMES.items():
        folder = tmp_path_factory.mktemp(name) / "run"
        out[name] = (load(path), folder, run_config(path, folder))
    return out


@pytest.fixture(scope="module")
def seq_build():
    cfg = load(SEQ)
    return cfg, build_abstraction(cfg)


# -- the shipped configs ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(NAMES))
def test_shipped_lumped_task_configs_meet_their_expect_blocks(runs, name):
    cfg, folder, res = runs[name]
    assert cfg.lump == T and cfg.horizon == 2 * K_LUMPED and cfg.spec.type == \
        {"sequence": "temporal", "safety": "safety"}[name]
    assert res["ok"], res["expect"]
    assert [e["check"] for e in res["expect"]] == ["min_reach_fraction", "min_lower_bound",
                                                   "max_violations"]
    assert all(e["ok"] for e in res["expect"])
    b, s, sim = res["build"], res["solve"], res["simulation"]
    assert (b["lump"], b["horizon_steps"], b["horizon_lumped"]) == (T, 24, K_LUMPED)
    assert (b["samples_per_step"], b["samples_lumped"], b["samples"]) == (40000, 20000, 20000)
    assert b["input_matrix"] == "square" and b["guarantee"] == "covered"
    assert (s["lump"], s["horizon_steps"], s["horizon_lumped"], s["task"]) == \
        (T, 24, K_LUMPED, cfg.spec.type)
    assert sim["violations"] == 0 and sim["starts"] == 40 and sim["runs"] == 400
    assert sim["lump"] == T and sim["horizon_steps"] == 24
    assert sim["every_step_mean_rate"] <= sim["certified_mean_rate"]
    per = json.loads((folder / "simulation.json").read_text())["per_start"]
    assert all(p["every_step_successes"] <= p["successes"] and not p["violation"] for p in per)
    # the measured figures the expect blocks were set from (margin 0.005)
    want = {"sequence": (0.5057, 0.4554), "safety": (0.4875, 0.4279)}[name]
    assert s["reach_fraction"] == pytest.approx(want[0], abs=1e-4)
    assert s["mean_lower"] == pytest.approx(want[1], abs=1e-4)
    assert res["seconds"] < 30
    sol = json.loads((folder / "solution.json").read_text())
    assert sol["lump"] == T and sol["horizon"] == K_LUMPED
    if name == "sequence":
        assert len(sol["automaton"]["accepting"]) == 4
        assert np.shape(sol["layer_lower"]) == (4, 442)


# -- the lumped product equals the product of the fully actuated T-step config, by hand ------------
def test_lumped_task_equals_the_hand_built_fully_actuated_config(seq_build, tmp_path):
    cfg, lumped = seq_build
    # the per-step draws of the build: count * T from default_rng(noise.seed), in order
    mean, cov = cfg.noise.params["mean"], cfg.noise.params["cov"]
    w = np.random.default_rng(cfg.noise.seed).multivariate_normal(
        mean, cov, size=cfg.noise.count * T, method="cholesky")
    assert np.array_equal(w, step_samples(cfg.noise, 2, T))
    # disjoint consecutive pairs: w_T = A w_{2g} + w_{2g+1}
    w_T = w[0::2] @ A.T + w[1::2]
    assert w_T.shape == (20000, 2)
    np.save(tmp_path / "w_T.npy", w_T)

    raw = read_config_file(SEQ)
    A2 = A @ A  # [[1, 2], [0, 1]]
    B2 = np.hstack([A @ B, B])  # [[1.5, 0.5], [1, 1]]
    assert A2.tolist() == [[1, 2], [0, 1]] and B2.tolist() == [[1.5, 0.5], [1, 1]]
    raw["system"] = {"A": A2.tolist(), "B": B2.tolist(), "q": [0.0, 0.0]}  # q_2 = A q + q = 0
    raw["inputs"] = {"lower": [-U, -U], "upper": [U, U]}
    raw["horizon"] = K_LUMPED
    raw["noise"] = {"samples_file": str(tmp_path / "w_T.npy")}
    direct_cfg = parse_config(raw, source=str(tmp_path / "direct.yaml"), base_dir=tmp_path)
    assert direct_cfg.lump == 1 and direct_cfg.task_horizon == Horizon(K_LUMPED, 1)
    assert cfg.task_horizon == Horizon(K_LUMPED, T)
    direct = build_abstraction(direct_cfg)
    assert direct.summary()["samples"] == lumped.summary()["samples"] == 20000

    a, b = lumped.imdp, direct.imdp
    assert a.n_states == b.n_states == 442 and a.has_subregions and b.has_subregions
    assert len(a.choice_row) > 8000
    for f in ("state_ptr", "choice_action", "choice_row", "row_ptr", "cols", "lo", "hi", "goal",
              "avoid", "sub_ptr", "sub_rows"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f

    raw["horizon"] = "inf"
    direct_inf = parse_config(raw, source=str(tmp_path / "direct.yaml"), base_dir=tmp_path)
    for (spec_l, H_l), (spec_d, H_d) in (
            ((cfg.spec, cfg.task_horizon), (direct_cfg.spec, direct_cfg.task_horizon)),
            ((load(SEQ, horizon="inf").spec, Horizon(None, T)),
             (direct_inf.spec, direct_inf.task_horizon))):
        x = solve_task(lumped, spec_l, H_l)
        y = solve_task(direct, spec_d, H_d)
        assert x.horizon.lumped == y.horizon.lumped
        for f in ("lower", "upper", "value", "layer_lower", "layer_upper"):
            assert np.allclose(getattr(x, f), getattr(y, f), rtol=0, atol=1e-12), f
        assert np.array_equal(x.policy, y.policy)
    assert x.lower[:441].max() > 0.99  # not a vacuous comparison


def test_temporal_values_grow_with_the_horizon_up_to_the_infinite_one(seq_build, runs):
    cfg, ab = seq_build
    inf_spec = load(SEQ, horizon="inf").spec
    assert inf_spec.infinite and not cfg.spec.infinite
    inf = solve_task(ab, inf_spec, Horizon(None, T))
    assert inf.info["converged"] and inf.info["policy_converged"]
    tol = inf_spec.tolerance
    prev = None
    for K in range(K_LUMPED + 1):
        fin = solve_task(ab, cfg.spec, Horizon(K, T))
        assert np.all(inf.lower >= fin.lower - tol), K  # infinite >= every finite (reach-type)
        assert np.all(inf.upper >= fin.lower - 1e-12), K
        if prev is not None:
            assert np.all(fin.lower >= prev.lower - 1e-12), K  # and finite ones grow with K
        prev = fin
    # 12 lumped steps are nearly the whole story on this robot
    assert np.max(inf.lower - prev.lower) < 0.01
    assert float(np.mean(prev.lower[:441])) == pytest.approx(0.4554, abs=1e-4)
    # the run folder's solution is the one computed here
    sol = json.loads((runs["sequence"][1] / "solution.json").read_text())
    assert np.allclose(sol["lower"], prev.lower, rtol=0, atol=1e-12)
    assert np.allclose(sol["layer_lower"], prev.layer_lower, rtol=0, atol=1e-12)


# -- the closed loop -------------------------------------------------------------------------------
def test_lumped_temporal_closed_loop_holds_its_bounds(runs):
    _, folder, _ = runs["sequence"]
    data, warnings = simulate_run(folder, runs=300, noise="config", sample="centres")
    assert warnings == []
    assert data["violations"] == 0 and data["status"] == "ok"
    per = data["per_start"]
    assert len(per) == data["starts"] > 250  # every cell with an action
    for p in per:
        assert p["every_step_successes"] <= p["successes"]
        assert p["every_step_rate"] <= p["rate"]
        assert p["ci"][1] >= p["bound"]
    bounds = np.array([p["bound"] for p in per])
    rates = np.array([p["rate"] for p in per])
    assert bounds.max() > 0.99 and np.mean(rates) >= np.mean(bounds)
    assert data["every_step_mean_rate"] <= data["certified_mean_rate"]


def own_rollout(ctl: Controller, x0: np.ndarray, runs: int, rng: np.random.Generator
                ) -> tuple[int, int]:
    """The certified event of a lumped temporal task, simulated here on the per-step robot:
    success iff the automaton, advanced on the state at times 0, 2, 4, ..., accepts within K
    lumped steps while the state at those times is inside the domain and has an action.
    Returns (successes, successes that were in region c at an odd time step)."""
    aut = ctl.automaton
    acc = np.asarray(aut["accepting"], bool)
    c_boxes = [np.asarray(b, float) for b in aut["regions"]["c"]]
    x = np.repeat(x0[None], runs, axis=0)
    q = ctl.initial_state(x)
    alive = np.ones(runs, bool)
    success = np.zeros(runs, bool)
    c_odd = np.zeros(runs, bool)
    cov = np.array([[0.15, 0.0], [0.0, 0.15]])

    def inside(p):
        return np.all((p >= -21) & (p <= 21), axis=1)

    for k in range(ctl.horizon + 1):
        done = alive & acc[q]
        success |= done
        alive &= ~done & inside(x)
        if k == ctl.horizon or not alive.any():
            break
        idx = np.flatnonzero(alive)
        res = ctl.input(x[idx], k, q=q[idx])
        ok = res.status == Status.OK
        alive[idx[~ok]] = False
        idx = idx[ok]
        u = res.inputs(T)[ok]
        xi = x[idx]
        for i in range(T):
            xi = xi @ A.T + u[:, i] @ B.T + rng.multivariate_normal([0, 0], cov, len(idx))
            if i < T - 1:
                for lo, hi in c_boxes:
                    c_odd[idx[np.all((xi >= lo) & (xi <= hi), axis=1)]] = True
        x[idx] = xi
        q[idx] = ctl.advance(q[idx], xi)
    return int(success.sum()), int((success & c_odd).sum())


def test_own_per_step_rollout_meets_the_certified_bound(runs):
    _, folder, _ = runs["sequence"]
    ctl = Controller.load(folder / "controller.json")
    rng = np.random.default_rng(20240611)
    n_runs, delta = 2000, 1e-6
    starts = np.array([[-16.0, 0.0], [-10.0, 0.0], [0.0, 0.0], [16.0, 0.0], [-4.0, -4.0]])
    cells = ctl.grid.locate(starts)
    bound = ctl.lower_bound[cells]
    assert np.all(bound > 0.98)
    in_c = 0
    for x0, b in zip(starts, bound):
        s, c = own_rollout(ctl, x0, n_runs, rng)
        upper = 1.0 if s == n_runs else stats.beta.ppf(1 - delta / 2, s + 1, n_runs - s)
        assert upper >= b, (x0.tolist(), s, b)
        assert s / n_runs >= b - 0.02, (x0.tolist(), s, b)
        in_c += c
    # What the certificate does not speak of: c is read at the lumped times only, and the
    # controller crosses the walls between them (measured: 5964 of 10000 successes were in c at
    # an odd time step); simulate's every-step event checks unsafe/outside only, not regions.
    assert in_c > 0


# -- the controller: T inputs per automaton state --------------------------------------------------
def test_lumped_temporal_controller_returns_T_inputs_that_land_on_the_reference(runs):
    _, folder, _ = runs["sequence"]
    ctl = Controller.load(folder / "controller.json")
    assert ctl.lump == T and ctl.horizon == K_LUMPED and ctl.n_layers == 4
    acc = np.asarray(ctl.automaton["accepting"], bool)
    rng = np.random.default_rng(5)
    with_action = 0
    for q in range(ctl.n_layers):
        for k in (0, 5, K_LUMPED - 1):
            cells = ctl.enabled_cells(k, q=q)
            if acc[q]:
                assert len(cells) == 0 or np.all(
                    ctl.input(ctl.grid.centres(cells), k, q=q).status == Status.GOAL)
                continue
            if len(cells) == 0:
                continue
            with_action += 1
            pick = rng.choice(cells, size=min(6, len(cells)), replace=False)
            pts = ctl.grid.centres(pick) + rng.uniform(-0.99, 0.99, (len(pick), 2))
            batch = ctl.input(pts, k, q=q)
            for j, x in enumerate(pts):
                res = ctl.input(x, k, q=q)
                assert res.statuses == Status.OK
                assert res.u.shape == (T * 1,) and res.inputs(T).shape == (T, 1)
                assert np.all(np.abs(res.u) <= U + 1e-12)
                assert np.array_equal(res.u, batch.u[j])
                u0, u1 = res.inputs(T)
                x1 = A @ x + B @ u0  # the per-step robot, no noise
                x2 = A @ x1 + B @ u1
                assert np.allclose(x2, res.reference, rtol=0, atol=1e-9)
                assert np.allclose(ctl.system.step(ctl.system.step(x[None], u0[None]),
                                                   u1[None])[0], x2, atol=1e-12)
                assert ctl.grid.locate(res.reference[None])[0] == res.target_cell
        assert ctl.input(ctl.grid.centres(np.arange(3)), K_LUMPED, q=q).status.tolist() in (
            [Status.DONE] * 3, [Status.GOAL] * 3)
    assert with_action >= 6  # at least two automaton states with actions at each k


# -- safety with horizon inf -----------------------------------------------------------------------
@pytest.mark.slow
def test_lumped_safety_with_horizon_inf_is_below_every_finite_value(runs, tmp_path):
    cfg_fin, folder_fin, _ = runs["safety"]
    raw = read_config_file(SAF)
    raw["horizon"] = "inf"
    raw["spec"] = {"type": "safety", "steps": 24}
    raw["simulate"] = {"starts": 10, "runs": 100, "delta": 1e-6}
    raw.pop("expect")
    cfg = parse_config(raw, source=str(SAF), base_dir=SAF.parent)
    assert cfg.horizon is None and cfg.spec.infinite and cfg.task_horizon == Horizon(None, T)
    res = run_config(cfg, tmp_path / "inf")
    sol = json.loads((tmp_path / "inf" / "solution.json").read_text())
    assert (sol["horizon"], sol["lump"], sol["horizon_lumped"], sol["horizon_steps"]) == \
        ("inf", T, "inf", "inf")
    it = sol["interval_iteration"]
    assert it["converged"] and it["policy_converged"]
    fin = json.loads((folder_fin / "solution.json").read_text())
    lo_inf, lo_fin = np.array(sol["lower"]), np.array(fin["lower"])
    assert lo_inf.shape == lo_fin.shape == (442,)
    assert np.all(lo_inf <= lo_fin + 1e-12)
    # Gaussian noise leaves the bounded safe set with positive probability at every step, so
    # no policy stays safe forever: a sound certificate is 0 up to the tolerance.
    assert lo_inf.max() <= cfg.spec.tolerance
    assert lo_fin.max() > 0.98
    assert res["simulation"]["violations"] == 0
    # every finite horizon: safety values shrink with K and stay above the infinite one
    ab = build_abstraction(cfg_fin)
    prev = None
    for K in (0, 1, 2, 6, K_LUMPED):
        v = solve_task(ab, cfg_fin.spec, Horizon(K, T)).lower
        assert np.all(v >= lo_inf - 1e-12)
        if prev is not None:
            assert np.all(v <= prev + 1e-12)
        prev = v
    assert np.allclose(prev, lo_fin, rtol=0, atol=1e-12)
    assert math.isclose(float(np.mean(prev[:441])), 0.4279, abs_tol=1e-4)
