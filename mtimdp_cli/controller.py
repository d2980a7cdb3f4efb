"""The refined feedback controller ``u(x, k)``: the iMDP policy turned back into inputs.

The policy says, for cell ``Q_i`` at step ``k``, which target set ``T_r`` to steer to. The paper's
control law (eq. ref-point-star, eq. control-law) makes that an input: ``c*(x, r)`` is the reference
point (centre) of the member cell of ``T_r`` with the LOWEST cell index whose Pre set contains x,
and ``u*(x, r) = B^-1 (c* - q - A x)``, so that the nominal successor ``A x + B u* + q`` is exactly
``c*``. This is the rule the abstraction's sub-regions (and hence its intervals) were computed for.

Tolerance (consistent with :mod:`enabled_actions`): a cell was accepted as covered when the cell
shrunk by ``SHRINK`` (1e-9) of its width on every side is covered. Membership ``x in Pre(c)`` is
tested in the coordinates ``z = G x`` (Pre sets are boxes there) with a numerical slack of
``NUM_TOL`` times the coordinates' scale. A point of the accepted cell that lies in no Pre set of
the members can only be in the documented 1e-9 sliver at the cell's border; it gets the member with
the least violation and its input is clipped into U. A clip larger than the sliver's worst case
would mean the policy uses an action that is not enabled — a bug, and it raises.

The controller file ``controller.json`` holds everything needed to compute ``u(x, k)`` without the
abstraction: grid, dynamics, input box, horizon, policy table, the members of every target set the
policy uses, the certified bounds and the confidence figures.

Lumped systems (``lump`` T > 1, module :mod:`lumping`): the file keeps the per-step A, B, q and U
and T; the rule above is applied to the T-step model (A^T, B_T, q_T, U^T), the step ``k`` counts
lumped steps (time ``k T``), and the input is the stacked ``v = (u_kT, ..., u_kT+T-1)`` of T
per-step inputs (:attr:`ControlResult.inputs`). With B_T square, v is the unique solution of
``B_T v = c* - A^T x - q_T``; with B_T wide, the choice documented at
:meth:`system.LinearSystem.input_to` (least scaled norm, else least scaled max-norm by LP); then
the membership test and its slack live in the Pre coordinates of :mod:`system` instead of U.
Files without ``lump`` (older ones) are T = 1.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field, fields
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from .enabled_actions import NUM_TOL, SHRINK
from .errors import InputError, ModelError
from .horizon import INF, Horizon
from .lumping import MAX_LUMP_PER_AXIS, lumped_system, row_rank
from .partition import Grid
from .spec.model import TYPES as TASKS
from .system import LinearSystem
from .target_sets import TargetSets

FORMAT_VERSION = 1
#: Files of tasks other than finite-horizon reach-avoid (they carry the task and the automaton).
FORMAT_VERSION_TASK = 2
#: Name of the controller file in a run folder.
CONTROLLER_FILE = "controller.json"


class Status(IntEnum):
    """Outcome of a controller query, one per point.

    When several apply, the first in this order wins: OUTSIDE, UNSAFE, GOAL, DONE, NO_ACTION, OK
    (what the state *is* matters more than what time it is).
    """

    OK = 0
    NO_ACTION = 1  # cell has no action at this step (no enabled action, or value 0 everywhere)
    OUTSIDE = 2  # point outside the domain (or not finite)
    GOAL = 3  # point in a goal cell: the task is done, no input needed
    UNSAFE = 4  # point in an unsafe cell: the task has failed
    DONE = 5  # k >= K: the horizon is over


@dataclass(frozen=True, eq=False)
class ControlResult:
    """Inputs for P query points. Check ``status`` before using ``u``.

    Parameters
    ----------
    u : (P, T m) float64
        Input, inside U^T (U when T = 1): the T per-step inputs ``u_kT, ..., u_kT+T-1``
        stacked; NaN where ``status != OK``.
    action : (P,) int64
        Target-set id the policy chose, -1 where there is none.
    cell : (P,) int64
        Cell of the point, ``N`` (the sink) outside the domain.
    reference : (P, n) float64
        The reference point c* steered to; NaN where ``status != OK``.
    target_cell : (P,) int64
        Cell whose centre is c*, -1 where ``status != OK``.
    status : (P,) int8
        :class:`Status` codes.
    """

    u: np.ndarray
    action: np.ndarray
    cell: np.ndarray
    reference: np.ndarray
    target_cell: np.ndarray
    status: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """(P,) bool, points with a valid input."""
        return self.status == Status.OK

    @property
    def statuses(self) -> Status | list[Status]:
        """The statuses as :class:`Status` members (one member for a single-state query)."""
        if np.ndim(self.status) == 0:
            return Status(int(self.status))
        return [Status(int(c)) for c in self.status]

    @property
    def status_names(self) -> str | list[str]:
        """The statuses by name, e.g. ``"OK"``, ``"NO_ACTION"`` (one name for a single state)."""
        st = self.statuses
        return st.name if isinstance(st, Status) else [c.name for c in st]

    def inputs(self, T: int) -> np.ndarray:
        """(P, T, m) the per-step inputs ``u_kT, ..., u_kT+T-1`` of a lump-T controller
        (``u`` split); (T, m) for a single-state result.

        Raises
        ------
        ValueError
            T is not a positive integer dividing the width of ``u``.
        """
        u = np.asarray(self.u)
        width = u.shape[-1] if u.ndim else 0
        if isinstance(T, bool) or not isinstance(T, (int, np.integer)) or T < 1 or \
                u.ndim not in (1, 2) or width % T:
            raise ValueError(f"inputs: T must be a positive integer dividing the {width} "
                             f"columns of u, got {T!r}")
        # as lumping.split_inputs, with m from the width (an empty batch does not carry it)
        return u.reshape(u.shape[:-1] + (int(T), width // int(T)))


@dataclass(frozen=True, eq=False)
class Controller:
    """A time-dependent feedback controller with its certified lower bounds.

    Parameters
    ----------
    name, method, model, backend : str
        Run name, "stp"/"mtp", solved model "imdp"/"rmdp", solver backend.
    horizon : int
        K in steps of the abstraction (lumped steps: ``K * lump`` time steps); the policy has
        rows for steps ``0 .. K-1``.
    domain_lower, domain_upper : (n,) float64
        The grid's box.
    cells : tuple of int
        Cells per axis (C order, as :class:`partition.Grid`).
    A : (n, n), B : (n, m) float64; q : (n,) float64
        Per-step dynamics ``x+ = A x + B u + q + w``; B_T of full row rank.
    u_lower, u_upper : (m,) float64
        Per-step input box U.
    policy : (K, N) int64
        Target-set id per step and cell, -1 = no action.
    target_ids : (T,) int64
        Strictly increasing ids of every target set the policy uses.
    target_members : (T, m) int64
        Their member cells, lowest index first (the c* order), padded with -1.
    lower_bound, upper_bound : (N,) float64
        Certified (pessimistic) and optimistic reach-avoid probability per cell at time 0.
    goal, unsafe : (N,) bool
        Cell labels (disjoint).
    alpha_union, alpha_paper : float
        Confidence figures of the abstraction (union bound over the events used; the paper's
        ``beta N M L_max``): the lower bounds hold with probability at least ``1 - alpha``.
    guarantee : str
        "covered", or why the bounds are not covered by the PAC guarantee.
    lump : int
        T, time steps per step of the abstraction (1: no lumping).
    format_version : int
        1 for finite-horizon reach-avoid; 2 for the other tasks, which add:
    task : str
        "reach_avoid", "reach", "safety" or "temporal".
    stationary : bool
        Infinite horizon: ``policy`` has one row, used at every step (``horizon`` is 0 in
        memory and ``"inf"`` in the file, see :attr:`task_horizon`).
    automaton : dict or None
        Temporal tasks: the DFA (``atoms``, ``states``, ``initial``, ``accepting``, ``delta``
        ``(Q, 2^atoms)``) and the ``regions`` (name -> list of [lower, upper] boxes); the policy
        then has ``Q * N`` columns, automaton state major.
    layer_bound : (Q, N) float64 or None
        Certified value per automaton state (after reading the cell's label) and cell.
    solve_stamp : str or None
        The stamp of the solve that wrote this file (also in its ``solution.json``): a run
        folder's files of one solve carry the same (see :func:`mtimdp_cli.pipeline.solve_run`).
    target_size : (n,) float64 or None
        A one-input system's target boxes (:mod:`target_boxes`): the input puts the nominal
        mean in the box of this size around the target cell's centre, instead of on it.
    """

    name: str
    method: str
    model: str
    backend: str
    horizon: int
    domain_lower: np.ndarray
    domain_upper: np.ndarray
    cells: tuple[int, ...]
    A: np.ndarray
    B: np.ndarray
    q: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray
    policy: np.ndarray
    target_ids: np.ndarray
    target_members: np.ndarray
    lower_bound: np.ndarray
    upper_bound: np.ndarray
    goal: np.ndarray
    unsafe: np.ndarray
    alpha_union: float
    alpha_paper: float
    guarantee: str
    format_version: int = FORMAT_VERSION
    lump: int = 1
    task: str = "reach_avoid"
    stationary: bool = False
    automaton: dict | None = None
    layer_bound: np.ndarray | None = None
    solve_stamp: str | None = None
    target_size: np.ndarray | None = None
    # Derived once (not saved): grid, system, G, tolerances, id -> row map, member tables.
    _grid: Grid = field(init=False, repr=False)
    _system: LinearSystem = field(init=False, repr=False)
    _lumped: LinearSystem = field(init=False, repr=False)
    _G: np.ndarray = field(init=False, repr=False)
    _tol: tuple[float, float] = field(init=False, repr=False)
    _row_of: np.ndarray = field(init=False, repr=False)
    _target_h: np.ndarray = field(init=False, repr=False)  # (K, T, m) h(c) of each member
    _target_c: np.ndarray = field(init=False, repr=False)  # (n, T, m) its centre
    _padded: bool = field(init=False, repr=False)
    _cell_status: np.ndarray = field(init=False, repr=False)  # (N+1,) status by cell alone

    def __post_init__(self) -> None:
        conv = {"domain_lower": np.float64, "domain_upper": np.float64, "A": np.float64,
                "B": np.float64, "q": np.float64, "u_lower": np.float64, "u_upper": np.float64,
                "policy": np.int64, "target_ids": np.int64, "target_members": np.int64,
                "lower_bound": np.float64, "upper_bound": np.float64, "goal": bool,
                "unsafe": bool}
        for name, dtype in conv.items():
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype))
        object.__setattr__(self, "cells", tuple(int(c) for c in self.cells))
        object.__setattr__(self, "horizon", int(self.horizon))
        object.__setattr__(self, "lump", int(self.lump))
        object.__setattr__(self, "alpha_union", float(self.alpha_union))
        object.__setattr__(self, "alpha_paper", float(self.alpha_paper))
        for name in ("layer_bound", "target_size"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name,
                                   np.ascontiguousarray(getattr(self, name), np.float64))
        self._check()
        object.__setattr__(self, "_grid", Grid(self.domain_lower, self.domain_upper, self.cells))
        step = LinearSystem(self.A, self.B, self.q, self.u_lower, self.u_upper)
        system = step if self.lump == 1 else lumped_system(self.A, self.B, self.q, self.u_lower,
                                                           self.u_upper, self.lump)
        object.__setattr__(self, "_system", step)
        object.__setattr__(self, "_lumped", system)
        boxes = self.target_size is not None  # no Pre coordinates: B has one column
        object.__setattr__(self, "_G", np.zeros((0, len(self.A))) if boxes else system.G)
        object.__setattr__(self, "_tol", self.box_tolerance() if boxes else self.tolerances())
        ids = self.target_ids
        row_of = np.full(int(ids.max(initial=-1)) + 1, -1, np.int64)
        row_of[ids] = np.arange(len(ids))
        object.__setattr__(self, "_row_of", row_of)
        mem = self.target_members
        c = self._grid.centres(np.where(mem >= 0, mem, 0).ravel())
        h = np.full((len(c), 0), np.nan) if boxes else system.h(c)
        for name, v in (("_target_c", c), ("_target_h", h)):
            v = np.where((mem >= 0)[..., None], v.reshape(mem.shape + (v.shape[-1],)), np.nan)
            object.__setattr__(self, name, np.ascontiguousarray(np.moveaxis(v, -1, 0)))
        object.__setattr__(self, "_padded", bool(np.any(mem < 0)))
        cs = np.full(self.n_cells + 1, Status.OK, np.int8)
        cs[:-1][self.goal] = Status.GOAL
        cs[:-1][self.unsafe] = Status.UNSAFE
        cs[-1] = Status.OUTSIDE
        object.__setattr__(self, "_cell_status", cs)

    # -- derived ------------------------------------------------------------------------------
    @property
    def grid(self) -> Grid:
        return self._grid

    @property
    def system(self) -> LinearSystem:
        """The per-step system (the true dynamics a simulation runs)."""
        return self._system

    @property
    def lumped_system(self) -> LinearSystem:
        """The T-step model the abstraction and the c* rule use (:attr:`system` when T = 1)."""
        return self._lumped

    @property
    def horizon_steps(self) -> int:
        """The horizon in time steps, ``horizon * lump`` (0 for a stationary policy)."""
        return self.horizon * self.lump

    @property
    def task_horizon(self) -> Horizon:
        """The horizon as every file writes it (infinite for a stationary policy)."""
        return Horizon(None if self.stationary else self.horizon, self.lump)

    @property
    def ndim(self) -> int:
        return self._grid.ndim

    @property
    def n_cells(self) -> int:
        return self._grid.n_cells

    @property
    def n_layers(self) -> int:
        """Automaton states (1 without an automaton)."""
        return 1 if self.automaton is None else len(self.automaton["accepting"])

    def enabled_cells(self, k: int = 0, q: int | None = None) -> np.ndarray:
        """(E,) cells with a policy action at step ``k`` (automaton state ``q``, default the
        state after reading the cell's own label from the initial one), increasing (none when
        ``k >= K``).

        These are the cells whose centre gets that action from :meth:`input` with the same
        ``k`` and ``q``, unless the cell (goal, unsafe) or ``q`` (accepting) is terminal.

        Raises
        ------
        ValueError
            ``k`` not an integer >= 0, or ``q`` not an automaton state (see :meth:`input`).
        """
        k_arr = np.asarray(k)
        if k_arr.ndim or not np.issubdtype(k_arr.dtype, np.integer):
            raise ValueError(f"k must be an integer, got {_short_repr(k)}")
        if k_arr < 0:
            raise ValueError("k must be >= 0")
        qv = None if q is None else self._states(q, ())
        if not self.stationary and int(k_arr) >= self.horizon:
            return np.zeros(0, np.int64)
        row = self.policy[0 if self.stationary else int(k_arr)]
        if self.automaton is None:
            return np.flatnonzero(row >= 0).astype(np.int64)
        N = self.n_cells
        cells = np.arange(N)
        if qv is None:
            qs = self.advance(np.full(N, self.automaton["initial"]), self.grid.centres(cells))
        else:
            qs = np.full(N, qv)
        return cells[row[qs * N + cells] >= 0]

    # -- the automaton ------------------------------------------------------------------------
    def _points(self, x: np.ndarray) -> np.ndarray:
        """``x`` as float64 of shape (P, n) or (n,); ValueError otherwise."""
        x = np.asarray(x, np.float64)
        n = self.ndim
        if x.ndim not in (1, 2) or x.shape[-1] != n:
            raise ValueError(f"x must have shape (P, {n}) or ({n},), got {x.shape}")
        return x

    def _states(self, q: Any, shape: tuple[int, ...]) -> np.ndarray:
        """Automaton states ``q`` (an integer, or integers of ``shape``) broadcast to ``shape``,
        int64; ValueError unless each is in ``0 .. n_layers - 1`` (only 0 without an
        automaton)."""
        qa = np.asarray(q)
        if not np.issubdtype(qa.dtype, np.integer) or qa.shape not in ((), shape):
            what = "an integer" if shape == () else f"an integer or {shape} integers"
            raise ValueError(f"q must be {what}, got {_short_repr(q)}")
        Q = self.n_layers
        if qa.size and (int(qa.min()) < 0 or int(qa.max()) >= Q):
            raise ValueError(f"q must be an automaton state 0..{Q - 1}, got "
                             f"{int(qa.min()) if int(qa.min()) < 0 else int(qa.max())}")
        return np.broadcast_to(qa.astype(np.int64, copy=False), shape)

    def advance(self, q: np.ndarray | int, x: np.ndarray) -> np.ndarray:
        """Automaton states after reading the labels of the points ``x`` (P, n) from ``q`` (P,)
        or one ``q`` for every point; for one state ``x`` (n,) and an integer ``q`` one state
        (an int64 scalar).

        A point's label is exact (which region boxes contain it); without an automaton the state
        stays 0.

        Raises
        ------
        ValueError
            ``x`` of the wrong shape, ``q`` of the wrong shape or not an automaton state.
        """
        x = self._points(x)
        shape = x.shape[:-1]
        qv = self._states(q, shape)
        if self.automaton is None:
            out = np.zeros(shape, np.int64)
        else:
            pts = x.reshape(-1, self.ndim)
            letter = np.zeros(len(pts), np.int64)
            for i, name in enumerate(self.automaton["atoms"]):
                inside = np.zeros(len(pts), bool)
                for lo, hi in self.automaton["regions"][name]:
                    inside |= np.all((pts >= np.asarray(lo)) & (pts <= np.asarray(hi)), axis=1)
                letter |= np.where(inside, 1 << i, 0)
            delta = np.asarray(self.automaton["delta"], np.int64)
            out = delta[qv.reshape(-1), letter].reshape(shape)
        return out[()] if out.ndim == 0 else out

    def initial_state(self, x: np.ndarray) -> np.ndarray:
        """(P,) automaton state after reading the start points' labels (P, n); one state (an
        int64 scalar) for one point (n,)."""
        q0 = 0 if self.automaton is None else int(self.automaton["initial"])
        return self.advance(q0, x)

    def tolerances(self) -> tuple[float, float]:
        """``(member_slack, clip_tol)`` in input units (see the module docstring).

        ``member_slack`` is the numerical zero of the Pre-membership test, ``NUM_TOL`` times a
        bound on ``|G x|`` over the domain (never smaller than the scale enabled_actions used).
        ``clip_tol`` is the largest clip accepted: the sliver's worst case ``|G| SHRINK width``
        (the gap left by the shrunk-cell cover) plus the slack, doubled for rounding.
        """
        G = self._lumped.G
        centre = (self.domain_lower + self.domain_upper) / 2
        half = (self.domain_upper - self.domain_lower) / 2
        width = self.grid.width
        scale = 1.0 + float(np.max(np.abs(G @ centre) + np.abs(G) @ half)) + \
            float(np.max(np.abs(G) @ width))
        slack = NUM_TOL * scale
        sliver = float(np.max(np.abs(G) @ (SHRINK * width)))
        return slack, 2.0 * (sliver + slack)

    def box_tolerance(self) -> tuple[float, float]:
        """``(0, clip_tol)`` of target boxes: the input interval may miss by float error only
        (the build enabled each action with the box shrunk by ``target_boxes.SHRINK``)."""
        u_span = float(np.max(self.u_upper - self.u_lower))
        return 0.0, NUM_TOL * (1.0 + u_span + float(np.max(np.abs(self.domain_upper))
                                                    + np.max(np.abs(self.domain_lower))))

    # -- the control law ----------------------------------------------------------------------
    def input(self, x: np.ndarray, k: int | np.ndarray,
              q: np.ndarray | int | None = None, cell: np.ndarray | None = None
              ) -> ControlResult:
        """The input ``u*(x, pi(cell(x), k))`` of the paper's control law, vectorized.

        Parameters
        ----------
        x : (P, n) or (n,) float
            States; a single state of shape (n,) gives a result for that state alone, equal to
            the corresponding row of a batch query (``u`` of shape (T m,), ``reference`` (n,),
            the other fields scalars, ``statuses`` one :class:`Status`).
        k : int or (P,) int
            Steps of the abstraction, ``k >= 0`` (lumped steps: time ``k * lump``);
            ``k >= K`` gives status DONE (never for a stationary policy). An int for a single
            state.
        q : int or (P,) int, optional
            Automaton state after reading the label of ``x`` (see :meth:`advance`), in
            ``0 .. n_layers - 1`` (only 0 without an automaton, where it changes nothing);
            default: :meth:`initial_state` of ``x``. An accepting state gives status GOAL.
            An int for a single state.
        cell : (P,) int, optional
            ``grid.locate(x)`` when the caller already has it (saves the lookup); an int for a
            single state. Not checked against ``x``.

        Returns
        -------
        ControlResult
            ``u`` (P, T m) in U^T where ``status == OK`` (the T per-step inputs stacked; (P, m)
            in U when T = 1), NaN elsewhere.

        Raises
        ------
        ValueError
            Wrong shapes or types, a negative step, a ``q`` that is no automaton state or a
            ``cell`` outside ``0 .. N`` (N: the sink).
        AssertionError
            A required clip exceeds the documented tolerance (the policy would use an action that
            is not enabled in the cell: a bug, never a user error).
        """
        n, K = self.ndim, self.horizon
        x = np.asarray(x, np.float64)
        if x.shape == (n,):
            # q and cell by keyword, as (1,) arrays (q is the third positional parameter)
            one: dict[str, np.ndarray] = {}
            for name, v in (("k", k), ("q", q), ("cell", cell)):
                if v is None:
                    continue
                va = np.asarray(v)
                if va.ndim > (0 if name == "k" else 1) or va.size != 1 or \
                        not np.issubdtype(va.dtype, np.integer):
                    raise ValueError(f"{name} must be an integer for a single state, got "
                                     f"{_short_repr(v)}")
                if name != "k":
                    one[name] = va.reshape(1)
            r = self.input(x[None], k, **one)
            return ControlResult(u=r.u[0], action=r.action[0], cell=r.cell[0],
                                 reference=r.reference[0], target_cell=r.target_cell[0],
                                 status=r.status[0])
        if x.ndim != 2 or x.shape[1] != n:
            raise ValueError(f"x must have shape (P, {n}) or ({n},), got {x.shape}")
        P = len(x)
        k_arr = np.asarray(k)
        if not np.issubdtype(k_arr.dtype, np.integer) or k_arr.ndim > 1 or \
                (k_arr.ndim == 1 and len(k_arr) != P):
            raise ValueError(f"k must be an integer or ({P},) integers, got {_short_repr(k)}")
        if np.any(k_arr < 0):
            raise ValueError("k must be >= 0")
        qv = None if q is None else self._states(q, (P,))
        if cell is None:
            cell = self.grid.locate(x)
        else:
            cell = np.asarray(cell)
            if not np.issubdtype(cell.dtype, np.integer) or cell.shape != (P,):
                raise ValueError(f"cell must be ({P},) integers, got {_short_repr(cell)}")
            if P and (cell.min() < 0 or cell.max() > self.n_cells):
                raise ValueError(f"cell must be a cell 0..{self.n_cells - 1} or the sink "
                                 f"{self.n_cells}")
            cell = cell.astype(np.int64, copy=False)
        status = self._cell_status[cell]  # OUTSIDE / UNSAFE / GOAL / OK by the cell alone
        live = status == Status.OK
        action = np.full(P, -1, np.int64)
        if self.format_version >= FORMAT_VERSION_TASK:
            col = cell
            if self.automaton is not None:
                if qv is None:
                    qv = self.initial_state(x)
                acc = np.asarray(self.automaton["accepting"], bool)[qv]
                status[live & acc] = Status.GOAL
                live &= ~acc
                col = qv * self.n_cells + np.minimum(cell, self.n_cells - 1)
            if self.stationary:
                action[live] = self.policy[0][col[live]]
            elif k_arr.ndim == 0 and int(k_arr) >= K:
                status[live] = Status.DONE
                live[:] = False
            else:
                kk = np.broadcast_to(k_arr, (P,))
                done = live & (kk >= K)
                status[done] = Status.DONE
                live &= ~done
                action[live] = self.policy[kk[live], col[live]]
        elif k_arr.ndim == 0:
            if int(k_arr) >= K:
                status[live] = Status.DONE
                live[:] = False
            else:
                action[live] = self.policy[int(k_arr)][cell[live]]
        else:
            done = live & (k_arr >= K)
            status[done] = Status.DONE
            live &= ~done
            action[live] = self.policy[k_arr[live], cell[live]]
        status[live & (action < 0)] = Status.NO_ACTION

        ok = status == Status.OK
        if ok.all():  # the common case in closed loop: no gather/scatter copies
            target, ref, u = self._steer(x, action)
        else:
            u = np.full((P, len(self._lumped.u_lower)), np.nan)
            ref = np.full((P, n), np.nan)
            target = np.full(P, -1, np.int64)
            if ok.any():
                target[ok], ref[ok], u[ok] = self._steer(x[ok], action[ok])
        return ControlResult(u=u, action=action, cell=cell, reference=ref, target_cell=target,
                             status=status)

    def _steer(self, x: np.ndarray, action: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """c* rule and input for (P, n) points with valid actions (P,).

        In ``z = G x`` coordinates (:mod:`system`) ``x in Pre(c)`` iff ``h(c) - z`` lies in the
        z-box of the inputs; for a square B (B_T) ``h(c) - z = B^-1 (c - q - A x)`` is the
        input itself, so one subtraction per member gives both the membership violation and
        the input. A wide B_T gets its input from :meth:`system.LinearSystem.input_to`.

        Returns
        -------
        target_cell (P,), reference (P, n), u (P, p).
        """
        P, n = x.shape
        sys = self._lumped
        row = self._row_of[action]
        if self.target_size is not None:
            return self._steer_box(x, row)
        m = self.target_members.shape[1]
        # z = G x (K, P), one row of x at a time: a matrix product's rounding depends on the
        # batch (BLAS kernels), so a point's input would depend on the other points queried.
        xt = np.ascontiguousarray(x.T)
        K = len(self._G)
        z = np.empty((K, P))
        for a in range(K):
            np.multiply(self._G[a, 0], xt[0], out=z[a])
            for j in range(1, n):
                z[a] += self._G[a, j] * xt[j]
        zlo, zhi = sys.z_box
        slack, clip_tol = self._tol
        viol = np.zeros((P, m))
        cand = np.empty((K, P, m))  # h(c) - z per member: the input when B is square
        # Loops over the few members and axes; reductions over a short last axis are slow.
        for a in range(K):
            np.subtract(self._target_h[a][row], z[a][:, None], out=cand[a])
            np.maximum(viol, zlo[a] - cand[a], out=viol)
            np.maximum(viol, cand[a] - zhi[a], out=viol)
        if self._padded:
            viol[self.target_members[row] < 0] = np.inf
        inpre = viol <= slack
        # argmax of a bool row = first True = lowest-index member whose Pre contains x.
        first = inpre.argmax(axis=1)
        none = ~inpre.any(axis=1)
        if np.any(none):  # the documented sliver: take the least violation, clip below
            first[none] = viol[none].argmin(axis=1)
        flat = row * m + first
        t_cell = self.target_members.ravel()[flat]
        ref = np.empty((P, n))
        for a in range(n):
            ref[:, a] = self._target_c[a].ravel()[flat]
        if sys.square:
            u = np.empty((P, K))
            for a in range(K):
                u[:, a] = cand[a].ravel()[np.arange(P) * m + first]
        else:  # the membership violation (z units) is what the tolerance bounds
            u = sys.input_to(x, ref)
        clipped = np.minimum(np.maximum(u, sys.u_lower), sys.u_upper)
        excess = np.max(np.abs(u - clipped), axis=1, initial=0.0) if sys.square else \
            viol[np.arange(P), first]
        if np.any(excess > clip_tol):
            p = int(np.argmax(excess))
            raise AssertionError(
                f"controller: x = {x[p].tolist()} (action {int(action[p])}) lies in no Pre set of "
                f"its target set: clip {excess[p]:.3g} > tolerance {clip_tol:.3g}; the policy "
                "uses an action that is not enabled in this cell")
        return t_cell, ref, clipped

    def _steer_box(self, x: np.ndarray, row: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Target boxes: the target cell, its centre and the input of :func:`box_input`."""
        from .target_boxes import box_input  # noqa: PLC0415 - only target-box controllers

        t_cell = self.target_members[row, 0]
        ref = self._target_c[:, row, 0].T
        u, gap = box_input(self._system, x, ref, self.target_size / 2)
        if np.any(gap > self._tol[1]):
            p = int(np.argmax(gap))
            raise AssertionError(
                f"controller: x = {x[p].tolist()} cannot reach the target box of cell "
                f"{int(t_cell[p])} (gap {gap[p]:.3g} > tolerance {self._tol[1]:.3g}); the policy "
                "uses an action that is not enabled in this cell")
        return t_cell, ref, u

    # -- persistence --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-able contents, in the file's key order (small fields first, tables last)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name.startswith("_") or (self.format_version < FORMAT_VERSION_TASK
                                          and f.name in _TASK_FIELDS) or \
                    (f.name in ("solve_stamp", "target_size") and getattr(self, f.name) is None):
                continue
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else \
                list(v) if isinstance(v, tuple) else v
        out["horizon"] = self.task_horizon.json()  # "inf" for a stationary policy
        order = ["format_version"] + [k for k in out if k != "format_version"]
        return {k: out[k] for k in order}

    def save(self, path: str | Path) -> Path:
        """Write ``controller.json`` atomically; equal controllers give equal bytes.

        One top-level key per line, values compact; floats are written by ``repr`` (shortest
        round-tripping form), so :meth:`load` gives back exactly the same arrays.
        """
        path = Path(path)
        lines = [f"  {json.dumps(k)}: {json.dumps(v, separators=(',', ':'), allow_nan=False)}"
                 for k, v in self.to_dict().items()]
        text = "{\n" + ",\n".join(lines) + "\n}\n"
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> Controller:
        """Read a controller file written by :meth:`save`.

        Raises
        ------
        InputError
            Missing/unreadable file, invalid JSON, wrong ``format_version``, a missing field or a
            field of the wrong type, shape or range; the message names the file and the field.
        """
        path = Path(path)
        if not path.is_file():
            raise InputError(path, "controller file not found (run `mtimdp solve DIR` first)")
        try:
            raw = json.loads(path.read_text())
        except OSError as exc:
            raise InputError(path, f"cannot read controller file: {exc.strerror}") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            line = getattr(exc, "lineno", None)
            raise InputError(path, f"not valid JSON ({getattr(exc, 'msg', exc)})",
                             line=line) from None
        except RecursionError:
            raise InputError(path, "not valid JSON for mtimdp (nested deeper than the parser "
                             "can follow)") from None
        if not isinstance(raw, dict):
            raise InputError(path, f"expected a JSON object, got {type(raw).__name__}")
        if "format_version" not in raw:
            raise InputError(path, "missing field 'format_version' (not a controller file?)")
        version = raw["format_version"]
        if version not in (FORMAT_VERSION, FORMAT_VERSION_TASK) or isinstance(version, bool):
            raise InputError(path, f"controller format_version {version!r}, this mtimdp reads "
                             f"versions {FORMAT_VERSION} and {FORMAT_VERSION_TASK}")
        kwargs: dict[str, Any] = {"format_version": version}
        for name, kind in _OPTIONAL_KINDS.items():
            if name in raw:
                try:
                    kwargs[name] = _convert(raw[name], kind)
                except ValueError as exc:
                    raise InputError(path, f"field '{name}': {exc}") from None
        kinds = dict(_FIELD_KINDS, **(_TASK_FIELDS if version == FORMAT_VERSION_TASK else {}))
        unknown = sorted(set(raw) - set(kinds) - set(_OPTIONAL_KINDS) - {"format_version"})
        if unknown:  # e.g. a task in a file of version 1, which would be read as reach-avoid
            raise InputError(path, f"unknown field {unknown[0]!r} for controller format_version "
                             f"{version}" + (" (a task other than reach-avoid needs version "
                                             f"{FORMAT_VERSION_TASK})" if unknown[0] in
                                             _TASK_FIELDS else ""))
        if raw.get("horizon") == INF:  # a stationary policy (older files: 0 and stationary)
            if version != FORMAT_VERSION_TASK or raw.get("stationary") is not True:
                raise InputError(path, "field 'horizon': \"inf\" needs format_version 2 and "
                                 "stationary true")
            raw = {**raw, "horizon": 0}
        for name, kind in kinds.items():
            if name not in raw:
                raise InputError(path, f"missing field '{name}'")
            try:
                kwargs[name] = _convert(raw[name], kind)
            except ValueError as exc:
                raise InputError(path, f"field '{name}': {exc}") from None
        if kwargs["policy"].size == 0:  # K = 0: JSON's [] does not carry the column count
            kwargs["policy"] = kwargs["policy"].reshape(0, int(np.prod(kwargs["cells"])))
        if version == FORMAT_VERSION_TASK and kwargs["automaton"] is not None and \
                not isinstance(kwargs["automaton"], dict):
            raise InputError(path, "field 'automaton': expected an object or null")
        try:
            return cls(**kwargs)
        except ValueError as exc:
            raise InputError(path, str(exc)) from None

    # -- invariants ---------------------------------------------------------------------------
    def _check(self) -> None:
        """Raise ValueError (naming the field) unless every array fits the others."""
        n = len(self.domain_lower)
        if n < 1:
            raise ValueError("field 'domain_lower': expected at least one axis")
        N, K = int(np.prod(self.cells)), self.horizon
        Q = 1 if self.automaton is None else len(self.automaton.get("accepting", []))
        rows = 1 if self.stationary else K
        if self.target_members.ndim != 2:
            raise ValueError("field 'target_members': expected a list of rows")
        T, m = self.target_members.shape
        if np.ndim(self.B) != 2 or len(self.B) != n:
            raise ValueError(f"field 'B': expected {n} rows, got shape {list(np.shape(self.B))}")
        p = self.B.shape[1]
        shapes = {"domain_upper": (n,), "cells": (n,), "A": (n, n), "B": (n, p), "q": (n,),
                  "u_lower": (p,), "u_upper": (p,), "policy": (rows, Q * N),
                  "target_ids": (len(self.target_ids),), "target_members": (T, m),
                  "lower_bound": (N,), "upper_bound": (N,), "goal": (N,), "unsafe": (N,)}
        for name, shape in shapes.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ValueError(f"field '{name}': expected shape {list(shape)}, got {list(got)}")
        if len(self.target_ids) != T:
            raise ValueError(f"field 'target_members': expected {len(self.target_ids)} rows (one "
                             f"per target id), got {T}")
        for name in ("domain_lower", "domain_upper", "A", "B", "q", "u_lower", "u_upper",
                     "lower_bound", "upper_bound"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"field '{name}': expected finite numbers")
        if K < 0:
            raise ValueError(f"field 'horizon': expected >= 0, got {K}")
        if min(self.cells) < 1:
            raise ValueError(f"field 'cells': expected positive counts, got {list(self.cells)}")
        if np.any(self.domain_upper <= self.domain_lower):
            raise ValueError("field 'domain_upper': expected upper > lower on every axis")
        if np.any(self.u_upper < self.u_lower):
            raise ValueError("field 'u_upper': expected u_upper >= u_lower on every axis")
        if not 1 <= self.lump <= MAX_LUMP_PER_AXIS * n:  # before B_T is formed
            raise ValueError(f"field 'lump': expected an integer >= 1, <= {MAX_LUMP_PER_AXIS} n "
                             f"= {MAX_LUMP_PER_AXIS * n}, got {self.lump}")
        if self.task not in TASKS:
            raise ValueError(f"field 'task': expected one of {', '.join(TASKS)}, got "
                             f"{_short(self.task)}")
        if (self.task == "temporal") != (self.automaton is not None):
            raise ValueError("field 'automaton': expected an automaton for task temporal, and "
                             f"only then (task {self.task})")
        if self.format_version == FORMAT_VERSION and (self.task != "reach_avoid"
                                                      or self.stationary):
            raise ValueError(f"field 'format_version': expected {FORMAT_VERSION_TASK} for a "
                             "task other than finite-horizon reach-avoid")
        if self.target_size is not None:
            ts = self.target_size
            if ts.shape != (n,) or not np.all(np.isfinite(ts)) or np.any(ts <= 0):
                raise ValueError(f"field 'target_size': expected {n} positive numbers")
            if p != 1 or self.lump != 1:
                raise ValueError("field 'target_size': expected a one-input system (B with one "
                                 "column) and lump 1")
        elif row_rank(np.hstack([np.linalg.matrix_power(self.A, self.lump - 1 - i) @ self.B
                                 for i in range(self.lump)])) < n:
            raise ValueError("field 'B': expected B_T = [A^(T-1) B, ..., B] of full row rank "
                             "(T = lump)")
        for name in ("lower_bound", "upper_bound"):
            v = getattr(self, name)
            if np.any((v < 0) | (v > 1)):
                raise ValueError(f"field '{name}': expected probabilities in [0, 1]")
        if T and np.any(np.diff(self.target_ids) <= 0):
            raise ValueError("field 'target_ids': expected strictly increasing ids")
        mem = self.target_members
        if T and (mem[:, 0].min() < 0 or mem.max() >= N or mem.min() < -1):
            raise ValueError(f"field 'target_members': expected cells 0..{N - 1} (-1 = padding) "
                             "and at least one member per target set")
        if T and m > 1:
            # Members increase (the c* order) and padding comes last: -1 never precedes a cell.
            a, b = mem[:, :-1], mem[:, 1:]
            if np.any((b >= 0) & ((a < 0) | (b <= a))):
                raise ValueError("field 'target_members': expected increasing cells per row, "
                                 "padding last")
        used = self.policy[self.policy >= 0]
        if np.any(self.policy < -1) or not np.all(np.isin(used, self.target_ids)):
            raise ValueError("field 'policy': expected -1 or an id listed in target_ids")
        if np.any(self.goal & self.unsafe):
            raise ValueError("fields 'goal'/'unsafe': a cell cannot be both")
        if self.layer_bound is not None and self.layer_bound.shape != (Q, N):
            raise ValueError(f"field 'layer_bound': expected shape {[Q, N]}")
        if self.layer_bound is not None and not np.all((self.layer_bound >= 0)
                                                       & (self.layer_bound <= 1)):
            raise ValueError("field 'layer_bound': expected probabilities in [0, 1]")
        if self.automaton is not None:
            d = self.automaton
            try:
                delta = np.asarray(d["delta"], np.int64)
                ok = delta.shape == (Q, 1 << len(d["atoms"])) and delta.min() >= 0 and \
                    delta.max() < Q and 0 <= int(d["initial"]) < Q and \
                    set(d["regions"]) >= set(d["atoms"])
            except (KeyError, TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError("field 'automaton': expected atoms, states, initial, accepting, "
                                 "a complete delta table and the regions of every atom")


#: How each file field is read: scalar kinds, or (dtype, ndim) for arrays.
_FIELD_KINDS: dict[str, Any] = {
    "name": "str", "method": "str", "model": "str", "backend": "str", "horizon": "int",
    "domain_lower": ("float", 1), "domain_upper": ("float", 1), "cells": ("int", 1),
    "A": ("float", 2), "B": ("float", 2), "q": ("float", 1), "u_lower": ("float", 1),
    "u_upper": ("float", 1), "policy": ("int", 2), "target_ids": ("int", 1),
    "target_members": ("int", 2), "lower_bound": ("float", 1), "upper_bound": ("float", 1),
    "goal": ("bool", 1), "unsafe": ("bool", 1), "alpha_union": "float",
    "alpha_paper": "float", "guarantee": "str",
}
#: Fields older files may lack (their default is the old behaviour).
_OPTIONAL_KINDS: dict[str, Any] = {"lump": "int", "solve_stamp": "str",
                                   "target_size": ("float", 1)}


#: Fields of format version 2 (tasks other than finite-horizon reach-avoid).
_TASK_FIELDS: dict[str, Any] = {"task": "str", "stationary": "bool", "automaton": "any",
                                "layer_bound": ("float", 2)}


def _convert(value: Any, kind: Any) -> Any:
    """One JSON value -> the field's Python/numpy value; ValueError says what was expected."""
    if kind == "any":
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"expected true or false, got {_short(value)}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ValueError(f"expected a string, got {_short(value)}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"expected an integer, got {_short(value)}")
        return value
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not math.isfinite(value):
            raise ValueError(f"expected a finite number, got {_short(value)}")
        return float(value)
    dtype, ndim = kind
    what = {1: "a list", 2: "a list of rows"}[ndim] + f" of {dtype} values"
    if not isinstance(value, list):
        raise ValueError(f"expected {what}, got {_short(value)}")
    try:
        arr = np.array(value)
    except (ValueError, OverflowError):  # ragged nesting
        raise ValueError(f"expected {what} (rows of equal length)") from None
    if arr.size == 0:
        return np.zeros((0,) * ndim, {"float": np.float64, "int": np.int64, "bool": bool}[dtype])
    if arr.ndim != ndim:
        raise ValueError(f"expected {what}, got nesting depth {arr.ndim}")
    # numpy's inferred kind says what the JSON held: b bools, i ints, f floats, else mixed/other.
    allowed = {"float": "if", "int": "i", "bool": "b"}[dtype]
    if arr.dtype.kind not in allowed:
        hint = {"int": " (whole numbers)", "bool": " (true/false)"}.get(dtype, "")
        raise ValueError(f"expected {what}{hint}")
    return arr.astype({"float": np.float64, "int": np.int64, "bool": bool}[dtype])


def _short_repr(value: Any, limit: int = 40) -> str:
    """``repr`` of a query argument, shortened."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _short(value: Any, limit: int = 40) -> str:
    text = json.dumps(value) if not isinstance(value, float) else repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def policy_targets(run: Any, grid: Any, policy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The target sets a policy table uses: their ids (sorted) and member cells ``(R, L)``,
    numbered as the build numbered them (shapes and lattice from build.json, checked against
    its count of target sets)."""
    build = run.build
    lattice = build.get("target_lattice")
    targets = TargetSets(grid=grid, shapes=tuple(tuple(s) for s in build["target_shapes"]),
                         lattice=tuple(lattice) if lattice and max(lattice) > 1 else None)
    if targets.count != build.get("target_sets"):
        raise ModelError(f"{run.folder}: build.json lists {build.get('target_sets')} target sets, "
                         f"its shapes give {targets.count}")
    ids = np.unique(policy[policy >= 0])
    members = targets.members(ids) if len(ids) else np.zeros((0, 0), np.int64)
    return ids, members
