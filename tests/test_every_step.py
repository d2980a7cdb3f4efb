"""Certifying every time step of a lumped abstraction (spec.every_step): the failure bound moved
to the sink holds the true probability that the intermediate state leaves the domain or enters
an unsafe cell (Gaussian, closed form), the rows change as documented, and the closed loop's
every-step rate respects the bounds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config, parse_config, read_config_file
from mtimdp_cli.errors import ConfigError
from mtimdp_cli.every_step import (
    failure_bounds,
    intermediate_boxes,
    partial_sums,
    with_failures,
)
from mtimdp_cli.intervals import ReferenceRows, offset_counts
from mtimdp_cli.lumping import lumped_samples, split_inputs
from mtimdp_cli.noise import step_samples

ROOT = Path(__file__).resolve().parents[1]
DI1 = ROOT / "configs" / "double_integrator_1input.yaml"


def every_step_config(**changes):
    raw = read_config_file(DI1)
    raw["spec"] = {"every_step": True}
    raw.pop("expect", None)
    raw.update(changes)
    return parse_config(raw, source=str(DI1), base_dir=DI1.parent)


def test_partial_sums_are_the_intermediate_noise_of_each_lumped_sample():
    rng = np.random.default_rng(0)
    A = np.array([[1.0, 0.3, 0.0], [0.0, 0.9, 0.2], [0.1, 0.0, 1.0]])
    w = rng.normal(size=(40, 3))
    W = partial_sums(w, A, 4)
    total = lumped_samples(w, A, 4)
    for g in range(10):
        x = np.zeros(3)
        for t in range(4):
            if t:
                assert np.allclose(W[g, t - 1], x)
            x = A @ x + w[4 * g + t]
        assert np.allclose(total[g], x)


def test_the_sink_mass_bounds_the_true_intermediate_failure_probability():
    cfg = every_step_config()
    ab = build_abstraction(cfg)
    grid, system, labels = ab.grid, ab.system, ab.labels
    act = ab.actions
    rng = np.random.default_rng(1)
    pick = rng.choice(len(act.sub_refs), 150, replace=False)
    owner = np.repeat(np.arange(act.n_choices), act.L)[pick]
    cells, refs = act.choice_state[owner], act.sub_refs[pick]
    lo, hi = intermediate_boxes(grid, cfg.A, cfg.B, cfg.q, system, cells, refs)
    samples = step_samples(cfg.noise, 2, 2)
    oc = offset_counts(lumped_samples(samples, cfg.A, 2), grid, "window", None, cfg.pilot,
                       cfg.margin)
    W = partial_sums(samples, cfg.A, 2)[oc.pilot:]
    fail, _ = failure_bounds(grid, labels.unsafe, lo, hi, W, int(np.abs(oc.window).max()) + 1,
                             cfg.beta)
    sd = np.sqrt(np.diag(cfg.noise.params["cov"]))
    safe = np.flatnonzero(~labels.unsafe)
    cell_lo = grid.lower + grid.multi_index(safe) * grid.width
    c = grid.centres(refs)
    checked = 0
    for trial in range(8):
        x = grid.centres(cells) + rng.uniform(-0.5, 0.5, (len(cells), 2)) * grid.width
        if trial == 0:
            x = grid.centres(cells) + 0.5 * grid.width  # a vertex
        v = system.input_to(x, c)
        inside = np.all(system.u_lower - 1e-9 <= v, 1) & np.all(v <= system.u_upper + 1e-9, 1)
        u = split_inputs(v, 2)
        x1 = x @ cfg.A.T + u[:, 0] @ cfg.B.T + cfg.q  # the mean one step in
        assert np.all(x1[inside] >= lo[inside, 0] - 1e-9) and \
            np.all(x1[inside] <= hi[inside, 0] + 1e-9)
        # P(x1 + w0 in a safe cell) in closed form: w0 ~ N(0, diag(sd^2))
        p = np.prod(norm.cdf((cell_lo[None] + grid.width - x1[:, None]) / sd)
                    - norm.cdf((cell_lo[None] - x1[:, None]) / sd), axis=2).sum(axis=1)
        assert np.all(1 - p[inside] <= fail[inside] + 1e-12)
        checked += int(inside.sum())
    assert checked > 600
    # the bound is informative: small in the interior, large next to the boundary
    assert fail.min() < 2e-3 and fail.max() > 0.1


def test_failure_bounds_move_to_the_sink_of_each_row():
    rows = ReferenceRows(refs=np.array([3, 5]), row_ptr=np.array([0, 3, 5]),
                         cols=np.array([1, 2, 9, 4, 9]), lo=np.array([0.3, 0.5, 0.0, 0.9, 0.02]),
                         hi=np.array([0.4, 0.6, 0.1, 1.0, 0.1]), events=7)
    new, sub = with_failures(rows, np.array([0, 0, 1]), np.array([0.1, 0.0, 0.05]), 2)
    assert new.events == 9
    # rows: (0, 0.0), (0, 0.1), (1, 0.05) in that order
    assert np.array_equal(sub, [1, 0, 2])
    assert np.allclose(new.lo, [0.3, 0.5, 0.0, 0.2, 0.4, 0.0, 0.85, 0.02])
    assert np.allclose(new.hi, [0.4, 0.6, 0.1, 0.4, 0.6, 0.2, 1.0, 0.15])


def test_every_step_bounds_are_below_the_lumped_ones_and_events_are_counted():
    plain = build_abstraction(load_config(DI1))
    every = build_abstraction(every_step_config())
    assert every.rows.events > plain.rows.events
    from mtimdp_cli.spec.solve import config_problem, solve

    a = solve(config_problem(plain.imdp, plain.grid, plain.config.spec,
                             plain.config.task_horizon))
    b = solve(config_problem(every.imdp, every.grid, every.config.spec,
                             every.config.task_horizon))
    assert np.all(b.lower <= a.lower + 1e-12)
    assert b.lower[:-1].mean() < a.lower[:-1].mean()
    assert every.summary()["every_step"] is True and "every_step" not in plain.summary()


@pytest.mark.slow
def test_closed_loop_every_step_rate_respects_the_certified_bound(tmp_path):
    from mtimdp_cli.pipeline import run_config, simulate_run

    cfg = every_step_config()
    run_config(cfg, tmp_path / "run", simulate_starts=False)
    data, _ = simulate_run(tmp_path / "run", sample="centres", runs=300, delta=1e-4)
    assert data["violations"] == 0
    assert data["certified_event"].startswith("every step")
    for s in data["per_start"]:  # the rate compared is the every-step one
        assert s["successes"] == s["every_step_successes"]


def test_every_step_is_refused_where_it_has_no_meaning():
    raw = read_config_file(ROOT / "configs" / "double_integrator_sequence.yaml")
    raw["spec"]["every_step"] = True
    with pytest.raises(ConfigError, match=r"spec.every_step: expected false for a temporal "
                                          r"task"):
        parse_config(raw, source="s.yaml")
    raw = read_config_file(DI1)
    raw["spec"] = {"every_step": True}
    raw["system"]["q_uncertain"] = {"lower": [0, 0], "upper": [0.01, 0.01]}
    with pytest.raises(ConfigError, match=r"spec.every_step: expected false with system.models"):
        parse_config(raw, source="s.yaml")


def test_intermediate_boxes_hold_the_true_intermediate_means_with_a_wide_lumped_b():
    """lump 3 with one input: B_T is 2 x 3 (wide), the inputs are not affine in x and the
    boxes bound them by U^T; every intermediate mean of the controller's inputs lies inside."""
    raw = read_config_file(DI1)
    raw["system"]["lump"] = 3
    raw["horizon"] = 15
    raw["method"] = "stp"
    raw.pop("expect", None)
    cfg = parse_config(raw, source=str(DI1), base_dir=DI1.parent)
    ab = build_abstraction(cfg)
    system, grid, act = ab.system, ab.grid, ab.actions
    assert not system.square
    rng = np.random.default_rng(7)
    pick = rng.choice(act.n_choices, 200, replace=False)
    cells, refs = act.choice_state[pick], act.sub_refs[act.sub_ptr[pick]]
    lo, hi = intermediate_boxes(grid, cfg.A, cfg.B, cfg.q, system, cells, refs)
    assert lo.shape == (200, 2, 2)
    for _ in range(5):
        x = grid.centres(cells) + rng.uniform(-0.5, 0.5, (200, 2)) * grid.width
        u = np.clip(split_inputs(system.input_to(x, grid.centres(refs)), 3), cfg.u_lower,
                    cfg.u_upper)
        for t in range(1, 3):
            x = x @ cfg.A.T + u[:, t - 1] @ cfg.B.T + cfg.q
            assert np.all(x >= lo[:, t - 1] - 1e-9) and np.all(x <= hi[:, t - 1] + 1e-9)
