"""A deliberately simple robust value iterator, used only by the tests to check the fast one.

Plain Python loops over states, choices and rows, one ``sorted()`` per row, no numpy
vectorization, no sharing of work between choices. Same semantics as
:mod:`mtimdp_cli.solvers.bundled` (goal wins over avoid; values capped at 1).
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError
from ..imdp import IMDP
from .solution import NO_ACTION


def row_bound(imdp: IMDP, row: int, values: list[float], pessimistic: bool) -> float:
    """Min (``pessimistic``) or max of ``sum_j p_j values[j]`` over the interval set of a row.

    Parameters
    ----------
    imdp : IMDP
        The model.
    row : int
        Row index in the pool.
    values : list of float, length S
        Successor values.
    pessimistic : bool
        True: minimum (mass to the lowest values first); False: maximum.

    Returns
    -------
    float
    """
    entries = []
    for e in range(int(imdp.row_ptr[row]), int(imdp.row_ptr[row + 1])):
        entries.append((values[int(imdp.cols[e])], float(imdp.lo[e]), float(imdp.hi[e])))
    total = sum(lo * x for x, lo, _ in entries)
    left = 1.0 - sum(lo for _, lo, _ in entries)
    for x, lo, hi in sorted(entries, key=lambda item: item[0], reverse=not pessimistic):
        if left <= 0.0:
            break
        give = min(hi - lo, left)
        total += give * x
        left -= give
    return total


def choice_rows(imdp: IMDP, choice: int, model: str) -> list[int]:
    """The rows nature may pick from for a choice under ``model``."""
    if model == "rmdp" and imdp.sub_ptr is not None:
        return [int(r) for r in imdp.sub_rows[imdp.sub_ptr[choice]:imdp.sub_ptr[choice + 1]]]
    return [int(imdp.choice_row[choice])]


def choice_bound(imdp: IMDP, choice: int, values: list[float], model: str,
                 pessimistic: bool) -> float:
    """Pessimistic (min over rows of row minimum) or optimistic (max of maxima) choice value."""
    bounds = [row_bound(imdp, r, values, pessimistic) for r in choice_rows(imdp, choice, model)]
    return min(bounds) if pessimistic else max(bounds)


def _check(model: str, horizon: int) -> None:
    if model not in ("imdp", "rmdp"):
        raise ModelError(f"unknown model {model!r}")
    if horizon < 0:
        raise ModelError("horizon must be >= 0")


def _terminal_value(imdp: IMDP, s: int) -> float | None:
    """Fixed value of a goal/avoid/choice-less state, None for a state that chooses."""
    if imdp.goal[s]:
        return 1.0
    if imdp.avoid[s] or imdp.state_ptr[s] == imdp.state_ptr[s + 1]:
        return 0.0
    return None


def solve(imdp: IMDP, horizon: int, model: str = "imdp"
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reference value iteration.

    Parameters
    ----------
    imdp : IMDP
    horizon : int
        K >= 0.
    model : str
        ``"imdp"`` or ``"rmdp"``.

    Returns
    -------
    lower, upper : (S,) float64
        V_0 and U_0.
    policy : (K, S) int64
        Action label of the first maximizing choice of the pessimistic value, ``NO_ACTION`` for
        goal, avoid and choice-less states.
    """
    _check(model, horizon)
    S = imdp.n_states
    v = [1.0 if imdp.goal[s] else 0.0 for s in range(S)]
    u = list(v)
    policy = np.full((horizon, S), NO_ACTION, dtype=np.int64)
    for t in range(horizon - 1, -1, -1):
        new_v, new_u = [], []
        for s in range(S):
            fixed = _terminal_value(imdp, s)
            if fixed is not None:
                new_v.append(fixed)
                new_u.append(fixed)
                continue
            best, best_choice, best_u = -1.0, -1, -1.0
            for c in range(int(imdp.state_ptr[s]), int(imdp.state_ptr[s + 1])):
                low = choice_bound(imdp, c, v, model, pessimistic=True)
                if low > best:  # strict: the first (lowest-index) maximizer wins ties
                    best, best_choice = low, c
                best_u = max(best_u, choice_bound(imdp, c, u, model, pessimistic=False))
            policy[t, s] = imdp.choice_action[best_choice]
            new_v.append(min(best, 1.0))
            new_u.append(min(best_u, 1.0))
        v, u = new_v, new_u
    lower = np.array(v)
    return lower, np.maximum(np.array(u), lower), policy


def evaluate_policy(imdp: IMDP, horizon: int, policy: np.ndarray, model: str = "imdp"
                    ) -> np.ndarray:
    """Worst-case reach-avoid value of a fixed time-dependent policy.

    Parameters
    ----------
    imdp : IMDP
    horizon : int
        K >= 0.
    policy : (K, S) int64
        Action label per time and state (ignored for goal/avoid/choice-less states).
    model : str
        ``"imdp"`` or ``"rmdp"``.

    Returns
    -------
    (S,) float64
        ``W_0`` where ``W_t(s) = min over nature of sum_j p_j W_{t+1}(j)`` for the choice whose
        label is ``policy[t, s]``.

    Raises
    ------
    ModelError
        If a state that chooses is given a label that is not one of its actions.
    """
    _check(model, horizon)
    S = imdp.n_states
    w = [1.0 if imdp.goal[s] else 0.0 for s in range(S)]
    for t in range(horizon - 1, -1, -1):
        new_w = []
        for s in range(S):
            fixed = _terminal_value(imdp, s)
            if fixed is not None:
                new_w.append(fixed)
                continue
            lo_c, hi_c = int(imdp.state_ptr[s]), int(imdp.state_ptr[s + 1])
            labels = [int(a) for a in imdp.choice_action[lo_c:hi_c]]
            if int(policy[t, s]) not in labels:
                raise ModelError(f"policy[{t}, {s}] = {policy[t, s]} is not an action of state "
                                 f"{s} (actions {labels})")
            c = lo_c + labels.index(int(policy[t, s]))
            new_w.append(min(choice_bound(imdp, c, w, model, pessimistic=True), 1.0))
        w = new_w
    return np.array(w)
