"""``mtimdp solve MODEL --property TEXT --backend storm``: Storm's values of every property the
engine solves where Storm can express it, against the documented values of the public PRISM and
Storm test models (../shared/peer_models), a hand-made model with ``G<=K`` in every direction,
and random graph-preserving iMDPs written as DRN; the one-line refusals (an unbounded property
with zero lower bounds, PRISM).

Skipped when stormpy is missing (the peer-model rows also when ../shared/peer_models is).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtimdp_cli.cli.main import cli
from mtimdp_cli.imdp import IMDP
from mtimdp_cli.model_files import solve_property
from mtimdp_cli.solvers.foreign import read_model
from mtimdp_cli.spec.pctl import parse_property

from .brute_force import brute_force_globally
from .peer_values import PEER_MODELS, PEER_VALUES
from .rows import pool_model

pytest.importorskip("stormpy")

#: Storm's values against the engine's (unbounded: the engine iterates to 1e-10).
AGREE = 1e-6
TIGHT = "1e-10"
DIRECTIONS = ("maxmin", "maxmax", "minmax", "minmin")
peer = pytest.mark.skipif(not PEER_MODELS.is_dir(),
                          reason=f"{PEER_MODELS} is absent (a user's clone)")


def solve_cli(model: Path, prop: str, out: Path, *extra: str, as_json: bool = True):
    return CliRunner().invoke(cli, ["solve", str(model), "--property", prop, "--out", str(out),
                                    *(["--json"] if as_json else []), "--backend", "storm",
                                    *extra])


def engine(model: Path, prop: str, tolerance: float = float(TIGHT)):
    """The bundled engine's solution of one property (independently of the CLI)."""
    sol, _ = solve_property(read_model(model), parse_property(prop), tolerance=tolerance)
    return sol


# ---------------------------------------------------------------------------------------------
# The documented values of the peer models
# ---------------------------------------------------------------------------------------------

@peer
@pytest.mark.parametrize("row", PEER_VALUES, ids=[f"{r.model}:{r.prop}" for r in PEER_VALUES])
def test_documented_value_from_storm(row, tmp_path):
    model = PEER_MODELS / row.model
    res = solve_cli(model, row.prop, tmp_path / "out", "--tolerance", TIGHT)
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["backend"] == "storm"
    assert out["value_initial"] == pytest.approx(row.value, abs=row.tol)
    check = out["storm_check"]
    assert check["max_abs_diff"] <= AGREE
    unbounded = "<=" not in row.prop
    if unbounded:
        assert check["max_outside_engine_bracket"] <= AGREE
    written = json.loads((tmp_path / "out" / "solution.json").read_text())
    assert written["property"] == row.prop and written["storm_check"] == check
    values = np.array(written["values"])
    assert values[written["initial_state"]] == out["value_initial"]
    ref = engine(model, row.prop)
    np.testing.assert_allclose(values, ref.value, atol=AGREE, rtol=0)
    assert np.max(np.abs(values - ref.value)) <= check["max_abs_diff"] + 1e-15
    np.testing.assert_array_equal(np.load(tmp_path / "out" / "policy.npy"), ref.state_policy())
    assert written["policy_source"].startswith(f"bundled engine ({ref.policy_source}); ")
    assert written["policy_source"].endswith(
        "Storm's scheduler is not read" if unbounded else
        "Storm gives no scheduler for bounded properties")
    lower, upper = np.array(written["lower"]), np.array(written["upper"])
    assert np.all(lower <= upper)
    if unbounded:  # Storm's one value
        np.testing.assert_array_equal(lower, values)
        np.testing.assert_array_equal(upper, values)
    else:  # nature pessimistic / optimistic, as the engine's finite-horizon bounds
        np.testing.assert_allclose(lower, ref.lower, atol=AGREE, rtol=0)
        np.testing.assert_allclose(upper, ref.upper, atol=AGREE, rtol=0)


@peer
def test_storm_direction_mapping_on_the_storm_models(tmp_path):
    # Pmaxmin = Pmax + robust, Pmaxmax = Pmax + cooperative, Pminmax = Pmin + robust,
    # Pminmin = Pmin + cooperative (Storm's RobustMdpPrctlModelCheckerTest values).
    want = {"maxmin": ("Pmax", "robust"), "maxmax": ("Pmax", "cooperative"),
            "minmax": ("Pmin", "robust"), "minmin": ("Pmin", "cooperative")}
    for row in PEER_VALUES:
        if not row.model.startswith("storm/"):
            continue
        res = solve_cli(PEER_MODELS / row.model, row.prop, tmp_path / "o", "--force")
        assert res.exit_code == 0, res.output
        check = json.loads(res.output)["storm_check"]
        quantifier, resolution = want[row.prop[1:7]]
        assert check["property"].startswith(f"{quantifier}=? [ F")
        assert check["uncertainty_resolution"] == resolution
        assert check["labels"] == {"goal": 1, "avoid": 0}


@peer
def test_a_properties_file_through_storm(tmp_path):
    rows = [r for r in PEER_VALUES if r.model == "storm/tiny-03.drn"]
    props = tmp_path / "tiny.props"
    props.write_text("\n".join(r.prop for r in rows) + "\n")
    res = solve_cli(PEER_MODELS / "storm/tiny-03.drn", str(props), tmp_path / "o")
    assert res.exit_code == 0, res.output
    got = json.loads(res.output)["properties"]
    assert [g["property"] for g in got] == [r.prop for r in rows]
    for g, r in zip(got, rows, strict=True):
        assert g["value_initial"] == pytest.approx(r.value, abs=r.tol)
        assert g["storm_check"]["max_abs_diff"] <= AGREE


# ---------------------------------------------------------------------------------------------
# A hand-made model: G<=K in every direction, a deadlock that stays safe
# ---------------------------------------------------------------------------------------------

# State 0 (x=0): two actions; state 1 (x=1) is bad and leaves again; state 2 (x=2) has no
# choice: a deadlock, where the run stays (safe forever, as PRISM and Storm read it).
HAND_TRA = """3 3 8
0 0 0 [0.3,0.6] a
0 0 1 [0.2,0.5] a
0 0 2 [0.1,0.4] a
0 1 0 [0.5,0.7] b
0 1 1 [0.1,0.3] b
0 1 2 [0.1,0.3] b
1 0 0 [0.4,0.6] a
1 0 1 [0.4,0.6] a
"""
HAND_LAB = '0="init" 1="bad"\n0: 0\n1: 1\n'
HAND_STA = "(x)\n0:(0)\n1:(1)\n2:(2)\n"
#: K = 1 from state 0: 1 - P(next = 1), the controller picks a or b, nature p1 in its interval.
HAND_K1 = {"maxmin": 0.7, "maxmax": 0.9, "minmax": 0.8, "minmin": 0.5}


@pytest.fixture
def hand(tmp_path) -> Path:
    (tmp_path / "hand.tra").write_text(HAND_TRA)
    (tmp_path / "hand.lab").write_text(HAND_LAB)
    (tmp_path / "hand.sta").write_text(HAND_STA)
    return tmp_path / "hand.tra"


@pytest.mark.parametrize("direction", DIRECTIONS)
@pytest.mark.parametrize("bound", [0, 1, 3, 8, None])
@pytest.mark.parametrize("invariant", ["x!=1", '!"bad"'])
def test_globally_in_every_direction(hand, tmp_path, direction, bound, invariant):
    b = "" if bound is None else f"<={bound}"
    prop = f"P{direction}=? [ G{b} {invariant} ]"
    res = solve_cli(hand, prop, tmp_path / "o", "--tolerance", TIGHT)
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    check = out["storm_check"]
    assert check["max_abs_diff"] <= AGREE
    flipped = {"max": "Pmin", "min": "Pmax"}[direction[:3]]
    assert check["property"] == f'{flipped}=? [ F{b} "avoid" ]'
    assert check["value"] == "1 - Storm's result" and check["labels"] == {"goal": 0, "avoid": 1}
    values = np.array(json.loads((tmp_path / "o" / "solution.json").read_text())["values"])
    ref = engine(hand, prop)
    np.testing.assert_allclose(values, ref.value, atol=AGREE, rtol=0)
    fm = read_model(hand)
    brute = brute_force_globally(fm.imdp, direction[:3], direction[3:], ~fm.labels["bad"],
                                 bound)
    np.testing.assert_allclose(values, brute, atol=AGREE, rtol=0)
    assert values[2] == 1.0 and values[1] == 0.0, "the deadlock stays safe; bad fails at once"
    if bound == 1:
        assert out["value_initial"] == pytest.approx(HAND_K1[direction], abs=1e-12)
    if bound == 0:
        assert out["value_initial"] == 1.0


# ---------------------------------------------------------------------------------------------
# Refusals: one line, exit 2, nothing written
# ---------------------------------------------------------------------------------------------

# State 2 ("done") has two zero lower bounds; state 1 is the goal (a sure self-loop).
ZERO_TRA = """3 3 7
0 0 0 [0.3,0.6] a
0 0 1 [0.2,0.5] a
0 0 2 [0.1,0.4] a
1 0 1 [1,1] a
2 0 0 [0,0.5] a
2 0 1 [0,0.3] a
2 0 2 [0.5,1] a
"""
ZERO_LAB = '0="init" 1="goal" 2="done"\n0: 0\n1: 1\n2: 2\n'


@pytest.fixture
def zeros(tmp_path) -> Path:
    (tmp_path / "z.tra").write_text(ZERO_TRA)
    (tmp_path / "z.lab").write_text(ZERO_LAB)
    return tmp_path / "z.tra"


@pytest.mark.parametrize("prop", ['Pmaxmin=? [ F "goal" ]', 'Pminmin=? [ G !"goal" ]'])
def test_unbounded_with_zero_lower_bounds_is_refused_in_one_line(zeros, tmp_path, prop):
    res = solve_cli(zeros, prop, tmp_path / "o", as_json=False)
    assert res.exit_code == 2
    assert res.output == (
        "Error: Storm checks unbounded properties of interval models only without zero lower "
        "bounds (it requires graph preservation); this model has 2 outside the property's goal "
        "and avoid states: the bundled engine (--backend bundled) answers it\n")
    assert not (tmp_path / "o").exists()
    # the bundled engine answers it; Storm answers the bounded property
    res = CliRunner().invoke(cli, ["solve", str(zeros), "--property", prop,
                                   "--out", str(tmp_path / "b"), "--json"])
    assert res.exit_code == 0, res.output
    bounded = prop.replace("F ", "F<=6 ").replace("G ", "G<=6 ")
    res = solve_cli(zeros, bounded, tmp_path / "s")
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["storm_check"]["max_abs_diff"] <= AGREE


@pytest.mark.parametrize("prop", ['Pmaxmin=? [ F "done" ]', 'Pmaxmax=? [ !"goal" U "done" ]',
                                  'Pminmax=? [ F "goal"|"done" ]', 'Pminmin=? [ G !"done" ]'])
def test_zero_lower_bounds_in_goal_and_avoid_states_do_not_matter(zeros, tmp_path, prop):
    # State 2 is the target or avoided: Storm gets it absorbing, without its row.
    res = solve_cli(zeros, prop, tmp_path / "o", "--tolerance", TIGHT)
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["storm_check"]["max_abs_diff"] <= AGREE
    values = json.loads((tmp_path / "o" / "solution.json").read_text())["values"]
    np.testing.assert_allclose(values, engine(zeros, prop).value, atol=AGREE, rtol=0)


def test_prism_refuses_a_property_in_one_line(hand, tmp_path):
    res = CliRunner().invoke(cli, ["solve", str(hand), "--property", 'Pmaxmin=? [ F x=2 ]',
                                   "--backend", "prism", "--out", str(tmp_path / "o")],
                             env={"MTIMDP_PRISM": "/nonexistent"})
    assert res.exit_code == 2
    assert res.output == (
        "Error: PRISM's IMDP check of a model file's property is not supported: use the bundled "
        "engine (--backend bundled) or Storm (--backend storm)\n")
    assert not (tmp_path / "o").exists()


def test_bundled_output_has_no_storm_check(hand, tmp_path):
    res = CliRunner().invoke(cli, ["solve", str(hand), "--property", 'Pmaxmin=? [ G<=3 x!=1 ]',
                                   "--out", str(tmp_path / "o"), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["backend"] == "bundled" and "storm_check" not in out


# ---------------------------------------------------------------------------------------------
# Random graph-preserving iMDPs, written as DRN
# ---------------------------------------------------------------------------------------------

@st.composite
def positive_imdp(draw) -> IMDP:
    """A random feasible iMDP without zero lower bounds (graph-preserving): states with 0-2
    choices, some goal and unsafe states."""
    n = draw(st.integers(2, 5))
    rows, choices = [], []
    for s in range(n):
        k = draw(st.sampled_from([0, 1, 1, 2]))
        for a in range(k):
            succ = sorted(draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=n)))
            w = np.array(draw(st.lists(st.integers(1, 5), min_size=len(succ),
                                       max_size=len(succ))), float)
            p = w / w.sum()
            shrink = np.array(draw(st.lists(st.sampled_from([0.0, 0.3, 0.6, 0.9]),
                                            min_size=len(succ), max_size=len(succ))))
            grow = np.array(draw(st.lists(st.sampled_from([0.0, 0.05, 0.4, 1.0]),
                                          min_size=len(succ), max_size=len(succ))))
            rows.append({j: (float(lo), float(hi)) for j, lo, hi in
                         zip(succ, p * (1 - shrink), np.minimum(1.0, p + grow), strict=True)})
            choices.append((s, a, len(rows) - 1, None))
    # at least one of each (the DRN lists a label only with its states)
    goal = tuple(s for s in range(n - 1) if draw(st.integers(0, 2)) == 0) or (0,)
    avoid = tuple(s for s in range(n) if s not in goal and draw(st.integers(0, 3)) == 0) or \
        (n - 1,)
    if not rows:
        rows.append({0: (1.0, 1.0)})
    return pool_model(n, rows, choices, goal, avoid)


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=positive_imdp(), K=st.integers(0, 5))
def test_storm_equals_the_engine_on_random_models(m, K):
    from mtimdp_cli.solvers.storm import export_drn

    paths = ['F "goal"', f'F<={K} "goal"', f'!"unsafe" U<={K} "goal"', f'G<={K} !"unsafe"',
             '!"unsafe" U "goal"', 'G !"unsafe"']
    props = [f"P{d}=? [ {p} ]" for p in paths for d in DIRECTIONS]
    with tempfile.TemporaryDirectory(prefix="mtimdp-test-") as tmp:
        drn = export_drn(m, Path(tmp) / "m.drn")
        (Path(tmp) / "all.props").write_text("\n".join(props) + "\n")
        res = solve_cli(drn, str(Path(tmp) / "all.props"), Path(tmp) / "o", "--tolerance",
                        TIGHT)
        assert res.exit_code == 0, res.output
        out = json.loads(res.output)
        written = json.loads((Path(tmp) / "o" / "solution.json").read_text())
        for prop, got, values in zip(props, out["properties"], written["property_values"],
                                     strict=True):
            assert got["property"] == prop
            assert got["storm_check"]["max_abs_diff"] <= AGREE, prop
            ref = engine(drn, prop)
            np.testing.assert_allclose(values, ref.value, atol=AGREE, rtol=0, err_msg=prop)
