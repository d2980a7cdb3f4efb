"""One-input systems without lumping: actions that steer the mean into a target box.

The enabling test is checked against a brute-force search over inputs at dense points of each
cell, the controller's input against the box it must reach, the intervals against the true
Gaussian probabilities of every mean in the box, and the closed loop on the true models."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config, parse_config, read_config_file
from mtimdp_cli.errors import ConfigError
from mtimdp_cli.partition import Grid
from mtimdp_cli.system import LinearSystem
from mtimdp_cli.target_boxes import box_input, feasible_inputs, target_box_actions

ROOT = Path(__file__).resolve().parents[1]
DRONE = ROOT / "configs" / "dynabs_aaai23" / "drone_par.yaml"


def small_system():
    A = np.array([[1.0, 1.0], [0.0, 0.95]])
    return LinearSystem(A=A, B=np.array([[0.5], [1.0]]), q=np.array([0.1, -0.05]),
                        u_lower=np.array([-2.0]), u_upper=np.array([2.0]))


def brute_reachable(system, x, c, half, inputs=1001):
    """(J, k) bool: some input of a dense grid over U puts the mean of state x[k] in the box
    around c[j] (x (k, n), c (J, n))."""
    u = np.linspace(system.u_lower[0], system.u_upper[0], inputs)
    mean = (x @ system.A.T + system.q)[:, None, :] + u[None, :, None] * system.B[:, 0]
    inside = np.all(np.abs(mean[None] - c[:, None, None, :]) <= half, axis=3)  # (J, k, U)
    return inside.any(axis=2)


def test_enabled_pairs_are_exactly_those_every_state_of_the_cell_can_steer_into_the_box():
    grid = Grid(lower=np.array([-4.0, -3.0]), upper=np.array([4.0, 3.0]), cells=(8, 6))
    system, size = small_system(), np.array([1.6, 1.2])
    act = target_box_actions(grid, system, size, np.ones(grid.n_cells, bool))
    assert act.n_choices > 20
    rng = np.random.default_rng(0)
    corner = np.array(list(itertools.product((0.0, 1.0), repeat=2)))
    c = grid.centres()
    for s in range(grid.n_cells):
        low = grid.lower + grid.multi_index(np.array([s]))[0] * grid.width
        pts = np.vstack([low + corner * grid.width, low + rng.uniform(0, 1, (16, 2)) *
                         grid.width])
        every = brute_reachable(system, pts, c, size / 2).all(axis=1)
        vertices = brute_reachable(system, pts[:4], c, size / 2 * (1 - 1e-3)).all(axis=1)
        mine = np.zeros(grid.n_cells, bool)
        mine[act.choice_action[act.choice_state == s]] = True
        assert np.all(every[mine]), s  # sound: every state of the cell reaches the box
        assert not np.any(vertices[~mine]), s  # complete, up to the input grid's resolution


def test_the_controller_input_puts_the_nominal_mean_in_the_target_box_within_the_inputs():
    grid = Grid(lower=np.array([-4.0, -3.0]), upper=np.array([4.0, 3.0]), cells=(8, 6))
    system, size = small_system(), np.array([1.6, 1.2])
    act = target_box_actions(grid, system, size, np.ones(grid.n_cells, bool))
    rng = np.random.default_rng(1)
    k = np.repeat(np.arange(act.n_choices), 20)
    x = grid.centres(act.choice_state[k]) + rng.uniform(-0.5, 0.5, (len(k), 2)) * grid.width
    c = grid.centres(act.sub_refs[k])
    u, gap = box_input(system, x, c, size / 2)
    assert np.all(gap == 0)
    mean = system.step(x, u)
    assert np.all(np.abs(mean - c) <= size / 2 * (1 + 1e-9))
    assert np.all((u >= system.u_lower) & (u <= system.u_upper))
    # of the feasible inputs, the one nearest the least-squares aim
    lo, hi = feasible_inputs(system, x, c, size / 2)
    b = system.B[:, 0]
    aim = (c - x @ system.A.T - system.q) @ b / (b @ b)
    assert np.allclose(u[:, 0], np.clip(aim, lo, hi))


def box_probability(m, lo, hi, sd):
    return np.prod(norm.cdf((hi - m) / sd) - norm.cdf((lo - m) / sd), axis=-1)


def test_intervals_hold_for_every_mean_of_the_target_box_and_model_set():
    cfg = load_config(DRONE).replace(noise=load_config(DRONE).noise)
    raw = read_config_file(DRONE)
    raw["noise"]["cov"] = [[0.09, 0], [0, 0.09]]  # noise that reaches the neighbours
    raw["noise"]["count"] = 4000
    cfg = parse_config(raw, source=str(DRONE), base_dir=DRONE.parent)
    ab = build_abstraction(cfg)
    rows, grid, g = ab.rows, ab.grid, ab.means
    sd = np.sqrt(np.diag(cfg.noise.params["cov"]))
    rng = np.random.default_rng(2)
    for r in rng.choice(len(rows.refs), 40, replace=False):
        grp = rows.groups[r]
        c = grid.centres(rows.refs[r:r + 1])[0]
        lo_box, hi_box = g.lo[grp] * grid.width, g.hi[grp] * grid.width
        corners = np.array(list(itertools.product(*zip(lo_box, hi_box))))
        means = c + np.vstack([corners, rng.uniform(lo_box, hi_box, (100, 2))])
        sl = slice(rows.row_ptr[r], rows.row_ptr[r + 1])
        cols, lo, hi = rows.cols[sl], rows.lo[sl], rows.hi[sl]
        cell_lo = grid.lower + grid.multi_index(cols[:-1]) * grid.width
        p = box_probability(means[:, None, :], cell_lo[None], cell_lo[None] + grid.width, sd)
        assert np.all(p >= lo[None, :-1]) and np.all(p <= hi[None, :-1])
        out = 1 - p.sum(axis=1)
        assert np.all(out >= lo[-1] - 1e-12) and np.all(out <= hi[-1] + 1e-12)
    # the box covers the target size and the model set's spread
    assert np.all(g.hi * grid.width >= cfg.target_size / 2)


@pytest.mark.slow
def test_closed_loop_on_every_vertex_and_twenty_random_models_of_the_drone(tmp_path):
    from mtimdp_cli.pipeline import run_config, simulate_run

    raw = read_config_file(DRONE)
    raw["horizon"] = 12  # the spec's end_time (DynAbs runs it unbounded)
    raw["simulate"] = {"starts": 40, "runs": 200, "delta": 1e-6}
    cfg = parse_config(raw, source=str(DRONE), base_dir=DRONE.parent)
    run_config(cfg, tmp_path / "run", simulate_starts=False)
    for i, model in enumerate(["vertex:0", "vertex:1"] + ["random"] * 20):
        data, _ = simulate_run(tmp_path / "run", model=model, seed=3000 + i)
        assert data["violations"] == 0, (model, i)


def test_the_controller_file_keeps_the_target_size(tmp_path):
    from mtimdp_cli.pipeline import load_controller, run_config

    raw = read_config_file(DRONE)
    raw["horizon"] = 4
    cfg = parse_config(raw, source=str(DRONE), base_dir=DRONE.parent)
    run_config(cfg, tmp_path / "run", simulate_starts=False)
    ctl = load_controller(tmp_path / "run")
    assert np.array_equal(ctl.target_size, cfg.target_size)
    # one state of every cell with an action at step 0, through the file's controller
    cells = np.flatnonzero(ctl.policy[0] >= 0)
    assert len(cells) > 100
    x = ctl.grid.centres(cells) + 0.37 * ctl.grid.width
    res = ctl.input(x, 0)
    assert np.all(res.status == 0)
    mean = ctl.system.step(x, res.u)
    assert np.all(np.abs(mean - res.reference) <= cfg.target_size / 2 * (1 + 1e-9))
    assert np.array_equal(res.reference, ctl.grid.centres(res.target_cell))
    one = ctl.input(x[0], 0)  # a single state gives that row
    assert np.array_equal(one.u, res.u[0])


def _raw(**system):
    raw = read_config_file(DRONE)
    raw["system"] = {**raw["system"], **system}
    return raw


def test_target_boxes_need_one_input_no_lumping_and_single_cell_targets():
    cases = [
        (_raw(B=[[0.5, 0], [1, 1]], models=None),
         "system.target_size: expected a system with one input (B with one column; with more "
         "inputs, lump time steps with system.lump instead), got B with 2 columns"),
        (_raw(lump=2), "system.lump: expected 1 with system.target_size (target boxes replace "
         "lumping), got 2"),
        ({**_raw(), "method": "mtp"}, "method: expected stp with system.target_size (each "
         "action aims at one cell's box), got 'mtp'"),
        (_raw(target_size=[2.4, 0]), "system.target_size: expected a value > 0, got [2.4, 0]"),
    ]
    for raw, message in cases:
        raw["inputs"] = {"lower": [-5] * len(raw["system"]["B"][0]),
                         "upper": [5] * len(raw["system"]["B"][0])}
        with pytest.raises(ConfigError) as info:
            parse_config(raw, source="d.yaml")
        assert str(info.value) == f"d.yaml: {message}"


def test_a_one_input_system_without_target_boxes_is_refused_as_before():
    raw = _raw()
    del raw["system"]["target_size"]
    with pytest.raises(ConfigError, match=r"system.lump: expected B_T = .* of full row rank 2 "
                                          r"\(needs system.lump: 2 or auto, or "
                                          r"system.target_size\)"):
        parse_config(raw, source="d.yaml")


def test_a_target_box_too_small_to_reach_warns_with_the_axis_and_the_size_needed():
    raw = read_config_file(ROOT / "configs" / "nonlinear" / "pendulum.yaml")
    raw["system"]["target_size"] = [0.02, 0.01]
    cfg = parse_config(raw, source="p.yaml", base_dir=ROOT / "configs" / "nonlinear")
    ab = build_abstraction(cfg)
    assert ab.actions.n_choices == 0
    (warning,) = [w for w in ab.warnings() if w.startswith("no state-action")]
    # the spread along the angle: |A| width + width = (0.02 + 0.05 * 0.05) + 0.02
    assert "along angle [rad] (0.02 < 0.0425) the input does not move the state" in warning
    assert warning.endswith("widen system.target_size there")


@pytest.mark.parametrize("name", ["building_par_15x25", "drone_spring_par"])
def test_every_true_mean_lies_in_the_mean_box_of_its_action(name):
    """The box is the target box cut to what the cell can reach (along the building's radiator
    axis, which the input does not move, far less than the box), plus the model set's spread
    over the inputs the controller can use: checked on the vertex models and random members."""
    cfg = load_config(ROOT / "configs" / "dynabs_aaai23" / f"{name}.yaml")
    ab = build_abstraction(cfg)
    act, grid, g = ab.actions, ab.grid, ab.means
    rng = np.random.default_rng(4)
    pick = rng.choice(act.n_choices, min(act.n_choices, 400), replace=False)
    k = np.repeat(pick, 20)
    x = grid.centres(act.choice_state[k]) + rng.uniform(-0.5, 0.5, (len(k), 2)) * grid.width
    c = grid.centres(act.sub_refs[k])
    u, gap = box_input(ab.system, x, c, cfg.target_size / 2)
    assert np.all(gap == 0)
    grp = g.of[k]
    ms = cfg.models
    truths = [ms.vertex(i, cfg.u_lower, cfg.u_upper) for i in range(ms.n_vertices)] + \
        [ms.random_member(rng, cfg.u_lower, cfg.u_upper) for _ in range(10)]
    for truth in truths:
        m = truth.step(x, u) - c
        assert np.all(m >= g.lo[grp] * grid.width - 1e-12)
        assert np.all(m <= g.hi[grp] * grid.width + 1e-12)
    if name.startswith("building"):  # the radiator axis: the cell's spread, not the box
        assert (g.hi[grp, 1] - g.lo[grp, 1]).max() * grid.width[1] < cfg.target_size[1] / 2
