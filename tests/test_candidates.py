"""The candidate generation of square systems (enabled_actions.candidate_anchors): the grouped
template query against a brute-force filter, the product over decoupled blocks against one
template, and the count of the build estimate against the generated candidates."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mtimdp_cli.enabled_actions as ea
from mtimdp_cli.abstraction import grid_of, system_of
from mtimdp_cli.config import load_config
from mtimdp_cli.partition import label_cells
from mtimdp_cli.target_sets import TargetSets

from .conftest import CONFIGS

SUITE = CONFIGS / "dynabs"


def _pairs(gen) -> set[tuple]:
    out = set()
    for own, k, *_ in gen:
        if len(own):
            out.update(zip(own.tolist(), map(tuple, k.reshape(len(own), -1).tolist())))
    return out


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 4), st.sampled_from([3, 50, 10**9]),
       st.booleans())
def test_template_query_is_the_brute_force_filter(seed, n, chunk, lattice):
    """Every (cell, offset) with |Dt_k - resid_p| <= kr on all axes, and nothing else, whatever
    the chunk size; residues on a lattice (few distinct values, big groups, values on the
    boundary of the boxes) and random ones."""
    rng = np.random.default_rng(seed)
    T, C = int(rng.integers(1, 60)), int(rng.integers(1, 40))
    Dt = rng.integers(-6, 7, (T, n)) * 0.5 if lattice else rng.normal(size=(T, n)) * 2
    kr = rng.uniform(0.2, 2.0, n)
    resid = rng.integers(-4, 5, (C, n)) * 0.25 if lattice else rng.normal(size=(C, n))
    if lattice:  # exact ties with the query boxes' faces
        kr = np.round(kr * 4) / 4 + 0.25
        resid = resid + rng.choice([0.0, 1e-13, -1e-13], (C, n))
    mp = pytest.MonkeyPatch()
    mp.setattr(ea, "CHUNK_CANDIDATES", chunk)
    try:
        got = _pairs(ea._template_query(ea._Groups.of(Dt, kr, resid)))
        groups = ea._Groups.of(Dt, kr, resid)
    finally:
        mp.undo()
    ok = np.all(np.abs(Dt[None] - resid[:, None]) <= kr, axis=-1)  # (C, T), the exact test
    p, k = np.nonzero(ok)
    assert got == set(zip(p.tolist(), ((x,) for x in k.tolist())))
    assert groups.cost >= ok.sum()


def test_components_of_a_permuted_block_diagonal_matrix():
    M = np.zeros((5, 5))
    M[np.ix_([0, 3], [1, 4])] = [[1.0, 2.0], [3.0, 4.0]]
    M[np.ix_([1, 4], [0, 2])] = [[5.0, 0.0], [6.0, 7.0]]
    M[2, 3] = 8.0
    got = [(R.tolist(), V.tolist()) for R, V in ea._components(M)]
    assert got == [([1, 4], [0, 2]), ([0, 3], [1, 4]), ([2], [3])]
    assert len(ea._components(np.ones((3, 3)))) == 1
    Z = np.eye(3)
    Z[2, 2] = 0.0  # a zero row and column: no block structure claimed
    assert [(R.tolist(), V.tolist()) for R, V in ea._components(Z)] == [([0, 1, 2], [0, 1, 2])]


def _stage(name, method, cells=None):
    cfg = load_config(SUITE / f"{name}.yaml")
    cfg = cfg.replace(cells=cells) if cells else cfg
    grid, system = grid_of(cfg), system_of(cfg)
    lab = label_cells(grid, cfg.goal, cfg.unsafe, cfg.goal_rule)
    targets = TargetSets.for_method(grid, method, cfg.target_shapes, cfg.singletons, cfg.lattice)
    cells = np.flatnonzero(~(lab.goal | lab.unsafe))
    G = system.G
    radius = np.abs(G) @ (grid.width * (0.5 - ea.SHRINK))
    centre = grid.centres(cells)
    z0 = centre @ G.T
    tol = ea.numerical_zero(float(np.abs(z0).max()), radius)
    boxes = ea.index_boxes(grid, system, centre, z0, radius, tol)
    return grid, system, targets, z0, radius, tol, boxes


def _anchor_pairs(stage, f):
    grid, system, targets, z0, radius, tol, boxes = stage
    a_lo, a_hi = ea.anchor_box(grid, targets, f, boxes)
    return _pairs(ea.candidate_anchors(grid, system, targets, f, z0, radius, tol, a_lo, a_hi))


@pytest.mark.parametrize("name,cells", [("uav_2d", None), ("spacecraft", (7, 13, 3, 3, 3, 3)),
                                        ("uav_3d", (9, 3, 5, 3, 5, 3))])
def test_block_product_equals_one_template(name, cells, monkeypatch):
    """Decoupled axes (double integrators; the spacecraft's out-of-plane axis): the product of
    the blocks' anchors is the set the one template of all axes gives, family by family; and
    candidate_counts counts it per cell."""
    stage = _stage(name, "mtp", cells)
    grid, system, targets, z0, radius, tol, boxes = stage
    D = np.linalg.solve(system.B, np.diag(grid.width))
    assert len(ea._components(D)) == {"uav_2d": 2, "uav_3d": 3, "spacecraft": 2}[name]
    seen = 0
    for f in range(len(targets.shapes)):
        blocks = _anchor_pairs(stage, f)
        seen += len(blocks)
        a_lo, a_hi = ea.anchor_box(grid, targets, f, boxes)
        counts, _ = ea.candidate_counts(grid, system, targets, f, z0, radius, tol, a_lo, a_hi,
                                        np.inf)
        assert np.array_equal(counts, np.bincount([p for p, _ in blocks], minlength=len(z0)))
        with monkeypatch.context() as mp:
            mp.setattr(ea, "_components", lambda M: [(np.arange(len(M)), np.arange(len(M)))])
            one = _anchor_pairs(stage, f)
            c1, _ = ea.candidate_counts(grid, system, targets, f, z0, radius, tol, a_lo, a_hi,
                                        np.inf)
        assert blocks == one
        assert np.array_equal(c1, counts)
        # more than the limit: not counted (the estimate then takes the boxes' points)
        capped = ea.candidate_counts(grid, system, targets, f, z0, radius, tol, a_lo, a_hi, 0)
        assert counts.sum() == 0 or capped is None
    assert seen > 1000


def test_estimate_falls_back_to_the_boxes_beyond_the_count_limit(monkeypatch):
    stage = _stage("uav_2d", "mtp")
    grid, system, targets, *_ = stage
    lab = label_cells(grid, *(lambda c: (c.goal, c.unsafe, c.goal_rule))(
        load_config(SUITE / "uav_2d.yaml")))
    active = ~(lab.goal | lab.unsafe)
    exact = ea.count_candidates(grid, system, targets, active)
    monkeypatch.setattr(ea, "COUNT_EXACT_MAX", 0)
    boxed = ea.count_candidates(grid, system, targets, active)
    assert sum(exact.pairs) == ea.enabled_actions(grid, system, targets, active).candidates
    assert all(b > e > 0 for b, e in zip(boxed.pairs, exact.pairs))  # an upper bound
