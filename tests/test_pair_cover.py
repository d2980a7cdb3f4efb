"""The closed-form two-box union test and the exact candidate anchors (MTP on the
4-D/6-D suite): cross-checked against scipy's LP, the elementary-box test they replace and the
independent reference of :mod:`geometry_check` (shapely in 2-D, LP polytope difference above)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import mtimdp_cli.enabled_actions as ea
from mtimdp_cli.abstraction import build_abstraction, grid_of, system_of
from mtimdp_cli.config import load_config
from mtimdp_cli.enabled_actions import (
    SHRINK,
    cover_and_subregions,
    enabled_actions,
    zonotope_normals,
)
from mtimdp_cli.geometry_check import reference_cover, verify_actions
from mtimdp_cli.pair_cover import greedy_tables, knapsack_max, pair_cover
from mtimdp_cli.partition import Grid, label_cells
from mtimdp_cli.solvers.bundled import solve
from mtimdp_cli.system import LinearSystem
from mtimdp_cli.target_sets import TargetSets

from .conftest import CONFIGS
from .vertex_check import check_and_drop_uncovered

SUITE = CONFIGS / "dynabs"


def _matrix(draw, n, lo=-1.5, hi=1.5):
    return np.array(draw(st.lists(st.floats(lo, hi), min_size=n * n, max_size=n * n))).reshape(n, n)


@settings(max_examples=60, deadline=None)
@given(st.data(), st.integers(1, 5))
def test_greedy_knapsack_equals_linprog(data, n):
    M = _matrix(data.draw, n)
    if data.draw(st.booleans()):  # integer entries: zero rows, ties between ratios
        M = np.round(M)
    M[np.abs(M) < 1e-3] = 0.0  # HiGHS, the reference, drops coefficients below 1e-9
    tables = greedy_tables(M)
    h = data.draw(st.integers(0, 2 * n - 1))
    a = (1.0 if h % 2 == 0 else -1.0) * M[h // 2]
    top = np.abs(a).sum()
    beta = data.draw(st.floats(-top - 1, top)) if top > 0 else -1.0
    got = knapsack_max(tables, np.array([h]), np.array([beta]))[0]
    for o in range(2 * n):
        c = (1.0 if o % 2 == 0 else -1.0) * M[o // 2]
        res = linprog(-c, A_ub=-a[None], b_ub=[-beta], bounds=[(-1, 1)] * n, method="highs",
                      options={"primal_feasibility_tolerance": 1e-10,
                               "dual_feasibility_tolerance": 1e-10})
        assert res.status == 0
        assert got[o] == pytest.approx(-res.fun, abs=1e-8), (h, o)


def _cell(G):
    n = len(G)
    half_in = np.full(n, 0.5 - SHRINK)
    M = G * half_in
    normals = zonotope_normals(np.hstack([np.eye(n), M]))
    return M, np.abs(G) @ half_in, normals, np.abs(normals @ M).sum(axis=1)


def _both(G, blo, bhi):
    """(closed form, elementary box test) on the cell [0, 1]^n and boxes (P, 2, n)."""
    M, radius, normals, support = _cell(G)
    z0 = np.broadcast_to(G @ np.full(len(G), 0.5), (len(blo), len(G)))
    tol = 1e-12 * (1 + np.abs(z0).max() + radius.max())
    fast = pair_cover(z0, radius, blo, bhi, greedy_tables(M), normals, support, tol)
    slow = cover_and_subregions(z0, radius, blo, bhi, normals, support, tol)
    return fast, slow


@st.composite
def pair_instances(draw, n):
    G = _matrix(draw, n) + draw(st.sampled_from([0.0, 1.0, 2.0])) * np.eye(n)
    if draw(st.booleans()):
        G = np.round(G * 2) / 2  # structured: faces of P parallel to or on faces of boxes
    if abs(np.linalg.det(G)) < 0.05:  # a flat cell: see test_flat_cells_are_decided_as_sets
        G = G + 3 * np.eye(n)
    z0 = G @ np.full(n, 0.5)
    radius = np.abs(G) @ np.full(n, 0.5)
    grid_q = draw(st.booleans())  # snap corners to quarters: touching boxes and shared faces

    def vec(lo, hi):
        v = np.array(draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n)))
        return np.round(v * 4) / 4 if grid_q else v

    c1 = z0 + vec(-1, 1) * radius
    w = np.maximum(vec(0.3, 1.5) * radius, 0.05)
    k = draw(st.integers(0, n - 1))
    delta = np.zeros(n)
    delta[k] = draw(st.sampled_from([-1.0, 1.0])) * (vec(0.5, 2.5) * w)[k]
    if draw(st.booleans()):
        delta = delta + vec(-0.3, 0.3) * w
    blo = np.stack([c1 - w, c1 + delta - w])
    bhi = np.stack([c1 + w, c1 + delta + w])
    return G, blo, bhi


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 3, 4])
def test_closed_form_equals_elementary_boxes_and_reference(n):
    @settings(max_examples=40 if n < 4 else 15, deadline=None)
    @given(pair_instances(n))
    def check(inst):
        G, blo, bhi = inst
        (cf, uf), (ce, ue) = _both(G, blo[None], bhi[None])
        assert cf[0] == ce[0]
        assert not cf[0] or uf[0].tolist() == ue[0].tolist()
        rc, ru = reference_cover(np.zeros(n), np.ones(n), G, blo, bhi)
        assert cf[0] == rc
        assert not rc or uf[0].tolist() == ru.tolist()

    check()


def test_many_random_pairs_at_once_agree_with_the_elementary_test():
    rng = np.random.default_rng(7)
    for n in (2, 3, 4):
        G = rng.normal(size=(n, n)) + np.eye(n)
        M, radius, _, _ = _cell(G)
        z0 = G @ np.full(n, 0.5)
        P = 3000 if n < 4 else 800
        w = radius * rng.uniform(0.7, 1.3, (P, n))
        c1 = z0 + rng.uniform(-1, 1, (P, n)) * (1.2 * radius - w)
        delta = np.zeros((P, n))
        k = rng.integers(0, n, P)
        delta[np.arange(P), k] = rng.uniform(0.3, 2.0, P) * w[np.arange(P), k]
        delta *= rng.choice([-1, 1], (P, 1))
        blo = np.stack([c1 - w, c1 + delta - w], 1)
        bhi = np.stack([c1 + w, c1 + delta + w], 1)
        (cf, uf), (ce, ue) = _both(G, blo, bhi)
        assert cf.sum() >= 15 and (~cf).sum() >= 15  # both outcomes occur
        assert np.array_equal(cf, ce)
        assert np.array_equal(uf[cf], ue[ce])
        assert uf[cf].all(axis=1).any() and (~uf[cf].all(axis=1)).any()


# Hand-built edge cases on the unit cell (G = I: P is the cell [0, 1]^2 itself, shrunk by
# SHRINK), and a sheared one. Expected (covered, used) worked out by hand.
EDGE = {
    # K1, K2 meet exactly on x = 0.5 inside the cell: an exact tiling.
    "touching at x = 0.5": (np.eye(2), [[-1, -1], [0.5, -1]], [[0.5, 2], [2, 2]],
                            True, [True, True]),
    # The cell's right face lies exactly on K1's right facet: K1 alone covers it.
    "cell face on K1's facet": (np.eye(2), [[0, 0], [1, 0]], [[1, 1], [2, 1]],
                                True, [True, False]),
    # K2 covers the cell, K1 touches it only along its left face: K2 is the only sub-region.
    "K1 touches the cell": (np.eye(2), [[-1, 0], [0, 0]], [[0, 1], [1, 1]], True,
                            [False, True]),
    # Identical Pre sets: the first one takes the whole cell.
    "identical boxes": (np.eye(2), [[0, 0], [0, 0]], [[1, 1], [1, 1]], True, [True, False]),
    # A gap of 1e-3 between them along x: not covered.
    "gap of 1e-3": (np.eye(2), [[-1, -1], [0.5005, -1]], [[0.4995, 2], [2, 2]], False, None),
    # A gap far below the documented tolerance (SHRINK of a cell): covered.
    "gap of 1e-14": (np.eye(2), [[-1, -1], [0.5 + 5e-15, -1]], [[0.5 - 5e-15, 2], [2, 2]],
                     True, [True, True]),
    # K2 continues K1 to the right but is lower: the top-right corner of the cell is bare.
    "corner left bare": (np.eye(2), [[-1, -1], [0.5, -1]], [[0.5, 2], [2, 0.9]], False, None),
    # Sheared cell (parallelogram (0,0), (1,0), (2,1), (1,1)): its bounding box pokes out of the
    # union at two corners, the parallelogram itself does not.
    "sheared, bounding box not covered": (np.array([[1.0, 1.0], [0.0, 1.0]]),
                                          [[-0.1, -0.1], [0.45, 0.45]],
                                          [[1.6, 0.55], [2.1, 1.1]], True, [True, True]),
    # The same with K1 narrower: the point x = (0, 0.6), z = (0.6, 0.6), is in neither.
    "sheared, not covered": (np.array([[1.0, 1.0], [0.0, 1.0]]), [[-0.1, -0.1], [0.9, 0.45]],
                             [[1.1, 0.55], [2.1, 1.1]], False, None),
}


@pytest.mark.parametrize("name", list(EDGE))
def test_edge_cases(name):
    G, lo, hi, covered, used = EDGE[name]
    blo, bhi = np.array(lo, float)[None], np.array(hi, float)[None]
    (cf, uf), (ce, ue) = _both(G, blo, bhi)
    assert bool(cf[0]) == covered == bool(ce[0])
    rc, ru = reference_cover(np.zeros(2), np.ones(2), G, blo[0], bhi[0])
    assert rc == covered
    if covered:
        assert uf[0].tolist() == used == ue[0].tolist() == ru.tolist()


def test_flat_cells_are_decided_as_sets():
    # G singular (the config refuses a singular A^T; the test itself must not misfire): P is a
    # segment; the elementary-box test sees no interior, the closed form tests the segment.
    G = np.array([[1.0, 1.0], [1.0, 1.0]])
    blo = np.array([[[-5, -5], [0.5, 0.5]]])
    bhi = np.array([[[0.9, 0.9], [5, 5]]])  # covers the segment z = (t, t), t in [0, 2]
    (cf, _), _ = _both(G, blo, bhi)
    assert cf[0]
    (cf, _), _ = _both(G, blo, bhi + np.array([[0, 0], [-3.5, 0]]))  # ends at z_1 = 1.5
    assert not cf[0]


# -- the whole enabled-actions stage: every pair of small grids ---------------------------------
def _random_system(draw, n, width):
    """A = I + shear, B (sheared) diagonal, and U of 0.9 to 1.6 times the size of a cell's
    image in the Pre coordinates: single cells and pairs both get enabled, with one and with
    two sub-regions."""
    A = np.eye(n) + 0.4 * _matrix(draw, n, -1, 1)
    if abs(np.linalg.det(A)) < 0.2:
        A = A + np.eye(n)
    B = np.diag(draw(st.lists(st.floats(0.5, 1.5), min_size=n, max_size=n)))
    if draw(st.booleans()):
        B = B + 0.3 * _matrix(draw, n, -1, 1)
        if abs(np.linalg.det(B)) < 0.1:
            B = B + np.eye(n)
    radius = np.abs(np.linalg.solve(B, A)) @ (width / 2)
    span = 2 * radius * np.array(draw(st.lists(st.floats(0.9, 1.6), min_size=n, max_size=n)))
    ulo = -span / 2 + span * np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=n,
                                                    max_size=n)))
    return LinearSystem(A=A, B=B, q=np.zeros(n), u_lower=ulo, u_upper=ulo + span)


def _old_way(monkeypatch, grid, system, targets, active):
    """The elementary-box test on the forward-reachable candidates (the previous algorithm)."""
    with monkeypatch.context() as mp:
        mp.setattr(ea, "_closed_form_pairs", lambda s: False)
        mp.setattr(ea, "_exact_candidates", lambda s: False)
        return enabled_actions(grid, system, targets, active)


def _same(a, b):
    for key in ("choice_state", "choice_action", "sub_ptr", "sub_refs"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key


def _reference_pairs(grid, system, targets, active, sample=300, seed=0):
    """Every candidate pair of the new generator, plus ``sample`` random pairs (nothing that is
    not a candidate is enabled), for the slow reference."""
    cells = np.flatnonzero(active)
    G = system.G
    half_in = grid.width * (0.5 - SHRINK)
    centre = grid.centres(cells)
    z0 = centre @ G.T
    radius = np.abs(G) @ half_in
    tol = ea.numerical_zero(float(np.abs(z0).max()), radius)
    boxes = ea.index_boxes(grid, system, centre, z0, radius, tol)
    cs, ts = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for f in range(len(targets.shapes)):
        a_lo, a_hi = ea.anchor_box(grid, targets, f, boxes)
        for owner, anchors, _ in ea.candidate_anchors(grid, system, targets, f, z0, radius,
                                                      tol, a_lo, a_hi):
            cs.append(cells[owner])
            ts.append(targets.ids(f, anchors))
    rng = np.random.default_rng(seed)
    cs.append(rng.choice(cells, sample))
    ts.append(rng.integers(0, targets.count, sample))
    return np.concatenate(cs), np.concatenate(ts)


GRIDS = {2: (5, 5), 3: (4, 3, 3), 4: (3, 3, 2, 2)}


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 3, 4])
def test_every_pair_of_small_grids_equals_elementary_and_reference(n, monkeypatch):
    """Closed form + exact candidates = elementary test on the reachable box, on every pair;
    and = the LP / shapely reference on every candidate and on random other pairs."""
    cells = GRIDS[n]
    grid = Grid(np.full(n, -1.5), np.full(n, 1.5), cells)
    shapes = tuple(tuple(2 if i == k else 1 for i in range(n)) for k in range(n))
    targets = TargetSets(grid, ((1,) * n,) + shapes)
    active = np.ones(grid.n_cells, bool)
    seen = []

    @settings(max_examples={2: 20, 3: 6, 4: 4}[n], deadline=None, derandomize=True)  # seen > 0
    @given(st.data())
    def check(data):
        system = _random_system(data.draw, n, grid.width)
        new = enabled_actions(grid, system, targets, active)
        _same(new, _old_way(monkeypatch, grid, system, targets, active))
        c, t = _reference_pairs(grid, system, targets, active, sample=100)
        # a cell vertex plainly outside every Pre set: not enabled (checked from the matrices);
        # the reference re-decides the others
        c, t = check_and_drop_uncovered(grid, system, targets, new, c, t)
        assert verify_actions(grid, system, targets, new, c, t) == []
        seen.append(int(np.sum(new.L == 2)))

    check()
    assert sum(seen) > 0  # two-cell sub-partitions occurred


@pytest.mark.slow
def test_shuttle_small_partition_every_pair(monkeypatch):
    # The shuttle's cell size (0.1, 0.1, 0.01, 0.01) on a smaller part of its domain: 144
    # cells, ~25,000 enabled choices, pairs with one and with two sub-regions.
    cfg = load_config(SUITE / "shuttle.yaml").replace(
        cells=(4, 4, 3, 3), domain_lower=np.array([-0.2, -0.4, -0.015, -0.015]),
        domain_upper=np.array([0.2, 0.0, 0.015, 0.015]))
    grid, system = grid_of(cfg), system_of(cfg)
    targets = TargetSets.for_method(grid, "mtp", cfg.target_shapes, True)
    assert len(targets.shapes) == 5
    active = np.ones(grid.n_cells, bool)
    new = enabled_actions(grid, system, targets, active)
    assert new.n_choices > 500 and np.any(new.L == 2) and np.any(new.L == 1)
    assert np.any(new.choice_action >= targets.family_offsets[1])  # pairs are enabled
    _same(new, _old_way(monkeypatch, grid, system, targets, active))
    c, t = _reference_pairs(grid, system, targets, active, sample=200)
    c, t = check_and_drop_uncovered(grid, system, targets, new, c, t)
    sel = np.random.default_rng(1).permutation(len(c))[:300]  # the LP reference is slow
    assert verify_actions(grid, system, targets, new, c[sel], t[sel]) == []


@pytest.mark.slow
@pytest.mark.parametrize("name,cells,domain", [
    ("shuttle", (12, 8, 3, 3), None),
    ("building_2room", (9, 9, 5, 5), None),
    # the UAV's cells (2, 1.5, 2, 1.5) on a part of its domain that holds the goal and a part
    # of the obstacle (its whole 7 x 4 x 7 x 4 partition took the elementary test ~30 s)
    ("uav_2d", (5, 4, 5, 2), ([-3, -3, -3, 0], [7, 3, 7, 3]))])
def test_suite_models_same_decisions_as_the_elementary_test(name, cells, domain, monkeypatch):
    cfg = load_config(SUITE / f"{name}.yaml").replace(cells=cells)
    if domain:
        cfg = cfg.replace(domain_lower=np.array(domain[0], float),
                          domain_upper=np.array(domain[1], float))
        assert np.allclose(grid_of(cfg).width, grid_of(load_config(SUITE / f"{name}.yaml")).width)
    grid, system = grid_of(cfg), system_of(cfg)
    lab = label_cells(grid, cfg.goal, cfg.unsafe, cfg.goal_rule)
    targets = TargetSets.for_method(grid, "mtp", cfg.target_shapes, True)
    active = ~(lab.goal | lab.unsafe)
    assert not domain or (lab.goal.any() and lab.unsafe.any())  # the part keeps both
    new = enabled_actions(grid, system, targets, active)
    old = _old_way(monkeypatch, grid, system, targets, active)
    assert np.any(new.L == 2)
    _same(new, old)
    assert new.candidates < old.candidates / 5
    assert sum(ea.count_candidates(grid, system, targets, active).pairs) == new.candidates
    # the candidates alone (elementary test on them) decide the same as well
    with monkeypatch.context() as mp:
        mp.setattr(ea, "_closed_form_pairs", lambda s: False)
        _same(enabled_actions(grid, system, targets, active), old)


def test_mtp_value_is_never_below_stp():
    """MTP's model contains STP's (singletons included, the same reference rows), so its
    certified value is at least STP's in every cell (hull and exact rmdp)."""
    cfg = load_config(SUITE / "uav_2d.yaml")
    stp = build_abstraction(cfg, "stp")
    mtp = build_abstraction(cfg, "mtp")
    assert mtp.actions.n_choices > stp.actions.n_choices
    K = cfg.task_horizon.lumped
    for model in ("imdp", "rmdp"):
        vs = solve(stp.imdp, K, model=model).lower
        vm = solve(mtp.imdp, K, model=model).lower
        assert vs.max() > 0.1
        assert np.all(vm >= vs - 1e-12), model
