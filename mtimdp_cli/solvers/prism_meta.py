"""What lies beside a PRISM ``.tra``: the horizon of its ``.pctl`` and the cells of its ``.sta``.

``mtimdp solve NAME.tra`` without ``--horizon`` takes ``K`` from ``NAME.pctl`` (``U<=K``: for
the exact multiple-target export that is already the doubled horizon of the intermediate-state
encoding). A ``.sta`` written by mtimdp names the grid coordinates ``(cell1,...,celln)`` and
gives -1 to the states that are not cells (the sink, intermediate states): those are left out
of "reach fraction" and the other per-cell figures.

:func:`read_sta` reads any PRISM ``.sta`` (the values of the model's variables in every state),
for properties that compare variables (``s=2``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError, option
from ..files import read_bytes, regular_file
from .prism_export import STA_CELL
from .prism_read import _fromstring

# All the digits (a longer bound is refused, never cut to its first digits).
_BOUND = re.compile(rb"U\s*<=\s*([0-9]+)")

#: Largest step bound ``U<=K`` read from a ``.pctl``.
MAX_PCTL_BOUND = 999_999_999


def pctl_horizon(tra: Path) -> int:
    """K of the step-bounded until in ``NAME.pctl`` beside ``NAME.tra``.

    Raises
    ------
    InputError
        No ``.pctl`` beside the file, no (or more than one distinct) ``U<=K`` in it, or a bound
        above :data:`MAX_PCTL_BOUND`.
    """
    pctl = tra.with_suffix(".pctl")
    if not pctl.exists():
        raise InputError(tra, f"{option('horizon')} is required: no {pctl.name} beside the "
                         "file to take it from")
    regular_file(pctl, "property file")
    found = _BOUND.findall(read_bytes(pctl, "property file")[:1 << 20])
    for digits in found:
        # Leading zeros aside, more than 9 digits is above the limit (checked on the text:
        # int() of a huge digit string is itself refused by Python).
        if len(digits.lstrip(b"0")) > len(str(MAX_PCTL_BOUND)) or int(digits) > MAX_PCTL_BOUND:
            shown = digits.decode() if len(digits) <= 30 else digits[:27].decode() + "..."
            raise InputError(pctl, f"step bound 'U<={shown}' is too large (at most "
                             f"{MAX_PCTL_BOUND})")
    bounds = {int(b) for b in found}
    if len(bounds) != 1:
        raise InputError(pctl, f"{option('horizon')} is required: expected one step bound "
                         f"'U<=K' in the property, found {len(bounds) or 'none'}")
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


# One state line: ``i:(v1,...,vn)`` (integers, true/false), trailing blanks allowed.
_STA_VALUE = rb"(?:-?[0-9]{1,18}|true|false)"
_STA_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_STA_BLANKS = bytes.maketrans(b":(),", b"    ")
_STA_HEAD = re.compile(rb"(?:[ \t\r]*(?:#[^\n]*)?\n)*([^\n]*)")


def read_sta(path: str | Path, n_states: int) -> dict[str, np.ndarray]:
    """The variables of a PRISM ``.sta`` file: their value in every state.

    Parameters
    ----------
    path : path
        ``NAME.sta``: ``#`` comment lines (PRISM writes ``# States``), then the header
        ``(x,y,...)`` naming the variables, then one line ``i:(v1,v2,...)`` per state, states
        ``0 .. n_states-1`` in order. Values are integers (also negative) or ``true`` /
        ``false`` (read as 1 / 0).
    n_states : int
        Number of states of the model the file describes.

    Returns
    -------
    dict[str, (S,) int64]
        Variable name -> its value in each state, in the header's order.

    Raises
    ------
    InputError
        ``FILE:LINE: message``: a missing or malformed header (not ``(name,...)``, a name twice),
        a malformed state line (wrong number of values, a value that is not an integer or a
        boolean), states out of order or not ``0 .. n_states-1``.
    """
    path = Path(path)
    raw = read_bytes(path, "state file")
    m = _STA_HEAD.match(raw)  # blank and comment lines, then the header line
    if m is None or not m.group(1).strip():
        raise InputError(path, "empty state file: expected a header like (x,y)", line=1)
    head = raw.count(b"\n", 0, m.start(1))  # 0-based line of the header
    text = m.group(1).strip().decode("utf-8", "replace")
    names = text[1:-1].split(",") if text.startswith("(") and text.endswith(")") else []
    if not names or not all(_STA_NAME.fullmatch(n) for n in names):
        shown = text if len(text) <= 80 else text[:77] + "..."
        raise InputError(path, f"bad header {shown!r}: expected the variable names like (x,y)",
                         line=head + 1)
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise InputError(path, f"variable {twice!r} named twice in the header", line=head + 1)
    k = len(names)
    first_body = head + 1
    body = raw[m.end(1) + 1:]
    # Each line blank or one state; the last one without its newline.
    one = (rb"[ \t\r]*(?:[0-9]{1,18}:\(" + _STA_VALUE + rb"(?:," + _STA_VALUE
           + rb"){%d}\)[ \t\r]*)?" % (k - 1))
    pattern = re.compile(rb"(?:" + one + rb"\n)*" + one)
    # One C-speed regex pass vouches for the whole body; the values are then read by numpy.
    # Only a file it rejects is read line by line, to name the line.
    if not pattern.fullmatch(body):
        _sta_error(path, raw.split(b"\n"), first_body, k)
    numbers = body.replace(b"true", b"1").replace(b"false", b"0").translate(_STA_BLANKS)
    values = _fromstring(np.frombuffer(numbers, np.uint8), np.int64).reshape(-1, k + 1)
    index = values[:, 0]
    expect = np.arange(len(index))
    wrong = np.flatnonzero(index != expect[: len(index)])
    if len(wrong):
        i = int(wrong[0])
        raise InputError(path, f"states must be listed as 0, 1, 2, ... in order: expected "
                         f"{i}, got {int(index[i])}",
                         line=_sta_line(raw.split(b"\n"), first_body, i))
    if len(index) != n_states:
        at = (_sta_line(raw.split(b"\n"), first_body, n_states) if len(index) > n_states
              else head + 1)
        raise InputError(path, f"the file lists {len(index)} states, the model has {n_states}",
                         line=at)
    return {name: np.ascontiguousarray(values[:, j + 1]) for j, name in enumerate(names)}


def _sta_line(lines: list[bytes], first_body: int, i: int) -> int:
    """1-based line of the ``i``-th state line (error path only)."""
    seen = -1
    for no in range(first_body, len(lines)):
        if lines[no].strip():
            seen += 1
            if seen == i:
                return no + 1
    return len(lines)  # pragma: no cover


def _sta_error(path: Path, lines: list[bytes], first_body: int, k: int) -> None:
    """Raise the InputError of the first malformed state line (error path only: a loop)."""
    one = re.compile(rb"[ \t]*([0-9]{1,18}):\((.*)\)[ \t\r]*")
    value = re.compile(_STA_VALUE)
    for no in range(first_body, len(lines)):
        line = lines[no]
        if not line.strip():
            continue
        shown = line.strip().decode("utf-8", "replace")
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        m = one.fullmatch(line)
        if not m:
            raise InputError(path, f"expected 'state:(value,...)', got {shown!r}", line=no + 1)
        vals = m.group(2).split(b",")
        if len(vals) != k:
            raise InputError(path, f"expected {k} values (the header names {k} variables), got "
                             f"{len(vals)}: {shown!r}", line=no + 1)
        bad = [v for v in vals if not value.fullmatch(v)]
        if bad:
            raise InputError(path, f"value {bad[0].decode('utf-8', 'replace')!r} is not an "
                             f"integer or a boolean: {shown!r}", line=no + 1)
    raise InputError(path, "malformed state lines", line=first_body + 1)  # pragma: no cover
