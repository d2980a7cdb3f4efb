"""What lies beside a PRISM ``.tra``: the horizon of its ``.pctl`` and the cells of its ``.sta``.

``mtimdp solve NAME.tra`` without ``--horizon`` takes ``K`` from ``NAME.pctl`` (``U<=K``: for
the exact multiple-target export that is already the doubled horizon of the intermediate-state
encoding). A ``.sta`` written by mtimdp names the grid coordinates ``(cell1,...,celln)`` and
gives -1 to the states that are not cells (the sink, intermediate states): those are left out
of "reach fraction" and the other per-cell figures.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import read_bytes, regular_file
from .prism_export import STA_CELL

_BOUND = re.compile(rb"U\s*<=\s*([0-9]{1,9})")


def pctl_horizon(tra: Path) -> int:
    """K of the step-bounded until in ``NAME.pctl`` beside ``NAME.tra``.

    Raises
    ------
    InputError
        No ``.pctl`` beside the file, or no (or more than one distinct) ``U<=K`` in it.
    """
    pctl = tra.with_suffix(".pctl")
    if not pctl.exists():
        raise InputError(tra, f"--horizon is required: no {pctl.name} beside the file to take "
                         "it from")
    regular_file(pctl, "property file")
    bounds = {int(b) for b in _BOUND.findall(read_bytes(pctl, "property file")[:1 << 20])}
    if len(bounds) != 1:
        raise InputError(pctl, "--horizon is required: expected one step bound 'U<=K' in the "
                         f"property, found {len(bounds) or 'none'}")
    return bounds.pop()


def sta_cells(tra: Path, n_states: int) -> np.ndarray | None:
    """(S,) bool, the states that are grid cells, from an mtimdp ``.sta``; None otherwise."""
    sta = tra.with_suffix(".sta")
    try:
        if not sta.is_file():
            return None
        raw = read_bytes(sta, "state file")
    except (OSError, InputError):
        return None
    head, _, body = raw.partition(b"\n")
    names = head.strip().strip(b"()").split(b",")
    if not names or not all(re.fullmatch(rb"%s[0-9]+" % STA_CELL.encode(), v) for v in names):
        return None
    text = re.sub(rb"[:(),]", b" ", body)
    values = np.array(text.split(), dtype=np.int64)
    width = len(names) + 1
    if len(values) != n_states * width:
        raise InputError(sta, f"expected {n_states} states with {len(names)} coordinates each")
    values = values.reshape(n_states, width)
    if not np.array_equal(values[:, 0], np.arange(n_states)):
        raise InputError(sta, "states must be listed as 0, 1, 2, ... in order")
    return np.all(values[:, 1:] >= 0, axis=1)
