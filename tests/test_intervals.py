"""Offset histogram vs brute-force counting, unseen-cell rules, MTP hulls, row feasibility."""

from __future__ import annotations

import numpy as np
import pytest

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config
from mtimdp_cli.intervals import offset_counts, pac_bounds, reference_rows
from mtimdp_cli.partition import Grid

from .conftest import CONFIGS

BETA = 1e-6


def brute_force_rows(grid, samples, refs, window):
    """Count, for every reference cell and successor, the samples with c + w in that cell."""
    Z = len(samples)
    out = {}
    for j in refs:  # deliberately plain loops: the independent computation
        c = grid.centres(np.array([j]))[0]
        dest = grid.locate(c + samples)
        J = grid.multi_index(np.array([j]))[0]
        row = {}
        for k in range(grid.n_cells):
            d = grid.multi_index(np.array([k]))[0] - J
            if np.all((d >= window[:, 0]) & (d <= window[:, 1])):
                row[k] = int((dest == k).sum())
        row[grid.sink] = Z - sum(row.values())
        out[int(j)] = row
    return out


@pytest.mark.parametrize("rule", ["window", "drop"])
def test_histogram_rows_equal_brute_force(rule):
    rng = np.random.default_rng(7)
    grid = Grid(np.array([0.0, 0.0]), np.array([5.0, 2.0]), (5, 4))
    samples = rng.normal(0, [0.9, 0.4], size=(3000, 2))
    window = np.array([[-1, 1], [-2, 2]]) if rule == "window" else None
    oc = offset_counts(samples, grid, rule, window, pilot=0, margin=0)
    refs = np.arange(grid.n_cells)
    rows = reference_rows(grid, oc, refs, BETA)
    bf = brute_force_rows(grid, samples, refs, oc.window)
    for r, j in enumerate(refs):
        seg = slice(rows.row_ptr[r], rows.row_ptr[r + 1])
        cols = rows.cols[seg]
        expect = {k: v for k, v in bf[int(j)].items()
                  if rule == "window" or v > 0 or k == grid.sink}
        assert cols.tolist() == sorted(expect)
        counts = np.array([expect[k] for k in cols])
        lo, hi = pac_bounds(oc.Z - counts, oc.Z, BETA)
        assert np.array_equal(rows.lo[seg], lo) and np.array_equal(rows.hi[seg], hi)
        assert rows.lo[seg].sum() <= 1 <= rows.hi[seg].sum()


def test_unseen_offsets_in_the_window_keep_a_positive_upper_bound():
    grid = Grid(np.array([0.0]), np.array([10.0]), (10,))
    samples = np.zeros((500, 1))  # every sample at offset 0
    oc = offset_counts(samples, grid, "window", np.array([[-2, 2]]), pilot=0, margin=0)
    rows = reference_rows(grid, oc, np.array([5]), BETA)
    assert rows.cols.tolist() == [3, 4, 5, 6, 7, grid.sink]
    h0 = 1 - (BETA / (2 * 500)) ** (1 / 500)
    unseen = [0, 1, 3, 4]
    assert np.allclose(rows.hi[unseen], h0, rtol=1e-9) and np.all(rows.lo[unseen] == 0)
    # the paper's rule drops them: only the seen cell and the outside state remain
    drop = reference_rows(grid, offset_counts(samples, grid, "drop", None, 0, 0),
                          np.array([5]), BETA)
    assert drop.cols.tolist() == [5, grid.sink]


def test_pilot_samples_choose_the_window_and_are_not_counted():
    grid = Grid(np.array([0.0, 0.0]), np.array([4.0, 4.0]), (4, 4))
    rng = np.random.default_rng(3)
    samples = rng.normal(0, 0.3, size=(2000, 2))
    oc = offset_counts(samples, grid, "window", None, pilot=300, margin=1)
    pilot_off = np.floor(samples[:300] / grid.width + 0.5)
    assert oc.Z == 1700 and oc.pilot == 300
    assert oc.window[:, 0].tolist() == (pilot_off.min(0) - 1).tolist()
    assert oc.window[:, 1].tolist() == (pilot_off.max(0) + 1).tolist()
    assert oc.counts.sum() + oc.outside_window == 1700


def test_mtp_hull_is_min_lo_max_hi_of_the_sub_regions():
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(11, 11))
    ab = build_abstraction(cfg, "mtp")
    m, rows = ab.imdp, ab.rows
    ref_row = {int(r): i for i, r in enumerate(rows.refs)}
    checked = 0
    for c in np.flatnonzero(ab.actions.L > 1)[:200]:
        subs = ab.actions.sub_refs[ab.actions.sub_ptr[c]:ab.actions.sub_ptr[c + 1]]
        per = []
        for ref in subs:
            r = ref_row[int(ref)]
            seg = slice(rows.row_ptr[r], rows.row_ptr[r + 1])
            per.append(dict(zip(rows.cols[seg].tolist(), zip(rows.lo[seg], rows.hi[seg]))))
        succ = sorted(set().union(*per))
        lo = [min(p[s][0] if s in p else 0.0 for p in per) for s in succ]
        hi = [max(p[s][1] for p in per if s in p) for s in succ]
        r = m.choice_row[c]
        seg = slice(m.row_ptr[r], m.row_ptr[r + 1])
        assert m.cols[seg].tolist() == succ
        assert m.lo[seg].tolist() == lo and m.hi[seg].tolist() == hi
        checked += 1
    assert checked > 50


@pytest.mark.parametrize("name", ["example1.yaml", "double_integrator.yaml",
                                  "double_integrator_paper.yaml"])
def test_every_row_is_feasible_and_confidence_is_reported(name):
    ab = build_abstraction(load_config(CONFIGS / name))
    m = ab.imdp
    row = np.repeat(np.arange(m.n_rows), m.row_lengths)
    assert np.all(np.bincount(row, m.lo, m.n_rows) <= 1 + 1e-12)
    assert np.all(np.bincount(row, m.hi, m.n_rows) >= 1 - 1e-12)
    assert 0 < ab.alpha_union < ab.alpha_paper
    assert ab.alpha_paper == pytest.approx(ab.config.beta * ab.grid.n_cells * ab.targets.count
                                           * ab.L_max)
    assert ab.alpha_union == pytest.approx(ab.config.beta * ab.rows.events)


def test_hull_rows_do_not_depend_on_the_chunking(monkeypatch):
    import mtimdp_cli.abstraction as abstraction

    cfg = load_config(CONFIGS / "example1.yaml")
    whole = build_abstraction(cfg).imdp
    monkeypatch.setattr(abstraction, "HULL_CHUNK", 500)  # many chunks
    assert build_abstraction(cfg).imdp.same_as(whole)
