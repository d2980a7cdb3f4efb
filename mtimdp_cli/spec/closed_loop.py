"""Closed-loop trajectories of a task controller (format version 2), automaton tracked on the
true system: the label of every visited point is read exactly (which region boxes contain it).

A trajectory SUCCEEDS when its task is satisfied: reach-type tasks when it is in a goal cell
(reach-avoid, reach) or the automaton accepts (temporal) before it enters an unsafe cell, leaves
the domain or meets a cell without an action; safety when none of those happens in the
trajectory's steps. Finite horizon: K steps. Infinite horizon: ``steps`` steps (default 200):
for safety the T-step rate is at least the infinite-horizon probability, so a violation is real;
for reach-type tasks a trajectory still running at T counts as a failure, which can only make the
check stricter (choose T large enough for the task).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..controller import Controller, Status
from ..simulation import GOAL, NO_ACTION, OUTSIDE, TIMEOUT, UNSAFE, NoiseDraw, steps_of


def task_rollout(steps: int | None) -> Callable:
    """A ``rollout``-compatible function (see :func:`simulation.rollout`) for the task."""

    def roll(controller: Controller, noise_draw: NoiseDraw, x0: np.ndarray,
             rng: np.random.Generator, record: bool = False
             ) -> tuple[np.ndarray, np.ndarray | None]:
        return rollout_task(controller, noise_draw, x0, rng, steps_of(controller, steps), record)

    return roll


def rollout_task(controller: Controller, noise_draw: NoiseDraw, x0: np.ndarray,
                 rng: np.random.Generator, steps: int, record: bool = False
                 ) -> tuple[np.ndarray, np.ndarray | None]:
    """R trajectories of ``steps`` steps (vectorized over trajectories).

    Returns
    -------
    outcome : (R,) int8 codes of :data:`simulation.OUTCOMES` (``goal`` = task satisfied).
    path : (R, steps+1, n) or None.
    """
    R = len(x0)
    grid, N = controller.grid, controller.n_cells
    safety = controller.task == "safety"
    x = np.array(x0, np.float64)
    outcome = np.full(R, GOAL if safety else TIMEOUT, np.int8)
    path = np.full((R, steps + 1, x.shape[1]), np.nan) if record else None
    alive = np.arange(R)
    q = controller.initial_state(x)
    accepting = None if controller.automaton is None else \
        np.asarray(controller.automaton["accepting"], bool)

    def settle(ids, states, q):
        cell = grid.locate(states)
        out = cell >= N
        safe = np.where(out, 0, cell)
        unsafe = ~out & controller.unsafe[safe]
        done = np.zeros(len(ids), bool)
        if not safety:
            done = ~out & ~unsafe & (controller.goal[safe] if accepting is None else accepting[q])
        outcome[ids[out]] = OUTSIDE
        outcome[ids[unsafe]] = UNSAFE
        outcome[ids[done]] = GOAL
        return ~(out | unsafe | done), cell

    if record:
        path[:, 0] = x
    keep, cell = settle(alive, x, q)
    alive, x, cell, q = alive[keep], x[keep], cell[keep], q[keep]
    for k in range(steps):
        if not len(alive):
            break
        res = controller.input(x, k, q=q, cell=cell)
        stuck = res.status != Status.OK
        outcome[alive[stuck]] = NO_ACTION
        go = ~stuck
        alive, x, u, q = alive[go], x[go], res.u[go], q[go]
        if not len(alive):
            break
        x = controller.system.step(x, u, noise_draw(rng, len(alive)))
        q = controller.advance(q, x)
        if record:
            path[alive, k + 1] = x
        keep, cell = settle(alive, x, q)
        alive, x, cell, q = alive[keep], x[keep], cell[keep], q[keep]
    if safety:
        outcome[alive] = GOAL  # survived every step
    return outcome, path
