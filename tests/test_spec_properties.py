"""Properties of the infinite-horizon engine on random small iMDPs (hypothesis): graph
precomputation against brute force over strategies and closed sets, finite-horizon values
converging monotonically to the infinite-horizon value, and soundness of the certified bounds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from mtimdp_cli.imdp import IMDP, from_entries
from mtimdp_cli.spec.engine import Layered
from mtimdp_cli.spec.product import plain_product

DYADIC = [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0]


@st.composite
def random_imdp(draw, max_states=5):
    """States 0..n-1; the last is the goal, the one before it the sink (avoid); rows with
    dyadic bounds and sum lo < 1 <= sum hi (so hi > 0 means nature can use the successor)."""
    n = draw(st.integers(3, max_states))
    cs, ca, ec, col, lo, hi = [], [], [], [], [], []
    c = 0
    for s in range(n - 2):
        for a in range(draw(st.integers(0, 2))):
            succ = sorted(draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=3)))
            los = [draw(st.sampled_from(DYADIC[:5])) for _ in succ]
            his = [max(lv, draw(st.sampled_from(DYADIC))) for lv in los]
            if sum(los) >= 1:
                los = [0.0] * len(los)
            if sum(his) < 1:
                his[-1] = min(1.0, his[-1] + 1 - sum(his))
                if sum(his) < 1:
                    continue
            cs.append(s)
            ca.append(a)
            for j, lv, hv in zip(succ, los, his):
                ec.append(c)
                col.append(j)
                lo.append(lv)
                hi.append(hv)
            c += 1
    goal = np.zeros(n, bool)
    goal[n - 1] = True
    avoid = np.zeros(n, bool)
    avoid[n - 2] = True
    return from_entries(n, cs, ca, ec, col, lo, hi, goal, avoid)


def rows_of(m):
    """choice -> list of (succ, lo, hi)."""
    out = []
    for c in range(m.n_choices):
        r = m.choice_row[c]
        out.append([(int(m.cols[e]), float(m.lo[e]), float(m.hi[e]))
                    for e in range(m.row_ptr[r], m.row_ptr[r + 1])])
    return out


def brute_positive(m):
    """Value > 0 iff the controller can force positive mass towards the goal: least set W with
    the goal, adding s when some choice's every distribution hits W (sum lo over W > 0 or
    sum hi outside W < 1), evaluated with exact sums."""
    rows = rows_of(m)
    W = set(np.flatnonzero(m.goal).tolist())
    changed = True
    while changed:
        changed = False
        for s in range(m.n_states):
            if s in W or m.avoid[s]:
                continue
            for c in range(m.state_ptr[s], m.state_ptr[s + 1]):
                lo_in = sum(lo for j, lo, _ in rows[c] if j in W)
                hi_out = sum(hi for j, _, hi in rows[c] if j not in W)
                if lo_in > 0 or hi_out < 1:
                    W.add(s)
                    changed = True
                    break
    return W


def brute_one(m):
    """Value 1 iff some memoryless controller strategy leaves nature no closed set avoiding the
    goal that it can steer to: brute force over strategies and subsets."""
    rows = rows_of(m)
    n = m.n_states
    states = [s for s in range(n) if not m.goal[s]]
    opts = [list(range(m.state_ptr[s], m.state_ptr[s + 1])) or [None] for s in range(n)]
    result = set(np.flatnonzero(m.goal).tolist())
    for sigma in itertools.product(*[opts[s] for s in range(n)]):
        def succ(s, sigma=sigma):
            c = sigma[s]
            if m.goal[s] or m.avoid[s] or c is None:
                return None
            return rows[c]

        closed = []
        for k in range(1, len(states) + 1):
            for R in itertools.combinations(states, k):
                R = set(R)
                ok = True
                for s in R:
                    row = succ(s)
                    if row is None:
                        continue  # absorbing non-goal: stays
                    if sum(lo for j, lo, _ in row if j not in R) > 0 or \
                            sum(hi for j, _, hi in row if j in R) < 1:
                        ok = False
                        break
                if ok:
                    closed.append(R)
        bad = set().union(*closed) if closed else set()
        # states that may reach a bad set (nature can use every successor with hi > 0)
        may = set(bad)
        changed = True
        while changed:
            changed = False
            for s in range(n):
                row = succ(s)
                if s not in may and row is not None and any(j in may and hi > 0
                                                            for j, _, hi in row):
                    may.add(s)
                    changed = True
        result |= {s for s in range(n) if s not in may}
    return result


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_imdp())
def test_graph_precomputation_matches_brute_force(m):
    game = Layered(m, plain_product(m, "reach_avoid"))
    plans = {0: game.plan} if len(game.states) else {}
    target, und = game._target(), game._undecided_mask(plans)
    zero, _ = game.prob0(plans, target, und)
    one, pick = game.prob1(plans, zero, target, und)
    pos = brute_positive(m)
    ones = brute_one(m)
    for s in game.states:
        assert zero[0, s] == (s not in pos), s
        assert one[0, s] == (s in ones), s
        if one[0, s]:
            assert pick[0, s] >= 0


#: Found by hypothesis: nature keeps all of cell 2's mass among undecided states, so the guess
#: ``lo + tol/2`` failed ``F(G) <= G`` there by one rounding error and the upper sequence stayed
#: at 1 (cell 0 has a self-loop choice): verification must take a few Bellman steps.
ROUNDING_STUCK = IMDP(
    state_ptr=np.array([0, 2, 4, 5, 5, 5]), choice_action=np.array([0, 1, 0, 1, 0]),
    choice_row=np.array([0, 1, 2, 3, 4]), row_ptr=np.array([0, 3, 4, 7, 9, 12]),
    cols=np.array([1, 2, 3, 0, 0, 2, 4, 0, 3, 0, 1, 2]),
    lo=np.array([0.5, 0, 0, 0, 0.375, 0.375, 0, 0, 0, 0.25, 0.375, 0]),
    hi=np.array([0.5, 0.5, 0.125, 1, 0.375, 0.375, 0.25, 0.75, 0.875, 0.5, 0.375, 0.5]),
    goal=np.array([False, False, False, False, True]),
    avoid=np.array([False, False, False, True, False]))


@pytest.mark.slow
@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_imdp())
@example(ROUNDING_STUCK)
def test_finite_values_increase_to_the_infinite_value(m):
    prod = plain_product(m, "reach_avoid")
    game = Layered(m, prod)
    tol = 1e-7
    opt = game.infinite(tol, 200000)
    assert opt.converged
    ev = game.infinite(tol, 200000, policy_choice=opt.choice[0])
    prev = None
    for K in (0, 1, 2, 4, 8, 16, 64, 256, 2048):
        v = prod.resolve(game.finite(K).lower)[0]
        if prev is not None:
            assert np.all(v >= prev - 1e-15)  # increasing in K
        assert np.all(v <= prod.resolve(opt.upper)[0] + 1e-12)  # the upper sequence bounds it
        prev = v
    inf_lo = prod.resolve(opt.lower)[0]
    assert np.all(np.abs(prev - inf_lo) <= 1e-5)
    # the stationary policy's certified value never exceeds what the optimum allows, and the
    # policy found is optimal to within the tolerance on these models
    pol = prod.resolve(ev.lower)[0]
    assert np.all(pol <= prod.resolve(opt.upper)[0] + 1e-12)
    assert np.all(pol >= inf_lo - 1e-5)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_imdp())
def test_safety_infinite_below_every_finite_horizon(m):
    prod = plain_product(m, "safety")
    game = Layered(m, prod)
    opt = game.infinite(1e-7, 200000)
    ev = game.infinite(1e-7, 200000, policy_choice=opt.choice[0])
    safe = 1.0 - ev.upper[0]
    prev = None
    for K in (0, 1, 2, 4, 16, 256, 2048):
        v = game.finite(K).lower[0]
        if prev is not None:
            assert np.all(v <= prev + 1e-15)  # safety values decrease in K
        assert np.all(safe <= v + 1e-12)  # the infinite-horizon certificate is below all
        prev = v
    assert np.all(np.abs(prev - safe) <= 1e-5)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_imdp(), st.sampled_from(["reach_avoid", "safety"]))
def test_storm_agrees_on_random_graph_preserving_models(m, kind):
    import pytest
    pytest.importorskip("stormpy")
    from mtimdp_cli.spec.export import product_model, storm_values

    from .test_spec_engine import graph_preserving

    m = graph_preserving(m)
    assume(np.all(m.lo > 0))  # Storm's unbounded properties need graph-preserving intervals
    prod = plain_product(m, kind)
    game = Layered(m, prod)
    opt = game.infinite(1e-12, 1000000)
    pm = product_model(m, prod, game.active)
    storm = storm_values(pm, None)[pm.initial]
    if kind == "reach_avoid":
        lo, hi = prod.resolve(opt.lower)[0], prod.resolve(opt.upper)[0]
    else:
        lo, hi = 1 - opt.upper[0], 1 - opt.lower[0]
    assert np.all(storm >= lo - 1e-9) and np.all(storm <= hi + 1e-9), (storm, lo, hi)
