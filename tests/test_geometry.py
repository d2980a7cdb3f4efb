"""Enabled actions and sub-regions: paper examples, published counts, hand-made and random
instances cross-checked against an independent reference (shapely in 2-D, LP in 3-D)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtimdp_cli.abstraction import build_abstraction, grid_of, system_of
from mtimdp_cli.config import load_config
from mtimdp_cli.enabled_actions import (
    SHRINK,
    cover_and_subregions,
    enabled_actions,
    zonotope_normals,
)
from mtimdp_cli.geometry_check import reference_cover, verify_actions
from mtimdp_cli.partition import Grid, label_cells
from mtimdp_cli.system import LinearSystem
from mtimdp_cli.target_sets import TargetSets

from .conftest import CONFIGS
from .vertex_check import check_and_drop_uncovered


def decide(G, cell_lo, cell_hi, zlo, zhi):
    """Run the fast method on one cell and one list of Pre boxes (z-coordinates)."""
    n = len(cell_lo)
    w = cell_hi - cell_lo
    half_in = w * (0.5 - SHRINK)
    z0 = G @ ((cell_lo + cell_hi) / 2)
    normals = zonotope_normals(np.hstack([np.eye(n), G * half_in]))
    support = np.abs(normals @ (G * half_in)).sum(axis=1)
    cov, used = cover_and_subregions(z0[None], np.abs(G) @ half_in, np.asarray(zlo)[None],
                                     np.asarray(zhi)[None], normals, support, 1e-12)
    return bool(cov[0]), used[0]


def corner_boxes(n, gap_lo=0.45, gap_hi=0.55):
    """One box per vertex of [0,1]^n, each covering its vertex but not the centre."""
    lo, hi = [], []
    for corner in itertools.product([0, 1], repeat=n):
        lo.append([-1.0 if c == 0 else gap_hi for c in corner])
        hi.append([gap_lo if c == 0 else 2.0 for c in corner])
    return np.array(lo), np.array(hi)


@pytest.mark.parametrize("n", [2, 3])
def test_all_vertices_covered_but_centre_is_not(n):
    zlo, zhi = corner_boxes(n)
    G = np.eye(n)
    # every vertex of the cell lies in some box ...
    for v in itertools.product([0.0, 1.0], repeat=n):
        assert np.any(np.all((zlo <= v) & (np.array(v) <= zhi), axis=1))
    covered, _ = decide(G, np.zeros(n), np.ones(n), zlo, zhi)
    assert not covered
    assert not reference_cover(np.zeros(n), np.ones(n), G, zlo, zhi)[0]


def test_3d_tunnel_is_rejected():
    # Four slabs leave a thin tunnel x, y in (0.45, 0.55) through the whole cell along z.
    zlo = np.array([[-1, -1, -1], [0.55, -1, -1], [-1, -1, -1], [-1, 0.55, -1]], float)
    zhi = np.array([[0.45, 2, 2], [2, 2, 2], [2, 0.45, 2], [2, 2, 2]], float)
    covered, used = decide(np.eye(3), np.zeros(3), np.ones(3), zlo, zhi)
    assert not covered
    assert not reference_cover(np.zeros(3), np.ones(3), np.eye(3), zlo, zhi)[0]


@pytest.mark.parametrize("n", [2, 3])
def test_exact_tilings_are_accepted(n):
    # 2^n boxes meeting exactly at the centre: covered, every box a first cover of volume.
    zlo, zhi = corner_boxes(n, 0.5, 0.5)
    covered, used = decide(np.eye(n), np.zeros(n), np.ones(n), zlo, zhi)
    assert covered and used.all()
    ref_cov, ref_used = reference_cover(np.zeros(n), np.ones(n), np.eye(n), zlo, zhi)
    assert ref_cov and ref_used.all()


def test_overlapping_boxes_first_cover_wins():
    # Box 0 covers the left 60 %, box 1 everything: box 1 is first cover of the right 40 % only;
    # box 2 (after a full cover) is never first.
    zlo = np.array([[-1, -1], [-1, -1], [-1, -1]], float)
    zhi = np.array([[0.6, 2], [2, 2], [2, 2]], float)
    covered, used = decide(np.eye(2), np.zeros(2), np.ones(2), zlo, zhi)
    assert covered and used.tolist() == [True, True, False]


def test_sheared_cell_needs_both_boxes():
    # G shears the cell into a parallelogram whose bounding box is NOT covered, but the
    # parallelogram itself is (the corners of the bounding box are outside it).
    G = np.array([[1.0, 1.0], [0.0, 1.0]])
    # image of [0,1]^2: vertices (0,0), (1,0), (1,1), (2,1)
    zlo = np.array([[-0.1, -0.1], [0.9, 0.45]])
    zhi = np.array([[1.1, 0.55], [2.1, 1.1]])
    covered, used = decide(G, np.zeros(2), np.ones(2), zlo, zhi)
    ref = reference_cover(np.zeros(2), np.ones(2), G, zlo, zhi)
    assert covered == ref[0]
    assert used.tolist() == ref[1].tolist()


def test_example1_stp_has_no_action_and_mtp_pairs_split_in_two():
    cfg = load_config(CONFIGS / "example1.yaml")
    stp = build_abstraction(cfg, "stp")
    assert stp.actions.n_choices == 0
    mtp = build_abstraction(cfg, "mtp")
    grid = mtp.grid
    # every non-goal cell but the leftmost column has exactly the pair action
    # {(ix-1, iy-1), (ix, iy-1)}: x - u moves left by u1 in [0,1] and down by u2 in [0.5,1.5]
    assert mtp.actions.n_choices == 49 * 49
    assert np.all(mtp.actions.L == 2)
    ix, iy = grid.multi_index(mtp.actions.choice_state).T
    assert ix.min() == 1 and iy.min() == 1
    refs = mtp.actions.sub_refs.reshape(-1, 2)
    expected = np.stack([grid.flat_index(np.c_[ix - 1, iy - 1]),
                         grid.flat_index(np.c_[ix, iy - 1])], axis=1)
    assert np.array_equal(refs, expected)
    members = mtp.targets.members(mtp.actions.choice_action)
    assert np.array_equal(members, expected)


@pytest.mark.parametrize("cells,stp_any", [(11, False), (15, False), (18, True), (20, True),
                                           (22, True)])
def test_double_integrator_enabled_actions(cells, stp_any):
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(cells, cells))
    assert (build_abstraction(cfg, "stp").actions.n_choices > 0) == stp_any
    assert build_abstraction(cfg, "mtp").actions.n_choices > 0


@pytest.mark.parametrize("cells,pairs,transitions", [(18, 662, 6423), (20, 1355, 13155),
                                                     (22, 1664, 22422)])
def test_paper_table_stp_column(cells, pairs, transitions):
    """Paper-compatible STP (unseen: drop, overlap goal rule, outside state always listed)."""
    cfg = load_config(CONFIGS / "double_integrator_paper.yaml").replace(cells=(cells, cells))
    ab = build_abstraction(cfg, "stp")
    outside_goal = ~ab.labels.goal[ab.actions.choice_state]
    assert int(outside_goal.sum()) == pairs == ab.actions.n_choices
    assert abs(ab.imdp.n_transitions / transitions - 1) < 0.05


def _random_system(draw, n):
    A = np.array(draw(st.lists(st.floats(-1.5, 1.5), min_size=n * n, max_size=n * n)))
    A = A.reshape(n, n) + 0.5 * np.eye(n)
    if abs(np.linalg.det(A)) < 0.2:
        A = A + np.eye(n)
    B = np.diag(draw(st.lists(st.floats(0.3, 2.0), min_size=n, max_size=n)))
    ulo = np.array(draw(st.lists(st.floats(-2, 0), min_size=n, max_size=n)))
    span = np.array(draw(st.lists(st.floats(0.3, 3), min_size=n, max_size=n)))
    return LinearSystem(A=A, B=B, q=np.zeros(n), u_lower=ulo, u_upper=ulo + span)


@st.composite
def systems2(draw):
    return _random_system(draw, 2)


@st.composite
def systems3(draw):
    return _random_system(draw, 3)


def _all_pairs(grid, system, targets, only_touching=False):
    active = np.ones(grid.n_cells, bool)
    actions = enabled_actions(grid, system, targets, active)
    cells = np.repeat(np.arange(grid.n_cells), targets.count)
    tids = np.tile(np.arange(targets.count), grid.n_cells)
    if only_touching:
        # Skip pairs whose target's reference points are all farther than the forward reachable
        # box can go: neither method could cover those (keeps the slow LP reference quick).
        members = targets.members(tids)
        c = grid.centres(np.where(members >= 0, members, 0))
        lo, hi = system.reach_box(grid.centres(cells), np.broadcast_to(grid.width / 2,
                                                                       (len(cells), grid.ndim)))
        near = np.all((c >= lo[:, None] - 1e-9) & (c <= hi[:, None] + 1e-9), axis=-1)
        keep = np.any(near & (members >= 0), axis=1)
        enabled = actions.choice_state * targets.count + actions.choice_action
        assert not np.isin((cells * targets.count + tids)[~keep], enabled).any()
        cells, tids = cells[keep], tids[keep]
    # pairs with a cell vertex plainly outside every Pre set: not enabled, checked from the
    # matrices directly (tests/vertex_check.py); the reference re-decides all the others
    cells, tids = check_and_drop_uncovered(grid, system, targets, actions, cells, tids)
    return verify_actions(grid, system, targets, actions, cells, tids), actions


@settings(max_examples=25, deadline=None)
@given(systems2())
def test_random_2d_instances_match_shapely(system):
    grid = Grid(np.array([-2.0, -2.0]), np.array([2.0, 2.0]), (4, 4))
    targets = TargetSets(grid, ((1, 1), (2, 1), (1, 2), (2, 2)))
    problems, _ = _all_pairs(grid, system, targets)
    assert problems == []


@settings(max_examples=20, deadline=None)  # the vertex check leaves the LP a few pairs each
@given(systems3())
def test_random_3d_instances_match_lp_reference(system):
    grid = Grid(np.array([-1.5, -1.5, -1.5]), np.array([1.5, 1.5, 1.5]), (3, 3, 3))
    targets = TargetSets(grid, ((1, 1, 1), (2, 1, 1), (1, 2, 2)))
    problems, _ = _all_pairs(grid, system, targets, only_touching=True)
    assert problems == []


def test_paper_configs_agree_with_reference_on_all_candidates():
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(11, 11))
    grid, system = grid_of(cfg), system_of(cfg)
    targets = TargetSets.for_method(grid, "mtp", cfg.target_shapes, True)
    labels = label_cells(grid, cfg.goal, cfg.unsafe, cfg.goal_rule)
    active = ~labels.goal
    actions = enabled_actions(grid, system, targets, active)
    assert actions.n_choices > 0
    cells = np.repeat(np.flatnonzero(active), targets.count)
    tids = np.tile(np.arange(targets.count), int(active.sum()))
    cells, tids = check_and_drop_uncovered(grid, system, targets, actions, cells, tids)
    assert verify_actions(grid, system, targets, actions, cells, tids) == []


def _choices_by_anchor(ab):
    """{(cell, family, anchor tuple)} of every enabled choice, from target ids."""
    t = ab.targets
    out = set()
    fam = np.searchsorted(t.family_offsets, ab.actions.choice_action, side="right") - 1
    for cell, f, tid in zip(ab.actions.choice_state, fam, ab.actions.choice_action):
        local = np.unravel_index(tid - t.family_offsets[f], t.anchor_shape(f))
        out.add((int(cell), int(f), tuple(int(v) * int(s) for v, s in zip(local, t.stride))))
    return out


@pytest.mark.slow
def test_lattice_keeps_exactly_the_anchors_on_the_lattice():
    cfg = load_config(CONFIGS / "example1.yaml").replace(cells=(100, 100), singletons=True)
    full = _choices_by_anchor(build_abstraction(cfg, "mtp"))
    coarse_ab = build_abstraction(cfg.replace(lattice=(2, 3)), "mtp")
    coarse = _choices_by_anchor(coarse_ab)
    expected = {c for c in full if c[2][0] % 2 == 0 and c[2][1] % 3 == 0}
    assert coarse == expected and len(coarse) < len(full)
    assert coarse_ab.targets.count < build_abstraction(cfg, "mtp").targets.count


def test_cap_keeps_the_choices_nearest_to_the_goal():
    cfg = load_config(CONFIGS / "example1.yaml").replace(cells=(100, 100), singletons=True)
    full = build_abstraction(cfg, "mtp")
    capped = build_abstraction(cfg.replace(max_per_cell=3), "mtp")
    assert np.bincount(capped.actions.choice_state).max() == 3
    goal = cfg.goal[0]
    for cell in np.unique(full.actions.choice_state)[::97]:  # brute force on a sample of cells
        sel = np.flatnonzero(full.actions.choice_state == cell)
        scored = []
        for c in sel:
            mem = full.targets.members(full.actions.choice_action[[c]])[0]
            centroid = full.grid.centres(mem[mem >= 0]).mean(axis=0)
            gap = np.maximum(np.maximum(goal[0] - centroid, centroid - goal[1]), 0)
            scored.append((float(np.hypot(*gap)), int(full.actions.choice_action[c])))
        want = sorted(a for _, a in sorted(scored)[:3])
        got = capped.actions.choice_action[capped.actions.choice_state == cell].tolist()
        assert got == want


@pytest.mark.parametrize("name,cells", [("double_integrator.yaml", (11, 11)),
                                        ("double_integrator.yaml", (18, 18)),
                                        ("example1.yaml", (50, 50)),
                                        ("triple_integrator.yaml", (16, 16, 13))])
def test_filters_change_no_decision(name, cells, monkeypatch):
    """The cheap filters in front of the elementary-box test are an optimization only: with
    them switched off every enabled action and every sub-region is the same."""
    import mtimdp_cli.enabled_actions as ea

    cfg = load_config(CONFIGS / name).replace(cells=cells)
    if cfg.ndim == 3:  # the same cell size as the shipped config, on a smaller domain
        cfg = cfg.replace(domain_lower=np.full(3, -4.0), domain_upper=np.full(3, 4.0))
    grid, system = grid_of(cfg), system_of(cfg)
    targets = TargetSets.for_method(grid, "mtp", cfg.target_shapes, True)
    active = np.ones(grid.n_cells, bool)
    fast = enabled_actions(grid, system, targets, active)

    def unfiltered(z0, radius, vertices, blo, bhi, normals, support_q, tol, sub=None):
        return ea.cover_and_subregions(z0, radius, blo, bhi, normals, support_q, tol)

    monkeypatch.setattr(ea, "_filtered_cover", unfiltered)
    plain = enabled_actions(grid, system, targets, active)
    assert fast.n_choices > 0
    for field in ("choice_state", "choice_action", "sub_ptr", "sub_refs"):
        assert np.array_equal(getattr(fast, field), getattr(plain, field)), field


@pytest.mark.parametrize("n,p", [(2, 2), (3, 3), (2, 3)])
def test_vertex_check_never_calls_a_covered_pair_uncovered(n, p):
    """tests/vertex_check.py stands in for the reference on the pairs it flags: on random
    systems (square B, and wide B with 3 inputs in 2-D) no enabled pair is flagged and every
    flagged pair the reference re-decides (a sample) is uncovered by it too."""
    from .vertex_check import clearly_uncovered

    rng = np.random.default_rng(10 * n + p)
    grid = Grid(np.full(n, -1.5), np.full(n, 1.5), (4,) * n if n == 2 else (3,) * n)
    targets = TargetSets(grid, ((1,) * n, (2,) + (1,) * (n - 1), (1,) + (2,) * (n - 1)))
    cells = np.repeat(np.arange(grid.n_cells), targets.count)
    tids = np.tile(np.arange(targets.count), grid.n_cells)
    flagged = 0
    for _ in range(6):
        A = rng.uniform(-1.5, 1.5, (n, n)) + 0.5 * np.eye(n)
        A = A + np.eye(n) if abs(np.linalg.det(A)) < 0.2 else A
        B = np.hstack([np.diag(rng.uniform(0.3, 2.0, n)), rng.uniform(-1, 1, (n, p - n))])
        ulo, span = rng.uniform(-2, 0, p), rng.uniform(1, 4, p) / (1 + p - n)
        system = LinearSystem(A=A, B=B, q=np.zeros(n), u_lower=ulo, u_upper=ulo + span)
        assert system.square == (p == n)
        actions = enabled_actions(grid, system, targets, np.ones(grid.n_cells, bool))
        out = clearly_uncovered(grid, system, targets, cells, tids)
        enabled = np.isin(cells * targets.count + tids,
                          actions.choice_state * targets.count + actions.choice_action)
        assert not (out & enabled).any()
        sample = rng.choice(np.flatnonzero(out), 8, replace=False)
        assert verify_actions(grid, system, targets, actions, cells[sample], tids[sample]) == []
        flagged += len(sample)
    assert flagged == 48
