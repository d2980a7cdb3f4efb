"""The Storm backend (mtimdp_cli.solvers.storm) against the bundled solver, the UMB construction
against Storm's documented matrix builder, and the DRN export read back by Storm.

stormpy is part of the test extras: these tests import it unconditionally and fail (not skip)
when it is missing.
"""

from __future__ import annotations

import builtins

import numpy as np
import pytest
import stormpy  # noqa: F401  (a missing stormpy must fail this module, not skip it)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtimdp_cli.errors import BackendError
from mtimdp_cli.solvers.bundled import solve
from mtimdp_cli.solvers.prism import explicit_model
from mtimdp_cli.solvers.storm import (
    POLICY_UNAVAILABLE,
    check,
    export_drn,
    solve_storm,
    storm_model,
)

from .test_prism import model, random_imdp

TOL = 1e-9


@pytest.fixture(scope="module")
def di(di11):
    return di11.imdp


@pytest.mark.slow
@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=random_imdp(subregions=True), horizon=st.integers(0, 6),
       kind=st.sampled_from(["imdp", "rmdp"]))
def test_storm_equals_the_bundled_solver_on_random_models(m, horizon, kind):
    ref = solve(m, horizon, model=kind)
    sol = solve_storm(m, horizon, model=kind)
    np.testing.assert_allclose(sol.lower, ref.lower, atol=TOL, rtol=0)
    np.testing.assert_allclose(sol.upper, ref.upper, atol=TOL, rtol=0)
    assert sol.backend == "storm" and sol.model == kind and sol.horizon == horizon
    assert sol.policy is None and sol.policy_source == POLICY_UNAVAILABLE


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=random_imdp(subregions=False, zeros=True), horizon=st.integers(1, 6))
def test_storm_without_subregions(m, horizon):
    for kind in ("imdp", "rmdp"):  # the same model when there are no sub-regions
        ref = solve(m, horizon, model=kind)
        sol = solve_storm(m, horizon, model=kind)
        np.testing.assert_allclose(sol.lower, ref.lower, atol=TOL, rtol=0)
        np.testing.assert_allclose(sol.upper, ref.upper, atol=TOL, rtol=0)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=random_imdp(subregions=True, zeros=True), horizon=st.integers(1, 5),
       kind=st.sampled_from(["imdp", "rmdp"]))
def test_umb_archive_and_matrix_builder_give_identical_values(m, horizon, kind):
    ex = explicit_model(m, kind)
    umb, how_u = storm_model(ex, "umb")
    built, how_b = storm_model(ex, "builder")
    assert (how_u, how_b) == ("umb", "builder")
    for mode in ("robust", "cooperative"):
        np.testing.assert_array_equal(check(umb, ex, horizon, mode),
                                      check(built, ex, horizon, mode))
    assert umb.nr_transitions == built.nr_transitions == ex.model.n_transitions
    assert set(umb.labeling.get_labels()) >= {"goal", "unsafe", "init"}
    for label in ("goal", "unsafe"):
        assert set(umb.labeling.get_states(label)) == set(built.labeling.get_states(label))


@pytest.mark.parametrize("kind", ["imdp", "rmdp"])
def test_storm_on_the_built_double_integrator(di, kind):
    ref = solve(di, 5, model=kind)
    sol = solve_storm(di, 5, model=kind)
    np.testing.assert_allclose(sol.lower, ref.lower, atol=TOL, rtol=0)
    np.testing.assert_allclose(sol.upper, ref.upper, atol=TOL, rtol=0)
    assert set(sol.timings) == {"build", "check", "solve"}
    assert ref.lower.max() > 0.5, "a meaningful model"


def test_hand_made_model():
    # Self-loop 0 [0.4, 0.6], goal 1 [0.3, 0.5], sink 2 [0.1, 0.2]: 0.525 / 0.78 at K = 3; the
    # sink (no choice) needs the added self-loop to be a valid Storm model.
    m = model(3, [{0: (0.4, 0.6), 1: (0.3, 0.5), 2: (0.1, 0.2)}], [(0, 0, 0, None)], goal=(1,))
    sol = solve_storm(m, 3)
    assert sol.lower.tolist() == pytest.approx([0.525, 1.0, 0.0], abs=1e-12)
    assert sol.upper.tolist() == pytest.approx([0.78, 1.0, 0.0], abs=1e-12)
    rows = [{1: (0.3, 0.8), 2: (0.0, 0.3), 3: (0.0, 0.3)}, {1: (0.3, 0.8), 2: (0.2, 0.3)},
            {1: (0.75, 0.8), 3: (0.2, 0.3)}]
    m = model(4, rows, [(0, 4, 0, [1, 2])], goal=(1,))
    assert solve_storm(m, 1, model="rmdp").lower[0] == pytest.approx(0.7, abs=1e-12)
    assert solve_storm(m, 1, model="imdp").lower[0] == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize("kind", ["imdp", "rmdp"])
def test_drn_export_reads_back_in_storm(di, kind, tmp_path):
    path = export_drn(di, tmp_path / "di.drn", 5, model=kind)
    again = export_drn(di, tmp_path / "again.drn", 5, model=kind)
    assert path.read_bytes() == again.read_bytes(), "deterministic"
    text = path.read_text()
    ex = explicit_model(di, kind)
    head = ["@type: MDP", "@value_type: double-interval", "@nr_states", str(ex.model.n_states),
            "@nr_choices", str(ex.model.n_choices), "@model"]
    lines = text.splitlines()
    assert [ln for ln in lines if ln in head] == head
    assert (tmp_path / "di.props").read_text() == ex.property_text(5, "Pmax") + "\n"
    sink = di.n_states - 1
    assert f"state {sink} init unsafe\n\taction absorb\n\t\t{sink} : [1.0, 1.0]\n" in text
    sm = stormpy.build_model_from_drn[stormpy.Interval](str(path))
    ref = solve(di, 5, model=kind)
    S = di.n_states
    np.testing.assert_allclose(check(sm, ex, 5, "robust")[:S], ref.lower, atol=TOL, rtol=0)
    np.testing.assert_allclose(check(sm, ex, 5, "cooperative")[:S], ref.upper, atol=TOL, rtol=0)


def test_missing_stormpy_is_a_clear_error(monkeypatch):
    real_import = builtins.__import__

    def no_stormpy(name, *args, **kwargs):
        if name == "stormpy" or name.startswith("stormpy."):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_stormpy)
    m = model(2, [{1: (1.0, 1.0)}], [(0, 0, 0, None)], goal=(1,))
    with pytest.raises(BackendError) as err:
        solve_storm(m, 1)
    assert str(err.value) == "stormpy is not installed: pip install 'mtimdp-cli[storm]'"
