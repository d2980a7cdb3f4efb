"""The refined controller: the paper's c* rule and control law, statuses, the controller file."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config
from mtimdp_cli.controller import Controller, Status
from mtimdp_cli.errors import BackendError, InputError
from mtimdp_cli.pipeline import run_problem
from mtimdp_cli.refinement import build_controller
from mtimdp_cli.runs import load_run, save_build
from mtimdp_cli.spec.solve import solve

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


@dataclasses.dataclass
class Case:
    ab: object  # Abstraction
    ctl: Controller
    folder: Path


def _case(tmp_path_factory, name: str) -> Case:
    ab = build_abstraction(load_config(CONFIGS / f"{name}.yaml"))
    folder = save_build(ab, tmp_path_factory.mktemp(name) / "run")
    run = load_run(folder)
    ctl = build_controller(run, solve(run_problem(run, run.config.horizon, "imdp")))
    return Case(ab=ab, ctl=ctl, folder=folder)


@pytest.fixture(scope="module")
def cases(tmp_path_factory) -> dict[str, Case]:
    return {name: _case(tmp_path_factory, name) for name in ("double_integrator", "example1")}


def random_points_in(ctl: Controller, cells: np.ndarray, count: int,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(count, n) uniform points in randomly chosen cells (inside, not on the border)."""
    pick = rng.choice(cells, count)
    offset = rng.uniform(-0.5, 0.5, (count, ctl.ndim)) * (1 - 1e-6)
    return ctl.grid.centres(pick) + offset * ctl.grid.width, pick


def brute_force_reference(case: Case, x: np.ndarray, action: np.ndarray,
                          tol: float = 1e-9) -> np.ndarray:
    """Lowest-index member c of the target set with B^-1 (c - q - A x) in U, independently of
    the controller: members from the abstraction's TargetSets, inputs by linear solves."""
    cfg = case.ab.config
    members = case.ab.targets.members(action)
    chosen = np.full(len(x), -1, np.int64)
    for j in range(members.shape[1]):  # members in index order (the c* order)
        valid = members[:, j] >= 0
        c = case.ab.grid.centres(np.where(valid, members[:, j], 0))
        u = np.linalg.solve(cfg.B, (c - cfg.q - x @ cfg.A.T).T).T
        in_u = np.all((u >= cfg.u_lower - tol) & (u <= cfg.u_upper + tol), axis=1)
        take = valid & in_u & (chosen < 0)
        chosen[take] = members[take, j]
    return chosen


@pytest.mark.parametrize("name", ["double_integrator", "example1"])
def test_control_law_steers_to_lowest_index_reference(cases, name):
    case = cases[name]
    ctl, ab = case.ctl, case.ab
    rng = np.random.default_rng(7)
    enabled = ctl.enabled_cells(0)
    assert len(enabled) > 100
    x, cell = random_points_in(ctl, enabled, 20000, rng)
    res = ctl.input(x, 0)
    assert np.all(res.status == Status.OK)
    assert np.array_equal(res.cell, cell)
    assert np.array_equal(res.action, ctl.policy[0, cell])
    # A x + B u + q = c*, u in U
    nominal = x @ ab.config.A.T + res.u @ ab.config.B.T + ab.config.q
    assert np.max(np.abs(nominal - res.reference)) <= 1e-9
    assert np.all(res.u >= ab.config.u_lower - 1e-9)
    assert np.all(res.u <= ab.config.u_upper + 1e-9)
    assert np.array_equal(res.reference, ab.grid.centres(res.target_cell))
    # c* is the lowest-index member whose Pre contains x (independent computation)
    expected = brute_force_reference(case, x, res.action)
    assert np.all(expected >= 0)
    assert np.array_equal(res.target_cell, expected)
    # ... and one of the sub-regions the abstraction built the intervals of this choice for
    acts = ab.actions
    choice = np.searchsorted(acts.choice_state * (ab.targets.count + 1) + acts.choice_action,
                             cell * (ab.targets.count + 1) + res.action)
    assert np.array_equal(acts.choice_state[choice], cell)
    assert np.array_equal(acts.choice_action[choice], res.action)
    lo, hi = acts.sub_ptr[choice], acts.sub_ptr[choice + 1]
    listed = np.zeros(len(x), bool)
    for j in range(int((hi - lo).max())):  # the few sub-regions of each choice
        has = lo + j < hi
        listed |= has & (acts.sub_refs[np.minimum(lo + j, len(acts.sub_refs) - 1)] ==
                         res.target_cell)
    assert listed.all()


@pytest.mark.parametrize("name", ["double_integrator", "example1"])
def test_time_dependent_rows(cases, name):
    ctl = cases[name].ctl
    rng = np.random.default_rng(3)
    K = ctl.horizon
    k = rng.integers(0, K, 5000)
    cells = np.flatnonzero((ctl.policy >= 0).all(axis=0))
    x, cell = random_points_in(ctl, cells, 5000, rng)
    res = ctl.input(x, k)
    assert np.all(res.ok)
    assert np.array_equal(res.action, ctl.policy[k, cell])


def test_example1_midline_split(cases):
    """Example 1: Pre sets of the two members split an interior cell at its mid-line (L_r = 2);
    the left half steers to the lower-index member."""
    case = cases["example1"]
    ctl, grid = case.ctl, case.ab.grid
    cell = int(grid.flat_index(np.array([[25, 30]]))[0])
    action = int(ctl.policy[0, cell])
    assert action >= 0
    members = case.ab.targets.members(np.array([action]))[0]
    assert len(members) == 2 and members[0] < members[1]
    acts = case.ab.actions
    choice = np.flatnonzero((acts.choice_state == cell) & (acts.choice_action == action))[0]
    assert acts.L[choice] == 2
    rng = np.random.default_rng(11)
    centre = grid.centres(np.array([cell]))[0]
    w = grid.width
    left = centre + np.column_stack([rng.uniform(-0.5, -1e-6, 500) * w[0],
                                     rng.uniform(-0.5, 0.5, 500) * w[1]])
    right = centre + np.column_stack([rng.uniform(1e-6, 0.5, 500) * w[0],
                                      rng.uniform(-0.5, 0.5, 500) * w[1]])
    r_left, r_right = ctl.input(left, 0), ctl.input(right, 0)
    assert np.all(r_left.ok) and np.all(r_right.ok)
    assert np.all(r_left.target_cell == members[0])
    assert np.all(r_right.target_cell == members[1])
    # x+ = x - u: the input is x - c*, inside U = [0, 1] x [0.5, 1.5]
    assert np.allclose(r_left.u, left - r_left.reference, atol=1e-12)
    # the mid-line itself lies in both Pre sets: the lower index wins
    on_line = ctl.input(centre[None], 0)
    assert on_line.target_cell[0] == members[0]


def test_statuses(cases):
    case = cases["example1"]
    ctl, grid = case.ctl, case.ab.grid
    no_action = np.flatnonzero((ctl.policy[0] < 0) & ~ctl.goal & ~ctl.unsafe)
    goal = np.flatnonzero(ctl.goal)
    assert len(no_action) and len(goal)
    ok_cell = ctl.enabled_cells(0)[:1]
    x = np.vstack([grid.centres(no_action[:3]), grid.centres(goal[:2]),
                   [[30.0, 0.0], [0.0, -25.5], [np.nan, 0.0], [np.inf, 1.0]],
                   grid.centres(ok_cell)])
    res = ctl.input(x, 0)
    S = Status
    assert res.status.tolist() == [S.NO_ACTION] * 3 + [S.GOAL] * 2 + [S.OUTSIDE] * 4 + [S.OK]
    bad = res.status != S.OK
    assert np.all(np.isnan(res.u[bad])) and np.all(np.isnan(res.reference[bad]))
    assert np.all(res.target_cell[bad] == -1) and np.all(res.action[bad] == -1)
    assert np.all(res.cell[5:9] == grid.sink)
    assert np.all(np.isfinite(res.u[~bad]))
    # the horizon is over: DONE, but the state's own label still wins
    done = ctl.input(x, ctl.horizon)
    assert done.status.tolist() == [S.DONE] * 3 + [S.GOAL] * 2 + [S.OUTSIDE] * 4 + [S.DONE]
    per_point = ctl.input(x[-2:], np.array([ctl.horizon + 3, 0]))
    assert per_point.status.tolist() == [S.OUTSIDE, S.OK]
    assert ctl.input(np.zeros((0, 2)), 0).u.shape == (0, 2)
    with pytest.raises(ValueError):
        ctl.input(x, -1)
    with pytest.raises(ValueError):
        ctl.input(x[:, :1], 0)
    with pytest.raises(ValueError):
        ctl.input(x, 0.5)


def test_sliver_is_clipped_and_a_real_miss_raises(cases):
    """Example 1's Pre sets meet the cell's top edge exactly: a point 1e-10 above it (inside the
    documented sliver) is clipped into U; a point 1e-3 above would need a big clip: a bug."""
    case = cases["example1"]
    ctl, grid = case.ctl, case.ab.grid
    cell = int(grid.flat_index(np.array([[25, 30]]))[0])
    top = grid.centres(np.array([cell]))[0] + np.array([0.2, 0.5]) * grid.width
    slack, clip_tol = ctl.tolerances()
    assert 1e-10 < clip_tol < 1e-7
    near = top + np.array([0.0, 1e-10])
    res = ctl.input(near[None], 0, cell=np.array([cell]))
    assert res.status[0] == Status.OK
    assert np.all(res.u >= ctl.u_lower) and np.all(res.u <= ctl.u_upper)
    assert np.max(np.abs(near + 0 - res.u - res.reference)) <= 2e-10  # x+ = x - u
    with pytest.raises(AssertionError, match="lies in no Pre set"):
        ctl.input((top + np.array([0.0, 1e-3]))[None], 0, cell=np.array([cell]))


def _fields(ctl: Controller) -> dict:
    return {f.name: getattr(ctl, f.name) for f in dataclasses.fields(ctl)
            if not f.name.startswith("_")}


@pytest.mark.parametrize("name", ["double_integrator", "example1"])
def test_round_trip_exact_and_deterministic(cases, name, tmp_path):
    ctl = cases[name].ctl
    p1 = ctl.save(tmp_path / "a" / "controller.json")
    back = Controller.load(p1)
    for key, value in _fields(ctl).items():
        other = getattr(back, key)
        if isinstance(value, np.ndarray):
            assert value.dtype == other.dtype and value.shape == other.shape, key
            assert np.array_equal(value, other), key
        else:
            assert value == other and type(value) is type(other), key
    p2 = back.save(tmp_path / "b.json")
    assert p1.read_bytes() == p2.read_bytes()
    raw = json.loads(p1.read_text())
    assert raw["format_version"] == 1 and list(raw)[0] == "format_version"
    # the reloaded controller computes the same inputs, bit for bit
    rng = np.random.default_rng(5)
    x, _ = random_points_in(ctl, ctl.enabled_cells(0), 1000, rng)
    a, b = ctl.input(x, 0), back.input(x, 0)
    assert np.array_equal(a.u, b.u) and np.array_equal(a.target_cell, b.target_cell)


def test_controller_contents(cases):
    case = cases["double_integrator"]
    ctl, ab = case.ctl, case.ab
    build = json.loads((case.folder / "build.json").read_text())
    assert ctl.horizon == 5 and ctl.policy.shape == (5, ab.grid.n_cells)
    assert ctl.method == "mtp" and ctl.model == "imdp" and ctl.backend == "bundled"
    assert ctl.alpha_union == build["alpha_union"] and ctl.alpha_paper == build["alpha_paper"]
    assert ctl.guarantee == "covered"
    assert np.array_equal(ctl.goal, ab.labels.goal)
    assert np.array_equal(ctl.unsafe, ab.labels.unsafe)
    used = np.unique(ctl.policy[ctl.policy >= 0])
    assert np.array_equal(ctl.target_ids, used)
    assert np.array_equal(ctl.target_members, ab.targets.members(used))
    assert np.all(ctl.lower_bound <= ctl.upper_bound)
    assert np.all(ctl.lower_bound[ctl.goal] == 1.0)


def _write(tmp_path: Path, data) -> Path:
    p = tmp_path / "controller.json"
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


def test_load_errors(cases, tmp_path):
    good = json.loads(cases["double_integrator"].ctl.save(tmp_path / "good.json").read_text())
    missing = tmp_path / "nope.json"
    with pytest.raises(InputError) as e:
        Controller.load(missing)
    assert str(e.value) == f"{missing}: controller file not found (run `mtimdp solve DIR` first)"
    p = _write(tmp_path, "{not json")
    with pytest.raises(InputError, match=r"controller.json:1: not valid JSON"):
        Controller.load(p)
    p = _write(tmp_path, [1, 2])
    with pytest.raises(InputError, match="expected a JSON object, got list"):
        Controller.load(p)
    p = _write(tmp_path, {**good, "format_version": 3})
    with pytest.raises(InputError) as e:
        Controller.load(p)
    assert str(e.value) == f"{p}: controller format_version 3, this mtimdp reads versions 1 and 2"
    p = _write(tmp_path, {**good, "format_version": 2})  # version 2 carries the task fields
    with pytest.raises(InputError, match="missing field 'task'"):
        Controller.load(p)
    p = _write(tmp_path, {k: v for k, v in good.items() if k != "format_version"})
    with pytest.raises(InputError, match="missing field 'format_version'"):
        Controller.load(p)
    p = _write(tmp_path, {k: v for k, v in good.items() if k != "policy"})
    with pytest.raises(InputError) as e:
        Controller.load(p)
    assert str(e.value) == f"{p}: missing field 'policy'"
    bad_cases = {
        "horizon": ("5", "field 'horizon': expected an integer, got \"5\""),
        "A": ([[1, 1], [0]], "field 'A': expected a list of rows of float values (rows of equal "
                             "length)"),
        "q": ([0.0, 0.0, 0.0], "field 'q': expected shape [2], got [3]"),
        "policy": (good["policy"][:3], "field 'policy': expected shape [5, 484], got [3, 484]"),
        "goal": ([1] * 484, "field 'goal': expected a list of bool values (true/false)"),
        "lower_bound": ([2.0] * 484, "field 'lower_bound': expected probabilities in [0, 1]"),
        "alpha_union": (None, "field 'alpha_union': expected a finite number, got null"),
        "cells": ([22.5, 22], "field 'cells': expected a list of int values (whole numbers)"),
    }
    for key, (value, message) in bad_cases.items():
        p = _write(tmp_path, {**good, key: value})
        with pytest.raises(InputError) as e:
            Controller.load(p)
        assert str(e.value) == f"{p}: {message}", key
    bad_policy = [row[:] for row in good["policy"]]
    bad_policy[0][0] = 99999
    p = _write(tmp_path, {**good, "policy": bad_policy})
    with pytest.raises(InputError, match="expected -1 or an id listed in target_ids"):
        Controller.load(p)


def test_build_controller_needs_a_policy(cases):
    case = cases["double_integrator"]
    run = load_run(case.folder)
    sol = solve(run_problem(run, 2, "imdp"))
    ctl = build_controller(run, sol)
    assert ctl.horizon == 2 and ctl.policy.shape == (2, case.ab.grid.n_cells)
    with pytest.raises(BackendError, match="has no policy"):
        build_controller(run, dataclasses.replace(sol, policy=None, backend="storm",
                                                  policy_source="unavailable"))


def test_controller_of_a_lattice_build(tmp_path):
    """Target sets anchored on a coarser lattice: the controller must number them the same way."""
    cfg = load_config(CONFIGS / "example1.yaml").replace(cells=(100, 100), singletons=True,
                                                          lattice=(2, 2))
    folder = save_build(build_abstraction(cfg), tmp_path / "run")
    run = load_run(folder)
    ctl = build_controller(run, solve(run_problem(run, 5, "imdp")))
    cells = ctl.enabled_cells(0)
    assert len(cells) > 0
    x = ctl.grid.centres(cells)
    res = ctl.input(x, 0)
    assert np.all(res.status == Status.OK)
    nxt = x @ cfg.A.T + res.u @ cfg.B.T + cfg.q
    assert np.allclose(nxt, res.reference, atol=1e-9)


def test_a_stationary_controller_writes_inf_and_older_files_still_load(tmp_path):
    from mtimdp_cli.pipeline import run_config

    run_config(CONFIGS / "double_integrator_inf.yaml", tmp_path / "run", simulate_starts=False)
    path = tmp_path / "run" / "controller.json"
    raw = json.loads(path.read_text())
    assert raw["horizon"] == "inf" and raw["stationary"] is True
    ctl = Controller.load(path)
    assert ctl.stationary and ctl.task_horizon.infinite and str(ctl.task_horizon) == "K = inf"
    old = tmp_path / "old.json"  # as earlier versions wrote it
    old.write_text(json.dumps({**raw, "horizon": 0}))
    assert np.array_equal(Controller.load(old).policy, ctl.policy)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**raw, "stationary": False}))
    with pytest.raises(InputError, match="needs format_version 2 and stationary true"):
        Controller.load(bad)
    sol = json.loads((tmp_path / "run" / "solution.json").read_text())
    build = json.loads((tmp_path / "run" / "build.json").read_text())
    for d in (sol, build):
        assert d["horizon"] == d["horizon_lumped"] == d["horizon_steps"] == "inf"
