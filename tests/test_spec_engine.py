"""Tasks on tiny hand-worked iMDPs: reach-avoid, reach, safety and a DFA task, finite and
infinite horizon. Every interval end is a dyadic fraction, so the floating-point values are
exact and compared with ==; the hand computation is in each test's comments."""

from __future__ import annotations

import numpy as np
import pytest

from mtimdp_cli.horizon import Horizon
from mtimdp_cli.imdp import from_entries
from mtimdp_cli.solvers import bundled
from mtimdp_cli.spec.engine import Layered
from mtimdp_cli.spec.ltlf import parse, to_dfa
from mtimdp_cli.spec.model import Spec
from mtimdp_cli.spec.product import letters_product, plain_product
from mtimdp_cli.spec.solve import config_problem, solve

from .brute_force import model


def solve_task(imdp, grid, spec, K, model="imdp"):
    """A config's task on its abstraction, K lumped steps (None: infinite)."""
    return solve(config_problem(imdp, grid, spec, Horizon(K), model=model))


class _Grid:  # solve_task needs a grid only for temporal tasks with regions
    n_cells = 0


# Model A (reach-avoid). s2 goal, s3 the sink (avoid).
#   s0, action 0: s0 [1/2, 1], s2 [0, 1/2]      (nature can stay forever: an end component)
#   s0, action 1: s1 [1/4, 3/4], s3 [1/4, 3/4]
#   s1, action 0: s2 [1/2, 3/4], s3 [1/4, 1/2]
A = model(4, [(0, 0, [(0, .5, 1), (2, 0, .5)]), (0, 1, [(1, .25, .75), (3, .25, .75)]),
              (1, 0, [(2, .5, .75), (3, .25, .5)])], goal=[2], avoid=[3])


def test_reach_avoid_finite_hand_values():
    # V_K = 1_goal. s1: nature gives s3 its upper 1/2 -> V(s1) = 1/2 for every K >= 1.
    # s0: action 1 gives 1/4 V(s1) (nature sends 3/4 to s3); action 0 gives min_p p0 V(s0) +
    # p2 = V(s0) (p0 = 1). K=1: 0; K=2: max(1/4 * 1/2, 0) = 1/8; K=3: max(1/8, 1/8) = 1/8.
    for K, v0 in ((1, 0.0), (2, 0.125), (3, 0.125)):
        sol = solve_task(A, _Grid(), Spec(), K)
        assert sol.lower.tolist() == [v0, 0.5 if K else 0, 1.0, 0.0]
        ref = bundled.solve(A, K)  # today's solver: identical numbers and policy
        assert np.array_equal(sol.lower, ref.lower) and np.array_equal(sol.upper, ref.upper)
        assert np.array_equal(sol.policy[:, 0, :], ref.policy)


def test_reach_avoid_infinite_hand_values_and_policy():
    # Infinite horizon: V(s1) = 1/2, V(s0) = max(1/8, V(s0)) -> least fixed point 1/8. The
    # upper sequence from 1 is stuck at U(s0) = 1 through the end component of action 0 (nature
    # keeps s0 forever); the optimistic guess 1/8 + tol/2 is verified (F(G) = G there).
    # The greedy tie at 1/8 must not pick action 0 (it loops: value 0): the policy is action 1.
    sol = solve_task(A, _Grid(), Spec(infinite=True, tolerance=1e-9), None)
    assert sol.lower.tolist() == [0.125, 0.5, 1.0, 0.0]
    assert sol.policy[0, 0, 0] == 1 and sol.policy[0, 0, 1] == 0
    assert sol.info["converged"] and sol.info["verified_upper"]
    assert np.all(sol.upper - sol.lower <= 1e-9) and np.all(sol.upper >= sol.lower)


# Model B (safety). s2 the sink (fail); s3 has a nature end component.
#   s0, action 0: s0 [1/2, 1], s2 [0, 1/2]    -> V = 1/2 V(s0) (decays to 0)
#   s0, action 1: s1 [3/4, 1], s2 [0, 1/4]    -> V = 3/4 V(s1)
#   s1, action 0: s1 [1, 1]                   -> surely safe forever
#   s3, action 0: s3 [0, 1], s0 [0, 1]        -> V = min(V(s3), V(s0))
B = model(4, [(0, 0, [(0, .5, 1), (2, 0, .5)]), (0, 1, [(1, .75, 1), (2, 0, .25)]),
              (1, 0, [(1, 1, 1)]), (3, 0, [(0, 0, 1), (3, 0, 1)])], avoid=[2])


def test_safety_finite_hand_values():
    # V_K = 1 off the sink. K=1: s0 max(1/2, 3/4) = 3/4, s1 1, s3 min(1, 1) = 1.
    # K=2: s0 max(1/2 * 3/4, 3/4 * 1) = 3/4, s3 min(1, 3/4) = 3/4. Then constant.
    spec = Spec(type="safety")
    assert solve_task(B, _Grid(), spec, 0).lower.tolist() == [1.0, 1.0, 0.0, 1.0]
    assert solve_task(B, _Grid(), spec, 1).lower.tolist() == [0.75, 1.0, 0.0, 1.0]
    for K in (2, 3, 10):
        sol = solve_task(B, _Grid(), spec, K)
        assert sol.lower.tolist() == [0.75, 1.0, 0.0, 0.75]
        assert sol.policy[0, 0, 0] == 1


def test_safety_infinite_is_one_minus_upper_reach_fail():
    # Reach-fail game R (controller min, nature max): s1 surely safe (R = 0, graph analysis);
    # R(s0) = min(1/2 R(s0) + 1/2, 1/4) = 1/4; R(s3) = max_p p3 R(s3) + p0 R(s0): least
    # fixed point 1/4 (nature staying forever never fails), but every R(s3) >= 1/4 is a fixed
    # point, so the upper sequence from 1 is stuck at 1 without the verified guess.
    # Certified safety = 1 - U: s0 3/4, s1 1, s3 3/4 (to within the tolerance, from below).
    tol = 1e-6
    sol = solve_task(B, _Grid(), Spec(type="safety", infinite=True, tolerance=tol), None)
    assert sol.lower[1] == 1.0 and sol.lower[2] == 0.0
    for s in (0, 3):
        assert 0.75 - tol <= sol.lower[s] <= 0.75
    assert sol.info["converged"] and sol.info["prob0_states"] == 1
    assert np.all(sol.upper >= sol.lower)


def test_safety_from_above_is_not_what_is_reported():
    # The finite-horizon safety values come from above (here 3/4 at s3 already at K = 2, but
    # 1 at K = 1): an infinite-horizon report must never exceed the K-step values.
    inf = solve_task(B, _Grid(), Spec(type="safety", infinite=True), None)
    for K in range(0, 6):
        fin = solve_task(B, _Grid(), Spec(type="safety"), K)
        assert np.all(inf.lower <= fin.lower + 1e-12)


# Model C (DFA task "F (a & F b)"): s0 label {}, s1 label {a}, s2 label {b}, s3 sink.
#   s0, action 0: s1 [1/2, 1], s3 [0, 1/2]
#   s0, action 1: s2 [1, 1]
#   s1, action 0: s2 [3/4, 1], s3 [0, 1/4]
#   s2, action 0: s0 [1/2, 1], s3 [0, 1/2]
C = model(4, [(0, 0, [(1, .5, 1), (3, 0, .5)]), (0, 1, [(2, 1, 1)]),
              (1, 0, [(2, .75, 1), (3, 0, .25)]), (2, 0, [(0, .5, 1), (3, 0, .5)])],
          avoid=[3])
DFA = to_dfa(parse("F (a & F b)"))  # q0 --a--> q1 --b--> q2 (accepting); q0 --a&b--> q2


def c_product(b_uncertain=False):
    a, b = 1 << DFA.atoms.index("a"), 1 << DFA.atoms.index("b")
    certain = np.array([0, a, 0 if b_uncertain else b, 0])
    partial = np.array([0, 0, b if b_uncertain else 0, 0])
    return letters_product(C, DFA, certain, partial)


def test_dfa_task_hand_values():
    # From (q0, s0): action 0 reaches s1 (reads a: q1) w.p. >= 1/2, then s2 (reads b: accept)
    # w.p. >= 3/4: 3/8 in two steps. Action 1 goes to s2 reading b in q0 (no progress) and back
    # to s0 w.p. >= 1/2: V = max(3/8, 1/2 V) -> 3/8. K = 1: nothing accepted yet -> 0.
    assert DFA.n_states == 3
    prod = c_product()
    game = Layered(C, prod)
    for K, want in ((1, 0.0), (2, 0.375), (5, 0.375)):
        fin = game.finite(K)
        assert prod.resolve(fin.lower)[prod.initial][0] == want
    inf = game.infinite(1e-9, 10000)
    ev = game.infinite(1e-9, 10000, policy_choice=inf.choice[0])
    assert prod.resolve(ev.lower)[prod.initial][0] == 0.375
    assert inf.converged and ev.converged


def test_uncertain_label_lets_nature_choose():
    # b only partly covers s2: entering s2 from q1 may leave the automaton in q1 (b false),
    # and nature takes that: from (q1, s2) the task can never be completed -> value 0.
    prod = c_product(b_uncertain=True)
    fin = Layered(C, prod).finite(6)
    assert prod.resolve(fin.lower)[prod.initial][0] == 0.0
    # the optimistic value lets nature pick b true: 3/8 + ... >= 3/8
    assert prod.resolve(fin.upper, "max")[prod.initial][0] >= 0.375


@pytest.mark.parametrize("kind", ["reach_avoid", "safety"])
def test_plain_product_layers(kind):
    p = plain_product(A, kind)
    assert p.n_layers == (1 if kind == "safety" else 2)


def test_resolve_gather_equals_dense_reduction():
    rng = np.random.default_rng(3)
    for b_unc in (False, True):
        prod = c_product(b_uncertain=b_unc)
        post = rng.random((prod.n_layers, C.n_states))
        for worst in ("min", "max"):
            assert np.array_equal(prod.resolve(post, worst), prod.resolve_dense(post, worst))
            assert np.array_equal(prod.resolve(post > 0.5, worst),
                                  prod.resolve_dense(post > 0.5, worst))


# -- Storm on the exported product ----------------------------------------------------------
storm = pytest.importorskip("stormpy")


def storm_check(m, prod, horizon, tol=1e-12):
    from mtimdp_cli.spec.export import product_model, storm_values
    game = Layered(m, prod)
    pm = product_model(m, prod, game.active)
    return storm_values(pm, horizon)[pm.initial], game


def graph_preserving(m):
    """The model with every zero lower bound raised to 1/16 (where the row allows): Storm's
    unbounded properties on interval models require that nature never drops a successor."""
    lo = m.lo.copy()
    for r in range(m.n_rows):
        e = slice(m.row_ptr[r], m.row_ptr[r + 1])
        zero = (lo[e] == 0) & (m.hi[e] >= 1 / 16)
        if lo[e].sum() + zero.sum() / 16 <= 1:
            lo[e] = np.where(zero, 1 / 16, lo[e])
    return from_entries(m.n_states, m.choice_state, m.choice_action,
                        np.repeat(np.arange(m.n_choices), m.row_lengths[m.choice_row]),
                        m.cols, lo, m.hi, m.goal, m.avoid)


@pytest.mark.parametrize("K", [None, 1, 3, 7])
def test_storm_agrees_on_reach_avoid(K):
    m = graph_preserving(A) if K is None else A
    vals, game = storm_check(m, plain_product(m, "reach_avoid"), K)
    want = solve_task(m, _Grid(), Spec(infinite=K is None, tolerance=1e-12), K)
    assert np.max(np.abs(vals - want.lower)) <= 1e-9, (vals, want.lower)


@pytest.mark.parametrize("K", [None, 1, 2, 6])
def test_storm_agrees_on_safety(K):
    m = graph_preserving(B) if K is None else B
    vals, game = storm_check(m, plain_product(m, "safety"), K)
    want = solve_task(m, _Grid(), Spec(type="safety", infinite=K is None, tolerance=1e-12), K)
    assert np.max(np.abs(vals - want.lower)) <= 1e-9, (vals, want.lower)


def test_storm_agrees_on_the_dfa_task():
    m = graph_preserving(C)
    a, b = 1 << DFA.atoms.index("a"), 1 << DFA.atoms.index("b")
    prod = letters_product(m, DFA, np.array([0, a, b, 0]), np.zeros(4, np.int64))
    vals, game = storm_check(m, prod, None)
    opt = game.infinite(1e-12, 100000)
    ev = game.infinite(1e-12, 100000, policy_choice=opt.choice[0])
    want = prod.resolve(ev.lower)[prod.initial]
    assert np.max(np.abs(vals - want)) <= 1e-9, (vals, want)
    prod0 = c_product()
    game0 = Layered(C, prod0)
    for K in (1, 2, 4):  # bounded: zero lower bounds are fine for Storm
        vals, _ = storm_check(C, prod0, K)
        assert np.max(np.abs(vals - prod0.resolve(game0.finite(K).lower)[prod0.initial])) \
            <= 1e-12


def _prism():
    import os
    from pathlib import Path

    from mtimdp_cli.errors import BackendError
    from mtimdp_cli.solvers.prism import find_prism
    try:
        return find_prism()
    except BackendError:
        path = Path("/opt/prism/bin/prism")
        if path.is_file() and os.access(path, os.X_OK):
            return str(path)
        pytest.skip("PRISM not found: set MTIMDP_PRISM or put prism on PATH")


@pytest.mark.parametrize("case", ["reach_avoid", "safety", "dfa"])
@pytest.mark.parametrize("K", [None, 3])
def test_prism_agrees_on_the_exported_product(case, K):
    from mtimdp_cli.spec.export import prism_values, product_model
    exe = _prism()
    m = {"reach_avoid": A, "safety": B, "dfa": C}[case]
    m = graph_preserving(m) if K is None else m
    if case == "dfa":
        a, b = 1 << DFA.atoms.index("a"), 1 << DFA.atoms.index("b")
        prod = letters_product(m, DFA, np.array([0, a, b, 0]), np.zeros(4, np.int64))
    else:
        prod = plain_product(m, case)
    game = Layered(m, prod)
    pm = product_model(m, prod, game.active)
    vals = prism_values(pm, K, prism=exe)[pm.initial]
    if K is None:
        opt = game.infinite(1e-12, 100000)
        if prod.objective == "reach":
            want = prod.resolve(opt.lower)[prod.initial]
        else:
            want = 1 - opt.upper[0]
        tol = 1e-9  # PRISM run with -epsilon 1e-12 -absolute
    else:
        want = prod.resolve(game.finite(K).lower)[prod.initial]
        tol = 1e-9  # the eps raise of zero lower bounds moves K-step values by ~1e-11
    assert np.max(np.abs(vals - want)) <= tol, (vals, want)
