"""The engine (:func:`mtimdp_cli.spec.solve.solve`) in every direction: controller max / min,
nature min / max, on reach-avoid, reach, safety (``stuck`` "fail" and "absorb") and DFA tasks,
at finite horizons and the infinite one.

1. Two hand-worked models, every combination, exact values (dyadic interval ends: the finite
   values are exact floats and compared with ==; the hand computation is in the comments).
2. Random small iMDPs (hypothesis) against an independent brute force that enumerates nature's
   vertex distributions (:mod:`tests.brute_force`) and does plain backward induction.
3. The returned policy achieves the returned value (evaluated by the same brute force).
4. The default reach-avoid path (:func:`mtimdp_cli.solvers.bundled.solve`) is the engine's.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mtimdp_cli.horizon import Horizon
from mtimdp_cli.imdp import IMDP, from_entries
from mtimdp_cli.solvers import bundled
from mtimdp_cli.spec.ltlf import parse, to_dfa
from mtimdp_cli.spec.product import letters_product, reach_avoid_product, safety_product
from mtimdp_cli.spec.solve import Problem, solve

from .brute_force import brute_force_globally, brute_force_values, model, row_vertices

DIRECTIONS = [("max", "min"), ("max", "max"), ("min", "min"), ("min", "max")]
TOL = 1e-9  # interval-iteration tolerance of the infinite-horizon solves


def mask(n, states):
    out = np.zeros(n, bool)
    out[list(states)] = True
    return out


# =========================================================================================
# Brute force: the task as an explicit layered game, nature's vertices enumerated
# =========================================================================================
class Task:
    """A task for the brute force, built from its definition (not from the engine's product).

    ``nxt[q][s]``: the automaton states entering ``s`` from ``q`` may lead to (several where
    the label is uncertain: nature picks); ``accept`` (Q,), ``fail`` (S,); ``objective``
    "reach" or "safety" (one layer); ``stuck``: what a non-fail state without a choice does
    (safety only; reach: value 0)."""

    def __init__(self, nxt, accept, fail, initial=0, objective="reach", stuck="fail"):
        self.nxt, self.accept, self.fail = nxt, list(accept), [bool(x) for x in fail]
        self.initial, self.objective, self.stuck = initial, objective, stuck
        self.Q, self.S = len(self.accept), len(self.fail)
        # post states some pre state resolves to (the others are never read)
        self.occupied = [[any(q in nxt[p][s] for p in range(self.Q)) for s in range(self.S)]
                         for q in range(self.Q)]


def ra_task(goal, avoid):
    goal = [bool(x) for x in goal]
    nxt = [[{1} if g else {0} for g in goal], [{1} for _ in goal]]
    return Task(nxt, [False, True], [bool(a) and not g for g, a in zip(goal, avoid)])


def safety_task(unsafe, stuck):
    return Task([[{0} for _ in unsafe]], [False], unsafe, objective="safety", stuck=stuck)


def dfa_task(dfa, certain, partial, fail):
    """Every valuation agreeing with the certain atoms, the uncertain ones free."""
    Q = dfa.n_states
    nxt = [[set() for _ in certain] for _ in range(Q)]
    for s, (c, p) in enumerate(zip(certain, partial)):
        bits = [b for b in range(len(dfa.atoms)) if (int(p) >> b) & 1]
        for m in range(1 << len(bits)):
            letter = int(c) | sum(1 << b for i, b in enumerate(bits) if (m >> i) & 1)
            for q in range(Q):
                nxt[q][s].add(int(dfa.delta[q, letter]))
    return Task(nxt, dfa.accepting.tolist(), fail, initial=dfa.initial)


def vertex_table(m):
    """Per state: list of (action label, successors, (V, L) array of nature's vertices)."""
    out = []
    for s in range(m.n_states):
        ch = []
        for c in range(int(m.state_ptr[s]), int(m.state_ptr[s + 1])):
            r = int(m.choice_row[c])
            a, b = int(m.row_ptr[r]), int(m.row_ptr[r + 1])
            verts = row_vertices([float(x) for x in m.lo[a:b]], [float(x) for x in m.hi[a:b]])
            ch.append((int(m.choice_action[c]), m.cols[a:b].copy(), np.array(verts)))
        out.append(ch)
    return out


def induct(m, task, controller, nature, K, policy=None, table=None, keep=()):
    """Backward induction over K steps; returns the start vector (S,) (pre state
    ``(initial, s)``, the start label read by nature), and if ``keep`` lists step counts,
    also a dict of the start vectors after those many steps.

    Post state ``(q, s)``: 0 if ``s`` fails (even on an accepting layer); reach: 1 on an
    accepting layer, 0 at a state without a choice; safety: the ``stuck`` value there;
    otherwise the controller's best (or the policy's) choice of nature's best (min or max)
    vertex of the expected pre-state value, a pre state ``(q, j)`` taking nature's pick among
    the possible automaton states. Terminal (0 steps left): reach 1 on accepting layers,
    safety 1 off ``fail``.

    ``policy``: None (optimal), (K, Q, S) action labels, or (1, Q, S) for a stationary one.
    A -1 where a choice is needed counts as "any choice": the one worst for the controller."""
    table = vertex_table(m) if table is None else table
    Q, S = task.Q, task.S
    reach = task.objective == "reach"
    pick_n = np.min if nature == "min" else np.max
    best = np.max if controller == "max" else np.min
    worst = np.min if controller == "max" else np.max
    acc, fail = np.array(task.accept, bool), np.array(task.fail, bool)
    if reach:
        W = np.where(acc[:, None] & ~fail[None, :], 1.0, 0.0)
        stuck_value = np.where(acc, 1.0, 0.0)
    else:
        W = np.where(fail, 0.0, 1.0)[None, :]
        stuck_value = np.full(Q, 0.0 if task.stuck == "fail" else 1.0)
    multi = [(q, s, sorted(task.nxt[q][s])) for q in range(Q) for s in range(S)
             if len(task.nxt[q][s]) > 1]
    gather = np.array([[min(task.nxt[q][s]) for s in range(S)] for q in range(Q)])
    pick_q = np.min if nature == "min" else np.max

    def pre(W):
        P = W[gather, np.arange(S)[None, :]]
        for q, s, qs in multi:
            P[q, s] = pick_q(W[qs, s])
        return P

    labels = [[a for a, _, _ in row] for row in table]
    kept = {0: pre(W)[task.initial].copy()} if 0 in keep else {}
    for step in range(1, K + 1):
        t = K - step
        P = pre(W)
        new = np.zeros((Q, S))
        for s in range(S):
            if fail[s]:
                continue
            if not table[s]:
                new[:, s] = stuck_value
                continue
            vals = np.array([pick_n(verts @ P[:, cols].T, axis=0)
                             for _, cols, verts in table[s]])  # (choices, Q)
            if policy is None:
                new[:, s] = best(vals, axis=0)
            else:
                for q in range(Q):
                    a = int(policy[t if len(policy) > 1 else 0][q][s])
                    new[q, s] = vals[labels[s].index(a), q] if a >= 0 else worst(vals[:, q])
        if reach:
            new[acc] = np.where(fail, 0.0, 1.0)
        W = new
        if step in keep:
            kept[step] = pre(W)[task.initial].copy()
    out = pre(W)[task.initial]
    return (out, kept) if keep else out


# =========================================================================================
# 1. Hand-worked models
# =========================================================================================
# Model E (an end component nature can keep the run in; a choice-less state).
#   s0, action 0: s0 [1/2, 1], s1 [0, 1/2]        nature min keeps s0 forever (p0 = 1)
#   s0, action 1: s1, s2, s3 each [1/4, 1/2]      (1/4 each, nature places the last 1/4)
#   s1, action 0: s1 [1, 1]                        (goal; surely safe)
#   s2, action 0: s0 [1, 1]                        (avoid / unsafe)
#   s3: no choice
E_CHOICES = [(0, 0, [(0, .5, 1), (1, 0, .5)]),
             (0, 1, [(1, .25, .5), (2, .25, .5), (3, .25, .5)]),
             (1, 0, [(1, 1, 1)]), (2, 0, [(0, 1, 1)])]
E = model(4, E_CHOICES, goal=[1], avoid=[2])
E_FREE = model(4, E_CHOICES)  # no goal / avoid labels: the DFA task reads its own atoms

# Model F (two choices whose order differs between min and max; nature can keep s2 and s3).
#   s0, action 0: s1 [1/2, 3/4], s2 [1/4, 1/2]
#   s0, action 1: s2 [1/2, 3/4], s3 [1/4, 1/2]
#   s1, action 0: s0 [0, 1/2],   s3 [1/2, 1]
#   s2, action 0: s0 [0, 1/2],   s2 [1/2, 1]      (avoid / unsafe)
#   s3, action 0: s0 [0, 1/2],   s3 [1/2, 1]      (goal)
F = model(4, [(0, 0, [(1, .5, .75), (2, .25, .5)]), (0, 1, [(2, .5, .75), (3, .25, .5)]),
              (1, 0, [(0, 0, .5), (3, .5, 1)]), (2, 0, [(0, 0, .5), (2, .5, 1)]),
              (3, 0, [(0, 0, .5), (3, .5, 1)])], goal=[3], avoid=[2])

U_DFA = to_dfa(parse("a U b"))  # q0 --a&!b--> q0, --b--> accept, --!a&!b--> reject
FF_DFA = to_dfa(parse("F a & F b"))  # q0, seen a, seen b, accept
BIT_A, BIT_B = 1, 2  # atoms sorted: a is bit 0, b bit 1 (checked below)

# Model E with "a U b": s0 {a}, s1 {b}, s2 {a} uncertain (a may be false: nature picks),
# s3 {b} (choice-less, but entering it accepts). Model F with "F a & F b": s0 {}, s1 {a},
# s2 {} (the avoid state fails), s3 {b}.
E_LETTERS = (np.array([BIT_A, BIT_B, 0, BIT_B]), np.array([0, 0, BIT_A, 0]))
F_LETTERS = (np.array([0, BIT_A, 0, BIT_B]), np.array([0, 0, 0, 0]))

# Hand values: HAND[model, task][controller, nature] = start vectors over s0..s3 at
# K = 0, 1, 2, 3 and the infinite horizon (last). x^k etc. are k-step (steps-to-go) values.
HAND = {
    # ---- E, reach-avoid (goal s1 = 1, s2 fails = 0, s3 choice-less = 0); x = V(s0):
    #   action 0: p0 x + p1 -> nature min x (p0 = 1), nature max (x + 1)/2 (p1 = 1/2)
    #   action 1: p1        -> nature min 1/4, nature max 1/2
    # max/min: x = max(x, 1/4): 1/4 from K = 1 (lfp 1/4; the upper sequence is stuck at 1)
    # max/max: x = max((x+1)/2, 1/2): 1/2, 3/4, 7/8 -> 1
    # min/min: x = min(x, 1/4) = 0 from 0 (action 0: nature keeps s0, value 0)
    # min/max: x = min((x+1)/2, 1/2) = 1/2 from K = 1
    ("E", "reach_avoid"): {
        ("max", "min"): [[0, 1, 0, 0]] + [[1/4, 1, 0, 0]] * 4,
        ("max", "max"): [[0, 1, 0, 0], [1/2, 1, 0, 0], [3/4, 1, 0, 0], [7/8, 1, 0, 0],
                         [1, 1, 0, 0]],
        ("min", "min"): [[0, 1, 0, 0]] * 5,
        ("min", "max"): [[0, 1, 0, 0]] + [[1/2, 1, 0, 0]] * 4,
    },
    # ---- E, reach s1 (s2 is no longer avoided: s2 -> s0, y^k = x^(k-1)):
    #   action 1: 1/4 each on s1 (1), s2 (y), s3 (0), the last 1/4 to the lowest / highest:
    #             nature min 1/4 + y/4, nature max 1/2 + y/4
    # max/min: x = max(x, 1/4 + y/4): x 0, 1/4, 1/4, 5/16; y 0, 0, 1/4, 1/4; lfp x = y = 1/3
    # max/max: x = max((x+1)/2, 1/2 + y/4): x 0, 1/2, 3/4, 7/8; y 0, 0, 1/2, 3/4; -> 1
    # min/min: x = 0 (action 0, nature keeps s0)
    # min/max: x = min((x+1)/2, 1/2 + y/4): x 0, 1/2, 1/2, 5/8; y 0, 0, 1/2, 1/2;
    #          limit x = 1/2 + x/4 = 2/3
    ("E", "reach"): {
        ("max", "min"): [[0, 1, 0, 0], [1/4, 1, 0, 0], [1/4, 1, 1/4, 0], [5/16, 1, 1/4, 0],
                         [1/3, 1, 1/3, 0]],
        ("max", "max"): [[0, 1, 0, 0], [1/2, 1, 0, 0], [3/4, 1, 1/2, 0], [7/8, 1, 3/4, 0],
                         [1, 1, 1, 0]],
        ("min", "min"): [[0, 1, 0, 0]] * 5,
        ("min", "max"): [[0, 1, 0, 0], [1/2, 1, 0, 0], [1/2, 1, 1/2, 0], [5/8, 1, 1/2, 0],
                         [2/3, 1, 2/3, 0]],
    },
    # ---- E, safety of s2, stuck = "fail": V_K = 1 off s2; before the last step s3 (no
    #   choice) fails: z^0 = 1, z^k = 0. s1 safe forever. x = V(s0):
    #   action 0: p0 x + p1 -> min x, max (x+1)/2 (both 1 while x = 1)
    #   action 1: p1 + p3 z -> k = 1 (z = 1): min 1/2 (p2 = 1/2), max 3/4;
    #                          k >= 2 (z = 0): min 1/4, max 1/2
    # max/*: action 0 keeps x = 1 (s0 and s1 are safe)
    # min/min: x = min(x, action 1): 1/2, 1/4, 1/4 (K = 3: tie, action 0 first); infinite:
    #          reach-fail max/max R = max(R, 3/4) -> safety 1/4
    # min/max: x = min((x+1)/2, action 1): 3/4, 1/2 (= min(7/8, 1/2)), 1/2; infinite:
    #          reach-fail max/min R = max(R/2, 1/2) = 1/2 -> 1/2
    ("E", "safety_fail"): {
        ("max", "min"): [[1, 1, 0, 1]] + [[1, 1, 0, 0]] * 4,
        ("max", "max"): [[1, 1, 0, 1]] + [[1, 1, 0, 0]] * 4,
        ("min", "min"): [[1, 1, 0, 1], [1/2, 1, 0, 0], [1/4, 1, 0, 0], [1/4, 1, 0, 0],
                         [1/4, 1, 0, 0]],
        ("min", "max"): [[1, 1, 0, 1], [3/4, 1, 0, 0], [1/2, 1, 0, 0], [1/2, 1, 0, 0],
                         [1/2, 1, 0, 0]],
    },
    # ---- E, safety of s2, stuck = "absorb": s3 is safe forever (z = 1):
    #   action 1: min 1/2 (p2 = 1/2), max 3/4
    # min/min: x = min(x, 1/2) = 1/2 from K = 1 (K = 2: tie x^1 = 1/2: action 0 first)
    # min/max: x = min((x+1)/2, 3/4) = 3/4 from K = 1
    ("E", "safety_absorb"): {
        ("max", "min"): [[1, 1, 0, 1]] * 5,
        ("max", "max"): [[1, 1, 0, 1]] * 5,
        ("min", "min"): [[1, 1, 0, 1]] + [[1/2, 1, 0, 1]] * 4,
        ("min", "max"): [[1, 1, 0, 1]] + [[3/4, 1, 0, 1]] * 4,
    },
    # ---- E, "a U b" (E_FREE: nothing fails). Post states x = (q0, s0), y = (q0, s2) = x
    #   one step later. Entering s1 or s3 reads b: accept (1); entering s2 from q0 leaves q0
    #   (a true) or rejects (a false): nature min 0, nature max y.
    #   action 0: min x, max (x+1)/2;  action 1: p1 + p3 + p2 * (0 | y): min 1/2 (p2 = 1/2),
    #   max 3/4 + y/4 (p2 = 1/4). Start vector: s0 x, s1 1, s2 lower 0 / upper y, s3 1.
    # max/min: x = max(x, 1/2) = 1/2 from K = 1 (upper sequence stuck at 1 without OVI)
    # max/max: x = max((x+1)/2, 3/4 + y/4): 3/4, 7/8, 15/16 (K = 3: tie); y 0, 3/4, 7/8
    # min/min: x = min(x, 1/2) = 0
    # min/max: x = min((x+1)/2, 3/4 + y/4): 1/2, 3/4 (tie), 7/8 (tie); y 0, 1/2, 3/4;
    #          (x+1)/2 <= 3/4 + x/4 for x <= 1: the limit of x = (x+1)/2 is 1
    ("E", "dfa"): {
        ("max", "min"): [[0, 1, 0, 1]] + [[1/2, 1, 0, 1]] * 4,
        ("max", "max"): [[0, 1, 0, 1], [3/4, 1, 0, 1], [7/8, 1, 3/4, 1],
                         [15/16, 1, 7/8, 1], [1, 1, 1, 1]],
        ("min", "min"): [[0, 1, 0, 1]] * 5,
        ("min", "max"): [[0, 1, 0, 1], [1/2, 1, 0, 1], [3/4, 1, 1/2, 1], [7/8, 1, 3/4, 1],
                         [1, 1, 1, 1]],
    },
    # ---- F, reach-avoid (goal s3 = 1, s2 fails = 0). x = V(s0), w = V(s1):
    #   s0 action 0: p1 w -> min w/2, max 3w/4; action 1: p3 -> min 1/4, max 1/2
    #   s1: p0 x + p3 -> min x/2 + 1/2 (p0 = 1/2), max 1 (p3 = 1)
    # max/min: x = max(w/2, 1/4), w = x/2 + 1/2: x 0, 1/4, 1/4 (tie), 5/16; w 0, 1/2, 5/8,
    #          5/8; lfp x = 1/3, w = 2/3 (action 0: x = (x/2 + 1/2)/2)
    # max/max: w = 1 from K = 1, x = max(3w/4, 1/2): 1/2, 3/4, 3/4
    # min/min: x = min(w/2, 1/4): 0, 1/4 (tie), 1/4; w 0, 1/2, 1/2, 5/8 -> (1/4, 5/8)
    # min/max: x = min(3w/4, 1/2): 0, 1/2, 1/2; w = 1
    ("F", "reach_avoid"): {
        ("max", "min"): [[0, 0, 0, 1], [1/4, 1/2, 0, 1], [1/4, 5/8, 0, 1], [5/16, 5/8, 0, 1],
                         [1/3, 2/3, 0, 1]],
        ("max", "max"): [[0, 0, 0, 1], [1/2, 1, 0, 1]] + [[3/4, 1, 0, 1]] * 3,
        ("min", "min"): [[0, 0, 0, 1], [0, 1/2, 0, 1], [1/4, 1/2, 0, 1]] +
                        [[1/4, 5/8, 0, 1]] * 2,
        ("min", "max"): [[0, 0, 0, 1], [0, 1, 0, 1]] + [[1/2, 1, 0, 1]] * 3,
    },
    # ---- F, reach s3 (s2 not avoided: v = V(s2) = p0 x + p2 v):
    #   nature min keeps s2 forever (v = 0 <= x, p2 = 1): the values of reach-avoid.
    #   nature max: v = (x + v)/2 (p0 = 1/2, x >= v); s0 action 0: 3w/4 + v/4 (w >= v),
    #   action 1: p2 v + p3 = v/2 + 1/2; w = 1 (k >= 1).
    # max/max: x 0, 1/2, 3/4, 13/16 (= 3/4 + 1/16); v 0, 0, 1/4, 1/2; limit x = v = 1
    # min/max: x 0, 0 (w^0 = 0), 1/2, 1/2 (= min(3/4 + v/4, 1/2 + v/2)); v 0, 0, 0, 1/4;
    #          limit 1
    ("F", "reach"): {
        ("max", "min"): [[0, 0, 0, 1], [1/4, 1/2, 0, 1], [1/4, 5/8, 0, 1], [5/16, 5/8, 0, 1],
                         [1/3, 2/3, 0, 1]],
        ("max", "max"): [[0, 0, 0, 1], [1/2, 1, 0, 1], [3/4, 1, 1/4, 1], [13/16, 1, 1/2, 1],
                         [1, 1, 1, 1]],
        ("min", "min"): [[0, 0, 0, 1], [0, 1/2, 0, 1], [1/4, 1/2, 0, 1]] +
                        [[1/4, 5/8, 0, 1]] * 2,
        ("min", "max"): [[0, 0, 0, 1], [0, 1, 0, 1], [1/2, 1, 0, 1], [1/2, 1, 1/4, 1],
                         [1, 1, 1, 1]],
    },
    # ---- F, safety of s2 (no choice-less state: "fail" and "absorb" agree). x, w, u =
    #   V(s0), V(s1), V(s3); V_K = 1 off s2.
    #   s0 action 0: p1 w -> min w/2, max 3w/4; action 1: p3 u -> min u/4, max u/2
    #   s1 and s3: p0 x + p3 u (p0 <= 1/2) -> min (x <= u) x/2 + u/2, max (x <= u) u
    # max/min: x 1/2, 1/2, 3/8; w 1, 3/4, 5/8; u 1, 3/4, 5/8; s0 is visited again and again,
    #          losing >= 1/4 each time: infinite 0 everywhere (u = x, w = x, x = x/2)
    # max/max: x = 3/4, w = u = 1 (nature keeps s3): 3/4 from K = 1, also infinite
    #          (reach-fail min/min: R(s3) = R(s1) = 0, R(s0) = 1/4)
    # min/min: x = min(w/2, u/4): 1/4, 1/4, 5/32; w = u: 1, 5/8, 7/16; infinite 0
    # min/max: x = min(3w/4, u/2) = 1/2, w = u = 1 (reach-fail max/min: R(s0) = 1/2)
    ("F", "safety_fail"): {
        ("max", "min"): [[1, 1, 0, 1], [1/2, 1, 0, 1], [1/2, 3/4, 0, 3/4],
                         [3/8, 5/8, 0, 5/8], [0, 0, 0, 0]],
        ("max", "max"): [[1, 1, 0, 1]] + [[3/4, 1, 0, 1]] * 4,
        ("min", "min"): [[1, 1, 0, 1], [1/4, 1, 0, 1], [1/4, 5/8, 0, 5/8],
                         [5/32, 7/16, 0, 7/16], [0, 0, 0, 0]],
        ("min", "max"): [[1, 1, 0, 1]] + [[1/2, 1, 0, 1]] * 4,
    },
    # ---- F, "F a & F b". Post states A = (q0, s0), B = (qa, s0), C = (qa, s1),
    #   D = (qb, s0), E = (qb, s3); the start vector is (A, C, 0, E) (s2 fails).
    #   A: action 0 -> s1 reads a: C (min C/2, max 3C/4); action 1 -> s3 reads b: E (E/4, E/2)
    #   B: action 0 -> C (C/2, 3C/4); action 1 -> s3 accepts (1/4, 1/2)
    #   C: s0 -> B, s3 accepts: min B/2 + 1/2, max 1
    #   D: action 0 -> s1 accepts (1/2, 3/4); action 1 -> E (E/4, E/2)
    #   E: s0 -> D, s3 -> E: nature min keeps s3 while D > E (E = 0 with nature min);
    #      nature max (D > E): (D + E)/2
    # max/min: E = 0, D = 1/2; B 0, 1/4, 1/4, 5/16; C 0, 1/2, 5/8, 5/8; A 0, 0, 1/4, 5/16;
    #          limit B = C/2, C = B/2 + 1/2: B = 1/3, C = 2/3, A = 1/3
    # max/max: C = 1, B = D = 3/4 (K >= 2), A 0, 0, 3/4, 3/4; E 0, 0, 3/8, 9/16 -> 3/4
    # min/min: A = 0 (action 1, E = 0); B 0, 0, 1/4; C 0, 1/2, 1/2, 5/8 -> 5/8
    # min/max: A = min(3C/4, E/2) = 0 (E = 0: D = min(3/4, E/2) = 0 and E keeps 0); C = 1
    ("F", "dfa"): {
        ("max", "min"): [[0, 0, 0, 0], [0, 1/2, 0, 0], [1/4, 5/8, 0, 0], [5/16, 5/8, 0, 0],
                         [1/3, 2/3, 0, 0]],
        ("max", "max"): [[0, 0, 0, 0], [0, 1, 0, 0], [3/4, 1, 0, 3/8], [3/4, 1, 0, 9/16],
                         [3/4, 1, 0, 3/4]],
        ("min", "min"): [[0, 0, 0, 0], [0, 1/2, 0, 0], [0, 1/2, 0, 0], [0, 5/8, 0, 0],
                         [0, 5/8, 0, 0]],
        ("min", "max"): [[0, 0, 0, 0]] + [[0, 1, 0, 0]] * 4,
    },
}
HAND[("F", "safety_absorb")] = HAND[("F", "safety_fail")]

MODELS = {"E": E, "F": F}
UNSAFE = {"E": mask(4, [2]), "F": mask(4, [2])}


def hand_problem(name, task):
    """(iMDP, engine product, brute-force task) of a hand case."""
    m = MODELS[name]
    if task == "reach_avoid":
        return m, reach_avoid_product(m.goal, m.avoid), ra_task(m.goal, m.avoid)
    if task == "reach":
        none = np.zeros(m.n_states, bool)
        return m, reach_avoid_product(m.goal, none), ra_task(m.goal, none)
    if task.startswith("safety"):
        stuck = task.split("_")[1]
        return (m, safety_product(UNSAFE[name], stuck=stuck),
                safety_task(UNSAFE[name], stuck))
    if name == "E":
        dfa, (certain, partial), m = U_DFA, E_LETTERS, E_FREE
    else:
        dfa, (certain, partial) = FF_DFA, F_LETTERS
    fail = m.avoid & ~m.goal
    return (m, letters_product(m, dfa, certain, partial),
            dfa_task(dfa, certain.tolist(), partial.tolist(), fail.tolist()))


def test_the_automata_are_as_the_comments_say():
    assert U_DFA.atoms == ("a", "b") and FF_DFA.atoms == ("a", "b")
    assert U_DFA.n_states == 3 and FF_DFA.n_states == 4
    q0 = U_DFA.initial
    assert U_DFA.delta[q0, BIT_A] == q0 and U_DFA.accepting[U_DFA.delta[q0, BIT_B]]
    assert not U_DFA.live()[U_DFA.delta[q0, 0]]
    assert FF_DFA.accepting[FF_DFA.delta[FF_DFA.delta[FF_DFA.initial, BIT_A], BIT_B]]


HAND_CASES = [(name, task, c, n) for (name, task) in HAND for (c, n) in DIRECTIONS]


@pytest.mark.parametrize("name,task,controller,nature", HAND_CASES)
@pytest.mark.parametrize("K", [0, 1, 2, 3])
def test_hand_values_finite(name, task, controller, nature, K):
    m, prod, bf = hand_problem(name, task)
    table = HAND[(name, task)]
    sol = solve(Problem(m, prod, Horizon(K), controller=controller, nature=nature))
    assert sol.lower.tolist() == table[(controller, "min")][K]
    assert sol.upper.tolist() == table[(controller, "max")][K]
    assert sol.value.tolist() == table[(controller, nature)][K]
    assert sol.policy.shape == (K, prod.n_layers, m.n_states) and not sol.stationary
    # the hand numbers are also what the brute force says, and the policy achieves them
    assert induct(m, bf, controller, nature, K).tolist() == table[(controller, nature)][K]
    achieved = induct(m, bf, controller, nature, K, policy=sol.policy)
    assert achieved.tolist() == table[(controller, nature)][K]


@pytest.mark.parametrize("name,task,controller,nature", HAND_CASES)
def test_hand_values_infinite(name, task, controller, nature):
    m, prod, bf = hand_problem(name, task)
    want = np.array(HAND[(name, task)][(controller, nature)][4], float)
    sol = solve(Problem(m, prod, Horizon(None), controller=controller, nature=nature,
                        tolerance=TOL))
    assert sol.stationary and sol.policy.shape == (1, prod.n_layers, m.n_states)
    assert np.all(sol.lower <= want + 1e-12) and np.all(want <= sol.upper + 1e-12), \
        (sol.lower, want, sol.upper)
    assert np.all(sol.upper - sol.lower <= TOL), sol.upper - sol.lower
    assert np.array_equal(sol.value, sol.lower if controller == "max" else sol.upper)
    # the stationary policy, run for many steps, stays inside what it is claimed to achieve
    pol, kept = induct(m, bf, controller, nature, 400, policy=sol.policy, keep=(200,))
    check_stationary(prod.objective, controller, sol, pol, kept[200])


def check_stationary(objective, controller, sol, pol400, pol200, slack=1e-6):
    """The K-step values of the returned stationary policy against its bracket: reach values
    increase to the policy's value (<= upper), safety values decrease to it (>= lower); once
    they have settled they are within ``slack`` of it, so the claimed end must hold."""
    settled = np.all(np.abs(pol400 - pol200) <= 1e-12)
    if objective == "reach":
        assert np.all(pol400 <= sol.upper + 1e-12), (pol400, sol.upper)
        if settled and controller == "max":
            assert np.all(sol.value <= pol400 + slack), (sol.value, pol400)
    else:
        assert np.all(sol.lower <= pol400 + 1e-12), (sol.lower, pol400)
        if settled and controller == "min":
            assert np.all(pol400 <= sol.value + slack), (pol400, sol.value)


def test_hand_stationary_policies():
    # E reach-avoid, max/min: action 0 ties at 1/4 but loops forever (value 0): action 1.
    # max/max: action 0 (1 in the limit) beats action 1 (1/2). min/max: action 1 (1/2 < 1).
    for (c, n), want in {("max", "min"): 1, ("max", "max"): 0, ("min", "max"): 1}.items():
        sol = solve(Problem(E, reach_avoid_product(E.goal, E.avoid), Horizon(None),
                            controller=c, nature=n, tolerance=TOL))
        assert sol.state_policy()[0, 0] == want, (c, n)
    # E safety, absorb, min/min: action 1 (1/2) rather than action 0 (safe forever)
    sol = solve(Problem(E, safety_product(UNSAFE["E"], stuck="absorb"), Horizon(None),
                        controller="min", nature="min", tolerance=TOL))
    assert sol.state_policy()[0, 0] == 1
    # F reach-avoid: max/min action 0 (1/3 > 1/4), min/min action 1 (1/4 < 1/3)
    for c, want in (("max", 0), ("min", 1)):
        sol = solve(Problem(F, reach_avoid_product(F.goal, F.avoid), Horizon(None),
                            controller=c, nature="min", tolerance=TOL))
        assert sol.state_policy()[0, 0] == want, c


def test_hand_finite_ties_take_the_first_action():
    # E reach-avoid, max/min, K = 2: at t = 0 action 0 (V^1(s0) = 1/4) ties action 1 (1/4):
    # the first one; at t = 1 only action 1 gives 1/4.
    sol = solve(Problem(E, reach_avoid_product(E.goal, E.avoid), Horizon(2)))
    assert sol.state_policy()[:, 0].tolist() == [0, 1]
    # F reach-avoid, min/min, K = 2: min(w^1/2, 1/4) = min(1/4, 1/4): action 0; K = 1:
    # min(0, 1/4): action 0
    sol = solve(Problem(F, reach_avoid_product(F.goal, F.avoid), Horizon(2),
                        controller="min"))
    assert sol.state_policy()[:, 0].tolist() == [0, 0]
    # F reach-avoid, min/max, K = 2: min(3/4, 1/2) at t = 0 -> action 1
    sol = solve(Problem(F, reach_avoid_product(F.goal, F.avoid), Horizon(2),
                        controller="min", nature="max"))
    assert sol.state_policy()[0, 0] == 1


# -- the engine discrepancy ----------------------------------------------------------------
# Found by this file: states safe whatever the controller does (reach-fail value 0) kept no
# choice when safety's controller minimizes, and the policy evaluation counted them as failed.
def test_safety_min_controller_value_at_surely_safe_states():
    # E, safety of s2, stuck = "fail", controller min, nature min: s1 (self-loop) is safe
    # forever, s0's optimum is 1/4 (action 1: at least 1/4 of the mass reaches s1).
    sol = solve(Problem(E, safety_product(UNSAFE["E"], stuck="fail"), Horizon(None),
                        controller="min", nature="min", tolerance=TOL))
    assert abs(sol.lower[0] - 0.25) <= TOL and sol.lower[1] == 1.0  # the lower end is right
    assert sol.value[1] == 1.0, sol.value  # got 0.0
    assert abs(sol.value[0] - 0.25) <= TOL, sol.value  # got 0.0
    # every state that chooses gets an action (got -1 at s1)
    assert sol.state_policy()[0, 1] == 0


# =========================================================================================
# 2./3. Random small iMDPs against the brute force
# =========================================================================================
EIGHTHS = [i / 8 for i in range(9)]
RARE = st.sampled_from([False, False, False, True])  # a label on about a quarter of the states


@st.composite
def small_imdp(draw, max_states=5):
    """2-5 states, 0-3 choices each (a choice-less state now and then), rows of 1-4
    successors with dyadic bounds, feasible (sum lo <= 1 <= sum hi); random labels."""
    n = draw(st.integers(2, max_states))
    cs, ca, ec, col, lo, hi = [], [], [], [], [], []
    c = 0
    for s in range(n):
        k = draw(st.sampled_from([0, 1, 1, 2, 2, 3]))
        for a in sorted(draw(st.sets(st.integers(0, 4), min_size=k, max_size=k))):
            succ = sorted(draw(st.sets(st.integers(0, n - 1), min_size=1,
                                       max_size=min(4, n))))
            los = [draw(st.sampled_from(EIGHTHS[:5])) for _ in succ]
            if sum(los) > 1:
                los = [0.0] * len(los)
            his = [max(lv, draw(st.sampled_from(EIGHTHS))) for lv in los]
            if sum(his) < 1:
                his[draw(st.integers(0, len(his) - 1))] = 1.0
            cs.append(s)
            ca.append(a)
            for j, lv, hv in zip(succ, los, his):
                ec.append(c)
                col.append(j)
                lo.append(lv)
                hi.append(hv)
            c += 1
    goal = draw(st.lists(RARE, min_size=n, max_size=n))
    goal[draw(st.integers(0, n - 1))] = True  # something to reach
    avoid = draw(st.lists(RARE, min_size=n, max_size=n))
    return from_entries(n, cs, ca, ec, col, lo, hi, np.array(goal), np.array(avoid))


@st.composite
def unsafe_set(draw, m):
    return np.array(draw(st.lists(RARE, min_size=m.n_states, max_size=m.n_states)))


def random_settings(n):
    return settings(max_examples=n, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def state_policy_array(sol):
    """:meth:`state_policy` (K, S) as a (K, Q, S) policy for :func:`induct` (plain
    products: a state's own layer is the only live one it is ever in)."""
    pol = sol.state_policy()
    return np.repeat(pol[:, None, :], sol.product.n_layers, axis=1)


@random_settings(40)
@given(small_imdp())
def test_random_reach_avoid_finite(m):
    prod = reach_avoid_product(m.goal, m.avoid)
    task = ra_task(m.goal, m.avoid)
    table = vertex_table(m)
    for K in range(5):
        bf = {(c, n): brute_force_values(m, c, n, m.goal, m.avoid, K)
              for c in ("max", "min") for n in ("min", "max")}
        for c, n in DIRECTIONS:
            assert np.array_equal(induct(m, task, c, n, K, table=table), bf[c, n])
            sol = solve(Problem(m, prod, Horizon(K), controller=c, nature=n))
            assert np.array_equal(sol.lower, bf[c, "min"]), (K, c, n, sol.lower, bf[c, "min"])
            assert np.array_equal(sol.upper, bf[c, "max"]), (K, c, n, sol.upper, bf[c, "max"])
            assert np.array_equal(sol.value, bf[c, n]), (K, c, n)
            # 3. the time-dependent policy achieves the value against nature's direction
            pol = sol.state_policy()
            got = induct(m, task, c, n, K, policy=state_policy_array(sol), table=table)
            assert np.array_equal(got, sol.value), (K, c, n, pol, got, sol.value)
            # an action exactly where a choice is made
            chooses = (np.diff(m.state_ptr) > 0) & ~m.goal & ~m.avoid
            assert np.array_equal(pol >= 0, np.broadcast_to(chooses, pol.shape)), pol


def safety_reference(m, unsafe, K, table):
    """{(controller, nature): K-step safety values} by the brute force (both stuck modes)."""
    out = {}
    for stuck in ("fail", "absorb"):
        task = safety_task(unsafe.tolist(), stuck)
        for c in ("max", "min"):
            for n in ("min", "max"):
                out[stuck, c, n] = induct(m, task, c, n, K, table=table)
    return out


@random_settings(40)
@given(st.data())
def test_random_safety_finite(data):
    m = data.draw(small_imdp())
    unsafe = data.draw(unsafe_set(m))
    table = vertex_table(m)
    for K in range(5):
        ref = safety_reference(m, unsafe, K, table)
        for c, n in DIRECTIONS:
            # tests.brute_force's own safety (1 - reach of the complement, both directions
            # flipped; a choice-less state absorbs there)
            assert np.array_equal(ref["absorb", c, n], brute_force_globally(m, c, n, ~unsafe, K))
            # failing at choice-less states never makes anything safer
            assert np.all(ref["fail", c, n] <= ref["absorb", c, n])
        for stuck in ("fail", "absorb"):
            prod = safety_product(unsafe, stuck=stuck)
            task = safety_task(unsafe.tolist(), stuck)
            for c, n in DIRECTIONS:
                sol = solve(Problem(m, prod, Horizon(K), controller=c, nature=n))
                want_lo, want_hi = ref[stuck, c, "min"], ref[stuck, c, "max"]
                assert np.array_equal(sol.lower, want_lo), (stuck, K, c, n, sol.lower, want_lo)
                assert np.array_equal(sol.upper, want_hi), (stuck, K, c, n, sol.upper, want_hi)
                assert np.array_equal(sol.value, ref[stuck, c, n]), (stuck, K, c, n)
                got = induct(m, task, c, n, K, policy=state_policy_array(sol), table=table)
                assert np.array_equal(got, sol.value), (stuck, K, c, n, got, sol.value)


FORMULAS = ["F a & F b", "a U b", "!a U (b & !a)", "F (a & X b)", "F (a & F b)"]
DFAS = {f: to_dfa(parse(f), ["a", "b"]) for f in FORMULAS}


@st.composite
def labelled(draw):
    """A random iMDP, a formula over atoms a, b and per-state certain / uncertain atoms."""
    m = draw(small_imdp(max_states=4))
    f = draw(st.sampled_from(FORMULAS))
    certain = np.array([draw(st.integers(0, 3)) for _ in range(m.n_states)], np.int64)
    partial = np.array([draw(st.integers(0, 3)) for _ in range(m.n_states)], np.int64)
    return m, DFAS[f], certain, partial & ~certain


def dfa_case(m, dfa, certain, partial):
    fail = m.avoid & ~m.goal
    return (letters_product(m, dfa, certain, partial),
            dfa_task(dfa, certain.tolist(), partial.tolist(), fail.tolist()))


@random_settings(25)
@given(labelled())
def test_random_dfa_task_finite(case):
    m, dfa, certain, partial = case
    prod, task = dfa_case(m, dfa, certain, partial)
    table = vertex_table(m)
    for K in range(4):
        ref = {(c, n): induct(m, task, c, n, K, table=table)
               for c in ("max", "min") for n in ("min", "max")}
        for c, n in DIRECTIONS:
            sol = solve(Problem(m, prod, Horizon(K), controller=c, nature=n))
            assert np.array_equal(sol.lower, ref[c, "min"]), (K, c, n, sol.lower, ref[c, "min"])
            assert np.array_equal(sol.upper, ref[c, "max"]), (K, c, n, sol.upper, ref[c, "max"])
            assert np.array_equal(sol.value, ref[c, n]), (K, c, n)
            got = induct(m, task, c, n, K, policy=sol.policy, table=table)
            assert np.array_equal(got, sol.value), (K, c, n, got, sol.value)


# -- infinite horizon ----------------------------------------------------------------------
def check_infinite(m, prod, task, controller, nature, table):
    """The bracket of an infinite-horizon solve against the brute force's 200- and 400-step
    values of the optimum and of the returned stationary policy.

    Must hold: reach values increase in K to the infinite value, so the K-step optimum is
    <= upper; safety values decrease, so it is >= lower. Once the brute force has settled
    (the 200- and 400-step values agree), the other end too, to within 1e-6."""
    sol = solve(Problem(m, prod, Horizon(None), controller=controller, nature=nature,
                        tolerance=TOL))
    assert sol.info["converged"] and sol.info["policy_converged"], sol.info
    assert np.all(sol.lower <= sol.upper)
    # lower and upper come from two interval iterations (the policy's, the optimum's), each
    # stopped at TOL: the bracket may be up to about twice as wide (see
    # test_bracket_is_the_policy_lower_and_the_optimum_upper)
    assert np.all(sol.upper - sol.lower <= 2 * TOL), (sol.lower, sol.upper)
    opt, kept = induct(m, task, controller, nature, 400, table=table, keep=(200,))
    settled = np.all(np.abs(opt - kept[200]) <= 1e-12)
    if prod.objective == "reach":
        assert np.all(opt <= sol.upper + 1e-12), (opt, sol.upper)
        if settled:
            assert np.all(sol.lower <= opt + 1e-6), (sol.lower, opt)
    else:
        assert np.all(sol.lower <= opt + 1e-12), (sol.lower, opt)
        if settled:
            assert np.all(opt <= sol.upper + 1e-6), (opt, sol.upper)
    assert np.array_equal(sol.value, sol.lower if controller == "max" else sol.upper), \
        (sol.value, sol.lower, sol.upper)
    pol, pkept = induct(m, task, controller, nature, 400, policy=sol.policy, table=table,
                        keep=(200,))
    check_stationary(prod.objective, controller, sol, pol, pkept[200])
    return sol


#: A minimizing controller against an optimistic nature: state 0 can be kept in state 0 by
#: nature (an end component of action 1), so the upper sequence stays at 1 there and its greedy
#: choice was action 0 (value 0.78125); the verified guess (0.125) must choose the policy too.
EC_CASE = IMDP(state_ptr=np.array([0, 2, 3, 3, 3]), choice_action=np.array([0, 1, 0]),
               choice_row=np.array([0, 1, 2]), row_ptr=np.array([0, 3, 7, 11]),
               cols=np.array([0, 1, 2, 0, 1, 2, 3, 0, 1, 2, 3]), lo=np.zeros(11),
               hi=np.array([0, 0.25, 0.75, 1, 0.125, 0, 0, 0, 0, 0.125, 1]),
               goal=np.array([False, False, True, False]),
               avoid=np.array([False, False, False, False]))


@pytest.mark.slow
@random_settings(25)
@given(small_imdp())
@example(EC_CASE)
def test_random_reach_avoid_infinite(m):
    prod, task, table = reach_avoid_product(m.goal, m.avoid), ra_task(m.goal, m.avoid), \
        vertex_table(m)
    for c, n in DIRECTIONS:
        check_infinite(m, prod, task, c, n, table)


@pytest.mark.slow
@random_settings(25)
@given(st.data())
def test_random_safety_infinite(data):
    m = data.draw(small_imdp())
    unsafe = data.draw(unsafe_set(m))
    table = vertex_table(m)
    for stuck in ("fail", "absorb"):
        prod, task = safety_product(unsafe, stuck=stuck), safety_task(unsafe.tolist(), stuck)
        for c, n in DIRECTIONS:
            check_infinite(m, prod, task, c, n, table)


#: Found by hypothesis: s1's only choice gives V = V/2 + 1/4 (value 1/2, approached
#: geometrically). The optimum's iteration stops at gap 0.93e-9, [0.49999999953, 0.5000000005];
#: the policy's own (lower sequence from 0) at [0.49999999907, 0.5]: the bracket
#: [policy lower, optimum upper] is 1.4e-9 wide.
SLOW_HALF = from_entries(5, [1], [0], [0, 0, 0, 0], [0, 1, 2, 4], [0, .5, 0, 0],
                         [0, .5, .25, .25], mask(5, [4]), mask(5, []))


def test_bracket_is_the_policy_lower_and_the_optimum_upper():
    """Each sequence stops at gap <= tolerance on its own; the bracket [policy's lower,
    optimum's upper] holds both and may be a little wider (here 1.4e-9 for 1e-9)."""
    sol = solve(Problem(SLOW_HALF, reach_avoid_product(SLOW_HALF.goal, SLOW_HALF.avoid),
                        Horizon(None), tolerance=TOL))
    assert sol.lower[1] <= 0.5 <= sol.upper[1]
    assert sol.info["gap"] <= TOL and sol.info["policy_gap"] <= TOL
    assert sol.upper[1] - sol.lower[1] <= 2 * TOL


@st.composite
def imdp_and_unsafe(draw):
    m = draw(small_imdp())
    return m, draw(unsafe_set(m))


@random_settings(25)
@given(imdp_and_unsafe())
@example((E, UNSAFE["E"]))  # s1 is safe forever whatever is done
def test_random_safety_infinite_min_controller_stuck_fail(case):
    _check_min_fail(*case)


def _check_min_fail(m, unsafe):
    table = vertex_table(m)
    prod, task = safety_product(unsafe, stuck="fail"), safety_task(unsafe.tolist(), "fail")
    for n in ("min", "max"):
        check_infinite(m, prod, task, "min", n, table)


@random_settings(15)
@given(labelled())
def test_random_dfa_task_infinite(case):
    m, dfa, certain, partial = case
    prod, task = dfa_case(m, dfa, certain, partial)
    table = vertex_table(m)
    for c, n in DIRECTIONS:
        check_infinite(m, prod, task, c, n, table)


# =========================================================================================
# 4. The default reach-avoid path is the engine's
# =========================================================================================
def default_path_agrees(m, K):
    ref = bundled.solve(m, K)
    sol = solve(Problem(m, reach_avoid_product(m.goal, m.avoid), Horizon(K)))
    assert np.array_equal(ref.lower, sol.lower) and np.array_equal(ref.upper, sol.upper)
    assert np.array_equal(ref.policy, sol.state_policy())
    assert np.array_equal(bundled.value_table(m, K)[0], sol.lower)


@pytest.mark.parametrize("K", [0, 1, 2, 3, 7])
@pytest.mark.parametrize("name", ["E", "F"])
def test_default_path_unchanged_on_the_hand_models(name, K):
    default_path_agrees(MODELS[name], K)
    # and it is the hand-worked pessimistic reach-avoid value
    if K <= 3:
        assert bundled.solve(MODELS[name], K).lower.tolist() == \
            HAND[(name, "reach_avoid")][("max", "min")][K]


@random_settings(30)
@given(small_imdp(), st.integers(0, 4))
def test_default_path_unchanged_on_random_models(m, K):
    default_path_agrees(m, K)


#: Found by hypothesis in a clean run: state 0's lower bounds sum to 1, so the unsafe state 2
#: (hi 0.125) can get no mass; the probability-0 test took it as reachable and the stationary
#: policy of a minimizing reach-fail controller was then left loose (bracket [0.5625, 1]).
LO_SUM_ONE = IMDP(
    state_ptr=np.array([0, 1, 4, 4, 4, 4]), choice_action=np.array([0, 0, 1, 2]),
    choice_row=np.array([0, 1, 2, 3]), row_ptr=np.array([0, 4, 5, 7, 8]),
    cols=np.array([0, 1, 2, 3, 0, 2, 3, 0]),
    lo=np.array([0, .5, 0, .5, 0, 0, .125, 0]), hi=np.array([0, .5, .125, .5, 1, 1, .125, 1]),
    goal=mask(5, [0]), avoid=mask(5, []))


def test_safety_where_the_lower_bounds_fix_a_successor_at_zero():
    m, unsafe = LO_SUM_ONE, mask(5, [2])
    table = vertex_table(m)
    for stuck in ("fail", "absorb"):
        prod, task = safety_product(unsafe, stuck=stuck), safety_task(unsafe.tolist(), stuck)
        for c, n in DIRECTIONS:
            check_infinite(m, prod, task, c, n, table)
