"""Models known only to a set: intervals robust to a box of successor means, checked against
brute-force counts, the true Gaussian probabilities of every model in the set, and closed loops
that run the true system."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config, parse_config, read_config_file
from mtimdp_cli.errors import ConfigError
from mtimdp_cli.intervals import reference_rows, robust_rows
from mtimdp_cli.noise import step_samples
from mtimdp_cli.partition import Grid
from mtimdp_cli.uncertainty import ModelSet, group_boxes, lumped_vertices, mean_boxes

ROOT = Path(__file__).resolve().parents[1]
UNCERTAIN = ROOT / "configs" / "double_integrator_uncertain.yaml"
#: Every shipped config with exactly known means (the paper's drop rule has no robust form).
SHIPPED = sorted(str(p.relative_to(ROOT / "configs").with_suffix(""))
                 for p in [*(ROOT / "configs").glob("*.yaml"),
                           *(ROOT / "configs" / "dynabs").glob("*.yaml")]
                 if "rule: drop" not in p.read_text() and "models:" not in p.read_text())


@pytest.mark.parametrize("name", SHIPPED)
def test_a_point_mean_set_gives_the_exact_rows_bit_for_bit(name):
    """The rows of 400 reference cells (any cell can be one; the rows do not depend on the
    actions), from the config's own samples and window."""
    from mtimdp_cli.abstraction import grid_of
    from mtimdp_cli.config import pilot_size
    from mtimdp_cli.intervals import offset_counts
    from mtimdp_cli.lumping import lumped_samples

    cfg = load_config(ROOT / "configs" / f"{name}.yaml")
    grid = grid_of(cfg)
    samples = lumped_samples(step_samples(cfg.noise, cfg.ndim, cfg.lump), cfg.A, cfg.lump)
    pilot = pilot_size(len(samples)) if cfg.pilot is None else cfg.pilot
    oc = offset_counts(samples, grid, cfg.unseen, cfg.window, pilot, cfg.margin)
    rng = np.random.default_rng(0)
    refs = np.sort(rng.choice(grid.n_cells, min(grid.n_cells, 400), replace=False))
    exact = reference_rows(grid, oc, refs, cfg.beta)
    zero = np.zeros((1, cfg.ndim))
    rows = robust_rows(grid, oc, samples[oc.pilot:], refs, np.zeros(len(refs), np.int64), zero,
                       zero, cfg.beta)
    for key in ("row_ptr", "cols", "lo", "hi"):
        assert np.array_equal(getattr(rows, key), getattr(exact, key)), key
    assert rows.events == exact.events


def test_a_config_without_a_model_set_builds_the_paper_rows():
    cfg = load_config(ROOT / "configs" / "double_integrator.yaml")
    ab = build_abstraction(cfg)
    assert ab.means.exact and ab.rows.groups is None
    again = reference_rows(ab.grid, ab.counts, ab.rows.refs, cfg.beta)
    assert np.array_equal(again.lo, ab.rows.lo) and np.array_equal(again.hi, ab.rows.hi)


def brute_counts(z, mean_lo, mean_hi, offset, region=None, points=25):
    """Samples (cell units) for which every / some mean of a dense lattice over the box lands
    in cell ``offset`` (half-open cells [d - 1/2, d + 1/2)), or in ``region`` (lo, hi) offsets."""
    axes = [np.linspace(lo, hi, points) for lo, hi in zip(mean_lo, mean_hi)]
    means = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(mean_lo))
    cell = np.floor(z[:, None, :] + means[None] + 0.5)  # (Z, M, n)
    if region is None:
        hit = np.all(cell == offset, axis=2)
    else:
        hit = np.all((cell >= region[0]) & (cell <= region[1]), axis=2)
    return int(hit.all(axis=1).sum()), int(hit.any(axis=1).sum())


def test_eroded_and_dilated_counts_match_brute_force_over_the_means():
    rng = np.random.default_rng(3)
    grid = Grid(lower=np.zeros(2), upper=np.array([8.0, 6.0]), cells=(8, 6))
    samples = rng.normal(0, 0.7, (300, 2)) * grid.width
    from mtimdp_cli.intervals import offset_counts

    oc = offset_counts(samples, grid, "window", np.array([[-2, 2], [-2, 2]]), 0, 0)
    mean_lo = np.array([[-0.3, -0.1], [-0.75, -0.6], [0.0, 0.0]])
    mean_hi = np.array([[0.2, 0.35], [0.75, 0.6], [0.0, 0.0]])
    refs = np.array([0, 0, 9, 9, 27, 47], np.int64)
    groups = np.array([0, 1, 0, 2, 1, 0], np.int64)
    rows = robust_rows(grid, oc, samples, refs, groups, mean_lo, mean_hi, beta=1e-3)
    from mtimdp_cli.intervals import pac_bounds

    z = samples / grid.width
    J = grid.multi_index(refs)
    for r in range(len(refs)):
        g = groups[r]
        cols = rows.cols[rows.row_ptr[r]:rows.row_ptr[r + 1]]
        lo = rows.lo[rows.row_ptr[r]:rows.row_ptr[r + 1]]
        hi = rows.hi[rows.row_ptr[r]:rows.row_ptr[r + 1]]
        for col, a, b in zip(cols[:-1], lo[:-1], hi[:-1]):
            d = grid.multi_index(np.array([col]))[0] - J[r]
            every, some = brute_counts(z, mean_lo[g], mean_hi[g], d)
            assert a == pac_bounds(len(z) - every, len(z), 1e-3)[0]
            assert b == pac_bounds(len(z) - some, len(z), 1e-3)[1]
        # the noise window [-2, 2] shifted by the group's box, clipped to the grid
        region = (np.maximum(-2 + np.floor(mean_lo[g]).astype(int), -J[r]),
                  np.minimum(2 + np.ceil(mean_hi[g]).astype(int), grid.shape - 1 - J[r]))
        every, some = brute_counts(z, mean_lo[g], mean_hi[g], None, region)
        assert lo[-1] == pac_bounds(some, len(z), 1e-3)[0]  # every mean leaves the region
        assert hi[-1] == pac_bounds(every, len(z), 1e-3)[1]  # some mean leaves it
        # the row lists every offset of that window inside the grid
        assert len(cols) - 1 == np.prod(region[1] - region[0] + 1)


def test_mean_boxes_contain_every_true_mean_of_the_hull():
    cfg = load_config(UNCERTAIN)
    ab = build_abstraction(cfg, "stp")
    rng = np.random.default_rng(5)
    act = ab.actions
    pick = rng.choice(act.n_choices, 200, replace=False)
    cells, refs = act.choice_state[pick], act.sub_refs[act.sub_ptr[pick]]
    lo, hi = mean_boxes(ab.grid, ab.system, cfg.models, 1, cells, refs)
    c = ab.grid.centres(refs)
    for trial in range(30):
        x = ab.grid.centres(cells) + rng.uniform(-0.5, 0.5, (len(cells), 2)) * ab.grid.width
        u = ab.system.input_to(x, c)
        true = cfg.models.random_member(rng, cfg.u_lower, cfg.u_upper) if trial else \
            cfg.models.vertex(0, cfg.u_lower, cfg.u_upper)
        m = true.step(x, u) - c
        assert np.all(m >= lo - 1e-12) and np.all(m <= hi + 1e-12)
    # the boxes are tight: at the vertex models the extremes are reached (up to the drift box)
    assert np.all(hi - lo > 0)


def test_lumped_vertex_sequences_compose_the_per_step_models():
    rng = np.random.default_rng(2)
    n, m, V, T = 2, 1, 2, 3
    ms = ModelSet(A=rng.normal(size=(V, n, n)), B=rng.normal(size=(V, n, m)),
                  q=rng.normal(size=(V, n)), eta_lower=np.zeros(n), eta_upper=np.zeros(n))
    A_s, B_s, q_s, R = lumped_vertices(ms, T)
    assert len(A_s) == V ** T
    for s, seq in enumerate(itertools.product(range(V), repeat=T)):
        x0, us, etas = rng.normal(size=n), rng.normal(size=(T, m)), rng.normal(size=(T, n))
        x = x0
        for t, i in enumerate(seq):
            x = ms.A[i] @ x + ms.B[i] @ us[t] + ms.q[i] + etas[t]
        lumped = A_s[s] @ x0 + B_s[s] @ us.ravel() + q_s[s] + sum(R[s, t] @ etas[t]
                                                                   for t in range(T))
        assert np.allclose(x, lumped, atol=1e-12)


def test_grouping_rounds_every_box_outward():
    rng = np.random.default_rng(4)
    lo = -rng.uniform(0, 2, (500, 3))
    hi = rng.uniform(0, 2, (500, 3))
    width = np.array([0.5, 1.0, 2.0])
    for limit in (1000, 64, 4):
        g = group_boxes(lo, hi, width, max_groups=limit)
        assert g.count <= max(limit, 1) or g.quantum == 1
        assert np.all(g.lo[g.of] * width <= lo) and np.all(g.hi[g.of] * width >= hi)


def box_probability(m, lo, hi, sd):
    """P(m + w in [lo, hi)) for w ~ N(0, diag(sd^2)), per axis product; m (k, n)."""
    return np.prod(norm.cdf((hi - m) / sd) - norm.cdf((lo - m) / sd), axis=-1)


def test_true_gaussian_probabilities_lie_in_every_interval_for_every_mean_of_the_set():
    cfg = load_config(UNCERTAIN)
    ab = build_abstraction(cfg, "stp")
    rows, grid, g = ab.rows, ab.grid, ab.means
    sd = np.sqrt(np.diag(cfg.noise.params["cov"]))
    rng = np.random.default_rng(9)
    used = np.unique(rows.groups)
    checked = 0
    for r in rng.choice(len(rows.refs), 60, replace=False):
        grp = rows.groups[r]
        assert grp in used
        c = grid.centres(rows.refs[r:r + 1])[0]
        lo_box, hi_box = g.lo[grp] * grid.width, g.hi[grp] * grid.width
        corners = np.array(list(itertools.product(*zip(lo_box, hi_box))))
        dense = rng.uniform(lo_box, hi_box, (200, 2))
        means = c + np.vstack([corners, dense])
        sl = slice(rows.row_ptr[r], rows.row_ptr[r + 1])
        cols, lo, hi = rows.cols[sl], rows.lo[sl], rows.hi[sl]
        cell_lo = grid.lower + grid.multi_index(cols[:-1]) * grid.width
        p = box_probability(means[:, None, :], cell_lo[None], cell_lo[None] + grid.width, sd)
        assert np.all(p >= lo[None, :-1]) and np.all(p <= hi[None, :-1])
        stay = p.sum(axis=1)  # the listed cells; the rest is the sink's event
        assert np.all(1 - stay >= lo[-1] - 1e-12) and np.all(1 - stay <= hi[-1] + 1e-12)
        checked += 1
    assert checked == 60


@pytest.mark.slow
def test_closed_loop_holds_on_every_vertex_and_twenty_random_models(tmp_path):
    from mtimdp_cli.pipeline import run_config, simulate_run

    run_config(UNCERTAIN, tmp_path / "run", runs=200)
    models = ["vertex:0", "vertex:1"] + ["random"] * 20
    for i, model in enumerate(models):  # each random model from its own simulation seed
        data, _ = simulate_run(tmp_path / "run", model=model, seed=2000 + i, runs=200)
        assert data["violations"] == 0, (model, i)
        assert data["model"] == model


def test_simulating_a_true_model_changes_the_trajectories(tmp_path):
    from mtimdp_cli.pipeline import load_controller, run_config
    from mtimdp_cli.simulation import noise_source, rollout, true_system

    cfg = load_config(UNCERTAIN)
    run_config(UNCERTAIN, tmp_path / "run", simulate_starts=False)
    ctl = load_controller(tmp_path / "run")
    x0 = np.array([[6.5, 2.5]] * 4)
    paths = {}
    for model in ("nominal", "vertex:1"):
        system = true_system(cfg, model, 0)
        _, path = rollout(ctl, noise_source(cfg), x0, np.random.default_rng(0), record=True,
                          system=system)
        paths[model] = path
    # vertex 1 has 10 % more actuator gain: the first step differs by exactly (B1 - B0) u
    u = ctl.input(x0[:1], 0).u[0]
    vert = cfg.models.vertex(1, cfg.u_lower, cfg.u_upper)
    diff = paths["vertex:1"][0, 1] - paths["nominal"][0, 1]
    assert np.allclose(diff, (vert.B - cfg.B) @ u + vert.q - cfg.q, atol=1e-12)


def _raw(**system):
    raw = read_config_file(UNCERTAIN)
    raw["system"] = {**raw["system"], **system}
    return raw


BAD = [
    ({"models": [{"A": [[1, 1]]}]}, "system.models[0].A: expected a 2 x 2 matrix (list of rows),"
     " got [[1, 1]]"),
    ({"models": [{"B": [[1], [2]]}]}, "system.models[0].B: expected a 2 x 2 matrix (list of "
     "rows), got [[1], [2]]"),
    ({"models": [{"C": 1}]}, "system.models[0]: expected a mapping of A, B and/or q (a missing "
     "one is the nominal system's), got {'C': 1}"),
    ({"models": []}, "system.models: expected a list of 1 to 64 vertex models {A, B, q}, got 0 "
     "entries"),
    ({"q_uncertain": {"lower": [0.1, 0], "upper": [0, 0]}}, "system.q_uncertain: expected lower "
     "<= upper on every axis, got {'lower': [0.1, 0.0], 'upper': [0.0, 0.0]}"),
    ({"q_uncertain": {}}, "system.q_uncertain: expected a box {lower: [..], upper: [..]}, got "
     "{}"),
    ({"q_uncertain": {"lower": [0, "x"], "upper": [0, 0]}}, "system.q_uncertain.lower: expected"
     " a list of 2 numbers, got [0, 'x']"),
]


@pytest.mark.parametrize("system,message", BAD, ids=[m.split(":")[0] + str(i)
                                                    for i, (_, m) in enumerate(BAD)])
def test_bad_model_sets_are_refused_with_the_key(system, message):
    with pytest.raises(ConfigError) as info:
        parse_config(_raw(**system), source="u.yaml")
    assert str(info.value) == f"u.yaml: {message}"


def test_the_paper_drop_rule_and_a_missing_vertex_are_refused():
    raw = _raw()
    raw["unseen"] = {"rule": "drop"}
    with pytest.raises(ConfigError, match=r"unseen.rule: expected window \(the paper's drop "):
        parse_config(raw, source="u.yaml")
    raw = _raw()
    raw["simulate"] = {"model": "vertex:2"}
    with pytest.raises(ConfigError, match=r"simulate.model: expected nominal, random or "
                                          r"vertex:0 .. vertex:1 \(one per system.models "
                                          r"entry\), got 'vertex:2'"):
        parse_config(raw, source="u.yaml")
    raw = read_config_file(ROOT / "configs" / "double_integrator.yaml")
    raw["simulate"] = {"model": "random"}
    with pytest.raises(ConfigError, match=r"simulate.model: expected nominal \(the config has "
                                           "no system.models"):
        parse_config(raw, source="u.yaml")


def test_the_cli_refuses_a_model_the_run_does_not_have(tmp_path):
    from click.testing import CliRunner

    from mtimdp_cli.cli.main import cli

    r = CliRunner().invoke(cli, ["run", str(UNCERTAIN), "--out", str(tmp_path / "r"), "-q"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["simulate", str(tmp_path / "r"), "--model", "vertex:7", "-q"])
    assert r.exit_code == 2
    assert r.output.strip().splitlines()[-1].endswith(
        "simulate.model: expected nominal, random or vertex:0 .. vertex:1 (one per "
        "system.models entry), got 'vertex:7'")


def test_config_round_trip_keeps_the_model_set():
    cfg = load_config(UNCERTAIN)
    again = parse_config(cfg.to_raw(), source="x")
    for key in ("A", "B", "q", "eta_lower", "eta_upper"):
        assert np.array_equal(getattr(again.models, key), getattr(cfg.models, key))


def test_build_json_says_what_the_certificate_covers():
    ab = build_abstraction(load_config(UNCERTAIN))
    s = ab.summary()["mean_sets"]
    assert s["vertex_models"] == 2 and s["groups"] == ab.means.count
    assert "convex hull of the 2 vertex models" in s["covers"]


def test_a_model_set_wider_than_a_cell_warns_that_the_lower_bounds_are_zero():
    raw = read_config_file(UNCERTAIN)
    raw["system"]["q_uncertain"] = {"lower": [-0.02, -0.8], "upper": [0.02, 0.8]}
    ab = build_abstraction(parse_config(raw, source="u.yaml"))
    (warning,) = [w for w in ab.warnings() if "known only to a box" in w]
    wide = ab.summary()["mean_sets"]["widest_box_cells"]
    assert wide[1] >= 1.6 and wide[0] < 1  # eta alone spans 1.6 velocity cells
    assert f"along velocity [m/s] ({wide[1]:.3g})" in warning
    assert "position" not in warning
    # the bounds say so: no single velocity cell gets a positive lower bound from such a row
    rows = ab.rows
    wide_rows = np.flatnonzero(ab.means.hi[rows.groups, 1] - ab.means.lo[rows.groups, 1] >= 1)
    body = np.concatenate([np.arange(rows.row_ptr[r], rows.row_ptr[r + 1] - 1)
                           for r in wide_rows[:50]])
    assert np.all(rows.lo[body] == 0)


def test_too_many_rows_fall_back_to_one_hull_per_reference_cell():
    rng = np.random.default_rng(6)
    refs = np.repeat(np.arange(50), 20)
    lo = -rng.uniform(0, 2, (1000, 2))
    hi = rng.uniform(0, 2, (1000, 2))
    width = np.array([1.0, 0.5])
    g = group_boxes(lo, hi, width, refs=refs, max_pairs=50)
    pairs = np.unique(refs * g.count + g.of)
    assert len(pairs) == 50  # one row per reference cell
    assert np.all(g.lo[g.of] * width <= lo) and np.all(g.hi[g.of] * width >= hi)
    for r in range(50):  # the hull of that cell's boxes, rounded outward
        sel = refs == r
        assert np.all(g.lo[g.of[sel]] * width <= lo[sel].min(axis=0))
    loose = group_boxes(lo, hi, width, refs=refs, max_pairs=10**6)
    assert len(np.unique(refs * loose.count + loose.of)) > 50


def test_means_that_overflow_are_refused_before_any_counting(tmp_path):
    from click.testing import CliRunner

    from mtimdp_cli.cli.main import cli

    raw = read_config_file(UNCERTAIN)
    raw["system"]["models"] = [{"A": [[1, 1e308], [0, 1e308]]}]  # finite entries, inf products
    path = tmp_path / "u.yaml"
    import yaml

    path.write_text(yaml.safe_dump(raw))
    r = CliRunner().invoke(cli, ["run", str(path), "--out", str(tmp_path / "o"), "-q"])
    assert r.exit_code == 2
    assert r.output.strip().splitlines()[-1].startswith(
        f"Error: {path}: system.models: expected successor means within 1e+06 cells of the "
        "reference point on every cell, got ")
    assert not (tmp_path / "o").exists()
