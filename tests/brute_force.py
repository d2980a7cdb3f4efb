"""An independent, deliberately naive checker of interval-MDP values (for tests only).

Nature's choices are enumerated, not optimised: every vertex of each row's set
``{p : lo <= p <= hi, sum p = 1}`` is produced by the greedy fill over every ordering of the
row's successors (start from ``lo``, then give each successor in turn as much of the remaining
mass as its interval allows). Every vertex of that set arises so: at a vertex at most one
coordinate is strictly between its bounds, and the ordering that puts the coordinates at their
upper bound first, that one next and those at their lower bound last fills exactly that point.
The values are then computed by plain backward induction in Python floats (no numpy in the
recursion), so that the engine's vectorised solvers are checked against something that shares
none of their code.
"""

from __future__ import annotations

from itertools import permutations

import numpy as np

from mtimdp_cli.imdp import IMDP, from_entries

#: Longest row enumerated (its orderings: MAX_ROW! of them).
MAX_ROW = 7


def row_vertices(lo: list[float], hi: list[float]) -> list[tuple[float, ...]]:
    """The distinct vertices of ``{p : lo <= p <= hi, sum p = 1}`` (greedy fills)."""
    n = len(lo)
    if n > MAX_ROW:
        raise ValueError(f"a row of {n} successors is too long to enumerate (at most {MAX_ROW})")
    vertices = set()
    base = 1.0 - sum(lo)
    for order in permutations(range(n)):
        p = list(lo)
        rest = base
        for j in order:
            add = min(hi[j] - lo[j], max(rest, 0.0))
            p[j] += add
            rest -= add
        vertices.add(tuple(p))
    return sorted(vertices)


def _rows(imdp: IMDP) -> list[list[tuple[list[int], list[tuple[float, ...]]]]]:
    """Per state, per choice: (successors, nature's vertex distributions)."""
    out = []
    cache: dict[int, tuple[list[int], list[tuple[float, ...]]]] = {}
    for s in range(imdp.n_states):
        choices = []
        for c in range(int(imdp.state_ptr[s]), int(imdp.state_ptr[s + 1])):
            r = int(imdp.choice_row[c])
            if r not in cache:
                a, b = int(imdp.row_ptr[r]), int(imdp.row_ptr[r + 1])
                cols = [int(j) for j in imdp.cols[a:b]]
                cache[r] = (cols, row_vertices([float(x) for x in imdp.lo[a:b]],
                                               [float(x) for x in imdp.hi[a:b]]))
            choices.append(cache[r])
        out.append(choices)
    return out


def brute_force_values(imdp: IMDP, controller: str, nature: str, target, avoid,
                       bound: int | None, *, tol: float = 1e-14,
                       max_iter: int = 200_000) -> np.ndarray:
    """Probability of reaching ``target`` within ``bound`` steps without entering ``avoid``.

    Parameters
    ----------
    imdp : IMDP
        Its own goal / avoid labels are ignored.
    controller, nature : str
        ``"max"`` or ``"min"``: the direction in which the choices and nature's distributions
        (a fresh one at every step, as in PRISM and Storm) optimise the probability.
    target, avoid : (S,) bool
        Target states (value 1) and states to avoid (value 0, target wins); a state without a
        choice is absorbing (value 1 if target, else 0).
    bound : int or None
        Step bound ``K``: exact backward induction. None: the unbounded value, approximated
        from below by iterating until no value moves by more than ``tol`` (raises if
        ``max_iter`` steps do not get there).

    Returns
    -------
    (S,) float64
    """
    pick_c = max if controller == "max" else min
    pick_n = max if nature == "max" else min
    target = [bool(x) for x in target]
    avoid = [bool(x) for x in avoid]
    rows = _rows(imdp)
    values = [1.0 if t else 0.0 for t in target]
    steps = bound if bound is not None else max_iter
    for _ in range(steps):
        new = []
        for s, choices in enumerate(rows):
            if target[s]:
                new.append(1.0)
            elif avoid[s] or not choices:
                new.append(0.0)
            else:
                new.append(pick_c(
                    pick_n(sum(p * values[j] for p, j in zip(dist, cols)) for dist in dists)
                    for cols, dists in choices))
        moved = max(abs(a - b) for a, b in zip(new, values))
        values = new
        if bound is None and moved <= tol:
            break
    else:
        if bound is None:
            raise RuntimeError(f"no convergence to {tol} in {max_iter} steps")
    return np.array(values)


def brute_force_globally(imdp: IMDP, controller: str, nature: str, invariant,
                         bound: int | None, **kw) -> np.ndarray:
    """Probability of staying in ``invariant`` for ``bound`` steps (forever if None):
    ``1 - P(F not invariant)`` with both directions flipped."""
    flip = {"max": "min", "min": "max"}
    reach = brute_force_values(imdp, flip[controller], flip[nature],
                               ~np.asarray(invariant, bool),
                               np.zeros(imdp.n_states, bool), bound, **kw)
    return 1.0 - reach


def model(n_states, choices, goal=(), avoid=()):
    """choices: list of (state, action, [(succ, lo, hi), ...]) sorted by state, action."""
    cs, ca, ec, col, lo, hi = [], [], [], [], [], []
    for c, (s, a, succ) in enumerate(choices):
        cs.append(s)
        ca.append(a)
        for j, low, high in sorted(succ):
            ec.append(c)
            col.append(j)
            lo.append(low)
            hi.append(high)
    g = np.zeros(n_states, bool)
    g[list(goal)] = True
    av = np.zeros(n_states, bool)
    av[list(avoid)] = True
    return from_entries(n_states, cs, ca, ec, col, lo, hi, g, av)
