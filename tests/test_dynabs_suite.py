"""The DynAbs benchmark suite: configs/dynabs/*.yaml.

* Every config loads, and its numbers are DynAbs's facts: the matrices are recomputed here from
  the physical parameters (BAS building parameters, Clohessy-Wiltshire equations, ...), the
  partitions, horizons, sample counts and confidence levels are those of DynAbs's
  models/JAIR22_specifications.py and run_experiments_JAIR22.sh.
* STP enabled pairs equal the counts DynAbs itself produced on this machine for the same model
  and partition (choices labelled ``a_*`` in the .tra file DynAbs wrote; DynAbs commit 617cc96,
  PRISM 4.10.1; see benchmarks/README.md).
* The closed loop finds no violated bound on every suite model, STP and MTP, for the interval
  hull and for the exact multiple-target model (small overrides keep the test time modest; the
  full partitions are simulated by ``benchmarks/suite.py --simulate``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.budget import Budget
from mtimdp_cli.config import load_config, read_config_file
from mtimdp_cli.pipeline import run_config, simulate_run, solve_run

from .conftest import CONFIGS

SUITE = CONFIGS / "dynabs"
#: model -> (cells per axis, lump, horizon in time steps, noise samples, beta), from DynAbs.
FACTS = {
    "robot": ((21, 21), 2, 16, 20000, 1e-8),
    "building_1room": ((19, 20), 1, 64, 3200, 0.01),
    "building_2room": ((21, 21, 9, 9), 1, 32, 3200, 0.01),
    "shuttle": ((20, 10, 4, 4), 2, 16, 1600, 0.01),
    "uav_2d": ((7, 4, 7, 4), 2, 32, 3200, 0.01),
    "uav_3d": ((15, 3, 9, 3, 7, 3), 2, 32, 6400, 1e-8),
    "spacecraft": ((11, 23, 5, 5, 5, 5), 2, 32, 3200, 7.86e-9),
    "spacecraft_2d": ((17, 29, 5, 5), 2, 32, 3200, 0.01),
    "spacecraft_1d": ((5, 5), 2, 16, 20000, 1e-8),
}
#: STP enabled pairs of DynAbs's own run (non-goal, non-critical states), measured here.
DYNABS_STP_PAIRS = {"robot": 1970, "building_1room": 1437, "uav_2d": 11175,
                    "spacecraft_1d": 136}


def _bas_building(rooms: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Euler discretization (tau = 15 min) of the BAS zone/radiator models, from the parameters
    of Cauchi & Abate (2018) as DynAbs lists them (core/BAS/parameters.py)."""
    Cpa, k0, k1, w_r, a1, a2 = 1.204, 0.0193, 8.9e-4, 5 / 60, -0.02399, 0.025
    C1, R1, C2, R2, m = 51.5203, 5.4176, 50.2437, 5.7952, 10 / 60
    tau = 15.0
    if rooms == 1:
        P, Tswb = 0.8, 75 - 20
        Ac = np.array([[-1 / (R1 * C1) - P * a2 / C1 - m * Cpa / C1, P * a2 / C1],
                       [k1, -k0 * w_r - k1]])
        Bc = np.diag([m * Cpa / C1, k0 * w_r])
        Wc = np.array([18 / (R1 * C1) + a1 / C1, k0 * w_r * Tswb])
        return np.eye(2) + tau * Ac, tau * Bc, tau * Wc
    P1, P2, w, k1 = 0.8 * 1.5, 0.6 * 1.5, w_r * 1.5, k1 * 5
    a2 = a1  # DynAbs's two-zone model uses alpha1 in the radiator terms (as listed there)
    Ac = np.zeros((4, 4))
    Ac[0, 0] = -2 / (R1 * C1) - P1 * a2 / C1 - m * Cpa / C1
    Ac[1, 1] = -2 / (R2 * C2) - P2 * a2 / C2 - m * Cpa / C2
    Ac[0, 1], Ac[1, 0] = 1 / (R1 * C1), 1 / (R2 * C2)
    Ac[0, 2], Ac[1, 3] = P1 * a2 / C1, P2 * a2 / C2
    Ac[2, 0] = Ac[3, 1] = k1
    Ac[2, 2] = Ac[3, 3] = -k0 * w - k1
    Bc = np.diag([m * Cpa / C1, m * Cpa / C2, k0 * w, k0 * w])
    Wc = np.array([23 / (R1 * C1) + a1 / C1, 21 / (R2 * C2) + a1 / C1, 0, 0])
    return np.eye(4) + tau * Ac, tau * Bc, tau * Wc


def _cw(planar: bool | None) -> tuple[np.ndarray, np.ndarray]:
    """Clohessy-Wiltshire, exact discretization at T = 1 s on GEO; None: out-of-plane part."""
    n = np.sqrt(3.986e14 / 1e9 / 42164**3)
    s, c = np.sin(n), np.cos(n)
    Axy = np.array([[4 - 3 * c, 0, s / n, 2 / n * (1 - c)],
                    [6 * (s - n), 1, -2 / n * (1 - c), (4 * s - 3 * n) / n],
                    [3 * n * s, 0, c, 2 * s], [-6 * n * (1 - c), 0, -2 * s, 4 * c - 3]])
    Bxy = np.array([[s / n, 2 / n * (1 - c)], [-2 / n * (1 - c), (4 * s - 3 * n) / n],
                    [c, 2 * s], [-2 * s, 4 * c - 3]])
    Az, Bz = np.array([[c, s / n], [-n * s, c]]), np.array([[s / n], [c]])
    if planar is None:
        return Az, Bz
    if planar:
        return Axy, Bxy
    # state order (x, y, z, vx, vy, vz): interleave the planar and out-of-plane blocks
    perm = [0, 1, 4, 2, 3, 5]
    A = np.zeros((6, 6))
    A[:4, :4], A[4:, 4:] = Axy, Az
    B = np.zeros((6, 3))
    B[:4, :2], B[4:, 2:] = Bxy, Bz
    return A[np.ix_(perm, perm)], B[perm]


def _expected_matrices(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    di_a, di_b = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.5], [1.0]])
    blocks = {"robot": 1, "uav_2d": 2, "uav_3d": 3}
    if name in blocks:
        k = blocks[name]
        return np.kron(np.eye(k), di_a), np.kron(np.eye(k), di_b), np.zeros(2 * k)
    if name.startswith("building"):
        return _bas_building(1 if name == "building_1room" else 2)
    if name == "shuttle":
        A0 = np.array([[1.000631, 0, 19.9986, 0.410039], [8.62e-6, 1, -0.41004, 19.9944],
                       [6.30e-05, 0, 0.99979, 0.041002], [-1.29e-6, 0, -0.041, 0.999159]])
        B0 = np.array([[0.666643, 0.009112], [-0.00911, 0.666573], [0.66662, 0.001367],
                       [-0.00137, 0.66648]])
        return (A0 - np.eye(4)) / 2 + np.eye(4), B0 / 2, np.zeros(4)
    A, B = _cw({"spacecraft": False, "spacecraft_2d": True, "spacecraft_1d": None}[name])
    return A, B, np.zeros(len(A))


@pytest.mark.parametrize("name", sorted(FACTS))
def test_config_loads_with_dynabs_facts(name):
    cfg = load_config(SUITE / f"{name}.yaml")
    cells, lump, horizon, count, beta = FACTS[name]
    assert cfg.cells == cells and cfg.lump == lump and cfg.horizon == horizon
    assert cfg.noise.count == count
    from benchmarks.suite import DYNABS_BETA

    # DynAbs's beta where it gives a meaningful confidence; else (alpha_union 1 or 0.16-0.18)
    # the config ships 1e-5 and the benchmark suite runs DynAbs's value
    assert (DYNABS_BETA.get(name, cfg.beta), cfg.beta) == \
        ((beta, 1e-5) if name in DYNABS_BETA else (beta, beta))
    assert cfg.horizon % cfg.lump == 0
    A, B, q = _expected_matrices(name)
    assert np.allclose(cfg.A, A, rtol=1e-13, atol=1e-15)
    assert np.allclose(cfg.B, B, rtol=1e-13, atol=1e-15)
    assert np.allclose(cfg.q, q, rtol=1e-13, atol=1e-15)
    # fully actuated after lumping: B_T is square (DynAbs's make_fully_actuated)
    assert B.shape[1] * lump == len(A)


def test_regions_and_inputs_are_dynabs_specifications():
    uav3 = load_config(SUITE / "uav_3d.yaml")
    assert np.array_equal(uav3.domain_lower, [-15, -2.25, -9, -2.25, -7, -2.25])
    assert np.array_equal(uav3.goal, [[[11, -2.25, 1, -2.25, -7, -2.25],
                                       [15, 2.25, 5, 2.25, -3, 2.25]]])
    assert len(uav3.unsafe) == 14 and np.array_equal(uav3.u_upper, [4, 4, 4])
    sh = load_config(SUITE / "shuttle.yaml")
    assert len(sh.unsafe) == 18 and sh.goal_rule == "overlap"  # goal inside no cell
    assert np.allclose(sh.unsafe[9], [[0.1, -0.2, -0.02, -0.02], [1, 0, 0.02, 0.02]])
    b2 = load_config(SUITE / "building_2room.yaml")
    assert np.array_equal(b2.u_lower, [14, 14, 65, 65])  # T_boiler 75 -+ 10
    assert np.allclose(b2.noise.params["cov"], 0.01 * np.eye(4))
    sc = load_config(SUITE / "spacecraft.yaml")
    assert np.allclose(sc.unsafe, [[[-1, 6, -2, -4, -4, -2], [1, 12.4, 2, 4, 4, 2]]])


@pytest.mark.parametrize("name", sorted(DYNABS_STP_PAIRS))
def test_small_models_build_and_stp_pairs_equal_dynabs(name):
    cfg = load_config(SUITE / f"{name}.yaml")
    stp = build_abstraction(cfg, "stp")
    assert stp.actions.n_choices == DYNABS_STP_PAIRS[name]
    # one pair shape on the 4-D model keeps the test short; single cells are always kept
    shapes = {"uav_2d": ((2, 1, 1, 1),)}.get(name, cfg.target_shapes)
    mtp = build_abstraction(cfg.replace(target_shapes=shapes), "mtp")
    # MTP keeps the single cells (targets.singletons): its single-cell choices are the STP pairs
    def single_cell_pairs(ab):
        members = ab.targets.members(ab.actions.choice_action)
        one = (members >= 0).sum(axis=1) == 1
        return set(zip(ab.actions.choice_state[one].tolist(), members[one, 0].tolist()))
    stp_pairs = single_cell_pairs(stp)
    assert len(stp_pairs) == stp.actions.n_choices
    assert single_cell_pairs(mtp) == stp_pairs
    assert mtp.actions.n_choices > stp.actions.n_choices


def _sub_domain(name: str, lower: list[float], upper: list[float]) -> list[tuple[str, object]]:
    """Overrides restricting a suite model to a sub-box of its domain at the SAME cell widths:
    the critical regions clipped to it (those outside dropped), the goal (inside) unchanged."""
    raw = read_config_file(SUITE / f"{name}.yaml")
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    boxes = []
    for box in raw["unsafe"]:
        b_lo, b_hi = np.maximum(box["lower"], lo), np.minimum(box["upper"], hi)
        if np.all(b_lo < b_hi):
            boxes.append({"lower": b_lo.tolist(), "upper": b_hi.tolist()})
    return [("domain.lower", lo.tolist()), ("domain.upper", hi.tolist()), ("unsafe", boxes)]


#: model -> config overrides (``--set`` keys) that keep the closed-loop test short: DynAbs's
#: partition where it takes a second, else fewer cells of the same width around the goal (the
#: full partitions are simulated in benchmarks/suite.py --simulate); one MTP pair shape on
#: the 6-D models and building_2room (the config's pairs along every axis elsewhere).
CLOSED_LOOP: dict[str, list[tuple[str, object]]] = {
    "robot": [],
    "building_1room": [],
    "spacecraft_1d": [],
    "uav_2d": [],
    "shuttle": [],
    # x in [-1, 1], y in [-2, 8.4] (reaching into the critical region y in [8, 12])
    "spacecraft_2d": [*_sub_domain("spacecraft_2d", [-1, -2, -4, -4], [1, 8.4, 4, 4]),
                      ("partition.cells", [5, 13, 5, 5])],
    # the radiator temperatures in 3 cells instead of 9 (the goal spans that whole axis)
    # (one pair shape: with all four, most sampled starts are cells only MTP enables, whose
    # bounds are ~0 at this coarse partition and the check would test little)
    "building_2room": [("partition.cells", [21, 21, 3, 3]),
                       ("targets.shapes", [[2, 1, 1, 1]])],
    # the 10 x 12 x 8 corner of positions around the goal (2 of the 14 obstacles meet it)
    "uav_3d": [*_sub_domain("uav_3d", [5, -2.25, -3, -2.25, -7, -2.25],
                            [15, 2.25, 9, 2.25, 1, 2.25]),
               ("partition.cells", [5, 3, 6, 3, 4, 3]),
               ("targets.shapes", [[2, 1, 1, 1, 1, 1]])],
    # x in [-0.6, 0.6], y in [-1.2, 6.8] (reaching into the critical region), z, v_z in 3 cells
    "spacecraft": [*_sub_domain("spacecraft", [-0.6, -1.2, -1.2, -4, -4, -1.2],
                                [0.6, 6.8, 1.2, 4, 4, 1.2]),
                   ("partition.cells", [3, 10, 3, 5, 5, 3]), ("horizon", 16),
                   ("targets.shapes", [[2, 1, 1, 1, 1, 1]])],
}
#: Trajectories per start and starts per simulation (a seeded sample of the enabled cells).
RUNS, STARTS = 150, 200
#: Pooled check: P(mean rate < mean bound - t) <= exp(-2 t^2 R S) when every bound holds.
POOLED_DELTA = 1e-6


def _check_closed_loop(sim: dict) -> None:
    """No start below its certified bound, per start (Clopper-Pearson, simulate's own verdict)
    and pooled over the starts (Hoeffding: all trajectories are independent)."""
    starts = sim["per_start"]
    assert sim["violations"] == 0, [s for s in starts if s["violation"]][:3]
    bound = np.array([s["bound"] for s in starts])
    rate = np.array([s["rate"] for s in starts])
    slack = np.sqrt(np.log(1 / POOLED_DELTA) / (2 * sim["runs"] * len(starts)))
    assert rate.mean() >= bound.mean() - slack, (rate.mean(), bound.mean(), slack)
    assert bound.mean() > 0.05 and (bound > 0).mean() > 0.5, bound.mean()  # not vacuous


@pytest.mark.slow
@pytest.mark.parametrize("name,method", [(n, m) for n in sorted(CLOSED_LOOP)
                                         for m in ("stp", "mtp")])
def test_closed_loop_finds_no_violated_bound(name, method, tmp_path):
    """Every suite model, STP and MTP (MTP: the interval hull and the exact sub-regions), built,
    solved and simulated through the pipeline: no violated bound."""
    cfg = load_config(SUITE / f"{name}.yaml", [*CLOSED_LOOP[name], ("simulate.starts", STARTS)])
    out = tmp_path / method
    res = run_config(cfg, out, method=method, model="imdp", runs=RUNS, budget=Budget(None))
    assert res["solve"]["reach_fraction"] > 0.15, res["solve"]["reach_fraction"]
    sim = json.loads((out / "simulation.json").read_text())
    assert sim["starts"] >= min(STARTS, 20) and sim.get("lump", 1) == cfg.lump
    _check_closed_loop(sim)
    if method == "mtp":
        hull = np.array(json.loads((out / "solution.json").read_text())["lower"])
        solve_run(out, model="rmdp", budget=Budget(None))
        exact = np.array(json.loads((out / "solution.json").read_text())["lower"])
        assert np.all(exact >= hull - 1e-9)  # the exact sub-regions are never worse
        sim, _ = simulate_run(out, runs=RUNS)
        _check_closed_loop(sim)


def test_the_closed_loop_check_detects_a_small_systematic_excess():
    """The check is not a stub: on synthetic starts whose true probability is the bound it
    passes; 0.03 below every bound (no single start is flagged at 150 runs) it fails."""
    rng = np.random.default_rng(7)
    bound = rng.uniform(0.2, 0.9, STARTS)

    def sim(p):
        k = rng.binomial(RUNS, p)
        return {"runs": RUNS, "violations": 0,
                "per_start": [{"bound": b, "rate": r / RUNS, "violation": False}
                              for b, r in zip(bound, k, strict=True)]}

    _check_closed_loop(sim(bound))
    with pytest.raises(AssertionError):
        _check_closed_loop(sim(bound - 0.03))


@pytest.mark.parametrize("name,method", [("robot", "stp"), ("robot", "mtp"), ("uav_2d", "stp"),
                                         ("building_1room", "mtp")])
def test_candidate_filters_change_no_decision(name, method, monkeypatch):
    """The single-target candidate box (square B_T) and the chunked candidate generation are
    filters only: the same enabled pairs and sub-regions as the plain forward-reachable box in
    one chunk."""
    import mtimdp_cli.enabled_actions as ea
    from mtimdp_cli.abstraction import grid_of, system_of
    from mtimdp_cli.partition import label_cells
    from mtimdp_cli.target_sets import TargetSets

    cfg = load_config(SUITE / f"{name}.yaml")
    grid, system = grid_of(cfg), system_of(cfg)
    lab = label_cells(grid, cfg.goal, cfg.unsafe, cfg.goal_rule)
    targets = TargetSets.for_method(grid, method, cfg.target_shapes, cfg.singletons, cfg.lattice)
    active = ~(lab.goal | lab.unsafe)
    monkeypatch.setattr(ea, "CHUNK_CANDIDATES", 997)
    fast = ea.enabled_actions(grid, system, targets, active)
    monkeypatch.setattr(ea, "CHUNK_CANDIDATES", 10**12)
    monkeypatch.setattr(ea, "_single_target_box", lambda g, s, z0, r, tol, lo, hi: (lo, hi))
    monkeypatch.setattr(ea, "_exact_candidates", lambda s: False)
    plain = ea.enabled_actions(grid, system, targets, active)
    for key in ("choice_state", "choice_action", "sub_ptr", "sub_refs"):
        assert np.array_equal(getattr(fast, key), getattr(plain, key)), key
    assert fast.candidates < plain.candidates  # the box is tighter on these sheared systems


def test_a_run_without_simulate_keeps_the_closed_loop_of_the_same_model():
    """`make bench` (no --simulate) must not drop the suite's simulated figures, and must not
    pin them on a different model."""
    from benchmarks.suite import keep_closed_loop

    sim = {"violations": 0, "starts": 500}
    model = {"enabled_pairs": 1970, "transitions": 19092, "mean_bound": 0.4059}
    new = {**model, "build_s": 0.02}
    keep_closed_loop({**model, "build_s": 0.03, "simulation": sim}, new)
    assert new["simulation"] == sim
    other = {**model, "enabled_pairs": 1971}
    keep_closed_loop({**model, "simulation": sim}, other)
    assert "simulation" not in other
    fresh = {**model, "simulation": {"violations": 1}}
    keep_closed_loop({**model, "simulation": sim}, fresh)
    assert fresh["simulation"] == {"violations": 1}
    keep_closed_loop(None, new)  # nothing measured before
