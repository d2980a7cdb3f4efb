"""Helpers shared by the solver tests."""

from __future__ import annotations

import numpy as np

from mtimdp_cli.imdp import IMDP


def hull_row(rows: list[dict[int, tuple[float, float]]]) -> dict[int, tuple[float, float]]:
    """Interval hull: a successor missing from a sub-region row gets lower bound 0 from it."""
    succ = sorted(set().union(*rows))
    return {j: (min(r[j][0] if j in r else 0.0 for r in rows),
                max(r[j][1] for r in rows if j in r)) for j in succ}


def pool_model(n_states: int, rows: list[dict[int, tuple[float, float]]],
               choices: list[tuple[int, int, int, list[int] | None]], goal: tuple[int, ...] = (),
               avoid: tuple[int, ...] = ()) -> IMDP:
    """A model over an explicit row pool: choices are ``(state, action, row, sub_rows)``."""
    row_ptr, cols, lo, hi = [0], [], [], []
    for row in rows:
        for j in sorted(row):
            cols.append(j)
            lo.append(row[j][0])
            hi.append(row[j][1])
        row_ptr.append(len(cols))
    state_ptr = np.zeros(n_states + 1, np.int64)
    np.cumsum(np.bincount([c[0] for c in choices], minlength=n_states), out=state_ptr[1:])
    subs = [c[3] for c in choices]
    sub_ptr = sub_rows = None
    if all(s is not None for s in subs) and subs:
        sub_ptr = np.concatenate([[0], np.cumsum([len(s) for s in subs])])
        sub_rows = np.array([r for s in subs for r in s], np.int64)
    g = np.zeros(n_states, bool)
    g[list(goal)] = True
    v = np.zeros(n_states, bool)
    v[list(avoid)] = True
    return IMDP(state_ptr=state_ptr, choice_action=np.array([c[1] for c in choices], np.int64),
                choice_row=np.array([c[2] for c in choices], np.int64),
                row_ptr=np.array(row_ptr, np.int64), cols=np.array(cols, np.int64),
                lo=np.array(lo, float), hi=np.array(hi, float), goal=g, avoid=v,
                sub_ptr=sub_ptr, sub_rows=sub_rows)
