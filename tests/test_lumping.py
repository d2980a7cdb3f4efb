"""T-step lumping: the lumped model, its noise, its config, enabled actions of lumped
systems (square and wide B_T), the controller's T per-step inputs and the closed loop."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

import mtimdp_cli.cli.commands  # noqa: F401  (registers the commands)
from mtimdp_cli.abstraction import build_abstraction, grid_of, system_of
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config, parse_config
from mtimdp_cli.enabled_actions import enabled_actions
from mtimdp_cli.errors import ConfigError, InputError
from mtimdp_cli.geometry_check import verify_actions
from mtimdp_cli.lumping import auto_lump, lumped_matrices, lumped_samples, lumped_system
from mtimdp_cli.noise import step_samples
from mtimdp_cli.partition import Grid
from mtimdp_cli.system import LinearSystem
from mtimdp_cli.target_sets import TargetSets

from .conftest import CONFIGS
from .vertex_check import check_and_drop_uncovered

DI1 = CONFIGS / "double_integrator_1input.yaml"
A_DI = np.array([[1.0, 1.0], [0.0, 1.0]])
B_DI = np.array([[0.5], [1.0]])


def raw_di1() -> dict:
    return yaml.safe_load(DI1.read_text())


# -- the lumped model, by hand --------------------------------------------------------------------
def test_hand_worked_two_step_model():
    """A = [[1,1],[0,1]], B = [0.5; 1], q = (0.1, 0.2), U = [-1, 1], T = 2, worked by hand:
    A^2 = [[1,2],[0,1]], B_2 = [A B, B] = [[1.5, 0.5], [1, 1]] (det 1),
    q_2 = (I + A) q = (0.4, 0.4), B_2^-1 = [[1, -0.5], [-1, 1.5]],
    B_2^-1 A^2 = [[1, 1.5], [-1, -0.5]], so the inputs steering x to c = 0 are
    v(x) = B_2^-1 (c - q_2 - A^2 x) = (-0.2, -0.2) - [[1, 1.5], [-1, -0.5]] x and
    Pre(0) = {x : |-0.2 - x1 - 1.5 x2| <= 1, |-0.2 + x1 + 0.5 x2| <= 1}."""
    q = np.array([0.1, 0.2])
    A2, B2, q2 = lumped_matrices(A_DI, B_DI, q, 2)
    assert np.array_equal(A2, [[1, 2], [0, 1]])
    assert np.array_equal(B2, [[1.5, 0.5], [1, 1]])
    assert np.allclose(q2, [0.4, 0.4])
    sys2 = lumped_system(A_DI, B_DI, q, np.array([-1.0]), np.array([1.0]), 2)
    assert sys2.square and np.allclose(sys2.G, [[1, 1.5], [-1, -0.5]])
    # Pre(0) in z = G x coordinates: the box [h(0) - 1, h(0) + 1] with h(0) = (-0.2, -0.2).
    zlo, zhi = sys2.pre_box(np.zeros(2))
    assert np.allclose(zlo, [-1.2, -1.2]) and np.allclose(zhi, [0.8, 0.8])
    x = np.array([[0.0, 0.0], [0.5, 0.5], [0.2, -0.2]])
    v = sys2.input_to(x, np.zeros((3, 2)))
    assert np.allclose(v, [[-0.2, -0.2], [-1.45, 0.55], [-0.1, -0.1]])
    # Two true steps with u_0 = v_1, u_1 = v_2 land exactly on c = 0.
    step = LinearSystem(A_DI, B_DI, q, np.array([-1.0]), np.array([1.0]))
    x1 = step.step(x, v[:, :1])
    assert np.allclose(step.step(x1, v[:, 1:]), 0.0)
    # Cells of width 0.4 on [-0.6, 0.6]^2: the centre cell [-0.2, 0.2]^2 lies in Pre(0)
    # (|v1 + 0.2| <= 0.2 (1 + 1.5) = 0.5, |v2 + 0.2| <= 0.2 (1 + 0.5) = 0.3); the corner cell
    # [0.2, 0.6]^2 does not (v1 <= -0.2 - (0.2 + 0.3) = -0.7 ... -1.7 leaves U at x = (0.6, 0.6)).
    grid = Grid(np.full(2, -0.6), np.full(2, 0.6), (3, 3))
    act = enabled_actions(grid, sys2, TargetSets(grid, ((1, 1),)), np.ones(9, bool))
    pairs = set(zip(act.choice_state.tolist(), act.choice_action.tolist()))
    assert (4, 4) in pairs and (8, 4) not in pairs
    # every pair against the explicit v(x) on a dense sample of each cell (vertices included)
    for cell in range(9):
        centre = grid.centres(np.array([cell]))[0]
        g = np.linspace(-0.2, 0.2, 9)
        pts = centre + np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
        for target in range(9):
            c = grid.centres(np.array([target]))[0]
            vv = (np.linalg.solve(B2, (c - q2 - pts @ A2.T).T)).T
            inside = bool(np.all(np.abs(vv) <= 1 + 1e-9))
            assert ((cell, target) in pairs) == inside, (cell, target)


def test_auto_lump_and_rank():
    assert auto_lump(A_DI, B_DI) == 2
    assert auto_lump(A_DI, np.eye(2)) == 1
    assert auto_lump(np.eye(2), np.array([[1.0], [0.0]])) is None  # not controllable
    triple = np.array([[1.0, 1, 0.5], [0, 1, 1], [0, 0, 1]])
    assert auto_lump(triple, np.array([[1 / 6], [0.5], [1.0]])) == 3


# -- noise
@pytest.mark.parametrize("T", [1, 2, 3])
def test_lumped_noise_groups_disjoint_consecutive_samples(T):
    rng = np.random.default_rng(3)
    A = np.array([[1.0, 0.3], [-0.2, 0.9]])
    w = rng.normal(size=(3 * T + T - 1, 2))  # a remainder of T - 1 samples is not used
    got = lumped_samples(w, A, T)
    want = []
    for g in range(3):  # the direct computation: w_T = sum_i A^(T-1-i) w_{gT+i}
        acc = np.zeros(2)
        for i in range(T):
            acc = acc + np.linalg.matrix_power(A, T - 1 - i) @ w[g * T + i]
        want.append(acc)
    assert got.shape == (3, 2) and np.allclose(got, want, atol=1e-14)


def test_generator_draws_T_per_step_samples_per_lumped_sample():
    cfg = load_config(DI1)
    per_step = step_samples(cfg.noise, 2, cfg.lump)
    assert per_step.shape == (2 * cfg.noise.count, 2)
    assert np.array_equal(per_step, step_samples(cfg.noise, 2, cfg.lump))  # by seed
    # the lumped law: Cov(A w0 + w1) = A S A^T + S
    lumped = lumped_samples(per_step, cfg.A, 2)
    S = cfg.noise.params["cov"]
    assert np.allclose(np.cov(lumped.T), cfg.A @ S @ cfg.A.T + S, atol=0.01)


def test_build_records_counts_and_horizons(tmp_path):
    ab = build_abstraction(load_config(DI1), "stp")
    s = ab.summary()
    assert (s["lump"], s["horizon"], s["horizon_steps"], s["horizon_lumped"]) == (2, 8, 16, 8)
    assert s["samples_per_step"] == 40000 and s["samples_lumped"] == 20000
    assert s["samples"] == 20000 - 1000  # the PAC intervals count the lumped samples (- pilot)
    assert ab.counts.Z == s["samples"]
    # a samples file of Z per-step samples gives floor(Z / T) lumped ones
    w = np.random.default_rng(0).normal(0, 0.2, (4001, 2))
    np.save(tmp_path / "w.npy", w)
    raw = raw_di1()
    raw["noise"] = {"samples_file": str(tmp_path / "w.npy")}
    cfg = parse_config(raw, source="c.yaml")
    ab = build_abstraction(cfg, "stp")
    assert ab.summary()["samples_per_step"] == 4001
    assert ab.summary()["samples_lumped"] == 2000
    assert np.array_equal(lumped_samples(w, cfg.A, 2)[:5], lumped_samples(w[:10], cfg.A, 2))
    np.save(tmp_path / "few.npy", w[:2001])  # 1000 lumped samples = unseen.pilot
    raw["noise"] = {"samples_file": str(tmp_path / "few.npy")}
    with pytest.raises(InputError, match="2001 samples give 1000 .* not more than unseen.pilot"):
        build_abstraction(parse_config(raw, source="c.yaml"), "stp")


# -- square B_T: the lumped build equals the fully actuated build of (A^2, B_2, U^2) --------------
@pytest.mark.parametrize("method", ["stp", "mtp"])
def test_lumped_build_equals_the_equivalent_fully_actuated_build(method):
    cfg = load_config(DI1)
    A2, B2, q2 = lumped_matrices(cfg.A, cfg.B, cfg.q, 2)
    direct = cfg.replace(A=A2, B=B2, q=q2, u_lower=np.tile(cfg.u_lower, 2),
                         u_upper=np.tile(cfg.u_upper, 2), lump=1, horizon=8)
    per_step = step_samples(cfg.noise, 2, 2)
    lumped_ab = build_abstraction(cfg, method, samples=per_step)
    direct_ab = build_abstraction(direct, method, samples=lumped_samples(per_step, cfg.A, 2))
    a, b = lumped_ab.actions, direct_ab.actions
    assert a.n_choices > 100
    for f in ("choice_state", "choice_action", "sub_ptr", "sub_refs"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    for f in ("state_ptr", "choice_row", "row_ptr", "cols", "lo", "hi"):
        assert np.array_equal(getattr(lumped_ab.imdp, f), getattr(direct_ab.imdp, f)), f


# -- bad input: one line, exit 2, nothing written -------------------------------------------------
def _bad(mutate):
    raw = raw_di1()
    mutate(raw)
    return raw


BAD = [
    ("lump 0", lambda r: r["system"].update(lump=0),
     "system.lump: expected an integer >= 1, <= 1000 or auto, got 0"),
    ("lump too small", lambda r: r["system"].update(lump=1),
     "system.lump: expected B_T = [A^(T-1) B, ..., A B, B] of full row rank 2 (needs "
     "system.lump: 2 or auto, or system.target_size), got rank 1 with B 2 x 1 and lump 1"),
    ("no lump for a single input", lambda r: r["system"].pop("lump"),
     "system.B: expected B_T = [A^(T-1) B, ..., A B, B] of full row rank 2 (needs "
     "system.lump: 2 or auto, or system.target_size), got rank 1 with B 2 x 1 and lump 1"),
    ("B of the wrong shape", lambda r: r["system"].update(B=[[0.5], [1], [2]]),
     "system.B: expected a 2 x 1 matrix (list of rows), got [[0.5], [1], [2]]"),
    ("U of the wrong size", lambda r: r["inputs"].update(lower=[-2, -2], upper=[2, 2]),
     "inputs.lower: expected 1 numbers: the per-step input box U, one bound per column of "
     "system.B (lumping forms U^T itself), got [-2, -2]"),
    ("horizon not a multiple", lambda r: r.update(horizon=15),
     "horizon: expected a multiple of system.lump = 2 (the horizon counts time steps, 2 per "
     "step of the abstraction), got 15"),
    ("not controllable", lambda r: r["system"].update(A=[[1, 0], [0, 1]], B=[[1], [0]],
                                                      lump="auto"),
     "system.lump: expected a lump T <= n = 2 with B_T = [A^(T-1) B, ..., A B, B] of full row "
     "rank 2, got auto, but rank B_T = 1 at T = 2: (A, B) is not controllable"),
]


@pytest.mark.parametrize("what,mutate,message", BAD, ids=[b[0] for b in BAD])
def test_bad_lumped_configs_are_one_line_exit_2_nothing_written(tmp_path, what, mutate, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_bad(mutate)))
    out = tmp_path / "never"
    res = CliRunner().invoke(cli, ["build", str(path), "--out", str(out), "--prism-dir",
                                   str(tmp_path / "pm")])
    assert res.exit_code == 2, res.output
    assert res.output == f"Error: {path}: {message}\n"
    assert list(tmp_path.iterdir()) == [path]


def test_auto_resolves_and_the_run_config_records_it():
    raw = raw_di1()
    raw["system"]["lump"] = "auto"
    cfg = parse_config(raw, source="c.yaml")
    assert cfg.lump == 2
    assert parse_config(cfg.to_raw(), source="again").lump == 2
    with pytest.raises(ConfigError):
        parse_config(_bad(lambda r: r["system"].update(lump="twice")), source="c.yaml")


# -- closed loop
@pytest.fixture(scope="module")
def di1_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("di1") / "run"
    runner = CliRunner()
    for args in (["build", str(DI1), "--out", str(folder), "--no-prism", "-q"],
                 ["solve", str(folder), "-q"]):
        res = runner.invoke(cli, args, catch_exceptions=False)
        assert res.exit_code == 0, res.output
    return folder


def test_solution_and_controller_state_the_lumped_horizon(di1_run):
    sol = json.loads((di1_run / "solution.json").read_text())
    assert (sol["horizon"], sol["lump"], sol["horizon_steps"]) == (8, 2, 16)
    ctl = json.loads((di1_run / "controller.json").read_text())
    assert ctl["lump"] == 2 and ctl["horizon"] == 8 and np.shape(ctl["B"]) == (2, 1)


def test_controller_returns_T_inputs_that_reach_c_star(di1_run):
    from mtimdp_cli.controller import Controller, Status

    ctl = Controller.load(di1_run / "controller.json")
    cells = ctl.enabled_cells(0)
    rng = np.random.default_rng(0)
    x = ctl.grid.centres(rng.choice(cells, 500)) + rng.uniform(-0.49, 0.49, (500, 2))
    res = ctl.input(x, 0)
    assert np.all(res.status == Status.OK)
    u = res.inputs(2)
    assert u.shape == (500, 2, 1)
    assert np.all((u >= -2 - 1e-12) & (u <= 2 + 1e-12))
    x1 = ctl.system.step(x, u[:, 0])
    assert np.allclose(ctl.system.step(x1, u[:, 1]), res.reference, atol=1e-9)


def test_closed_loop_has_no_violated_bound(di1_run):
    res = CliRunner().invoke(cli, ["simulate", str(di1_run), "--runs", "300", "--json",
                                   "--starts", "centres"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["violations"] == 0 and data["lump"] == 2 and data["horizon_steps"] == 16
    sim = json.loads((di1_run / "simulation.json").read_text())
    per = sim["per_start"]
    assert len(per) > 100
    assert all(p["every_step_successes"] <= p["successes"] for p in per)
    assert any(p["bound"] > 0.9 for p in per)


def test_old_controller_files_without_lump_load_as_T_1(tmp_path):
    cfg = load_config(CONFIGS / "double_integrator.yaml")
    from mtimdp_cli.controller import Controller
    from mtimdp_cli.pipeline import run_problem
    from mtimdp_cli.refinement import build_controller
    from mtimdp_cli.runs import load_run, save_build
    from mtimdp_cli.spec.solve import solve

    folder = save_build(build_abstraction(cfg, "stp"), tmp_path / "run")
    run = load_run(folder)
    ctl = build_controller(run, solve(run_problem(run, 5, "imdp")))
    d = ctl.to_dict()
    d.pop("lump")
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = Controller.load(tmp_path / "old.json")
    assert old.lump == 1
    x = ctl.grid.centres(ctl.enabled_cells(0))
    assert len(x) > 50 and np.array_equal(old.input(x, 0).u, ctl.input(x, 0).u)


# -- wide B_T -------------------------------------------------------------------------------------
def _wide_cases():
    three = LinearSystem(A=np.array([[1.0, 0.2], [-0.1, 0.9]]),
                         B=np.array([[1.0, 0.0, 0.6], [0.0, 1.0, -0.5]]), q=np.array([0.1, 0]),
                         u_lower=np.array([-0.6, -0.4, -0.5]), u_upper=np.array([0.4, 0.5, 0.3]))
    lump3 = lumped_system(A_DI, B_DI, np.zeros(2), np.array([-0.5]), np.array([0.5]), 3)
    return {"2-D, 3 inputs": three, "integrator, lump 3": lump3}


@pytest.mark.parametrize("name", list(_wide_cases()))
def test_wide_b_agrees_with_the_vertex_reference_on_every_pair(name):
    system = _wide_cases()[name]
    assert not system.square
    grid = Grid(np.full(2, -1.5), np.full(2, 1.5), (6, 6))
    targets = TargetSets(grid, ((1, 1), (2, 1), (1, 2), (2, 2)))
    active = np.ones(grid.n_cells, bool)
    actions = enabled_actions(grid, system, targets, active)
    assert actions.n_choices > 50 and np.any(actions.L > 1)
    cells = np.repeat(np.arange(grid.n_cells), targets.count)
    tids = np.tile(np.arange(targets.count), grid.n_cells)
    # a cell vertex plainly outside every Pre set: not enabled (checked from the matrices);
    # the vertex reference re-decides every other pair
    cells, tids = check_and_drop_uncovered(grid, system, targets, actions, cells, tids)
    assert verify_actions(grid, system, targets, actions, cells, tids) == []


@pytest.mark.slow
def test_wide_lp_fallback_decides_the_same(monkeypatch):
    import mtimdp_cli.enabled_actions as ea

    system = _wide_cases()["2-D, 3 inputs"]
    grid = Grid(np.full(2, -1.5), np.full(2, 1.5), (6, 6))
    targets = TargetSets(grid, ((2, 1), (1, 2)))
    active = np.ones(grid.n_cells, bool)
    fast = enabled_actions(grid, system, targets, active)
    monkeypatch.setattr(ea, "MAX_ELEMENTARY", 1)
    slow = enabled_actions(grid, system, targets, active)
    assert fast.n_choices > 20
    for f in ("choice_state", "choice_action", "sub_ptr", "sub_refs"):
        assert np.array_equal(getattr(fast, f), getattr(slow, f)), f


def test_wide_input_rule_lies_in_U_and_steers_exactly():
    system = _wide_cases()["2-D, 3 inputs"]
    rng = np.random.default_rng(1)
    v = rng.uniform(system.u_lower, system.u_upper, (400, 3))
    x = rng.uniform(-1, 1, (400, 2))
    c = system.step(x, v)  # reachable targets: each has an input in U
    u = system.input_to(x, c)
    assert np.allclose(system.step(x, u), c, atol=1e-9)
    assert np.all((u >= system.u_lower - 1e-9) & (u <= system.u_upper + 1e-9))
    # the least-scaled-norm solution is used where it lies in U
    uc, hw = (system.u_lower + system.u_upper) / 2, (system.u_upper - system.u_lower) / 2
    ln = uc + (c - system.q - x @ system.A.T - system.B @ uc) @ np.linalg.pinv(system.B * hw).T * hw
    inside = np.all(np.abs(ln - uc) <= hw, axis=1)
    assert 0 < inside.sum() < len(x)
    assert np.allclose(u[inside], ln[inside])


def test_wide_lumped_config_runs_closed_loop_without_violation(tmp_path):
    raw = raw_di1()
    raw.update(horizon=12)
    raw["system"]["lump"] = 3
    raw["partition"]["cells"] = [11, 11]
    raw["noise"]["count"] = 4000
    raw["unseen"]["pilot"] = 400
    path = tmp_path / "wide.yaml"
    path.write_text(yaml.safe_dump(raw))
    cfg = load_config(path)
    assert not system_of(cfg).square and grid_of(cfg).n_cells == 121
    out = tmp_path / "run"
    runner = CliRunner()
    for args in (["build", str(path), "--out", str(out), "--no-prism", "-q",
                  "--verify-geometry", "40"],
                 ["solve", str(out), "-q"],
                 ["simulate", str(out), "--runs", "200", "-q"]):
        res = runner.invoke(cli, args, catch_exceptions=False)
        assert res.exit_code == 0, res.output
    sim = json.loads((out / "simulation.json").read_text())
    assert sim["violations"] == 0 and sim["lump"] == 3 and sim["starts"] > 10
    build = json.loads((out / "build.json").read_text())
    assert build["input_matrix"] == "wide" and build["horizon"] == 4


def test_run_config_copy_is_a_valid_config_again(di1_run):
    again = load_config(di1_run / "config.yaml")
    assert again.lump == 2 and again.B.shape == (2, 1)
    assert copy.deepcopy(again.to_raw())["system"]["lump"] == 2


@st.composite
def wide_systems2(draw):
    p = draw(st.integers(3, 4))
    A = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))).reshape(2, 2)
    A = A + 1.2 * np.eye(2)
    if abs(np.linalg.det(A)) < 0.2:
        A = A + np.eye(2)
    B = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=2 * p, max_size=2 * p)))
    B = B.reshape(2, p) + np.hstack([np.eye(2), np.zeros((2, p - 2))])
    ulo = np.array(draw(st.lists(st.floats(-0.6, 0.0), min_size=p, max_size=p)))
    span = np.array(draw(st.lists(st.floats(0.2, 0.8), min_size=p, max_size=p)))
    return LinearSystem(A=A, B=B, q=np.zeros(2), u_lower=ulo, u_upper=ulo + span)


@settings(max_examples=10, deadline=None)
@given(wide_systems2())
def test_random_wide_2d_systems_match_shapely_hulls(system):
    grid = Grid(np.full(2, -1.0), np.full(2, 1.0), (4, 4))
    targets = TargetSets(grid, ((1, 1), (2, 1), (1, 2), (2, 2)))
    actions = enabled_actions(grid, system, targets, np.ones(grid.n_cells, bool))
    cells = np.repeat(np.arange(grid.n_cells), targets.count)
    tids = np.tile(np.arange(targets.count), grid.n_cells)
    cells, tids = check_and_drop_uncovered(grid, system, targets, actions, cells, tids)
    assert verify_actions(grid, system, targets, actions, cells, tids) == []


@pytest.mark.slow
def test_wide_3d_system_matches_the_qhull_reference():
    """3-D, 4 inputs: K = 6 facet directions, so unions go through the LP fallback; the
    reference builds its facets with qhull from the images of U's 16 vertices."""
    system = LinearSystem(A=np.array([[1.0, 0.1, 0], [0, 1.0, 0.1], [0.05, 0, 0.95]]),
                          B=np.array([[1.0, 0, 0, 0.4], [0, 1.0, 0, -0.3], [0, 0, 1.0, 0.5]]),
                          q=np.zeros(3), u_lower=np.full(4, -0.4), u_upper=np.full(4, 0.4))
    assert len(system.normals) == 6
    grid = Grid(np.full(3, -0.9), np.full(3, 0.9), (3, 3, 3))
    targets = TargetSets(grid, ((1, 1, 1), (2, 1, 1)))
    actions = enabled_actions(grid, system, targets, np.ones(grid.n_cells, bool))
    assert actions.n_choices > 20 and np.any(actions.L > 1)
    # every pair: those with a cell vertex plainly outside every Pre set are not enabled
    # (checked from the matrices); the LP reference (~0.1 s a pair) re-decides all the others,
    # the enabled pairs among them
    cells = np.repeat(np.arange(grid.n_cells), targets.count)
    tids = np.tile(np.arange(targets.count), grid.n_cells)
    cells, tids = check_and_drop_uncovered(grid, system, targets, actions, cells, tids)
    assert verify_actions(grid, system, targets, actions, cells, tids) == []


@pytest.mark.parametrize("scale", [1e-8, 1.0, 1e8])
def test_wide_pre_coordinates_do_not_depend_on_the_scale_of_B(scale):
    """Tiny or huge B_T (a spacecraft's thrust in SI units) must give the same facets: a
    dropped facet would make every Pre set too large."""
    triple = np.array([[1.0, 1, 0.5], [0, 1, 1], [0, 0, 1]])
    base = lumped_system(triple, np.array([[1 / 6], [0.5], [1.0]]), np.zeros(3),
                         np.array([-1.0]), np.array([1.0]), 4)
    scaled = LinearSystem(base.A, base.B * scale, base.q, base.u_lower, base.u_upper)
    assert len(base.normals) == 6  # C(4, 2) facet directions of 4 generators in 3-D
    assert np.allclose(scaled.normals, base.normals)
    x = np.random.default_rng(0).normal(size=(50, 3)) * scale
    c = x @ base.A.T + scale * (base.B @ np.random.default_rng(1).uniform(-1.2, 1.2, (4, 50))).T
    lo, hi = scaled.pre_box(c)
    z = x @ scaled.G.T
    inside = np.all((z >= lo - 1e-9 * scale) & (z <= hi + 1e-9 * scale), axis=1)
    u = scaled.input_to(x, c)
    feasible = np.all(np.abs(u) <= 1 + 1e-9, axis=1)  # the input rule's verdict: in U or not
    assert np.array_equal(inside, feasible) and 0 < inside.sum() < 50
