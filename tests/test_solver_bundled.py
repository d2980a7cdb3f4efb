"""Tests of the bundled robust value iterator (mtimdp_cli.solvers.bundled).

Hand-solved models first (expected numbers worked out in the comments), then property tests on
random feasible models against the loop-based reference implementation, then kernel agreement on
a larger random model.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtimdp_cli.errors import BackendError, ModelError
from mtimdp_cli.imdp import IMDP, from_entries
from mtimdp_cli.solvers import kernels, reference
from mtimdp_cli.solvers.bundled import solve, value_table
from mtimdp_cli.solvers.solution import NO_ACTION

from .rows import hull_row, pool_model

KERNELS = ["numpy"] + (["numba"] if kernels.numba_available() else [])
TOL = 1e-12


def build(n_states: int, choices: list[tuple[int, int, dict[int, tuple[float, float]]]],
          goal: tuple[int, ...] = (), avoid: tuple[int, ...] = ()) -> IMDP:
    """A one-row-per-choice model from ``(state, action, {successor: (lo, hi)})`` triples."""
    choice_state, choice_action, e_choice, e_col, e_lo, e_hi = [], [], [], [], [], []
    for c, (s, a, succ) in enumerate(choices):
        choice_state.append(s)
        choice_action.append(a)
        for j in sorted(succ):
            e_choice.append(c)
            e_col.append(j)
            e_lo.append(succ[j][0])
            e_hi.append(succ[j][1])
    g = np.zeros(n_states, bool)
    g[list(goal)] = True
    v = np.zeros(n_states, bool)
    v[list(avoid)] = True
    return from_entries(n_states, np.array(choice_state, np.int64),
                        np.array(choice_action, np.int64), np.array(e_choice, np.int64),
                        np.array(e_col, np.int64), np.array(e_lo, float), np.array(e_hi, float),
                        g, v)


# --------------------------------------------------------------------------------------------
# Hand-solved models
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kernel", KERNELS)
def test_single_interval_choice(kernel):
    # State 0 has one choice: goal 1 in [0.3, 0.6], sink 2 (no choice) in [0.4, 0.7]. K = 1.
    # Lower: lo gives 0.3 to the goal and 0.4 to the sink, the remaining 0.3 goes to the
    # lowest-valued successor first: the sink (value 0) takes all 0.3 (gap 0.3) -> 0.3 * 1 = 0.3.
    # Upper: the remaining 0.3 goes to the goal first (gap 0.3) -> 0.6.
    m = build(3, [(0, 0, {1: (0.3, 0.6), 2: (0.4, 0.7)})], goal=(1,))
    sol = solve(m, 1, kernel=kernel)
    np.testing.assert_allclose(sol.lower, [0.3, 1.0, 0.0], atol=TOL, rtol=0)
    np.testing.assert_allclose(sol.upper, [0.6, 1.0, 0.0], atol=TOL, rtol=0)
    assert sol.policy.tolist() == [[0, NO_ACTION, NO_ACTION]]
    assert sol.backend == "bundled" and sol.model == "imdp" and sol.horizon == 1
    assert sol.policy.dtype == np.int64 and set(sol.timings) == {"solve"}


@pytest.mark.parametrize("kernel", KERNELS)
def test_robust_and_optimistic_choices_differ(kernel):
    # State 0, goal 1, sink 2. Action 3: goal [0.5, 0.5], sink [0.5, 0.5] -> exactly 0.5 both ways.
    # Action 7: goal [0.2, 0.9], sink [0.1, 0.8]; remaining mass 1 - 0.3 = 0.7.
    #   lower: the sink takes 0.7 (gap 0.7) -> goal keeps 0.2 -> 0.2;
    #   upper: the goal takes 0.7 (gap 0.7) -> 0.9.
    # Robust choice: action 3 (0.5 > 0.2); optimistic value max(0.5, 0.9) = 0.9 from action 7.
    m = build(3, [(0, 3, {1: (0.5, 0.5), 2: (0.5, 0.5)}),
                  (0, 7, {1: (0.2, 0.9), 2: (0.1, 0.8)})], goal=(1,))
    sol = solve(m, 1, kernel=kernel)
    assert sol.lower[0] == pytest.approx(0.5, abs=TOL)
    assert sol.upper[0] == pytest.approx(0.9, abs=TOL)
    assert sol.policy[0, 0] == 3


@pytest.mark.parametrize("kernel", KERNELS)
def test_two_step_horizon(kernel):
    # Chain 0 -> 1 -> goal 2; sink 3 has no choice.
    #   state 0: 1 in [0.8, 1.0], 3 in [0.0, 0.2]   (remaining mass 0.2)
    #   state 1: 2 in [0.5, 0.9], 3 in [0.1, 0.5]   (remaining mass 0.4)
    # V_2 = [0, 0, 1, 0].
    # V_1: state 0 sees only value-0 successors -> 0; state 1: the sink takes the 0.4 -> 0.5.
    # V_0: state 0: lo part 0.8 * V_1(1) = 0.4; the 0.2 goes to the sink (value 0) -> 0.4.
    #      state 1: 0.5 again.
    # U_1: state 1: the goal takes 0.4 -> 0.9; state 0: 0.  U_0: state 0: 1 takes the 0.2
    #      (gap 0.2) -> 1.0 * 0.9 = 0.9; state 1: 0.9.
    m = build(4, [(0, 0, {1: (0.8, 1.0), 3: (0.0, 0.2)}),
                  (1, 0, {2: (0.5, 0.9), 3: (0.1, 0.5)})], goal=(2,))
    sol = solve(m, 2, kernel=kernel)
    np.testing.assert_allclose(sol.lower, [0.4, 0.5, 1.0, 0.0], atol=TOL, rtol=0)
    np.testing.assert_allclose(sol.upper, [0.9, 0.9, 1.0, 0.0], atol=TOL, rtol=0)
    # State 0 still gets its (only, value-0) action at t = 1: a choosing state always has one.
    assert sol.policy.tolist() == [[0, 0, NO_ACTION, NO_ACTION], [0, 0, NO_ACTION, NO_ACTION]]
    table = value_table(m, 2, kernel=kernel)
    np.testing.assert_allclose(table, [[0.4, 0.5, 1, 0], [0, 0.5, 1, 0], [0, 0, 1, 0]],
                               atol=TOL, rtol=0)
    # One step is not enough from state 0.
    assert solve(m, 1, kernel=kernel).lower[0] == 0.0


@pytest.mark.parametrize("kernel", KERNELS)
def test_self_loop_three_steps(kernel):
    # State 0: self [0.4, 0.6], goal 1 [0.3, 0.5], sink 2 [0.1, 0.2]; remaining mass 0.2.
    # Lower, V_3 = [0, 1, 0]:
    #   V_2(0): successors 0 and 2 have value 0, so the 0.2 lands on value 0 -> 0.3 (goal's lo).
    #   V_1(0): order sink (0) < self (0.3) < goal (1). lo part 0.4*0.3 + 0.3 = 0.42; the sink
    #           takes 0.1 (its gap), the self-loop the other 0.1 -> + 0.1*0.3 = 0.45.
    #   V_0(0): lo part 0.4*0.45 + 0.3 = 0.48; sink 0.1, self 0.1*0.45 -> 0.525.
    # Upper: the 0.2 always goes to the goal first (gap 0.2):
    #   U_2 = 0.3 + 0.2 = 0.5;  U_1 = 0.4*0.5 + 0.5 = 0.7;  U_0 = 0.4*0.7 + 0.5 = 0.78.
    m = build(3, [(0, 0, {0: (0.4, 0.6), 1: (0.3, 0.5), 2: (0.1, 0.2)})], goal=(1,))
    sol = solve(m, 3, kernel=kernel)
    assert sol.lower[0] == pytest.approx(0.525, abs=TOL)
    assert sol.upper[0] == pytest.approx(0.78, abs=TOL)
    np.testing.assert_allclose(value_table(m, 3, kernel=kernel)[:, 0], [0.525, 0.45, 0.3, 0.0],
                               atol=TOL, rtol=0)


@pytest.mark.parametrize("kernel", KERNELS)
def test_goal_avoid_and_absorbing_states(kernel):
    # 0: goal with a choice      -> 1, no action (absorbing)
    # 1: avoid, its choice would reach the goal surely -> 0, no action
    # 2: goal AND avoid          -> goal wins: 1, no action
    # 3: no choice, not goal     -> 0, no action
    # 4: 2 in [0.5, 0.5], 3 in [0.5, 0.5]        -> 0.5 (state 2 counts as goal)
    # 5: 1 in [1, 1]                             -> 0 (entering the avoid state ends the run)
    m = build(6, [(0, 0, {3: (1.0, 1.0)}), (1, 0, {0: (1.0, 1.0)}),
                  (4, 0, {2: (0.5, 0.5), 3: (0.5, 0.5)}), (5, 1, {1: (1.0, 1.0)})],
              goal=(0, 2), avoid=(1, 2))
    for horizon in (1, 4):
        sol = solve(m, horizon, kernel=kernel)
        np.testing.assert_allclose(sol.lower, [1, 0, 1, 0, 0.5, 0], atol=TOL, rtol=0)
        np.testing.assert_allclose(sol.upper, [1, 0, 1, 0, 0.5, 0], atol=TOL, rtol=0)
        for t in range(horizon):
            assert sol.policy[t].tolist() == [NO_ACTION] * 4 + [0, 1]


@pytest.mark.parametrize("kernel", KERNELS)
def test_ties_pick_the_lowest_action(kernel):
    # Two identical choices (labels 2 and 5) and a worse one (label 9): 2 wins the tie.
    succ = {1: (0.5, 0.5), 2: (0.5, 0.5)}
    m = build(3, [(0, 2, succ), (0, 5, succ), (0, 9, {2: (1.0, 1.0)})], goal=(1,))
    sol = solve(m, 2, kernel=kernel)
    assert sol.policy[:, 0].tolist() == [2, 2]


@pytest.mark.parametrize("kernel", KERNELS)
def test_rows_in_any_pool_order(kernel):
    # State 0 uses pool row 1 and state 1 uses pool row 0 (and state 2 shares row 1 with state 0).
    #   row 0: goal 3 [0.2, 0.4], sink 4 [0.6, 0.8]          -> lower 0.2, upper 0.4
    #   row 1: goal 3 [0.5, 0.5], state 1 [0.5, 0.5]         -> 0.5 + 0.5 * V(1)
    # K = 2: V_1 = [0.5, 0.2, 0.5, 1, 0], V_0(0) = 0.5 + 0.5 * 0.2 = 0.6; upper 0.5 + 0.5 * 0.4.
    rows = [{3: (0.2, 0.4), 4: (0.6, 0.8)}, {1: (0.5, 0.5), 3: (0.5, 0.5)}]
    m = pool_model(5, rows, [(0, 0, 1, None), (1, 0, 0, None), (2, 0, 1, None)], goal=(3,))
    sol = solve(m, 2, kernel=kernel)
    np.testing.assert_allclose(sol.lower, [0.6, 0.2, 0.6, 1, 0], atol=TOL, rtol=0)
    np.testing.assert_allclose(sol.upper, [0.7, 0.4, 0.7, 1, 0], atol=TOL, rtol=0)
    m2 = pool_model(5, rows, [(0, 0, 1, None), (1, 0, 0, None)], goal=(3,))
    np.testing.assert_allclose(solve(m2, 2, kernel=kernel).lower, [0.6, 0.2, 0, 1, 0],
                               atol=TOL, rtol=0)


@pytest.mark.parametrize("kernel", KERNELS)
def test_horizon_zero(kernel):
    m = build(3, [(0, 0, {1: (0.3, 0.6), 2: (0.4, 0.7)})], goal=(1,), avoid=(2,))
    sol = solve(m, 0, kernel=kernel)
    assert sol.lower.tolist() == [0.0, 1.0, 0.0] and sol.upper.tolist() == [0.0, 1.0, 0.0]
    assert sol.policy.shape == (0, 3) and sol.policy.dtype == np.int64
    assert value_table(m, 0, kernel=kernel).tolist() == [[0.0, 1.0, 0.0]]


# The rmdp example. State 0 has one choice with two sub-region rows; 1 is the goal, 2 and 3 are
# value-0 sinks (no choice). K = 1.
#   row A: goal [0.3, 0.8], sink 2 [0.2, 0.3]. Remaining 0.5: sink 2 takes 0.1 (gap), the goal
#          the other 0.4 -> lower 0.3 + 0.4 = 0.7; upper: goal takes 0.5 -> 0.8.
#   row B: goal [0.75, 0.8], sink 3 [0.2, 0.3]. Remaining 0.05 -> sink 3 -> lower 0.75;
#          upper 0.8.
#   rmdp: lower = min(0.7, 0.75) = 0.7, upper = max(0.8, 0.8) = 0.8.
#   hull: goal [min 0.3, max 0.8], sink 2 [0 (B lacks it), 0.3], sink 3 [0 (A lacks it), 0.3].
#         Remaining 1 - 0.3 = 0.7: sinks take 0.3 + 0.3, goal 0.1 -> lower 0.4 (< 0.7: the hull
#         combines A's low goal bound with B's sink 3); upper: goal takes 0.5 -> 0.8.
RMDP_ROWS = [
    {1: (0.3, 0.8), 2: (0.0, 0.3), 3: (0.0, 0.3)},  # 0: the hull
    {1: (0.3, 0.8), 2: (0.2, 0.3)},  # 1: A
    {1: (0.75, 0.8), 3: (0.2, 0.3)},  # 2: B
]


@pytest.mark.parametrize("kernel", KERNELS)
def test_rmdp_beats_the_hull(kernel):
    m = pool_model(4, RMDP_ROWS, [(0, 4, 0, [1, 2])], goal=(1,))
    hull = solve(m, 1, model="imdp", kernel=kernel)
    exact = solve(m, 1, model="rmdp", kernel=kernel)
    assert hull.lower[0] == pytest.approx(0.4, abs=TOL)
    assert exact.lower[0] == pytest.approx(0.7, abs=TOL)
    assert hull.upper[0] == pytest.approx(0.8, abs=TOL)
    assert exact.upper[0] == pytest.approx(0.8, abs=TOL)
    assert exact.model == "rmdp" and exact.policy[0, 0] == 4
    # Each single sub-region alone: A -> 0.7, B -> 0.75 (both >= the rmdp value).
    only_a = pool_model(4, RMDP_ROWS, [(0, 4, 1, None)], goal=(1,))
    only_b = pool_model(4, RMDP_ROWS, [(0, 4, 2, None)], goal=(1,))
    assert solve(only_a, 1, kernel=kernel).lower[0] == pytest.approx(0.7, abs=TOL)
    assert solve(only_b, 1, kernel=kernel).lower[0] == pytest.approx(0.75, abs=TOL)
    ref_lower, ref_upper, _ = reference.solve(m, 1, "rmdp")
    assert ref_lower[0] == pytest.approx(0.7, abs=TOL) and ref_upper[0] == pytest.approx(0.8)


@pytest.mark.parametrize("kernel", KERNELS)
def test_rmdp_without_subregions_is_imdp(kernel):
    m = build(3, [(0, 0, {0: (0.4, 0.6), 1: (0.3, 0.5), 2: (0.1, 0.2)})], goal=(1,))
    a, b = solve(m, 3, model="imdp", kernel=kernel), solve(m, 3, model="rmdp", kernel=kernel)
    assert np.array_equal(a.lower, b.lower) and np.array_equal(a.upper, b.upper)
    assert np.array_equal(a.policy, b.policy)


def test_bad_options():
    m = build(2, [(0, 0, {1: (1.0, 1.0)})], goal=(1,))
    with pytest.raises(ModelError, match="model"):
        solve(m, 1, model="hull")
    with pytest.raises(ModelError, match="horizon"):
        solve(m, -1)
    with pytest.raises(ModelError, match="horizon"):
        solve(m, 1.5)
    with pytest.raises(ModelError, match="kernel"):
        solve(m, 1, kernel="cuda")


def test_numba_missing(monkeypatch):
    monkeypatch.setattr(kernels, "_NUMBA", None)
    assert kernels.resolve_kernel("auto") == "numpy"
    with pytest.raises(BackendError, match="numba"):
        solve(build(2, [(0, 0, {1: (1.0, 1.0)})], goal=(1,)), 1, kernel="numba")
    sol = solve(build(2, [(0, 0, {1: (1.0, 1.0)})], goal=(1,)), 1, kernel="auto")
    assert sol.lower.tolist() == [1.0, 1.0]


def test_auto_kernel_weighs_numba_start_up():
    small = kernels._NUMBA_MIN_WORK - 1
    assert kernels.resolve_kernel("auto", small) == "numpy"
    want = "numba" if kernels.numba_available() else "numpy"
    assert kernels.resolve_kernel("auto", kernels._NUMBA_MIN_WORK) == want
    assert kernels.resolve_kernel("auto") == want


def test_progress_bar_does_not_change_results(capsys):
    m = build(3, [(0, 0, {0: (0.4, 0.6), 1: (0.3, 0.5), 2: (0.1, 0.2)})], goal=(1,))
    sol = solve(m, 3, progress=True)
    assert sol.lower[0] == pytest.approx(0.525, abs=TOL)
    assert capsys.readouterr().out == ""


# --------------------------------------------------------------------------------------------
# Property tests on random feasible models
# --------------------------------------------------------------------------------------------

HORIZONS = st.sampled_from([1, 2, 3, 4, 5, 6, 0])  # 0 last: it is the trivial case
SHRINK = [0.0, 0.0, 0.1, 0.3, 0.5, 1.0]  # lo = p (1 - shrink): repeated 0 makes point masses common
GROW = [0.0, 0.0, 0.05, 0.3, 1.0]  # hi = min(1, p + grow)


@st.composite
def random_row(draw, n_states: int) -> dict[int, tuple[float, float]]:
    succ = sorted(draw(st.sets(st.integers(0, n_states - 1), min_size=1, max_size=n_states)))
    n = len(succ)
    weights = np.array(draw(st.lists(st.integers(1, 4), min_size=n, max_size=n)), float)
    # Mostly grid values (exact ties, point masses, gaps equal to the remaining mass), some
    # arbitrary ones.
    unit = st.floats(0.0, 1.0)
    shrink = np.array(draw(st.lists(st.sampled_from(SHRINK) | unit, min_size=n, max_size=n)))
    grow = np.array(draw(st.lists(st.sampled_from(GROW) | unit, min_size=n, max_size=n)))
    p = weights / weights.sum()
    lo = p * (1.0 - shrink)
    hi = np.minimum(1.0, p + grow)
    return {j: (float(a), float(b)) for j, a, b in zip(succ, lo, hi, strict=True)}


@st.composite
def random_model(draw, subregions: bool) -> IMDP:
    n_states = draw(st.integers(2, 8))
    rows: list[dict[int, tuple[float, float]]] = []
    choices: list[tuple[int, int, int, list[int] | None]] = []
    for s in range(n_states):
        # sampled_from, not integers(0, 3): hypothesis favours 0 for integers, and a model where
        # nobody chooses tests little.
        n_choices = draw(st.sampled_from([1, 2, 3, 0]))
        labels = sorted(draw(st.sets(st.integers(0, 6), min_size=n_choices, max_size=n_choices)))
        for a in labels:
            if choices and draw(st.integers(0, 3)) == 0:
                # Pool a row (or a set of sub-region rows) already used by another choice.
                _, _, row, subs = choices[draw(st.integers(0, len(choices) - 1))]
                choices.append((s, a, row, subs))
                continue
            if subregions:
                subs = []
                for _ in range(draw(st.integers(1, 3))):
                    rows.append(draw(random_row(n_states)))
                    subs.append(len(rows) - 1)
                rows.append(hull_row([rows[r] for r in subs]))
                choices.append((s, a, len(rows) - 1, subs))
            else:
                rows.append(draw(random_row(n_states)))
                choices.append((s, a, len(rows) - 1, None))
    goal = tuple(s for s in range(n_states) if draw(st.integers(0, 2)) == 0)
    avoid = tuple(s for s in range(n_states) if draw(st.integers(0, 4)) == 0)
    if not rows:  # the model needs a (possibly unused) row pool shape; one dummy row is fine
        rows.append({0: (1.0, 1.0)})
    return pool_model(n_states, rows, choices, goal, avoid)


def check_solution(m: IMDP, horizon: int, model: str) -> dict[str, np.ndarray]:
    """All invariants of one (model, horizon, model kind); returns the lower bounds by kernel."""
    ref_lower, ref_upper, _ = reference.solve(m, horizon, model)
    inactive = m.goal | m.avoid | (np.diff(m.state_ptr) == 0)
    lowers = {}
    for kernel in KERNELS:
        sol = solve(m, horizon, model=model, kernel=kernel)
        np.testing.assert_allclose(sol.lower, ref_lower, atol=TOL, rtol=0)
        np.testing.assert_allclose(sol.upper, ref_upper, atol=TOL, rtol=0)
        assert np.all(sol.lower <= sol.upper)
        assert np.all((sol.lower >= 0) & (sol.upper <= 1))
        assert np.all(sol.lower[m.goal] == 1.0) and np.all(sol.upper[m.goal] == 1.0)
        assert np.all(sol.upper[(m.avoid | (np.diff(m.state_ptr) == 0)) & ~m.goal] == 0.0)
        assert sol.policy.shape == (horizon, m.n_states) and sol.policy.dtype == np.int64
        assert np.all((sol.policy == NO_ACTION) == inactive[None, :])
        # The returned policy achieves the robust value against the worst case.
        achieved = reference.evaluate_policy(m, horizon, sol.policy, model)
        np.testing.assert_allclose(achieved, sol.lower, atol=TOL, rtol=0)
        table = value_table(m, horizon, model=model, kernel=kernel)
        assert table.shape == (horizon + 1, m.n_states)
        np.testing.assert_array_equal(table[0], sol.lower)
        np.testing.assert_array_equal(table[horizon], m.goal.astype(float))
        lowers[kernel] = sol.lower
    return lowers


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=random_model(subregions=False), horizon=HORIZONS)
def test_random_imdp_matches_reference(m, horizon):
    for model in ("imdp", "rmdp"):
        check_solution(m, horizon, model)


def single_region(m: IMDP, pick: int) -> IMDP:
    """The model where every choice keeps only one of its sub-region rows (0 first, -1 last)."""
    rows = m.sub_rows[m.sub_ptr[:-1]] if pick == 0 else m.sub_rows[m.sub_ptr[1:] - 1]
    return IMDP(state_ptr=m.state_ptr, choice_action=m.choice_action, choice_row=rows,
                row_ptr=m.row_ptr, cols=m.cols, lo=m.lo, hi=m.hi, goal=m.goal, avoid=m.avoid)


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=random_model(subregions=True), horizon=HORIZONS)
def test_random_subregion_model(m, horizon):
    hull = check_solution(m, horizon, "imdp")
    exact = check_solution(m, horizon, "rmdp")
    for kernel in KERNELS:
        assert np.all(exact[kernel] >= hull[kernel] - TOL)
    if m.sub_ptr is None:
        return
    # Union of the sub-region sets lies inside the hull: optimistic values can only shrink.
    assert np.all(solve(m, horizon, model="rmdp").upper <= solve(m, horizon).upper + TOL)
    for pick in (0, -1):
        fixed = solve(single_region(m, pick), horizon)
        assert np.all(exact[KERNELS[0]] <= fixed.lower + TOL)
        assert np.all(fixed.upper <= solve(m, horizon, model="rmdp").upper + TOL)


# --------------------------------------------------------------------------------------------
# Larger random models: kernel agreement, long rows, pooled rows
# --------------------------------------------------------------------------------------------

def large_model(n_states: int, choices: int, seed: int, long_rows: bool = True,
                sub_regions: int = 1) -> IMDP:
    """Random feasible model with local successors, varied row lengths and sub-region rows.

    Every choice gets ``sub_regions`` sub-region rows plus their hull (or one row when
    ``sub_regions == 1``); row lengths are mostly 1..12, with some rows of 33..60 successors
    (the numba kernel sorts those differently) when ``long_rows``.
    """
    rng = np.random.default_rng(seed)
    n_choices = n_states * choices
    n_rows = n_choices * sub_regions
    lengths = rng.integers(1, 13, n_rows)
    if long_rows:
        pick = rng.random(n_rows) < 0.03
        lengths[pick] = rng.integers(33, 61, pick.sum())
    lengths = np.minimum(lengths, n_states)
    row_cols, row_lo, row_hi = [], [], []
    owner = np.repeat(np.arange(n_states), choices * sub_regions)
    for r in range(n_rows):  # building only; the solver itself never loops like this
        window = np.arange(owner[r] - 40, owner[r] + 41) % n_states
        cols = np.sort(rng.choice(np.unique(window), lengths[r], replace=False))
        p = rng.random(lengths[r]) + 0.05
        p /= p.sum()
        shrink = np.where(rng.random(lengths[r]) < 0.2, 0.0, rng.random(lengths[r]))
        grow = np.where(rng.random(lengths[r]) < 0.2, 0.0, 0.3 * rng.random(lengths[r]))
        row_cols.append(cols)
        row_lo.append(p * (1 - shrink))
        row_hi.append(np.minimum(1.0, p + grow))
    if sub_regions > 1:
        pool = [dict(zip(c.tolist(), zip(a.tolist(), b.tolist(), strict=True), strict=True))
                for c, a, b in zip(row_cols, row_lo, row_hi, strict=True)]
        hulls = [hull_row(pool[c * sub_regions:(c + 1) * sub_regions]) for c in range(n_choices)]
        rows = pool + hulls
        chosen = [(c // choices, c % choices, n_rows + c,
                   list(range(c * sub_regions, (c + 1) * sub_regions))) for c in range(n_choices)]
    else:
        rows = [dict(zip(c.tolist(), zip(a.tolist(), b.tolist(), strict=True), strict=True))
                for c, a, b in zip(row_cols, row_lo, row_hi, strict=True)]
        # Pool rows: every fifth choice reuses the row of the choice before it.
        chosen = [(c // choices, c % choices, c - 1 if c % 5 == 4 else c, None)
                  for c in range(n_choices)]
    labels = rng.random(n_states)
    goal = tuple(np.flatnonzero(labels < 0.05).tolist())
    avoid = tuple(np.flatnonzero(labels > 0.95).tolist())
    return pool_model(n_states, rows, chosen, goal, avoid)


@pytest.mark.skipif(not kernels.numba_available(), reason="numba not installed")
def test_numba_and_numpy_kernels_agree_on_a_large_model():
    m = large_model(2000, 4, seed=1)
    assert len(m.cols) > 40_000
    a = solve(m, 25, kernel="numpy")
    b = solve(m, 25, kernel="numba")
    np.testing.assert_allclose(a.lower, b.lower, atol=TOL, rtol=0)
    np.testing.assert_allclose(a.upper, b.upper, atol=TOL, rtol=0)
    assert 0.0 < a.lower.mean() < a.upper.mean() < 1.0  # a non-trivial model
    # Equal values give equal argmax sets; only exact float ties could break differently, and
    # the rows here have no such near-ties in practice.
    assert np.mean(a.policy == b.policy) > 0.999
    # The solve above is small enough for the serial numba loop; check the threaded one too,
    # on arbitrary value vectors (ties included).
    rows = np.arange(m.n_rows)
    rng = np.random.default_rng(5)
    v = rng.random(m.n_states)
    u = np.round(rng.random(m.n_states), 1)
    ref = kernels.NumpyKernel(m.row_ptr, m.cols, m.lo, m.hi, rows).evaluate(v, u)
    for parallel in (True, False):
        got = kernels.NumbaKernel(m.row_ptr, m.cols, m.lo, m.hi, rows, parallel).evaluate(v, u)
        np.testing.assert_allclose(got[0], ref[0], atol=TOL, rtol=0)
        np.testing.assert_allclose(got[1], ref[1], atol=TOL, rtol=0)


def test_medium_models_match_reference():
    # Long rows (numba's argsort branch, several numpy length groups), pooled rows, sub-regions.
    for m in (large_model(150, 3, seed=2), large_model(80, 2, seed=3, sub_regions=3)):
        for model in ("imdp", "rmdp"):
            ref_lower, ref_upper, _ = reference.solve(m, 4, model)
            for kernel in KERNELS:
                sol = solve(m, 4, model=model, kernel=kernel)
                np.testing.assert_allclose(sol.lower, ref_lower, atol=TOL, rtol=0)
                np.testing.assert_allclose(sol.upper, ref_upper, atol=TOL, rtol=0)
                achieved = reference.evaluate_policy(m, 4, sol.policy, model)
                np.testing.assert_allclose(achieved, sol.lower, atol=TOL, rtol=0)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.floats(0, 0.3)), min_size=1, max_size=80),
       st.floats(0, 1))
def test_quickselect_fill_equals_sort_then_fill(pairs, left):
    """The long-row path (three-way quickselect) against a plain sort; keys with many ties."""
    from mtimdp_cli.solvers.kernels import _fill_py, _select_fill_py

    keys = np.array([k / 7 for k, _ in pairs])
    gaps = np.array([g for _, g in pairs])
    for sign in (1.0, -1.0):
        k_sel = sign * keys  # the kernel passes -u for the optimistic order
        want = _fill_py(len(keys), k_sel[np.argsort(k_sel, kind="stable")],
                        gaps[np.argsort(k_sel, kind="stable")], left, 0.0, sign)
        got = _select_fill_py(len(keys), k_sel.copy(), gaps.copy(), left, 0.0, sign)
        assert got == pytest.approx(want, abs=1e-12)


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6), st.floats(0, 0.3)), min_size=1,
                max_size=16), st.floats(0, 1), st.floats(-1, 1))
def test_rank_fill_equals_sort_then_fill(entries, left, acc):
    """The short-row path (fill by ranks, no sort) against a stable sort then the fill, for the
    pessimistic keys and the optimistic ones at once; many ties, zero gaps, left beyond the gaps."""
    from mtimdp_cli.solvers.kernels import _fill_py, _rank_fill_py

    n = len(entries)
    key_v = np.array([a / 7 for a, _, _ in entries])
    key_u = np.array([-b / 7 for _, b, _ in entries])
    gaps = np.array([g for _, _, g in entries])
    got = _rank_fill_py(n, key_v.copy(), key_u.copy(), gaps.copy(), left, acc, -acc,
                        np.empty(n), np.empty(n))
    for k, keys, sign, start in ((0, key_v, 1.0, acc), (1, key_u, -1.0, -acc)):
        order = np.argsort(keys, kind="stable")
        want = _fill_py(n, keys[order], gaps[order], left, start, sign)
        assert got[k] == pytest.approx(want, abs=1e-15 * n)
