"""Under-actuated systems without lumping: actions that steer the mean into a target BOX.

With one input and n > 1 states, ``A x + B u + q`` sweeps a segment as u ranges over U, so no
input puts a whole cell onto one point (the paper's Assumption 1 fails). Instead (as DynAbs's
AAAI23 models do) the action of target cell j steers the nominal mean into the box
``T_j = c_j + [-s/2, s/2]`` (``system.target_size`` s): it is enabled in a cell when every state
of the cell can reach T_j, i.e. (Pre sets of convex sets being convex) every vertex v of the cell
has a u in U with ``A v + B u + q`` in T_j. The successor's mean is then anywhere in T_j, which
:mod:`intervals` accounts for as a set of means (eroded / dilated counts). Lumping
(``system.lump``) is the alternative: T steps make B_T square, and the mean is one point again;
the user chooses per config.

The controller's input at x: of the u in U that put the mean in T_j, the one closest to the
least-squares input that aims at c_j (a clip of it to the feasible interval).
"""

from __future__ import annotations

import itertools

import numpy as np

from .arrays import ranges
from .budget import Budget
from .enabled_actions import EnabledActions
from .partition import Grid
from .system import LinearSystem, feasible_inputs

#: The enabling test asks for the mean in the box shrunk by this fraction of its half width:
#: float error in the controller's input then never puts the nominal mean outside T_j.
SHRINK = 1e-9
#: Candidate pairs tested at once.
PAIR_BLOCK = 200_000


def box_input(system: LinearSystem, x: np.ndarray, c: np.ndarray,
              half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The controller's input (P, 1) for states x (P, n) and target centres c (P, n), and how
    far (input units) the feasible interval is from existing (0 when it exists)."""
    lo, hi = feasible_inputs(system, x, c, half)
    b = system.B[:, 0]
    aim = (c - x @ system.A.T - system.q) @ b / (b @ b)
    gap = np.maximum(lo - hi, 0.0)
    mid = np.where(gap > 0, (lo + hi) / 2, aim)
    u = np.clip(np.where(gap > 0, mid, np.clip(aim, lo, hi)), system.u_lower[0],
                system.u_upper[0])
    return u[:, None], gap


def target_box_actions(grid: Grid, system: LinearSystem, size: np.ndarray,
                       active: np.ndarray, budget: Budget | None = None,
                       source: str = "") -> EnabledActions:
    """Every (cell, target cell) pair whose target box every state of the cell can reach.

    Parameters
    ----------
    grid : Grid
    system : the one-input system.
    size : (n,) full widths of the target boxes.
    active : (N,) bool, cells that get actions.
    budget : checked against the candidate pairs' arrays before they are made.

    Candidates first: the targets whose box meets, for every vertex, the box around the segment
    ``A v + q + b U`` (an outer bound of the reachable means, per axis); then the exact test on
    the vertices.
    """
    n = grid.ndim
    half = np.asarray(size, np.float64) / 2
    cells = np.flatnonzero(active)
    corner = np.array(list(itertools.product((0.0, 1.0), repeat=n)))  # (2^n, n)
    lower = grid.lower + grid.multi_index(cells) * grid.width  # (P, n)
    verts = lower[:, None, :] + corner[None] * grid.width  # (P, 2^n, n)
    r = verts @ system.A.T + system.q
    b = system.B[:, 0]
    ends = np.stack([r + b * system.u_lower[0], r + b * system.u_upper[0]])
    seg_lo, seg_hi = ends.min(axis=0), ends.max(axis=0)  # (P, 2^n, n)
    c_lo = (seg_lo - half).max(axis=1)  # a target centre within reach of every vertex
    c_hi = (seg_hi + half).min(axis=1)
    j_lo = np.maximum(np.ceil((c_lo - grid.lower) / grid.width - 0.5), 0).astype(np.int64)
    j_hi = np.minimum(np.floor((c_hi - grid.lower) / grid.width - 0.5),
                      grid.shape - 1).astype(np.int64)
    lens = np.maximum(j_hi - j_lo + 1, 0)
    count = np.prod(lens, axis=1)
    total = float(count.sum())
    if budget is not None:
        budget.check(f"{source}target boxes", total * (n + 4) * 8,
                     f"{total:.4g} candidate (cell, target box) pairs, {n + 4} numbers each")
    owner = np.repeat(np.arange(len(cells)), count)
    t = ranges(np.zeros(len(cells), np.int64), count)  # index within the cell's candidates
    jj = np.empty((len(t), n), np.int64)
    rest = t.copy()
    for a in range(n - 1, -1, -1):  # mixed radix, last axis fastest: C order of the targets
        L = lens[owner, a]
        jj[:, a] = j_lo[owner, a] + rest % L
        rest //= L
    target = grid.flat_index(jj)
    keep = np.zeros(len(t), bool)
    shrunk = half * (1 - SHRINK)
    for s in range(0, len(t), PAIR_BLOCK):
        sl = slice(s, s + PAIR_BLOCK)
        c = grid.centres(target[sl])
        lo, hi = feasible_inputs(system, verts[owner[sl]], c[:, None, :], shrunk)
        keep[sl] = np.all(lo <= hi, axis=1)
    state, action = cells[owner[keep]], target[keep]
    C = len(state)
    return EnabledActions(choice_state=state, choice_action=action,
                          sub_ptr=np.arange(C + 1, dtype=np.int64), sub_refs=action.copy(),
                          candidates=int(len(t)))
