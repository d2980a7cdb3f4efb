"""The compact product of the cell-level iMDP with an automaton.

Product states are pairs ``(q, s)`` of an automaton state and an iMDP state, kept as ``Q`` layers
of the cell-level model: a choice of cell ``s`` in layer ``q`` has the successors ``(q, s')`` of
the cell's own row, so no product row is ever stored and a value-iteration step is one kernel
call per live layer over the same pooled rows.

Labels are read on entering a cell. A *pre* state ``(q, s)`` ("in cell s, automaton in q, the
label of s not read yet") resolves to a *post* state ``(q', s)`` with ``q' = delta(q, L(s))``.
Where a region covers a cell only in part, ``L(s)`` is uncertain: every valuation that agrees
with the cell's certain atoms is possible, and nature picks the worst of the resulting ``q'``
(adversarial labelling, sound for any formula). ``succ[q, s, q']`` lists the possible ``q'``.
A cell that a region covers entirely (up to ``partition.OVERLAP_TOL``) has that atom true; one it
does not touch has it false: aligned regions leave nothing uncertain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..imdp import IMDP
from ..partition import OVERLAP_TOL, Grid, coverage_fraction
from .ltlf import DFA
from .model import Spec


@dataclass(frozen=True, eq=False)
class Product:
    """Layers, labels and absorbing sets of a task on an iMDP with S states.

    Parameters
    ----------
    succ : (Q, S, Q) bool
        ``succ[q, s, q']``: entering ``s`` in automaton state ``q`` may lead to ``q'``.
    accept : (Q,) bool
        Accepting layers: absorbing with value 1 (the task is done).
    fail : (S,) bool
        Absorbing value-0 states (unsafe cells, the sink).
    initial : int
        Automaton state before the first label (the start cell's) is read.
    objective : str
        ``"reach"`` (reach an accepting layer) or ``"safety"`` (never reach ``fail``).
    dfa : DFA or None
        The automaton of a temporal task (None for the plain tasks).
    uncertain : (S,) bool
        Cells whose label is uncertain.
    stuck : str
        What a state without a choice does: ``"fail"`` (a cell of an abstraction that cannot
        be steered: the task fails there) or ``"absorb"`` (a deadlock of a model file: it stays
        forever, as PRISM and Storm read it). Only safety tells them apart.
    """

    succ: np.ndarray
    accept: np.ndarray
    fail: np.ndarray
    initial: int
    objective: str
    dfa: DFA | None = None
    uncertain: np.ndarray | None = None
    stuck: str = "fail"

    def __post_init__(self) -> None:
        # Most (q, s) have one possible q': resolve those by a gather, the rest by a min.
        count = self.succ.sum(axis=2)
        if np.any(count == 0):
            raise ValueError("every (q, s) needs a successor automaton state")
        object.__setattr__(self, "_next", self.succ.argmax(axis=2))
        multi = np.argwhere(count > 1)
        object.__setattr__(self, "_multi", (multi[:, 0], multi[:, 1]))

    @property
    def n_layers(self) -> int:
        return len(self.accept)

    @property
    def live(self) -> np.ndarray:
        """(Q,) layers from which an accepting layer can be reached in the automaton (the
        others, and the accepting ones, need no value iteration)."""
        if self.objective == "safety":
            return np.ones(self.n_layers, bool)
        live = self.accept.copy()
        step = self.succ.any(axis=1)  # (Q, Q) q -> q' on some cell
        while True:
            new = live | (step & live[None, :]).any(axis=1)
            if np.array_equal(new, live):
                return live
            live = new

    def resolve(self, post: np.ndarray, worst: str = "min") -> np.ndarray:
        """Pre-state values from post-state values: ``V[q, s] = min_{q' in succ} W[q', s]``.

        Parameters
        ----------
        post : (Q, S) float64 or bool
        worst : ``"min"`` (nature minimizes the value) or ``"max"``.
        """
        if self.n_layers == 1:
            return post
        out = post[self._next, np.arange(post.shape[1])[None, :]]
        mq, ms = self._multi
        if len(mq) == 0:
            return out
        cand = self.succ[mq, ms]  # (M, Q)
        vals = post[:, ms].T  # (M, Q)
        if post.dtype == bool:
            out[mq, ms] = (~cand | vals).all(axis=1) if worst == "min" else \
                (cand & vals).any(axis=1)
        else:
            fill = np.inf if worst == "min" else -np.inf
            red = np.where(cand, vals, fill)
            out[mq, ms] = red.min(axis=1) if worst == "min" else red.max(axis=1)
        return out

    def resolve_dense(self, post: np.ndarray, worst: str = "min") -> np.ndarray:
        """:meth:`resolve` by the dense (Q, S, Q) reduction (the tests' reference)."""
        if self.n_layers == 1:
            return post
        if post.dtype == bool:
            return (~self.succ | post.T[None, :, :]).all(axis=2) if worst == "min" else \
                (self.succ & post.T[None, :, :]).any(axis=2)
        fill = np.inf if worst == "min" else -np.inf
        vals = np.where(self.succ, post.T[None, :, :], fill)
        return vals.min(axis=2) if worst == "min" else vals.max(axis=2)


def plain_product(imdp: IMDP, spec_type: str) -> Product:
    """Reach-avoid / reach (two layers: running, done) and safety (one layer) over the
    model's own goal / avoid labels."""
    if spec_type == "safety":
        return safety_product(imdp.avoid)
    return reach_avoid_product(imdp.goal, imdp.avoid)


def reach_avoid_product(goal: np.ndarray, avoid: np.ndarray, stuck: str = "fail") -> Product:
    """Reach ``goal`` (S,) bool without entering ``avoid`` first: two layers, running and
    done. A state in both counts as goal: the accepting layer is read before the fail set
    (reaching it completes the task before the violation matters)."""
    goal, avoid = np.asarray(goal, bool), np.asarray(avoid, bool)
    S = len(goal)
    succ = np.zeros((2, S, 2), bool)
    succ[0, :, 1] = goal
    succ[0, :, 0] = ~goal
    succ[1, :, 1] = True
    return Product(succ=succ, accept=np.array([False, True]), fail=avoid & ~goal,
                   initial=0, objective="reach", stuck=stuck)


def safety_product(unsafe: np.ndarray, stuck: str = "fail") -> Product:
    """Never enter ``unsafe`` (S,) bool: one layer."""
    unsafe = np.asarray(unsafe, bool)
    S = len(unsafe)
    return Product(succ=np.ones((1, S, 1), bool), accept=np.zeros(1, bool), fail=unsafe.copy(),
                   initial=0, objective="safety", stuck=stuck)


def cell_letters(grid: Grid, dfa: DFA, regions: dict) -> tuple[np.ndarray, np.ndarray]:
    """Certain and uncertain atoms of every cell.

    Returns
    -------
    certain : (N,) int64
        Bit ``i`` set: every point of the cell satisfies atom ``i``.
    partial : (N,) int64
        Bit ``i`` set: the region of atom ``i`` covers the cell only in part.
    """
    certain = np.zeros(grid.n_cells, np.int64)
    partial = np.zeros(grid.n_cells, np.int64)
    for i, name in enumerate(dfa.atoms):
        frac = coverage_fraction(grid, regions[name])
        certain |= np.where(frac >= 1 - OVERLAP_TOL, 1 << i, 0)
        partial |= np.where((frac > OVERLAP_TOL) & (frac < 1 - OVERLAP_TOL), 1 << i, 0)
    return certain, partial


def temporal_product(imdp: IMDP, grid: Grid, spec: Spec) -> Product:
    """The product with a temporal task's DFA (the sink reads the empty valuation; it fails)."""
    certain, partial = cell_letters(grid, spec.dfa, spec.regions)
    S = imdp.n_states
    return letters_product(imdp, spec.dfa, np.append(certain, 0)[:S], np.append(partial, 0)[:S])


def letters_product(imdp: IMDP, dfa: DFA, certain: np.ndarray, partial: np.ndarray) -> Product:
    """The product from per-state certain / uncertain atom bits (S,) int64 each."""
    Q, S = dfa.n_states, imdp.n_states
    succ = np.zeros((Q, S, Q), bool)
    patterns, inverse = np.unique(np.stack([certain, partial], 1), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    for k, (c, p) in enumerate(patterns):  # few distinct patterns: loop over them, not cells
        bits = [b for b in range(len(dfa.atoms)) if (p >> b) & 1]
        letters = np.array([c | sum(1 << b for j, b in enumerate(bits) if (m >> j) & 1)
                            for m in range(1 << len(bits))], np.int64)
        block = np.zeros((Q, Q), bool)
        block[np.repeat(np.arange(Q), len(letters)), dfa.delta[:, letters].ravel()] = True
        succ[:, inverse == k, :] = block[:, None, :]
    return Product(succ=succ, accept=dfa.accepting.copy(), fail=imdp.avoid & ~imdp.goal,
                   initial=dfa.initial, objective="reach", dfa=dfa, uncertain=partial != 0)


def product_of(imdp: IMDP, grid: Grid, spec: Spec) -> Product:
    if spec.type == "temporal":
        return temporal_product(imdp, grid, spec)
    return plain_product(imdp, spec.type)
