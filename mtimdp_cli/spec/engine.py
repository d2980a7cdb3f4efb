"""Robust value iteration on a layered product: finite horizon, and infinite horizon by interval
iteration with graph precomputation and optimistic verification.

The game: the controller picks a choice, nature picks a distribution inside the choice's interval
set (for ``model="rmdp"`` first one of its sub-region rows), and the worse automaton state where a
label is uncertain. Objectives (see :class:`product.Product`):

* ``reach``: maximize the probability of reaching an accepting layer (controller max, nature
  min). The value is the least fixed point of the Bellman operator ``F``. The lower sequence starts
  below it (0, and 1 on the states that reach almost surely, found by graph analysis) and every
  iterate is a sound lower bound.
* ``safety``: the probability of never entering ``fail`` (nor a state without a choice) is
  ``1 - R`` with ``R`` the least fixed point of the *reach-fail* operator (controller min, nature
  max). Iterating safety from "all safe" comes from above and certifies nothing; the certified
  value is ``1 - U`` with ``U`` an upper bound on ``R``.

Upper sequences and end components: ``U_0`` (1 off the probability-0 states) satisfies
``F(U_0) <= U_0``, so every iterate is a pre-fixed point and, by Knaster-Tarski, at least the
least fixed point, whatever the end components. End components only stop the upper sequence from
*converging* (it may approach a larger fixed point). That is handled as Storm's optimistic value
iteration does (Hartmanns & Kaminski, CAV 2020): once the lower sequence has settled, the guess
``G = min(U, L + tol/2)`` is tried, and accepted only if ``F(G) <= G`` holds on every undecided
state: then ``G`` is itself a pre-fixed point and a sound upper bound. The graph precomputation
(probability-0 and probability-1 states, as PRISM and Storm do) uses exact support tests
(``lo > 0``, ``hi > 0``), conservative in the direction that matters for soundness.

Vectorized: per step one kernel call per live layer over the pooled rows the layer's choices use,
then gathers and ``reduceat`` reductions; Python loops run over steps, layers and fixed-point
rounds only.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..arrays import ranges
from ..errors import ModelError
from ..imdp import IMDP
from ..solvers.kernels import make_kernel
from .product import Product

NO_ACTION = -1
#: Margin of the "nature must put mass here" test on sums of upper bounds (rounding of sum hi).
SUM_TOL = 1e-9
#: How often (in steps) optimistic verification may be tried at most (the wait doubles after
#: each failed phase).
OVI_EVERY = 8
#: Sweeps over the entries that the probability-1 precomputation may take (its nested fixed
#: point can shrink one state at a time: S rounds of a full sweep each); past them it is left
#: out, which is sound (it only fixes values the lower sequence reaches anyway) and keeps the
#: precomputation below the cost of ~100 Bellman steps.
PROB1_SWEEPS = 100
#: Bellman steps of one verification phase: a guess that is exact where nature keeps all mass
#: among undecided states fails ``F(G) <= G`` by one rounding error, and a few steps let the
#: states with a real contraction pull it below.
VERIFY_STEPS = 16


class Plan:
    """One layer's choices: ``states`` (A,) with ``counts`` choices each, ``choices`` (Ca,)
    global choice ids, evaluated over the distinct pooled rows they use."""

    def __init__(self, imdp: IMDP, states: np.ndarray, choices: np.ndarray, counts: np.ndarray,
                 model: str, kernel: str, steps: int | None = None):
        self.states = states
        self.counts = counts
        self.seg = np.cumsum(counts) - counts
        self.choices = choices
        self.labels = imdp.choice_action[choices]
        self.pos = np.arange(len(choices), dtype=np.int64)
        self.sub_starts = None
        if model == "rmdp" and imdp.sub_ptr is not None:
            n_sub = np.diff(imdp.sub_ptr)[choices]
            used = imdp.sub_rows[ranges(imdp.sub_ptr[choices], n_sub)]
            self.sub_starts = np.cumsum(n_sub) - n_sub
        else:
            used = imdp.choice_row[choices]
        if np.all(used[1:] > used[:-1]):
            # every (choice, row) pair has its own row, in pool order (an STP build): no gather
            self.rows, self.gather = used.astype(np.int64), None
        else:
            self.rows, gather = np.unique(used, return_inverse=True)
            self.gather = gather.astype(np.int64).ravel()
        self.kern = make_kernel(imdp.row_ptr, imdp.cols, imdp.lo, imdp.hi, self.rows, kernel,
                                steps=steps)
        self._imdp = imdp
        self._nrows = len(self.rows)
        self._entries: tuple[np.ndarray, ...] | None = None

    @property
    def entries(self) -> tuple[np.ndarray, ...]:
        """(row, successor, lo > 0, hi > 0, hi) of every entry of the evaluated rows: only the
        graph precomputation of an infinite horizon needs them, so they are made on first use
        (a finite horizon keeps the memory of the kernel alone)."""
        if self._entries is None:
            m = self._imdp
            lens = m.row_lengths[self.rows]
            ent = ranges(m.row_ptr[self.rows], lens)
            self._entries = (np.repeat(np.arange(self._nrows), lens), m.cols[ent],
                             m.lo[ent] > 0, m.hi[ent] > 0, m.hi[ent])
        return self._entries

    @property
    def empty(self) -> bool:
        return len(self.states) == 0

    def choice_values(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per choice ``(min_p p.x, max_p p.y)``, nature also picking the sub-region."""
        a, b = self.kern.evaluate(x, y)
        if self.gather is not None:
            a, b = a[self.gather], b[self.gather]
        if self.sub_starts is not None:
            a = np.minimum.reduceat(a, self.sub_starts)
            b = np.maximum.reduceat(b, self.sub_starts)
        return a, b

    def best(self, vals: np.ndarray, maximize: bool) -> tuple[np.ndarray, np.ndarray]:
        """Per state the best choice value and the position of the first choice attaining it."""
        red = np.maximum if maximize else np.minimum
        best = red.reduceat(vals, self.seg)
        hit = vals == np.repeat(best, self.counts)
        first = np.minimum.reduceat(np.where(hit, self.pos, len(self.pos)), self.seg)
        return best, first

    # -- exact support tests (graph precomputation) -----------------------------------------
    def _per_choice_all(self, row_ok: np.ndarray) -> np.ndarray:
        ok = row_ok if self.gather is None else row_ok[self.gather]
        if self.sub_starts is not None:  # nature picks the sub-region: must hold for all
            ok = np.logical_and.reduceat(ok, self.sub_starts)
        return ok

    def stays(self, inside: np.ndarray) -> np.ndarray:
        """(Ca,) no possible successor (``hi > 0``) outside ``inside`` (S,) bool, whatever
        nature does."""
        erow, ecol, _, ehi_pos, _ = self.entries
        out = np.bincount(erow, ~inside[ecol] & ehi_pos, minlength=self._nrows) > 0
        return self._per_choice_all(~out)

    def surely_hits(self, target: np.ndarray) -> np.ndarray:
        """(Ca,) every distribution nature may pick puts positive mass on ``target``: some
        successor there has ``lo > 0``, or the upper bounds elsewhere sum to less than 1."""
        erow, ecol, elo_pos, _, ehi = self.entries
        lo_in = np.bincount(erow, target[ecol] & elo_pos, minlength=self._nrows) > 0
        hi_out = np.bincount(erow, np.where(target[ecol], 0.0, ehi), minlength=self._nrows)
        return self._per_choice_all(lo_in | (hi_out < 1 - SUM_TOL))

    def may_hit(self, target: np.ndarray) -> np.ndarray:
        """(Ca,) :meth:`surely_hits` without its rounding margin, for the probability-0 test
        (which fixes upper values only: a rounding-level misclassification can move the upper
        sequence by rounding-level amounts, never the certified lower one)."""
        erow, ecol, elo_pos, _, ehi = self.entries
        lo_in = np.bincount(erow, target[ecol] & elo_pos, minlength=self._nrows) > 0
        hi_out = np.bincount(erow, np.where(target[ecol], 0.0, ehi), minlength=self._nrows)
        return self._per_choice_all(lo_in | (hi_out < 1))

    def can_hit(self, target: np.ndarray) -> np.ndarray:
        """(Ca,) some distribution nature may pick puts positive mass on ``target``: a
        successor there with ``hi > 0`` whose mass the other lower bounds do not already fix
        at 0 (they sum to 1 or more). Only used to declare states positive, so where rounding
        leaves it unsure it says "can" (keeping a state out of the probability-0 set)."""
        erow, ecol, elo_pos, ehi_pos, _ = self.entries
        m = self._imdp
        lens = m.row_lengths[self.rows]
        lo = m.lo[ranges(m.row_ptr[self.rows], lens)]
        others = np.repeat(np.bincount(erow, lo, minlength=self._nrows), lens) - lo
        free = ehi_pos & (elo_pos | (others < 1.0))
        hit = np.bincount(erow, target[ecol] & free, minlength=self._nrows) > 0
        ok = hit if self.gather is None else hit[self.gather]
        if self.sub_starts is not None:  # nature picks the sub-region too: some row suffices
            ok = np.logical_or.reduceat(ok, self.sub_starts)
        return ok

    def all_state(self, ok: np.ndarray) -> np.ndarray:
        """Per state: every choice ok."""
        return np.logical_and.reduceat(ok, self.seg)

    def any_state(self, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per state: some choice ok, and the first such choice's position (or -1)."""
        first = np.minimum.reduceat(np.where(ok, self.pos, len(self.pos)), self.seg)
        has = first < len(self.pos)
        return has, np.where(has, first, -1)


def full_plan(imdp: IMDP, states: np.ndarray, model: str, kernel: str,
              steps: int | None = None) -> Plan:
    counts = np.diff(imdp.state_ptr)[states]
    return Plan(imdp, states, ranges(imdp.state_ptr[states], counts), counts, model, kernel,
                steps)


def policy_plan(imdp: IMDP, states: np.ndarray, choice: np.ndarray, model: str,
                kernel: str) -> Plan:
    """The plan of a fixed policy: ``choice`` (A,) global choice id per state, -1 = none."""
    keep = choice >= 0
    return Plan(imdp, states[keep], choice[keep], np.ones(int(keep.sum()), np.int64), model,
                kernel)


@dataclass(frozen=True, eq=False)
class LayerSolution:
    """Values of every post state ``(q, s)`` and the policy.

    ``lower``/``upper`` (Q, S); ``policy`` (K, Q, S) action labels (K = 1 for a stationary
    policy); ``choice`` (1, Q, S) global choice ids of the stationary policy (None for a finite
    horizon); ``table`` (K+1, Q, S) every step's lower values when asked for. Infinite horizon:
    ``iterations``, ``gap`` (largest ``upper - lower`` over undecided states), ``converged``,
    ``verified`` (the upper bound came from an accepted optimistic guess), ``prob0``/``prob1``
    counts.
    """

    lower: np.ndarray
    upper: np.ndarray
    policy: np.ndarray
    choice: np.ndarray | None
    table: np.ndarray | None = None
    iterations: int = 0
    gap: float = 0.0
    converged: bool = True
    verified: bool = False
    prob0: int = 0
    prob1: int = 0
    seconds: float = 0.0


#: The controller's and nature's directions.
CONTROLLERS = ("max", "min")
NATURES = ("min", "max")


class Layered:
    """The product game over an iMDP (see the module docstring).

    ``controller`` ("max" | "min") and ``nature`` ("min": pessimistic, against the controller
    when it maximizes; "max": optimistic) are the directions of the *objective's* value: the
    probability of reaching an accepting layer, or of never entering ``fail`` (safety). Safety
    is solved as its dual, the reach-fail game with both directions flipped.
    """

    def __init__(self, imdp: IMDP, product: Product, model: str = "imdp",
                 kernel: str = "auto", controller: str = "max", nature: str = "min"):
        if model not in ("imdp", "rmdp"):
            raise ModelError(f"unknown model {model!r}: expected imdp or rmdp")
        if controller not in CONTROLLERS or nature not in NATURES:
            raise ModelError(f"unknown directions controller {controller!r}, nature {nature!r}: "
                             "expected max or min each")
        self.imdp, self.prod, self.model, self.kernel = imdp, product, model, kernel
        self.controller, self.nature = controller, nature
        self.S, self.Q = imdp.n_states, product.n_layers
        n_choices = np.diff(imdp.state_ptr)
        self.active = (n_choices > 0) & ~product.fail  # states that choose
        self.live = product.live & ~product.accept  # layers that need iteration
        self.layers = np.flatnonzero(self.live)
        # dead layers (the accepting ones cannot be reached from them): value 0 whatever is
        # chosen, so the first choice is optimal there, as an iteration would find
        self.dead = np.flatnonzero(~product.live & ~product.accept)
        # states that choose in some non-accepting layer they can be in (a goal cell of
        # reach-avoid is only ever in the accepting layer: it costs nothing)
        steer = np.concatenate([self.layers, self.dead])
        occupied = product.succ[:, :, steer].any(axis=(0, 2)) if len(steer) else \
            np.zeros(self.S, bool)
        self.states = np.flatnonzero(self.active & occupied)
        self._plan: Plan | None = None
        self._steps: int | None = None
        self.prob1_skipped = False

    @property
    def plan(self) -> Plan:
        if self._plan is None:
            self._plan = full_plan(self.imdp, self.states, self.model, self.kernel, self._steps)
        return self._plan

    @property
    def reach(self) -> bool:
        return self.prod.objective == "reach"

    # -- terminal values ---------------------------------------------------------------------
    def fixed(self) -> tuple[np.ndarray, np.ndarray]:
        """(Q, S) bool mask of post states with a fixed value, and that value (fail first:
        entering a fail state fails even if the automaton would accept). A state without a
        choice keeps the value of staying where it is: 1 on accepting layers; for safety 0
        (``stuck="fail"``: a cell that cannot be steered) or 1 (``stuck="absorb"``: a model
        file's deadlock stays forever)."""
        Q, S = self.Q, self.S
        fixed = np.ones((Q, S), bool)
        fixed[np.ix_(self.layers, self.states)] = False
        value = np.zeros((Q, S))
        if self.reach:
            value[self.prod.accept, :] = 1.0
        elif self.prod.stuck == "absorb":
            value[:, ~self.active] = 1.0
        value[:, self.prod.fail] = 0.0
        return fixed, value

    # -- finite horizon ----------------------------------------------------------------------
    def finite(self, horizon: int, progress: bool = False,
               keep_table: bool = False) -> LayerSolution:
        """Exact K-step values for the controller's direction: ``lower`` with nature
        pessimistic (min), ``upper`` optimistic (max); the time-dependent policy is optimal
        for the requested nature (ties: the first choice, i.e. the lowest action label).

        Reach: ``W_K`` = 1 on accepting layers. Safety: ``W_K`` = 1 off ``fail`` (at the last step
        nothing is left to steer); before it states without a choice fail (``stuck="fail"``).
        ``keep_table``: also return every step's lower values, ``table`` (K+1, Q, S) (row t:
        K - t steps left).
        """
        t0 = time.perf_counter()
        K, Q, S = int(horizon), self.Q, self.S
        self._steps = K
        fixed, value = self.fixed()
        lo = value.copy()
        if not self.reach:
            lo[:, ~self.prod.fail] = 1.0
        hi = lo.copy()
        # int32 labels: a two-layer task holds the memory of one int64 (K, S) table
        policy = np.full((K, Q, S), NO_ACTION, np.int32)
        table = np.empty((K + 1, Q, S)) if keep_table else None
        if table is not None:
            table[K] = lo
        plan = self.plan if len(self.layers) or len(self.dead) else None
        if plan is not None and not plan.empty and self.reach:
            policy[:, self.dead[:, None], plan.states[None, :]] = plan.labels[plan.seg]
        maximize, by_lower = self.controller == "max", self.nature == "min"
        red = np.maximum if maximize else np.minimum
        for t in steps_down(K, progress):
            vx, vy = self.prod.resolve(lo), self.prod.resolve(hi, "max")
            lo, hi = value.copy(), value.copy()
            for q in self.layers:
                if plan.empty:
                    break
                a, b = plan.choice_values(vx[q], vy[q])
                if by_lower:
                    best_lo, first = plan.best(a, maximize)
                    best_hi = red.reduceat(b, plan.seg)
                else:
                    best_hi, first = plan.best(b, maximize)
                    best_lo = red.reduceat(a, plan.seg)
                lo[q, plan.states] = np.minimum(best_lo, 1.0)
                hi[q, plan.states] = np.minimum(best_hi, 1.0)
                policy[t, q, plan.states] = plan.labels[first]
            if table is not None:
                table[t] = lo
        return LayerSolution(lower=lo, upper=np.maximum(hi, lo), policy=policy, choice=None,
                             table=table, seconds=time.perf_counter() - t0)

    # -- the reach game of the infinite horizon ----------------------------------------------
    @property
    def _game(self) -> tuple[bool, bool]:
        """(controller maximizes, nature minimizes) in the reach game: the task's own
        directions for reach-type tasks, both flipped for safety (solved as reach-fail)."""
        c_max, n_min = self.controller == "max", self.nature == "min"
        return (c_max, n_min) if self.reach else (not c_max, not n_min)

    def _target(self) -> np.ndarray:
        """(Q, S) post states counted as reached: accepting layers (reach) / fail states, and
        choice-less ones unless they absorb (the reach-fail game of safety)."""
        fixed, value = self.fixed()
        if self.reach:
            return fixed & (value == 1.0)
        hit = self.prod.fail if self.prod.stuck == "absorb" else ~self.active
        return np.broadcast_to(hit, (self.Q, self.S)).copy()

    def prob0(self, plans: dict, target: np.ndarray, und: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """(Q, S) undecided post states whose reach value is 0, and for a minimizing
        controller the choice (global id) that keeps it there (-1 elsewhere).

        The complement of the positive attractor: a choice is positive when nature cannot
        avoid (pessimistic nature: ``may_hit``) or can reach (optimistic: ``can_hit``) states
        already positive; a state when some (maximizing) or every (minimizing) choice is.
        Both tests are supersets, so only true zeros are declared."""
        c_max, n_min = self._game
        pos = target.copy()
        while True:
            pre = self.prod.resolve(pos, "min" if n_min else "max")
            new = pos.copy()
            for q, plan in plans.items():
                ok = plan.may_hit(pre[q]) if n_min else plan.can_hit(pre[q])
                has = plan.any_state(ok)[0] if c_max else plan.all_state(ok)
                new[q, plan.states] |= has
            if np.array_equal(new, pos):
                break
            pos = new
        zero = ~pos & und
        # the choice that keeps a zero there: any (the first) for a maximizing controller,
        # whose every choice is zero; a non-positive one for a minimizing controller
        pick = np.full((self.Q, self.S), -1, np.int64)
        pre = self.prod.resolve(pos, "min" if n_min else "max")
        for q, plan in plans.items():
            ok = plan.may_hit(pre[q]) if n_min else plan.can_hit(pre[q])
            has, first = plan.any_state(~ok if not c_max else np.ones_like(ok))
            keep = has & zero[q, plan.states]
            pick[q, plan.states[keep]] = plan.choices[first[keep]]
        return zero, pick

    def prob1(self, plans: dict, zero: np.ndarray, target: np.ndarray, und: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """(Q, S) post states that reach the target almost surely against a pessimistic nature
        (nested fixed point nu Y. mu X: a choice keeps every possible successor in Y and surely
        puts mass into X; some choice for a maximizing controller, every choice for a
        minimizing one), and the attractor choice (global id) of each. Empty for an optimistic
        nature: the set only speeds convergence, and leaving it out is sound."""
        c_max, n_min = self._game
        none = np.zeros((self.Q, self.S), bool), np.full((self.Q, self.S), -1, np.int64)
        if not n_min:
            return none
        sweeps = 0
        Y = (und & ~zero) | target
        while True:
            X = target.copy()
            pick = np.full((self.Q, self.S), -1, np.int64)
            ypre = self.prod.resolve(Y, "min")
            stay = {q: plan.stays(ypre[q]) for q, plan in plans.items()}  # Y fixed inside
            while True:
                sweeps += 1
                if sweeps > PROB1_SWEEPS:  # the greatest fixed point shrinks slowly: skip it
                    self.prob1_skipped = True
                    return none
                xpre = self.prod.resolve(X, "min")
                new = X.copy()
                for q, plan in plans.items():
                    ok = stay[q] & plan.surely_hits(xpre[q])
                    has, first = plan.any_state(ok)
                    if not c_max:
                        has = plan.all_state(ok)
                    add = has & ~X[q, plan.states] & Y[q, plan.states]
                    new[q, plan.states[add]] = True
                    pick[q, plan.states[add]] = plan.choices[first[add]]
                if np.array_equal(new, X):
                    break
                X = new
            if np.array_equal(X, Y):
                break
            Y = X
        one = X & und
        return one, np.where(one, pick, -1)

    def _undecided_mask(self, plans: dict) -> np.ndarray:
        m = np.zeros((self.Q, self.S), bool)
        for q, plan in plans.items():
            m[q, plan.states] = True
        return m

    # -- infinite horizon --------------------------------------------------------------------
    def infinite(self, tolerance: float, max_iterations: int,
                 policy_choice: np.ndarray | None = None,
                 upper_start: np.ndarray | None = None) -> LayerSolution:
        """Interval iteration to ``tolerance``; with ``policy_choice`` (Q, S) global choice ids
        (-1: none), the values of that stationary policy instead of the optimum.

        Returns values of the objective's *reach* game (see :attr:`_game`): for safety the
        caller takes ``1 - upper`` / ``1 - lower``.

        ``upper_start`` (Q, S), maximizing reach game only: a pre-fixed point of the optimal
        operator ``F`` (the optimum's upper sequence) to start the policy's upper sequence
        from: ``F_pi <= F``, so it is a pre-fixed point of ``F_pi`` too, hence above the
        policy's value.
        """
        t0 = time.perf_counter()
        c_max, n_min = self._game
        plans: dict[int, Plan] = {}
        for q in self.layers:
            p = self.plan if policy_choice is None else policy_plan(
                self.imdp, self.states, policy_choice[q, self.states], self.model, self.kernel)
            if not p.empty:
                plans[int(q)] = p
        target = self._target()
        und = self._undecided_mask(plans)
        # decided states: 1 on the target, else 0; in the reach-fail game of safety every
        # state that does not choose (no choice, no policy action) has failed unless it absorbs
        reached = target | (~und if not self.reach and self.prod.stuck == "fail" else False)
        fixed_value = reached.astype(np.float64)
        zero, pick0 = self.prob0(plans, target, und)
        one, pick1 = self.prob1(plans, zero, target, und)
        free = und & ~zero & ~one
        lo = fixed_value.copy()
        lo[one] = 1.0
        hi = lo.copy()
        hi[free] = 1.0
        if upper_start is not None and c_max:
            hi[free] = np.maximum(np.minimum(1.0, upper_start[free]), lo[free])
        # policy: the attractor choice on probability-1 states, the choice that keeps a
        # probability-0 state at 0, otherwise (below) the last strictly improving choice
        choice = np.full((self.Q, self.S), -1, np.int64)
        choice[one] = pick1[one]
        choice[zero] = pick0[zero]
        it, gaps, verified, converged = 0, [], False, True
        # automaton states in reverse topological order of their components: a layer only reads
        # layers it can move to, so each component converges with the later ones already fixed
        # (at sound lower / upper bounds; their gaps are tolerance/4 so that they never keep an
        # earlier layer from converging)
        groups = self.layer_groups([q for q in plans])
        for g, group in enumerate(groups):
            tol = tolerance if g == len(groups) - 1 else tolerance / 4
            gp = {q: plans[q] for q in group}
            mask = np.zeros(self.Q, bool)
            mask[group] = True
            gfree = free & mask[:, None]
            n, gap, ok, ver = self._iterate(gp, gfree, lo, hi, choice, tol, max_iterations)
            it += n
            gaps.append(gap)
            converged &= ok
            verified |= ver
        gap = float(max(gaps, default=0.0))
        if policy_choice is not None:
            choice = np.where(und, policy_choice, -1)
        policy = np.full((1, self.Q, self.S), NO_ACTION, np.int64)
        if self.imdp.n_choices:
            policy[0] = np.where(choice >= 0, self.imdp.choice_action[np.maximum(choice, 0)],
                                 NO_ACTION)
        return LayerSolution(lower=lo, upper=np.maximum(hi, lo), policy=policy,
                             choice=choice[None], iterations=it, gap=gap, converged=converged,
                             verified=verified, prob0=int(zero.sum()), prob1=int(one.sum()),
                             seconds=time.perf_counter() - t0)

    def layer_groups(self, layers: list[int]) -> list[list[int]]:
        """Strongly connected components of the automaton-layer graph (q -> q' when entering
        some cell from q may lead to q'), later components first."""
        step = self.prod.succ.any(axis=1)  # (Q, Q)
        reach = step | np.eye(self.Q, dtype=bool)
        for k in range(self.Q):  # transitive closure (Q is small)
            reach |= reach[:, [k]] & reach[[k], :]
        left = list(layers)
        out = []
        while left:
            # a component none of whose layers reaches a remaining layer outside it
            for q in left:
                comp = [r for r in left if reach[q, r] and reach[r, q]]
                if not any(reach[c, r] for c in comp for r in left if r not in comp):
                    out.append(comp)
                    left = [r for r in left if r not in comp]
                    break
        return out

    def _iterate(self, plans: dict, free: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 choice: np.ndarray, tolerance: float, max_iterations: int
                 ) -> tuple[int, float, bool, bool]:
        """Interval iteration of the layers in ``plans`` (``lo``, ``hi``, ``choice`` updated in
        place). Returns (iterations, gap, converged, verified)."""
        c_max, _ = self._game
        it, verified, last_try, wait = 0, False, -OVI_EVERY, OVI_EVERY
        gap = float(np.max((hi - lo)[free], initial=0.0))
        converged = gap <= tolerance
        started = np.zeros((self.Q, self.S), bool)
        while not converged and it < max_iterations:
            it += 1
            new_lo, new_hi, best_choice = self._step(plans, lo, hi)
            improve = free & ((new_lo > lo) if c_max else (new_hi < hi))
            pick = free & (improve | ~started)
            choice[pick] = best_choice[pick]
            started |= free
            change = float(np.max(np.abs(new_lo - lo)[free], initial=0.0))
            lo[free] = np.maximum(lo, new_lo)[free]
            hi[free] = np.minimum(hi, new_hi)[free]
            gap = float(np.max((hi - lo)[free], initial=0.0))
            if gap <= tolerance:
                converged = True
                break
            if change <= tolerance / 4 and it - last_try >= wait:
                last_try = it
                guess = self._verify(plans, free, lo, hi, tolerance)
                if guess is not None:
                    hi[free], verified = guess[free], True
                    if not c_max:  # the policy greedy for U (F(U) <= U): its value is <= U
                        greedy = self._step(plans, lo, hi)[2]
                        sel = free & (greedy >= 0)
                        choice[sel] = greedy[sel]
                    gap = float(np.max((hi - lo)[free], initial=0.0))
                    converged = gap <= tolerance
                else:  # a failed phase costs VERIFY_STEPS steps: back off (doubling)
                    wait *= 2
        return it, gap, converged, verified

    def _verify(self, plans: dict, free: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                tolerance: float) -> np.ndarray | None:
        """Optimistic verification phase: from the guess ``G = min(hi, lo + tol/2)`` apply the
        upper Bellman step up to ``VERIFY_STEPS`` times (never above the known upper bound) and
        return the first iterate ``U`` with ``F(U) <= U`` on every free state, or None.

        Only that test makes ``U`` an upper bound (a pre-fixed point is above the least fixed
        point); how ``U`` was reached does not matter."""
        u = np.where(free, np.minimum(hi, lo + tolerance / 2), hi)
        for _ in range(VERIFY_STEPS):
            _, f_hi, _ = self._step(plans, lo, u)
            if np.all(f_hi[free] <= u[free]):
                return u
            u = np.where(free, np.minimum(f_hi, hi), u)
        return None

    def _step(self, plans: dict, lo: np.ndarray, hi: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One Bellman step of both sequences of the reach game; the policy follows the lower
        sequence of a maximizing controller and the upper one of a minimizing controller (the
        side that certifies its value)."""
        c_max, n_min = self._game
        label_worst = "min" if n_min else "max"
        vlo, vhi = self.prod.resolve(lo, label_worst), self.prod.resolve(hi, label_worst)
        new_lo, new_hi = lo.copy(), hi.copy()
        best_choice = np.full((self.Q, self.S), -1, np.int64)
        for q, plan in plans.items():
            if n_min:  # min p.lo and min p.hi = -max p.(-hi)
                a, b = plan.choice_values(vlo[q], -vhi[q])
                c_lo, c_hi = a, -b
            else:  # max p.lo = -min p.(-lo), max p.hi
                a, b = plan.choice_values(-vlo[q], vhi[q])
                c_lo, c_hi = -a, b
            b_lo, first_lo = plan.best(c_lo, c_max)
            b_hi, first_hi = plan.best(c_hi, c_max)
            new_lo[q, plan.states] = np.clip(b_lo, 0.0, 1.0)
            new_hi[q, plan.states] = np.clip(b_hi, 0.0, 1.0)
            best_choice[q, plan.states] = plan.choices[first_lo if c_max else first_hi]
        return new_lo, new_hi, best_choice


def steps_down(horizon: int, progress: bool) -> Iterable[int]:
    """Time indices K-1 .. 0, optionally with a progress bar on stderr."""
    steps = range(horizon - 1, -1, -1)
    if not progress:
        return steps
    from tqdm import tqdm

    return tqdm(steps, total=horizon, desc="value iteration", unit="step", file=sys.stderr)
