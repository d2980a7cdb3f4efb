"""Interval models written by other tools, read for ``mtimdp solve MODEL --property TEXT``.

* ``NAME.tra``: PRISM's explicit format (MDP / IMDP with a choice column, DTMC / IDTMC
  without), with ``NAME.lab`` beside it (required: labels, the ``init`` label gives the initial
  states) and ``NAME.sta`` (optional: the variables, for properties like ``s=2``);
* ``NAME.drn``: Storm's DRN (MDP or DTMC, ``double`` or ``double-interval``), labels and
  initial states (label ``init``) inside.

No state is goal or avoid in the model read: the property decides. A state without a choice
(a deadlock, or a state whose only choice is a sure self-loop) is absorbing: it stays forever.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..imdp import IMDP
from .drn_read import read_drn
from .prism_meta import read_sta
from .prism_read import read_prism

__all__ = ["SUFFIXES", "ForeignModel", "read_model"]

#: Model files read, by suffix.
SUFFIXES = (".tra", ".drn")


@dataclass(frozen=True, eq=False)
class ForeignModel:
    """A model read by :func:`read_model`.

    Parameters
    ----------
    imdp : IMDP
        The model; goal and avoid all False (the property decides what is goal).
    labels : dict[str, (S,) bool]
        Every label of the file (PRISM's ``init`` / ``deadlock`` included when present).
    variables : dict[str, (S,) int64]
        The ``.sta`` variables (``{}`` without a ``.sta``, and for DRN files).
    initial : (S,) bool
        The initial states (label ``init``); all False without that label.
    action_names : dict[int, str]
        Action id -> name in the file.
    path : Path
        The model file.
    kind : str
        What was read: ``"mdp"``, ``"imdp"``, ``"dtmc"``, ``"idtmc"`` (PRISM ``.tra``) or
        ``"drn-mdp"``, ``"drn-imdp"``, ``"drn-dtmc"``, ``"drn-idtmc"``.
    absorbing : int
        States without a choice in :attr:`imdp` (deadlocks and sure self-loops): they stay
        forever.
    timings : dict
        Seconds: ``parse``, ``model`` (and ``sta`` when read).
    """

    imdp: IMDP
    labels: dict[str, np.ndarray]
    variables: dict[str, np.ndarray]
    initial: np.ndarray
    action_names: dict[int, str]
    path: Path
    kind: str
    absorbing: int = 0
    timings: dict = field(default_factory=dict)

    @property
    def one_choice(self) -> bool:
        """Whether no state has more than one choice (a Markov chain: ``P=?`` applies)."""
        return bool(np.all(np.diff(self.imdp.state_ptr) <= 1))


def read_model(path: str | Path, budget: Any = None) -> ForeignModel:
    """Read a PRISM ``.tra`` (with its ``.lab``, and its ``.sta`` if present) or a Storm
    ``.drn``.

    Parameters
    ----------
    path : path
    budget : budget.Budget, optional
        A ``.tra`` whose header's counts would not fit it is refused before it is read.

    Returns
    -------
    ForeignModel

    Raises
    ------
    InputError
        An unknown suffix, a missing file (the ``.lab`` of a ``.tra`` too), or a malformed file
        (``FILE:LINE: message``, see :func:`~.prism_read.read_prism`,
        :func:`~.drn_read.read_drn` and :func:`~.prism_meta.read_sta`).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".tra":
        pm = read_prism(path, goal_label=None, avoid_label=None, budget=budget)
        n = pm.imdp.n_states
        sta = path.with_suffix(".sta")
        timings = dict(pm.timings)
        variables: dict[str, np.ndarray] = {}
        if sta.exists():
            t0 = time.perf_counter()
            variables = read_sta(sta, n)
            timings["sta"] = time.perf_counter() - t0
        return ForeignModel(imdp=pm.imdp, labels=pm.labels, variables=variables,
                            initial=pm.initial, action_names=pm.action_names, path=path,
                            kind=pm.kind, absorbing=_choiceless(pm.imdp), timings=timings)
    if suffix == ".drn":
        dm = read_drn(path)
        return ForeignModel(imdp=dm.imdp, labels=dm.labels, variables={}, initial=dm.initial,
                            action_names=dm.action_names, path=path, kind=dm.kind,
                            absorbing=_choiceless(dm.imdp), timings=dict(dm.timings))
    raise InputError(path, f"unknown model format {path.suffix or '(no suffix)'!r}: expected a "
                     "PRISM .tra (with its .lab beside it) or a Storm .drn file")


def _choiceless(imdp: IMDP) -> int:
    return int(np.count_nonzero(np.diff(imdp.state_ptr) == 0))
