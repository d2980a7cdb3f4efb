"""The build's memory and work estimate: it counts exactly the candidates the build
generates (the same code, on the lumped model), bounds the enabled pairs, and its bytes bound the
measured peak of the enabled-action stage (tracemalloc) without being absurdly above it."""

from __future__ import annotations

import itertools
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtimdp_cli.abstraction import build_abstraction, grid_of, system_of
from mtimdp_cli.budget import (
    DEFAULT_SHARE,
    OPS_PER_SECOND,
    WORK_LIMIT,
    Budget,
    BudgetError,
    actions_estimate,
    check_build,
)
from mtimdp_cli.config import load_config
from mtimdp_cli.enabled_actions import enabled_actions, lattice_count, zonotope_volume
from mtimdp_cli.partition import label_cells
from mtimdp_cli.target_sets import TargetSets

from .conftest import CONFIGS

DYN = CONFIGS / "dynabs"

# (config, method, overrides): square and wide B, lumped and not, STP and MTP, a lattice
CASES = [
    (CONFIGS / "double_integrator.yaml", "mtp", []),
    (CONFIGS / "double_integrator.yaml", "stp", [("partition.cells", [44, 44])]),
    (CONFIGS / "example1.yaml", "mtp", []),
    (CONFIGS / "double_integrator_1input.yaml", "mtp", []),  # lump 2, square B_2
    (CONFIGS / "double_integrator_1input.yaml", "mtp",
     [("system.lump", 3), ("horizon", 15), ("partition.cells", [12, 12])]),  # wide B_3
    (CONFIGS / "double_integrator_1input.yaml", "stp", [("system.lump", 3), ("horizon", 15)]),
    (CONFIGS / "double_integrator.yaml", "mtp", [("targets.lattice", [2, 3]),
                                                  ("targets.singletons", True)]),
    (CONFIGS / "double_integrator_1input.yaml", "mtp", [("system.A", [[0, 1], [0, 0]])]),  # A^2 = 0
    (DYN / "robot.yaml", "stp", []),
    (DYN / "robot.yaml", "mtp", []),
    (DYN / "uav_2d.yaml", "stp", []),
    (DYN / "spacecraft_2d.yaml", "stp", [("partition.cells", [9, 15, 5, 5])]),
]


def _stage(cfg, method):
    grid, system = grid_of(cfg), system_of(cfg)
    labels = label_cells(grid, cfg.goal, cfg.unsafe, cfg.goal_rule)
    targets = TargetSets.for_method(grid, method, cfg.target_shapes, cfg.singletons, cfg.lattice)
    return grid, system, targets, ~(labels.goal | labels.unsafe)


@pytest.mark.parametrize("path,method,over", CASES,
                         ids=[f"{p.stem}-{m}-{i}" for i, (p, m, _) in enumerate(CASES)])
def test_estimate_counts_the_candidates_the_build_generates(path, method, over):
    cfg = load_config(path, over)
    est = actions_estimate(cfg, method)
    actions = enabled_actions(*_stage(cfg, method))
    assert est.pairs == actions.candidates > 0
    assert actions.n_choices <= est.enabled <= est.pairs


def test_lumped_estimate_uses_the_lumped_model():
    """lump 2 counts on A^2, B_2, U^2: the same as the equivalent fully actuated config."""
    cfg = load_config(CONFIGS / "double_integrator_1input.yaml")
    system = system_of(cfg)
    direct = cfg.replace(A=system.A, B=system.B, q=system.q, u_lower=system.u_lower,
                         u_upper=system.u_upper, lump=1)
    for method in ("stp", "mtp"):
        a, b = actions_estimate(cfg, method), actions_estimate(direct, method)
        assert a.pairs == b.pairs and a.enabled == b.enabled
        assert a.pairs == enabled_actions(*_stage(cfg, method)).candidates


MEMORY = [
    (CONFIGS / "double_integrator.yaml", "mtp", [("partition.cells", [44, 44])]),
    (DYN / "robot.yaml", "stp", []),
    (DYN / "robot.yaml", "mtp", []),
    (DYN / "shuttle.yaml", "stp", []),
    (DYN / "spacecraft_2d.yaml", "stp", [("partition.cells", [9, 15, 5, 5])]),
    (CONFIGS / "double_integrator_1input.yaml", "mtp",
     [("system.lump", 3), ("horizon", 15), ("partition.cells", [12, 12])]),
]


@pytest.mark.parametrize("path,method,over", MEMORY,
                         ids=[f"{p.stem}-{m}-{i}" for i, (p, m, _) in enumerate(MEMORY)])
def test_estimate_bounds_the_measured_peak(path, method, over):
    cfg = load_config(path, over)
    est = actions_estimate(cfg, method)
    args = _stage(cfg, method)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        enabled_actions(*args)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert peak <= est.nbytes <= 10 * peak, (peak, est.nbytes)


#: The default memory limit on a 24 GiB machine with 85 % of it free.
DEFAULT_24_GIB = int(DEFAULT_SHARE * 24 * 2**30 * 0.85)


def _estimate_once(monkeypatch, cfg, method):
    """``actions_estimate(cfg, method)``, and the same object to :func:`check_build`'s own call
    of it (a pure function of the config: on DynAbs's spacecraft each call takes 5-30 s), which
    is counted; every other call (the sampled estimate) is made as usual."""
    import mtimdp_cli.budget as budget

    real = budget.actions_estimate
    est = real(cfg, method)
    calls = []

    def once(config, m, sample=None):
        if config is cfg and m == method and sample is None:
            calls.append(m)
            return est
        return real(config, m, sample)

    monkeypatch.setattr(budget, "actions_estimate", once)
    return est, calls


@pytest.mark.slow
def test_spacecraft_stp_fits_the_default_limits(monkeypatch):
    """DynAbs's 158,125-cell partition, STP: the template query counts 6,970,115 single-cell
    candidates (the single-target box gave 717,165,466, ~12 min of work, refused), a few more
    than the 6,052,073 enabled pairs of the recorded build; 2.4 GB: the default limits of a
    24 GiB machine let it build."""
    cfg = load_config(DYN / "spacecraft.yaml")
    est, calls = _estimate_once(monkeypatch, cfg, "stp")
    assert est.pairs == 6_970_115
    assert 6_052_073 <= est.enabled <= est.pairs
    assert 1e9 < est.nbytes < 4e9
    assert est.ops / OPS_PER_SECOND < 60
    check_build(cfg, "stp", Budget(DEFAULT_24_GIB))
    with pytest.raises(BudgetError) as err:  # a tight limit: refused on memory, with the figure
        check_build(cfg, "stp", Budget(1 << 30))
    assert "needs about 2.27 GB of memory" in str(err.value)
    assert calls == ["stp", "stp"]  # both checks judged this estimate


@pytest.mark.slow
def test_spacecraft_mtp_is_counted_exactly_and_passes(monkeypatch):
    """DynAbs's partition, MTP: the template query counts the build's 102,293,875 candidates
    (its anchor boxes held 5.5e10, "139 GB", refused); the enabled pairs (63,371,853 measured)
    are bounded; the memory bound holds the measured 14.0 GB peak of the whole build; the work
    is above the 194-261 s the enabled actions took and under the limit."""
    cfg = load_config(DYN / "spacecraft.yaml")
    est, calls = _estimate_once(monkeypatch, cfg, "mtp")
    assert est.pairs == 102_293_875  # = the build's candidate_pairs (benchmarks/README.md)
    assert 63_371_853 <= est.enabled <= est.pairs
    assert 14.0e9 < est.nbytes < 20e9
    assert 194 < est.ops / OPS_PER_SECOND < 600 and est.ops < WORK_LIMIT
    check_build(cfg, "mtp", Budget(DEFAULT_24_GIB))  # the whole check passes: it builds by default
    assert calls == ["mtp"]


def _brute(H, lo, hi, blo, bhi):
    pts = np.array(list(itertools.product(*[range(a, b + 1) for a, b in zip(blo, bhi)])))
    if pts.size == 0:
        return 0
    v = pts @ H.T
    return int(np.all((v >= lo) & (v <= hi), axis=1).sum())


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 3), st.booleans())
def test_lattice_count_against_brute_force(seed, n, sparse):
    rng = np.random.default_rng(seed)
    K = n + int(rng.integers(0, 2))
    H = rng.normal(size=(K, n))
    if sparse:  # block structure and tiny couplings, as in the decoupled suite models
        H[rng.random((K, n)) < 0.5] = 0.0
        H[rng.random((K, n)) < 0.2] *= 1e-5
        H[np.arange(K), np.arange(K) % n] = rng.normal(size=K) + 2.0
    P = 5
    blo = rng.integers(-4, 2, size=(P, n))
    bhi = blo + rng.integers(-1, 6, size=(P, n))
    centre = rng.normal(size=(P, K)) * 2
    half = rng.uniform(0, 3, size=(P, K))
    got = lattice_count(H, centre - half, centre + half, blo, bhi)
    want = np.array([_brute(H, centre[p] - half[p], centre[p] + half[p], blo[p], bhi[p])
                     for p in range(P)])
    assert np.all(got >= want)
    if not sparse:  # no relaxation: exact
        assert np.array_equal(got, want)


def test_zonotope_volume_by_hand():
    assert zonotope_volume(np.eye(2)) == pytest.approx(4.0)  # [-1, 1]^2
    # the square plus a diagonal generator: a hexagon of area 4 + 2 * 2 * |det| terms
    g = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    assert zonotope_volume(g) == pytest.approx(4 * (1 + 1 + 1))
    assert zonotope_volume(np.array([[2.0, 0, 0], [0, 3, 0], [0, 0, 0.5]])) == pytest.approx(24)


# --- the solve ---------------------------------------------------------------------------------
SOLVE_CASES = [
    (CONFIGS / "double_integrator.yaml", "stp", "imdp", [("partition.cells", [44, 44])]),
    (CONFIGS / "double_integrator.yaml", "mtp", "imdp", []),
    (CONFIGS / "double_integrator.yaml", "mtp", "rmdp", []),
    (DYN / "uav_2d.yaml", "mtp", "rmdp", []),
]


@pytest.mark.parametrize("path,method,model,over", SOLVE_CASES,
                         ids=[f"{p.stem}-{m}-{k}" for p, m, k, _ in SOLVE_CASES])
@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_solve_estimate_bounds_the_measured_peak(path, method, model, over, kernel):
    from mtimdp_cli.budget import check_solve
    from mtimdp_cli.solvers import bundled
    from mtimdp_cli.solvers.kernels import numba_available

    if kernel == "numba" and not numba_available():
        pytest.skip("numba is not installed")
    cfg = load_config(path, over)
    imdp = build_abstraction(cfg, method).imdp
    K = cfg.horizon
    seen = {}

    class Spy(Budget):
        def check(self, stage, nbytes, what, ops=0.0, rate=None):
            seen.update(nbytes=nbytes, what=what)

    check_solve(imdp, K, Spy(1 << 40), "", "bundled", model)
    bundled.solve(imdp, K, model=model, kernel=kernel)  # compile outside the measurement
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        bundled.solve(imdp, K, model=model, kernel=kernel)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert peak <= seen["nbytes"] <= max(20 * peak, 64 << 20), (peak, seen)
    assert f"{len(imdp.cols)} pooled entries" in seen["what"]


def test_solve_estimate_counts_pooled_entries_not_listed_transitions():
    from mtimdp_cli.budget import check_solve

    cfg = load_config(CONFIGS / "double_integrator.yaml", [("partition.cells", [44, 44])])
    imdp = build_abstraction(cfg, "stp").imdp
    seen = {}

    class Spy(Budget):
        def check(self, stage, nbytes, what, ops=0.0, rate=None):
            seen[what] = nbytes

    check_solve(imdp, 10, Spy(1 << 40), "", "bundled", "imdp")
    check_solve(imdp, 10, Spy(1 << 40), "", "storm", "imdp")
    (bundled_what, b), (storm_what, s) = seen.items()
    T, E = imdp.n_transitions, len(imdp.cols)
    assert T > 5 * E  # pooling shares rows between choices: the point of this test
    assert s - b == pytest.approx(48.0 * T)
    assert storm_what == f"{bundled_what}, {T} transitions for storm"
