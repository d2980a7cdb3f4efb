"""Reading Storm's explicit DRN format (``.drn``): MDPs and DTMCs, with point or interval values.

The format (Storm's ``DirectEncodingParser``): a header of ``@`` directives up to ``@model``,
then one block per state::

    @type: MDP                      (or DTMC)
    @value_type: double-interval    (or double; absent: double)
    @parameters
                                    (the next line: no parameter)
    @reward_models
    steps                           (the next line: reward model names, ignored)
    @nr_states
    3
    @nr_choices
    4
    @model
    state 0 init [1]                (id, optional rewards [r1, ...], labels)
        action 0 [2]                (name, optional rewards)
            1 : [0.4, 0.9]          (successor : [lo, hi] or successor : p)
            2 : 0.5
    state 1 target
    ...

Initial states are those of the label ``init``. Comments are lines starting with ``//``. Rewards
are skipped (their values are not checked); a reward group may come before or after the labels
(Storm's own test files have both). A label with a blank in it is written in double quotes.

Every line is validated, with numpy over whole chunks of lines (no Python step per state or
transition): a malformed file is one :class:`~mtimdp_cli.errors.InputError` naming
``FILE:LINE``. The choices then go through the checks of the PRISM reader (bounds inside
[0, 1], successors in range and listed once, feasible rows) and the same model construction
(rows pooled, a state whose only choice is a sure self-loop read as a state without a choice).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..arrays import ranges
from ..errors import InputError
from ..files import read_bytes
from ..imdp import IMDP
from .prism_read import _build, _fromstring, _gather, _Tra, distinct_rows

__all__ = ["DrnModel", "read_drn"]

#: Model types read (Storm's names); the other types Storm knows are refused by name.
MODEL_TYPES = ("MDP", "DTMC")
OTHER_TYPES = ("CTMC", "Markov Automaton", "POMDP", "S2PG", "SMG")
VALUE_TYPES = ("double", "double-interval")
OTHER_VALUE_TYPES = ("rational", "rational-interval", "parametric")

#: Storm's name for an unlabelled choice.
NO_LABEL = "__NOLABEL__"

_LINES_PER_CHUNK = 1 << 19
_BLANK, _COMMENT, _STATE, _ACTION, _TRANS = 0, 1, 2, 3, 4

# Delimiters of a transition line, by code: 1 ':', 2 '[', 3 ']', 4 ',', 5 '(', 6 ')'.
_DELIM = np.zeros(256, np.uint8)
for _code, _char in enumerate(b":[],()", start=1):
    _DELIM[_char] = _code
_DIGIT = np.zeros(256, bool)
_DIGIT[np.frombuffer(b"0123456789", np.uint8)] = True
_NUMBER_CHAR = _DIGIT.copy()
_NUMBER_CHAR[np.frombuffer(b".eE+-", np.uint8)] = True

#: Bytes gathered at most for the distinct label / action texts of a chunk (longer texts, a
#: pathological file, are looked up one by one).
_GATHER_BUDGET = 1 << 27


@dataclass(frozen=True, eq=False)
class DrnModel:
    """A model read by :func:`read_drn`.

    Parameters
    ----------
    imdp : IMDP
        The model; goal and avoid all False. Choices of a state sorted by action id.
    action_names : dict[int, str]
        Action id -> name in the file (ids in order of first appearance; ``__NOLABEL__``
        choices, and every choice of a DTMC, are named ``#<choice index>``).
    labels : dict[str, (S,) bool]
        Every state label of the file (``init`` included).
    path : Path
    kind : str
        ``"drn-mdp"``, ``"drn-imdp"``, ``"drn-dtmc"`` or ``"drn-idtmc"`` (``@type`` and
        ``@value_type``).
    absorbing : int
        States whose only choice was a sure self-loop, read as states without a choice.
    timings : dict
        ``parse`` and ``model`` seconds.
    """

    imdp: IMDP
    action_names: dict[int, str]
    labels: dict[str, np.ndarray]
    path: Path
    kind: str
    absorbing: int = 0
    timings: dict = field(default_factory=dict)

    @property
    def initial(self) -> np.ndarray:
        """(S,) bool: the states labelled ``init`` (all False without that label)."""
        init = self.labels.get("init")
        return init.copy() if init is not None else np.zeros(self.imdp.n_states, bool)


@dataclass
class _Header:
    model_type: str = ""
    value_type: str = ""
    n_states: int = 0
    n_choices: int | None = None
    type_line: int = 0
    states_line: int = 0
    choices_line: int = 0
    model_line: int = 0
    body: int = 0  # byte offset of the line after @model


def read_drn(path: str | Path) -> DrnModel:
    """Read a Storm DRN file (MDP or DTMC; ``double`` or ``double-interval`` values).

    Parameters
    ----------
    path : path
        The ``.drn`` file.

    Returns
    -------
    DrnModel

    Raises
    ------
    InputError
        ``FILE:LINE: message``: a header directive unknown, repeated or malformed (``@type``
        other than MDP / DTMC, ``@value_type`` other than double / double-interval, parameters,
        placeholders, a count that is not a positive integer), no ``@model`` line; in the model:
        a line that is neither ``state``, ``action`` nor ``successor : value``, state ids not
        ``0, 1, 2, ...``, more or fewer states than ``@nr_states``, another number of actions
        than ``@nr_choices`` (MDP), a transition before the first action of its state (MDP), an
        action without transition, two actions in a DTMC state, an interval in a ``double``
        model, a malformed interval or number, and the checks of the PRISM reader (bounds
        outside [0, 1], a successor out of range or listed twice, an infeasible choice).
    """
    t0 = time.perf_counter()
    path = Path(path)
    if not path.exists():
        raise InputError(path, "no such file")
    raw = read_bytes(path, "DRN model file")
    head = _parse_header(path, raw)
    buf = np.frombuffer(raw, np.uint8)[head.body:]
    parts = _parse_body(path, raw, head, buf)
    tra, labels = _assemble(path, raw, head, buf, parts)
    t1 = time.perf_counter()
    none = np.zeros(head.n_states, bool)
    imdp, names, n_loops = _build(path, tra, none, none)
    interval = head.value_type == "double-interval"
    kind = "drn-" + ("i" if interval else "") + head.model_type.lower()
    return DrnModel(imdp=imdp, action_names=names, labels=labels, path=path, kind=kind,
                    absorbing=n_loops,
                    timings={"parse": t1 - t0, "model": time.perf_counter() - t1})


# ---------------------------------------------------------------------------------------------
# Header (a few lines: read in Python)
# ---------------------------------------------------------------------------------------------

def _show(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _parse_header(path: Path, raw: bytes) -> _Header:
    """The ``@`` directives up to ``@model`` (Storm's order-free header)."""
    h = _Header()
    pos, no = 0, 0
    seen: set[str] = set()

    def next_line() -> tuple[str, int] | None:
        nonlocal pos, no
        if pos > len(raw) or (pos == len(raw) and no > 0 and raw.endswith(b"\n")):
            return None
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        text = raw[pos:end].decode("utf-8", "replace").rstrip("\r")
        pos, no = end + 1, no + 1
        return text, no

    def once(name: str, line: int) -> None:
        if name in seen:
            raise InputError(path, f"{name} declared twice", line=line)
        seen.add(name)

    def count(name: str, line: int) -> tuple[int, int]:
        got = next_line()
        text = got[0].strip() if got else ""
        if not re.fullmatch(r"[0-9]{1,18}", text) or int(text) < (1 if name == "@nr_states"
                                                                   else 0):
            what = "a positive integer" if name == "@nr_states" else "a non-negative integer"
            raise InputError(path, f"{name}: expected {what} on the next line, got "
                             f"{_show(text)!r}", line=got[1] if got else line)
        return int(text), got[1]

    while (got := next_line()) is not None:
        text, line = got
        stripped = text.strip()
        if not stripped or stripped.startswith("//"):
            continue
        if stripped.startswith("@type:"):
            once("@type", line)
            value = stripped[6:].strip()
            if value in OTHER_TYPES:
                raise InputError(path, f"@type: {value} is not supported: expected MDP or DTMC",
                                 line=line)
            if value not in MODEL_TYPES:
                raise InputError(path, f"unknown @type {_show(value)!r}: expected MDP or DTMC",
                                 line=line)
            h.model_type, h.type_line = value, line
        elif stripped.startswith("@value_type:"):
            once("@value_type", line)
            value = stripped[12:].strip()
            if value in OTHER_VALUE_TYPES:
                raise InputError(path, f"@value_type: {value} is not supported: expected "
                                 "double or double-interval", line=line)
            if value not in VALUE_TYPES:
                raise InputError(path, f"unknown @value_type {_show(value)!r}: expected double "
                                 "or double-interval", line=line)
            h.value_type = value
        elif stripped == "@parameters":
            once("@parameters", line)
            params = next_line()
            if params is not None and params[0].strip():
                raise InputError(path, "parametric models are not supported (parameters "
                                 f"{_show(params[0].strip())!r})", line=params[1])
        elif stripped == "@placeholders":
            raise InputError(path, "@placeholders are not supported (Storm writes them for "
                             "parametric models)", line=line)
        elif stripped == "@reward_models":
            once("@reward_models", line)
            next_line()  # the names of the reward models: rewards are not read
        elif stripped == "@nr_states":
            once("@nr_states", line)
            h.n_states, h.states_line = count("@nr_states", line)
        elif stripped == "@nr_choices":
            once("@nr_choices", line)
            value, h.choices_line = count("@nr_choices", line)
            h.n_choices = value or None  # 0: not declared (Storm's reading)
        elif stripped == "@model":
            if not h.model_type:
                raise InputError(path, "no @type before @model", line=line)
            if not h.n_states:
                raise InputError(path, "no @nr_states before @model", line=line)
            # Without @value_type (older files) Storm reads doubles.
            h.value_type = h.value_type or "double"
            # Every state needs a "state N" line: a count beyond the bytes left is a corrupt
            # (or hostile) header, refused before anything is sized by it.
            if max(len(raw) - pos, 0) < h.n_states:
                raise InputError(path, f"@nr_states says {h.n_states} states, more than the "
                                 f"@model section can describe ({max(len(raw) - pos, 0)} "
                                 "bytes)", line=h.states_line)
            h.model_line, h.body = line, min(pos, len(raw))
            return h
        elif stripped.startswith("state ") or stripped == "state":
            raise InputError(path, "no @model line before the states (the header must end "
                             "with '@model')", line=line)
        else:
            raise InputError(path, f"unexpected line {_show(stripped)!r} in the header: "
                             "expected @type, @value_type, @parameters, @reward_models, "
                             "@nr_states, @nr_choices or @model", line=line)
    raise InputError(path, "no @model line: the header must end with '@model' followed by the "
                     "states", line=max(no, 1))


# ---------------------------------------------------------------------------------------------
# Body: chunks of lines, with numpy
# ---------------------------------------------------------------------------------------------

@dataclass
class _Part:
    """What one chunk of body lines holds (line numbers are the file's)."""

    kind: np.ndarray  # (n,) int8 of the content lines (state, action, transition), in order
    line: np.ndarray  # (n,) int64
    state_id: np.ndarray  # (n_state_lines,)
    label_state: np.ndarray  # (n_label_tokens,) index among the chunk's state lines
    label_name: list[str]  # (n_label_tokens,) via label_code
    label_code: np.ndarray
    action_code: np.ndarray  # (n_action_lines,) into action_names
    action_names: list[str]
    dst: np.ndarray  # (n_transitions,)
    lo: np.ndarray
    hi: np.ndarray
    interval: np.ndarray  # (n_transitions,) bool: written [lo, hi]


def _parse_body(path: Path, raw: bytes, head: _Header, buf: np.ndarray) -> list[_Part]:
    nl = np.flatnonzero(buf == 10)
    line_start = np.concatenate([[0], nl + 1])
    line_end = np.concatenate([nl, [len(buf)]])
    if len(buf) and buf[-1] == 10:  # no line after the final newline
        line_start, line_end = line_start[:-1], line_end[:-1]
    parts = []
    for a in range(0, len(line_start), _LINES_PER_CHUNK):
        b = min(a + _LINES_PER_CHUNK, len(line_start))
        parts.append(_Chunk(path, raw, head, buf, line_start, line_end, a, b).part())
    return parts


def _spans(seg: np.ndarray, offset: int, solid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (offsets + ``offset``) of the runs of ``solid`` bytes."""
    edges = np.flatnonzero(solid[1:] != solid[:-1]) + 1
    if len(seg) and solid[0]:
        edges = np.concatenate([[0], edges])
    if len(edges) % 2:
        edges = np.append(edges, len(seg))
    return edges[0::2] + offset, edges[1::2] + offset


def _uints(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Tokens read as non-negative integers of at most 18 digits (exact in int64), from a
    gathered copy of their bytes: (values, ok); ``ok`` False for any other token."""
    n = len(starts)
    lens = ends - starts
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    width = int(min(max(int(lens.max()), 1), 19))
    digits = _gather(buf, starts, np.minimum(lens, width), width).astype(np.int64) - 48
    inside = np.arange(width)[None, :] < lens[:, None]
    ok = (lens <= 18) & np.all(~inside | ((digits >= 0) & (digits <= 9)), axis=1)
    power = np.where(inside, lens[:, None] - 1 - np.arange(width)[None, :], 0)
    values = np.where(inside & ok[:, None], digits * _POW10[np.clip(power, 0, 18)], 0).sum(1)
    return values, ok


_POW10 = 10 ** np.arange(19, dtype=np.int64)


def _values(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray] | None:
    """The value fields ``p`` / ``[lo, hi]`` (their delimiters already checked), each DISTINCT
    text parsed once (built models repeat a few intervals many times): (lo, hi), or None when
    some number does not read (the caller then finds the line)."""
    lens = ends - starts
    long = np.flatnonzero(lens > _LONG_FIELD)
    if len(long):
        # A few very long fields (a hostile or odd file) would make the gathered copy of every
        # field that wide: they are read one by one, the others as usual.
        lo, hi = np.zeros(len(starts)), np.zeros(len(starts))
        for i in long.tolist():
            text = bytes(buf[starts[i]:ends[i]]).decode("ascii", "replace").strip()
            m = _INTERVAL.fullmatch(text) or _POINT.fullmatch(text)
            if m is None:
                return None
            lo[i], hi[i] = (float(m.group(1)), float(m.group(2))) if m.re is _INTERVAL else (
                float(text), float(text))
        short = np.flatnonzero(lens <= _LONG_FIELD)
        if len(short):
            got = _values(buf, starts[short], ends[short])
            if got is None:
                return None
            lo[short], hi[short] = got
        return lo, hi
    width = -(-max(int(lens.max()), 1) // 8) * 8
    text = _gather(buf, starts, lens, width)
    rep, inverse = distinct_rows(text)
    u, u_len = text[rep], lens[rep]
    interval = u[:, 0] == ord("[")
    inside = np.arange(width)[None, :] < u_len[:, None]
    chars_ok = np.all(~inside | _VALUE_CHAR[u], axis=1)
    per = np.where(interval, 2, 1)
    flat = np.concatenate([u, np.full((len(u), 1), 32, np.uint8)], axis=1)
    flat = flat.tobytes().replace(b"\0", b"").translate(_BLANK_DELIMS)
    values = _fromstring(np.frombuffer(flat, np.uint8), np.float64)
    if not chars_ok.all() or len(values) != int(per.sum()):
        return None
    at = np.cumsum(per) - per
    return values[at][inverse], values[at + per - 1][inverse]


_BLANK_DELIMS = bytes.maketrans(b"[],", b"   ")
#: Bytes of a value field: number characters, [ , ] and the blanks strtod skips (not NUL).
_VALUE_CHAR = _NUMBER_CHAR.copy()
_VALUE_CHAR[np.frombuffer(b"[,] \t\n\x0b\x0c\r", np.uint8)] = True
#: Value fields longer than this are read one by one (see :func:`_values`).
_LONG_FIELD = 256


def _texts(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Distinct token texts (decoded) and the code of each token, with numpy."""
    n = len(starts)
    if n == 0:
        return [], np.zeros(0, np.int64)
    lens = ends - starts
    width = max(int(lens.max()), 1)
    if width * n <= _GATHER_BUDGET:
        texts = _gather(buf, starts, lens, width).view(f"S{width}").ravel()
        uniq, inverse = np.unique(texts, return_inverse=True)
        return ([u.decode("utf-8", "replace") for u in uniq.tolist()],
                inverse.ravel().astype(np.int64))
    table: dict[bytes, int] = {}  # pathological: very long texts, one by one
    codes = np.array([table.setdefault(buf[s:e].tobytes(), len(table))
                      for s, e in zip(starts.tolist(), ends.tolist())], np.int64)
    return [t.decode("utf-8", "replace") for t in table], codes


class _Chunk:
    """Lines ``a..b-1`` of the body, classified and read."""

    def __init__(self, path, raw, head, buf, line_start, line_end, a, b):
        self.path, self.raw, self.head, self.buf = path, raw, head, buf
        self.line_start, self.line_end, self.a, self.b = line_start, line_end, a, b
        self.bs = bs = int(line_start[a])
        self.seg = seg = buf[bs:int(line_end[b - 1])]
        self.ls = line_start[a:b]
        self.t_start, self.t_end = _spans(seg, bs, seg > 32)
        self.first = np.searchsorted(self.t_start, self.ls)
        self.count = np.diff(np.append(self.first, len(self.t_start)))

    def lineno(self, i) -> np.ndarray | int:
        """File line number of chunk-relative line(s) ``i``."""
        return self.head.model_line + 1 + self.a + i

    def text(self, i: int) -> str:
        j = self.a + int(i)
        return self.raw[self.head.body + int(self.line_start[j]):
                        self.head.body + int(self.line_end[j])].decode(
            "utf-8", "replace").strip()

    def fail(self, i: int, message: str) -> None:
        """Raise the InputError of chunk-relative line ``i``; ``{text}``: the line."""
        raise InputError(self.path, message.format(text=_show(self.text(i))),
                         line=int(self.lineno(int(i))))

    def part(self) -> _Part:
        buf, first, count = self.buf, self.first, self.count
        n = len(first)
        kind = np.full(n, _BLANK, np.int8)
        has = np.flatnonzero(count > 0)
        f = first[has]
        flen = self.t_end[f] - self.t_start[f]
        word = _gather(buf, self.t_start[f], np.minimum(flen, 7), 7)
        kind[has] = _TRANS
        kind[has[(word[:, 0] == ord("/")) & (word[:, 1] == ord("/"))]] = _COMMENT
        kind[has[(flen == 5) & np.all(word[:, :5] == np.frombuffer(b"state", np.uint8), 1)]] = \
            _STATE
        kind[has[(flen == 6) & np.all(word[:, :6] == np.frombuffer(b"action", np.uint8), 1)]] = \
            _ACTION
        content = np.flatnonzero(kind >= _STATE)
        sid, l_state, l_names, l_codes = self._states(np.flatnonzero(kind == _STATE))
        a_codes, a_names = self._actions(np.flatnonzero(kind == _ACTION))
        dst, lo, hi, interval = self._transitions(np.flatnonzero(kind == _TRANS))
        return _Part(kind=kind[content], line=np.asarray(self.lineno(content), np.int64),
                     state_id=sid, label_state=l_state, label_name=l_names, label_code=l_codes,
                     action_code=a_codes, action_names=a_names, dst=dst, lo=lo, hi=hi,
                     interval=interval)

    # -- state lines: "state ID [rewards] labels" ------------------------------------------
    def _states(self, lines: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray]:
        buf, ts, te = self.buf, self.t_start, self.t_end
        f, c = self.first[lines], self.count[lines]
        form = "expected 'state ID [rewards] labels...', got {text!r}"
        short = np.flatnonzero(c < 2)
        if len(short):
            self.fail(lines[short[0]], form)
        ids = self._integers(lines, f + 1, "the state id must be a non-negative integer: "
                             "{text!r}")
        # Tokens after the id: one optional reward group [ ... ], the rest labels.
        n_rest = c - 2
        tok = ranges(f + 2, n_rest)
        owner = np.repeat(np.arange(len(lines)), n_rest)
        opens = buf[ts[tok]] == ord("[")
        closes = buf[te[tok] - 1] == ord("]")
        n_open = np.bincount(owner[opens], minlength=len(lines))
        n_close = np.bincount(owner[closes], minlength=len(lines))
        open_at = np.full(len(lines), -1, np.int64)
        close_at = np.full(len(lines), -1, np.int64)
        open_at[owner[opens]] = tok[opens]
        close_at[owner[closes]] = tok[closes]
        bad = (n_open > 1) | (n_close != n_open) | (close_at < open_at)
        if bad.any():
            self.fail(lines[np.argmax(bad)], "expected one group of rewards [r1, ...] at most "
                      "(then the labels): {text!r}")
        in_group = (tok >= open_at[owner]) & (tok <= close_at[owner]) & (open_at[owner] >= 0)
        label_tok, label_owner = tok[~in_group], owner[~in_group]
        quoted = buf[ts[label_tok]] == ord('"')
        if quoted.any() or np.any(buf[te[label_tok] - 1] == ord('"')):
            return (ids, *self._quoted_labels(lines, label_tok, label_owner, in_group, tok,
                                              owner))
        names, codes = _texts(buf, ts[label_tok], te[label_tok])
        return ids, label_owner, names, codes

    def _quoted_labels(self, lines, label_tok, label_owner, in_group, tok, owner):
        """Labels of state lines with double quotes (a label with blanks; rare): the lines
        with a quote are split in Python, as Storm does, the others by token."""
        buf = self.buf
        q_line = np.zeros(len(lines), bool)
        q_line[label_owner[buf[self.t_start[label_tok]] == ord('"')]] = True
        q_line[label_owner[buf[self.t_end[label_tok] - 1] == ord('"')]] = True
        plain = ~q_line[label_owner]
        names, codes = _texts(buf, self.t_start[label_tok[plain]], self.t_end[label_tok[plain]])
        table = {name: i for i, name in enumerate(names)}
        extra_owner, extra_code = [], []
        for j in np.flatnonzero(q_line).tolist():  # only the lines with a quote
            toks = tok[(owner == j) & ~in_group]
            start, end = int(self.t_start[toks[0]]), int(self.t_end[toks[-1]])
            text = bytes(buf[start:end]).decode("utf-8", "replace")
            found = _LABEL.findall(text)
            if _LABEL.sub("", text).strip():
                self.fail(lines[j], "bad label (an unbalanced double quote?): {text!r}")
            for quoted_name, bare in found:
                name = quoted_name or bare
                extra_owner.append(j)
                extra_code.append(table.setdefault(name, len(table)))
        all_names = list(table)
        return (np.concatenate([label_owner[plain], np.array(extra_owner, np.int64)]),
                all_names, np.concatenate([codes, np.array(extra_code, np.int64)]))

    # -- action lines: "action NAME [rewards]" -------------------------------------------
    def _actions(self, lines: np.ndarray) -> tuple[np.ndarray, list[str]]:
        buf, ts, te = self.buf, self.t_start, self.t_end
        f, c = self.first[lines], self.count[lines]
        last = f + c - 1
        bad = (c < 2) | ((c > 2) & ((buf[ts[np.minimum(f + 2, last)]] != ord("["))
                                    | (buf[te[last] - 1] != ord("]"))))
        if bad.any():
            self.fail(lines[np.argmax(bad)], "expected 'action NAME [rewards]', got {text!r}")
        names, codes = _texts(buf, ts[f + 1], te[f + 1])
        return codes, names

    # -- transition lines: "successor : p" or "successor : [lo, hi]" ----------------------
    def _transitions(self, lines: np.ndarray) -> tuple[np.ndarray, ...]:
        buf, seg, bs = self.buf, self.seg, self.bs
        n = len(lines)
        if n == 0:
            z = np.zeros(0)
            return np.zeros(0, np.int64), z, z, np.zeros(0, bool)
        # Delimiters, counted and located per line (one of each at most, where it matters).
        code = _DELIM[seg]
        at = np.flatnonzero(code)
        # The line of each delimiter: newlines before it (cheaper than a search per byte).
        line_of = np.cumsum(seg == 10, dtype=np.int32)[at]
        n_lines = len(self.ls)
        counts = np.bincount(line_of * 7 + code[at], minlength=n_lines * 7).reshape(n_lines, 7)
        where = np.full((n_lines, 7), -1, np.int64)
        where[line_of, code[at]] = at + bs
        # Tokens with the delimiters as blanks: 2 (successor, p) or 3 (successor, lo, hi).
        s2, e2 = _spans(seg, bs, (seg > 32) & (code == 0))
        if len(s2) == 0:  # delimiters only
            self._transition_error(lines[0])
        f2 = np.searchsorted(s2, self.ls[lines])
        c2 = np.diff(np.append(np.searchsorted(s2, self.ls), len(s2)))[lines]
        cnt, pos = counts[lines], where[lines]
        interval = c2 == 3
        last = len(s2) - 1
        t0, t1, t2 = f2.clip(0, last), (f2 + 1).clip(0, last), (f2 + 2).clip(0, last)
        colon, lb, comma, rb = pos[:, 1], pos[:, 2], pos[:, 4], pos[:, 3]
        ok = ((c2 == 2) | interval) & (cnt[:, 1] == 1) & (cnt[:, 5] == 0) & (cnt[:, 6] == 0)
        ok &= np.where(interval, (cnt[:, 2] == 1) & (cnt[:, 3] == 1) & (cnt[:, 4] == 1),
                       (cnt[:, 2] == 0) & (cnt[:, 3] == 0) & (cnt[:, 4] == 0))
        ok &= (e2[t0] <= colon) & (colon < s2[t1])
        ok &= ~interval | ((colon < lb) & (lb < s2[t1]) & (e2[t1] <= comma) & (comma < s2[t2])
                           & (e2[t2] <= rb))
        dst, dst_ok = _uints(buf, s2[t0], e2[t0])
        ok &= dst_ok
        if not ok.all():
            self._transition_error(lines[np.argmax(~ok)])
        # The value field: from '[' to ']' (an interval) or the one number.
        v_start = np.where(interval, lb, s2[t1])
        v_end = np.where(interval, rb + 1, e2[t1])
        read = _values(buf, v_start, v_end)
        if read is None:  # a malformed number: find its line (error path only)
            for i in range(n):
                self._transition_error(lines[i], quiet=True)
            self._transition_error(lines[0])  # pragma: no cover
        lo, hi = read
        return dst, lo, hi, interval

    def _transition_error(self, i: int, quiet: bool = False) -> None:
        """Raise the precise InputError of transition line ``i`` (unless ``quiet`` and the
        line is well-formed)."""
        text = self.text(i)
        problem = _transition_problem(text)
        if problem is None:
            if quiet:
                return
            problem = "expected 'successor : probability' or 'successor : [lo, hi]', got {text!r}"
        self.fail(i, problem)

    def _integers(self, lines: np.ndarray, tok: np.ndarray, message: str) -> np.ndarray:
        """The non-negative integers (at most 18 digits) of tokens ``tok`` of ``lines``."""
        values, ok = _uints(self.buf, self.t_start[tok], self.t_end[tok])
        if not ok.all():
            self.fail(lines[np.argmax(~ok)], message)
        return values


# Storm's label syntax: "quoted label" (no quote inside) or a bare word.
_LABEL = re.compile(r'"([^"]+?)"(?=\s|$|")|([^\s"]+)(?=\s|$)')
_NUMBER = r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
_POINT = re.compile(_NUMBER)
_INTERVAL = re.compile(r"\[\s*(" + _NUMBER + r")\s*,\s*(" + _NUMBER + r")\s*\]")


def _transition_problem(text: str) -> str | None:
    """What is wrong with transition line ``text`` (None: nothing). The message may hold
    ``{text!r}`` (the caller formats it)."""
    dst, colon, value = text.partition(":")
    dst, value = dst.strip(), value.strip()
    if not colon:
        return ("expected 'successor : probability' or 'successor : [lo, hi]' (or a 'state' / "
                "'action' line), got {text!r}")
    if not re.fullmatch(r"[0-9]{1,18}", dst):
        return "the successor must be a non-negative integer state: {text!r}"
    if value.startswith("(") or value.endswith(")"):
        return "open interval bounds ( ) are not supported: {text!r}"
    if value.startswith("[") or value.endswith("]") or "," in value:
        if not _INTERVAL.fullmatch(value):
            return "bad interval in {text!r}: expected [lo, hi]"
        return None
    if not _POINT.fullmatch(value):
        return "bad probability in {text!r}: expected a number or [lo, hi]"
    return None


# ---------------------------------------------------------------------------------------------
# Assembly: states, choices, transitions of the whole file
# ---------------------------------------------------------------------------------------------

def _line_text(raw: bytes, head: _Header, buf: np.ndarray, lineno: int) -> str:
    """Text of body line ``lineno`` (error path only)."""
    lines = bytes(buf).split(b"\n")
    i = lineno - head.model_line - 1
    return _show(lines[i].decode("utf-8", "replace").strip()) if 0 <= i < len(lines) else ""


def _assemble(path: Path, raw: bytes, head: _Header, buf: np.ndarray, parts: list[_Part]
              ) -> tuple[_Tra, dict[str, np.ndarray]]:
    """The parsed lines as the PRISM reader's columns (checked there), and the labels."""
    S, dtmc = head.n_states, head.model_type == "DTMC"
    kind = np.concatenate([p.kind for p in parts]) if parts else np.zeros(0, np.int8)
    line = np.concatenate([p.line for p in parts]) if parts else np.zeros(0, np.int64)

    def fail(at: int, message: str) -> None:
        raise InputError(path, message, line=int(at))

    if len(kind) == 0:
        fail(head.model_line, f"@nr_states says {S} states, the @model section lists none")
    if kind[0] != _STATE:
        fail(line[0], f"expected 'state 0' first after @model, got "
             f"{_line_text(raw, head, buf, int(line[0]))!r}")
    is_state, is_action, is_trans = kind == _STATE, kind == _ACTION, kind == _TRANS
    state_line = line[is_state]
    ids = np.concatenate([p.state_id for p in parts])
    if len(ids) > S:
        fail(state_line[S], f"more states than @nr_states ({S})")
    wrong = np.flatnonzero(ids != np.arange(len(ids)))
    if len(wrong):
        i = int(wrong[0])
        fail(state_line[i], f"state ids must be 0, 1, 2, ... in order: expected {i}, got "
             f"{int(ids[i])}")
    if len(ids) < S:
        fail(head.states_line, f"@nr_states says {S} states, the @model section lists "
             f"{len(ids)}")
    s_of = np.cumsum(is_state) - 1  # state of every content line
    a_of = np.cumsum(is_action) - 1  # last action (its rank) at every content line
    pos = np.arange(len(kind))
    last_state = np.maximum.accumulate(np.where(is_state, pos, -1))
    last_action = np.maximum.accumulate(np.where(is_action, pos, -1))
    a_state = s_of[is_action]  # state of each action
    n_actions = int(is_action.sum())
    # Action names: one table for the file.
    names: dict[str, int] = {}
    a_code = np.zeros(n_actions, np.int64)
    at = 0
    for p in parts:
        remap = np.array([names.setdefault("" if t == NO_LABEL else t, len(names))
                          for t in p.action_names], np.int64)
        a_code[at:at + len(p.action_code)] = remap[p.action_code] if len(remap) else 0
        at += len(p.action_code)
    t_src = s_of[is_trans]
    t_line = line[is_trans]
    t_act = a_of[is_trans]
    orphan = last_action[is_trans] < last_state[is_trans]  # no action since the state line
    if dtmc:
        twice = np.flatnonzero(a_state[1:] == a_state[:-1]) + 1
        if len(twice):
            fail(line[is_action][twice[0]], f"state {int(a_state[twice[0]])} has a second "
                 "action: a DTMC state has one")
        # The transitions of a DTMC state are its one choice, with or without an action line.
        per_state = np.bincount(t_src, minlength=S)
        empty = np.flatnonzero(per_state[a_state] == 0)
        if len(empty):
            fail(line[is_action][empty[0]], f"the action of state {int(a_state[empty[0]])} has "
                 "no transition")
        t_choice = np.zeros(len(t_src), np.int64)
        t_label = np.full(len(t_src), names.setdefault("", len(names)), np.int64)
        n_choices = int(np.count_nonzero(per_state))
    else:
        if orphan.any():
            i = int(np.argmax(orphan))
            fail(t_line[i], f"transition before any 'action' line of state {int(t_src[i])}")
        per_action = np.bincount(t_act, minlength=n_actions)
        empty = np.flatnonzero(per_action == 0)
        if len(empty):
            j = int(empty[0])
            name = next(k for k, v in names.items() if v == a_code[j]) or NO_LABEL
            fail(line[is_action][j], f"action {name!r} of state {int(a_state[j])} has no "
                 "transition")
        if head.n_choices is not None and head.n_choices != n_actions:
            fail(head.choices_line, f"@nr_choices says {head.n_choices}, the model has "
                 f"{n_actions} actions")
        first_action = np.zeros(S + 1, np.int64)
        np.cumsum(np.bincount(a_state, minlength=S), out=first_action[1:])
        t_choice = t_act - first_action[t_src]
        t_label = a_code[t_act]
        n_choices = n_actions
    interval = np.concatenate([p.interval for p in parts])
    if head.value_type == "double" and interval.any():
        i = int(np.argmax(interval))
        fail(t_line[i], "an interval in a model with @value_type: double (write "
             f"@value_type: double-interval): {_line_text(raw, head, buf, int(t_line[i]))!r}")
    label_names = [""] * len(names)
    for text, code in names.items():
        label_names[code] = text
    tra = _Tra(S, n_choices, len(t_src), head.states_line, t_src, t_choice,
               np.concatenate([p.dst for p in parts]), np.concatenate([p.lo for p in parts]),
               np.concatenate([p.hi for p in parts]), t_label, label_names, t_line, dtmc=dtmc)
    return tra, _labels(path, head, parts)


def _labels(path: Path, head: _Header, parts: list[_Part]) -> dict[str, np.ndarray]:
    """Label name -> (S,) bool, from the (state, label) pairs of every chunk."""
    table: dict[str, int] = {}
    states, codes = [], []
    offset = 0
    for p in parts:
        remap = np.array([table.setdefault(t, len(table)) for t in p.label_name], np.int64)
        states.append(p.label_state + offset)
        codes.append(remap[p.label_code] if len(remap) else np.zeros(0, np.int64))
        offset += len(p.state_id)
    S = head.n_states
    if len(table) * S > 1 << 31:  # the masks would not fit: a hostile file
        raise InputError(path, f"{len(table)} distinct labels on {S} states: too many labels")
    masks = np.zeros((len(table), S), bool)
    if table:
        masks[np.concatenate(codes), np.concatenate(states)] = True
    return {name: masks[i] for name, i in table.items()}
