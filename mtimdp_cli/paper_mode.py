"""The paper's reading of its MTP column (Table I), as an explicit and flagged mode.

The paper's Table I cannot be reproduced with the construction its text describes (the c* rule
and the interval hull, which is what this tool computes by default). It comes out exactly when
four departures are made, each switched on by a key of the config's ``paper:`` section:

``mtp_rows: both``
    every multiple-cell target set uses *all* its cells as sub-regions (L = 2 for a pair), as if
    each of them were a possible c*, not only the sub-regions the c* rule produces. Alone this
    is sound (a wider hull), only conservative.
``lower_floor: 1e-4``
    every listed successor of a sub-region row gets lower bound ``max(floor, lo)``, and the
    hull's lower bound of a successor is the least of the rows *that list it* instead of 0 for
    a successor that some sub-region does not list. DynAbs (``core/compute_probabilities.py``,
    ``Pmin = 1e-4``), which the paper's code descends from, writes every listed lower bound as at
    least 1e-4, so a hull lower bound of 0 never reaches PRISM. NOT sound: see
    :mod:`mtimdp_cli.soundness`.
``count: dynabs``
    transitions counted as DynAbs writes them to PRISM: the model's entries (one "deadlock" /
    outside entry per choice included), one self-loop per non-goal cell without an action, and
    3 more (DynAbs's extra absorbing states).
``alpha: enabled_pairs``
    the confidence printed in the table, ``beta x N x (enabled state-action pairs) x 2``; the
    Theorem 2 figure ``beta N M L_max`` stays reported as ``alpha_paper``.

A build with any of them is marked "NOT covered" (like ``unseen: drop``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .enabled_actions import EnabledActions
from .target_sets import TargetSets

#: The paper's values (Table I): cells per axis -> (transitions, reach %, alpha) per method.
TABLE_I = {
    "stp": {18: (6423, 54.3, None), 20: (13155, 62.5, None), 22: (22422, 61.1, None)},
    "mtp": {11: (1907, 61.9, 0.0006), 15: (5592, 62.2, 0.002), 18: (26511, 66.0, 0.01),
            20: (52580, 68.5, 0.03), 22: (90896, 66.9, 0.05)},
}

#: DynAbs's absorbing states beyond the partition, counted once each with a self-loop.
DYNABS_EXTRA = 3


@dataclass(frozen=True)
class PaperMode:
    """The config's ``paper:`` section (defaults: the sound construction, nothing changed)."""

    mtp_rows: str = "c_star"  # or "both"
    lower_floor: float = 0.0  # 0: off
    count: str = "model"  # or "dynabs"
    alpha: str = "theorem2"  # or "enabled_pairs"

    @property
    def active(self) -> bool:
        return self != PaperMode()

    @property
    def sound(self) -> bool:
        """Only ``lower_floor`` changes the bounds in an unsound way; the rest is bookkeeping or
        (``mtp_rows: both``) a wider hull."""
        return self.lower_floor == 0.0

    def to_dict(self) -> dict:
        return asdict(self)

    def note(self) -> str:
        """The guarantee note of a build in this mode ("" when inactive)."""
        if not self.active:
            return ""
        keys = ", ".join(f"{k}: {v}" for k, v in asdict(self).items()
                         if v != getattr(PaperMode(), k))
        return f"paper mode ({keys}) — NOT covered by the PAC guarantee"


def both_cells_subregions(actions: EnabledActions, targets: TargetSets) -> EnabledActions:
    """The choices with every cell of their target set as a sub-region (``mtp_rows: both``).

    Single-cell target sets keep their one sub-region; the enabled pairs are unchanged.
    """
    members = targets.members(actions.choice_action)  # (C, m_max), -1 padded, c* order
    valid = members >= 0
    L = valid.sum(axis=1)
    return EnabledActions(choice_state=actions.choice_state, choice_action=actions.choice_action,
                          sub_ptr=np.concatenate([[0], np.cumsum(L)]).astype(np.int64),
                          sub_refs=members[valid], candidates=actions.candidates)


def floor_lower(lo: np.ndarray, hi: np.ndarray, floor: float) -> np.ndarray:
    """``max(floor, lo)`` on every listed entry, never above its upper bound."""
    return np.minimum(np.maximum(lo, floor), hi) if floor > 0 else lo


def dynabs_transitions(n_transitions: int, n_cells: int, goal: np.ndarray,
                       choice_state: np.ndarray) -> int:
    """Transitions as DynAbs lists them in PRISM's ``.tra`` file.

    Parameters
    ----------
    n_transitions : the model's (choice, successor) entries, outside state included.
    n_cells : N; goal : (N,) bool; choice_state : (C,) cell of each choice.
    """
    has_action = np.zeros(n_cells, bool)
    has_action[choice_state] = True
    return int(n_transitions + np.sum(~goal[:n_cells] & ~has_action) + DYNABS_EXTRA)


def alpha_enabled_pairs(beta: float, n_cells: int, n_choices: int) -> float:
    """The paper's Table I alpha: ``beta x N x (enabled pairs) x 2`` (capped at 1)."""
    return min(1.0, beta * n_cells * n_choices * 2)

