"""Reading any PRISM explicit MDP / interval MDP ``.tra`` with its ``.lab``.

Also files other tools wrote (e.g. DynAbs: ``goal_label="reached"``, ``avoid_label="failed"``),
with strict validation: every malformed input is an :class:`~mtimdp_cli.errors.InputError`
naming ``FILE:LINE``.

Besides the MDP format (header ``states choices transitions``, lines ``src choice dst p``), the
(interval) Markov chain format that PRISM writes for DTMCs and IDTMCs is read too: header
``states transitions``, lines ``src dst p`` (no choice column), read as one choice per state.
"""

from __future__ import annotations

import re
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..arrays import ranges
from ..budget import Budget
from ..errors import InputError, ModelError, option
from ..files import read_bytes, regular_file
from ..imdp import FEASIBILITY_TOL, IMDP
from . import prism_fast

# ---------------------------------------------------------------------------------------------
# Reading any PRISM explicit (interval) MDP
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class PrismModel:
    """A model read by :func:`read_prism`.

    Parameters
    ----------
    imdp : IMDP
        The model. Choices of a state are sorted by action id; rows identical in successors and
        bounds are pooled (one row, shared).
    action_names : dict[int, str]
        Action id -> label in the file. Labels ``a<int>`` (the ones this tool writes, e.g.
        ``a17``) keep their number as id when every kept choice is labelled that way; otherwise
        ids are ``0, 1, ...`` in order of first appearance. An unlabelled choice is named
        ``#<choice index>``; a label used twice in one state is named ``label#<choice index>``
        from its second use on.
    labels : dict[str, (S,) bool]
        Every label of the ``.lab`` file.
    path : Path
        The ``.tra`` file.
    absorbing : int
        Number of states whose only choice was a sure self-loop: read as states without a
        choice (same values; no action in the policy).
    kind : str
        What the file holds: ``"mdp"`` / ``"imdp"`` (header with 3 numbers) or ``"dtmc"`` /
        ``"idtmc"`` (header with 2 numbers: one choice per state, its choices unlabelled); the
        interval kinds when some probability is written as ``[lo,hi]``.
    """

    imdp: IMDP
    action_names: dict[int, str]
    labels: dict[str, np.ndarray]
    path: Path
    absorbing: int = 0
    timings: dict = field(default_factory=dict)
    kind: str = "mdp"

    @property
    def initial(self) -> np.ndarray:
        """(S,) bool: the states of the ``.lab`` label ``"init"`` (all False without it)."""
        init = self.labels.get("init")
        return init.copy() if init is not None else np.zeros(self.imdp.n_states, bool)


def read_prism(tra_path: str | Path, *, goal_label: str | None = "goal",
               avoid_label: str | None = "unsafe", budget: Budget | None = None
               ) -> PrismModel:
    """Read a PRISM explicit MDP or interval MDP (``.tra`` + ``.lab`` beside it).

    Also the (interval) DTMC format (header ``states transitions``, lines ``src dst p``), as a
    model with one unlabelled choice per state.

    Parameters
    ----------
    tra_path : path
        ``NAME.tra``; ``NAME.lab`` must exist beside it (``NAME.sta`` is not needed).
    goal_label : str or None
        Label of the goal states (``"reached"`` in DynAbs files); None: no goal state (the
        caller decides what is goal, e.g. from a property naming labels).
    avoid_label : str or None
        Label of the states to avoid (``"failed"`` in DynAbs files); None: nothing to avoid.

    Returns
    -------
    PrismModel

    Raises
    ------
    InputError
        ``FILE:LINE: message`` for a malformed file: bad header or header counts that do not
        match the content, lines not sorted by source then choice, a gap in the choice indices
        of a state, a successor out of range or listed twice in a choice, spaces inside
        brackets, bounds outside [0, 1] or lo > hi, a choice whose lines carry different
        labels, an infeasible choice (sum lo > 1 or sum hi < 1, reported at its first line),
        a malformed ``.lab`` line, or a requested label that the ``.lab`` does not declare.

    Notes
    -----
    Plain probabilities ``p`` read as ``[p,p]``. A state without a choice is absorbing (value 0
    unless goal), as in PRISM; so is a state whose only choice is a sure self-loop. The action
    labels of a DTMC file's lines (PRISM writes the command's action) are not choices: read but
    dropped.
    """
    t0 = time.perf_counter()
    tra = Path(tra_path)
    if not tra.exists():
        raise InputError(tra, "no such file")
    tra_size = regular_file(tra, "PRISM model file")
    lab = tra.with_suffix(".lab")
    if not lab.exists():
        raise InputError(tra, f"the labels file {lab.name} is missing (it must lie beside the "
                         ".tra file)")
    lab_size = regular_file(lab, "labels file")
    _check_claims(tra, tra_size, lab_size, budget)  # from the header alone, before reading
    raw = read_bytes(tra, "PRISM model file")
    data = _parse_tra(tra, raw)
    _check_header_size(tra, data, tra_size + lab_size)
    t1 = time.perf_counter()
    labels, head_line = _parse_lab(lab, data.n_states)
    for role, want in ((option("goal"), goal_label), (option("avoid"), avoid_label)):
        if want is not None and want not in labels:
            raise InputError(lab, f"no label {want!r} ({role}); labels in this file: "
                             + ", ".join(labels), line=head_line)
    none = np.zeros(data.n_states, bool)
    goal = labels[goal_label] if goal_label is not None else none
    avoid = labels[avoid_label] if avoid_label is not None else none
    imdp, names, n_absorbing = _build(tra, data, goal, avoid)
    t2 = time.perf_counter()
    kind = ("i" if _has_intervals(raw) else "") + ("dtmc" if data.dtmc else "mdp")
    return PrismModel(imdp=imdp, action_names=names, labels=labels, path=tra,
                      absorbing=n_absorbing, timings={"parse": t1 - t0, "model": t2 - t1},
                      kind=kind)


_COMMENT_LINE = re.compile(rb"(?m)^[ \t]*#[^\n]*")


def _has_intervals(raw: bytes) -> bool:
    """Whether some probability of a ``.tra`` is written ``[lo,hi]``: a ``[`` outside the
    ``#`` comment lines (a C-speed scan; comment lines are few)."""
    n = raw.count(b"[")
    return n > sum(c.count(b"[") for c in _COMMENT_LINE.findall(raw)) if n else False


#: Bytes of memory per claimed transition and state of a ``.tra`` (read peak measured at about
#: 150 per transition; per state, the reader's arrays and the per-state results a solve of the
#: file holds and writes: about 280 in all on a model of 4e6 states), with the file's own bytes.
READ_BYTES_PER_TRANSITION = 150.0
READ_BYTES_PER_STATE = 300.0
#: Bytes of the file read to find its header (comment lines before it included).
_PEEK = 1 << 16


def _check_claims(path: Path, tra_size: int, lab_size: int, budget: Budget | None) -> None:
    """The header's counts against the files' sizes and the memory ``budget``, before the
    file is read: more states than bytes, more transitions than the lines the file can hold
    (each at least two bytes per field) or counts whose arrays would not fit are refused."""
    with open(path, "rb") as fh:
        head = fh.read(_PEEK)
    m = _FIRST_CONTENT.match(head)
    fields = m.group(1).split() if m else []
    if not 2 <= len(fields) <= 3 or not all(f.isdigit() for f in fields):
        return  # a malformed header: the parser says what is wrong, with its line
    line = head[:m.start(1)].count(b"\n") + 1
    S, T = int(fields[0]), int(fields[-1])
    if S > tra_size + lab_size + 1:
        raise InputError(path, f"header says {S} states, more than the .tra and .lab files can "
                         f"describe ({tra_size + lab_size} bytes)", line=line)
    per_line = 2 * (len(fields) + 1)  # src (choice) dst p, one blank or newline after each
    if T > tra_size // per_line:
        raise InputError(path, f"header says {T} transitions, more than the .tra file can hold "
                         f"({tra_size} bytes, at least {per_line} per transition)", line=line)
    if budget is not None:
        from ..budget import human

        budget.check(f"{path}: read", tra_size + T * READ_BYTES_PER_TRANSITION
                     + S * READ_BYTES_PER_STATE,
                     f"the header's {S} states and {T} transitions, a {human(tra_size)} file")


def _check_header_size(path: Path, d: _Tra, file_bytes: int) -> None:
    """Never trust a header before the content: a state the files neither mention nor label
    costs them no byte, so more states than bytes is a corrupt (or hostile) header, refused
    before anything is sized by it."""
    if d.n_states > file_bytes + 1:
        raise InputError(path, f"header says {d.n_states} states, more than the .tra and .lab "
                         f"files can describe ({file_bytes} bytes)", line=d.header_line)


@dataclass
class _Tra:
    n_states: int
    n_choices: int
    n_transitions: int
    header_line: int
    src: np.ndarray
    choice: np.ndarray
    dst: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    label: np.ndarray  # (T,) code into label_names
    label_names: list[str]  # "" = unlabelled
    line: np.ndarray  # (T,) 1-based line number
    compiled: bool = False  # read by the compiled pass (then checked and pooled by it too)
    # One choice per state (no choice column; n_choices is then the number of sources): the
    # messages speak of states, not of choices.
    dtmc: bool = False


#: First line that is neither blank nor a ``#`` comment (matched in C, whatever the number of
#: comment lines before it).
_FIRST_CONTENT = re.compile(rb"(?:[ \t\r]*(?:#[^\n]*)?\n)*[ \t\r]*([^\n]*)")


def _header_fields(raw: bytes) -> int:
    """Number of blank-separated fields of the header line (2: a Markov chain)."""
    m = _FIRST_CONTENT.match(raw)
    return len(m.group(1).split()) if m else 0


_LINES_PER_CHUNK = 1 << 19


def _parse_tra(path: Path, raw: bytes) -> _Tra:
    """Tokenize and parse a ``.tra`` file: large well-formed files with the compiled fast path
    (:mod:`.prism_fast`), everything else with numpy, in chunks of lines (bounded memory)."""
    buf = np.frombuffer(raw, np.uint8)
    # The compiled pass knows the MDP format only; a 2-number header (a Markov chain, rare and
    # small in practice) is read by numpy, without a wasted compiled attempt.
    if len(raw) >= prism_fast.MIN_BYTES and prism_fast.usable() and _header_fields(raw) != 2:
        fast = prism_fast.parse(buf)
        if fast is not None:
            S, C, T, hline = fast["header"]
            names = [text.decode("utf-8", "replace") for text in fast["label_names"]]
            return _Tra(S, C, T, hline, fast["src"], fast["choice"], fast["dst"], fast["lo"],
                        fast["hi"], fast["label"], names, fast["line"], compiled=True)
    nl = np.flatnonzero(buf == 10)
    line_start = np.concatenate([[0], nl + 1])
    line_end = np.concatenate([nl, [len(buf)]])
    n_lines = len(line_start)
    header: tuple[int, int, int, int] | None = None
    parts: list[tuple[np.ndarray, ...]] = []
    names: dict[bytes, int] = {}
    for a in range(0, n_lines, _LINES_PER_CHUNK):
        b = min(a + _LINES_PER_CHUNK, n_lines)
        chunk = _Chunk(path, raw, buf, line_start, line_end, a, b)
        if len(chunk.lines) == 0:  # blank or comment lines only
            continue
        if header is None:
            header = chunk.header()
        body = chunk.body(names, dtmc=header[1] < 0)
        if body is not None:
            parts.append(body)
    if header is None:
        raise InputError(path, "empty file: expected the header 'states choices transitions'",
                         line=1)
    S, C, T, hline = header
    if parts:
        src, ch, dst, lo, hi, lab, line = (np.concatenate(x) for x in zip(*parts, strict=True))
    else:
        src = ch = dst = lab = line = np.zeros(0, np.int64)
        lo = hi = np.zeros(0)
    dtmc = C < 0
    if dtmc:  # one choice per source: as many choices as runs of equal sources
        C = int(np.count_nonzero(src[1:] != src[:-1])) + 1 if len(src) else 0
    return _Tra(S, C, T, hline, src, ch, dst, lo, hi, lab, _label_names(names), line,
                dtmc=dtmc)


def _label_names(names: dict[bytes, int]) -> list[str]:
    label_names = [""] * len(names)
    for text, code in names.items():
        label_names[code] = text.decode("utf-8", "replace")
    return label_names


def _label_codes(buf: np.ndarray, l_start: np.ndarray, l_len: np.ndarray,
                 names: dict[bytes, int]) -> np.ndarray:
    """Label code of each line (length 0: no label, code of ``b""``). A choice's lines share
    one label, so only the lines where the label text changes need a dictionary look-up."""
    width = max(int(l_len.max(initial=0)), 1)
    texts = _gather(buf, l_start, l_len, width).view(f"S{width}").ravel()
    run = np.ones(len(texts), bool)
    run[1:] = texts[1:] != texts[:-1]
    run_idx = np.flatnonzero(run)
    codes = np.empty(len(run_idx), np.int64)
    for j, label_text in enumerate(texts[run_idx].tolist()):
        codes[j] = names.setdefault(label_text, len(names))
    return codes[np.cumsum(run) - 1]


class _Chunk:
    """Lines ``a..b-1`` of a ``.tra`` file, tokenized.

    The work per byte is a few comparisons; integers are read by ``np.fromstring`` (C) from a
    compacted copy of their fields, and each DISTINCT probability field is read once (built
    models repeat a few thousand intervals millions of times), also by ``np.fromstring``, which
    reads back every double exactly.
    """

    def __init__(self, path, raw, buf, line_start, line_end, a, b):
        self.path, self.raw, self.buf, self.a = path, raw, buf, a
        self.line_start, self.line_end = line_start, line_end
        self.bs = bs = int(line_start[a])
        seg = buf[bs:int(line_end[b - 1])]
        self.n_bytes = n_bytes = len(seg)
        solid = seg > 32  # not blank (space, tab, CR, LF and other control bytes are blank)
        edges = np.flatnonzero(solid[1:] != solid[:-1]) + 1
        if n_bytes and solid[0]:
            edges = np.concatenate([[0], edges])
        if len(edges) % 2:
            edges = np.append(edges, n_bytes)
        self.seg = seg
        self.t_start, self.t_end = edges[0::2] + bs, edges[1::2] + bs  # tokens, file offsets
        first = np.searchsorted(self.t_start, line_start[a:b])  # first token of each line
        self.first = first
        self.count = np.diff(np.append(first, len(self.t_start)))
        # Comment lines (first token starts with '#', as PRISM writes '# Transitions (IMDP)'
        # before the header) count as blank.
        has = self.count > 0
        comment = np.zeros(len(first), bool)
        comment[has] = buf[self.t_start[first[has]]] == ord("#")
        self.count[comment] = 0
        self.lines = np.flatnonzero(self.count)  # non-blank lines, chunk-relative

    def fail(self, i: int, message: str) -> None:
        """Raise the InputError of chunk-relative line ``i``; ``{text}`` = the line."""
        i = int(i)
        text = _line_text(self.raw, self.line_start, self.line_end, self.a + i)
        if _SPACE_IN_BRACKETS.search(text):
            message = ("spaces inside brackets in {text!r}: write intervals as [lo,hi] without "
                       "spaces")
        raise InputError(self.path, message.format(text=text), line=self.a + i + 1)

    def header(self) -> tuple[int, int, int, int]:
        """The first non-blank line (of the file): ``states choices transitions``, or
        ``states transitions`` (a Markov chain: choices returned as -1)."""
        h = int(self.lines[0])
        self.lines = self.lines[1:]
        toks = self.first[h] + np.arange(min(int(self.count[h]), 3))
        text = b" ".join(self.raw[s:e] for s, e in zip(self.t_start[toks].tolist(),
                                                       self.t_end[toks].tolist(), strict=True))
        vals = [int(t) for t in text.split() if re.fullmatch(rb"[0-9]{1,18}", t)]
        if self.count[h] == 2 and len(vals) == 2:
            return vals[0], -1, vals[1], self.a + h + 1
        if self.count[h] != 3 or len(vals) != 3:
            self.fail(h, "bad header: expected 'states choices transitions' (3 integers), got "
                      "{text!r}")
        return vals[0], vals[1], vals[2], self.a + h + 1

    def body(self, names: dict[bytes, int], dtmc: bool = False
             ) -> tuple[np.ndarray, ...] | None:
        """Columns ``src, choice, dst, lo, hi, label code, line number`` of the body lines.

        ``dtmc``: lines ``src dst p [action]`` (choice 0; the action is checked for being one
        field, then dropped: all lines unlabelled)."""
        lines = self.lines
        if len(lines) == 0:
            return None
        k = 2 if dtmc else 3  # integer fields before the probability
        n_tok = self.count[lines]
        bad = (n_tok < k + 1) | (n_tok > k + 2)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            form = ("'src dst [lo,hi] action' (3 or 4 fields)" if dtmc else
                    "'src choice dst [lo,hi] action' (4 or 5 fields)")
            self.fail(lines[i], f"expected {form}, got {int(n_tok[i])} fields: {{text!r}}")
        f0 = self.first[lines]
        ints = self._integers(f0, k)
        lo, hi = self._probabilities(f0 + k)
        lineno = (self.a + lines + 1).astype(np.int64)
        if dtmc:
            labels = self._labels(f0 + k + 1, np.zeros(len(f0), bool), names)
            return ints[:, 0], np.zeros(len(f0), np.int64), ints[:, 1], lo, hi, labels, lineno
        labels = self._labels(f0 + k + 1, n_tok == 5, names)
        return ints[:, 0], ints[:, 1], ints[:, 2], lo, hi, labels, lineno

    def _integers(self, f0: np.ndarray, k: int = 3) -> np.ndarray:
        """(n, k) int64: the first ``k`` fields, from a compacted copy of their bytes."""
        bs, n = self.bs, len(f0)
        i_start = self.t_start[f0] - bs
        i_end = self.t_end[f0 + k - 1] - bs + 1  # keep the blank after the last as a separator
        nxt = np.append(i_start[1:], self.n_bytes)
        keep = np.repeat(np.tile(np.array([True, False]), n),
                         np.stack([i_end - i_start, nxt - i_end], axis=1).ravel())
        keep = np.concatenate([np.zeros(i_start[0], bool), keep])
        values = _fromstring(self.seg[keep], np.int64)
        if len(values) != k * n:
            spans = (self.t_start[f0], self.t_end[f0 + k - 1])
            what = "source, choice and successor state" if k == 3 else "source and successor state"
            self.fail(self.lines[_first_bad(self.raw, *spans, _integer)], "expected "
                      f"non-negative integers for {what}: {{text!r}}")
        return values.reshape(n, k)

    def _probabilities(self, fp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``[lo,hi]`` or ``p`` (read as ``[p,p]``) at tokens ``fp``, each distinct field text
        parsed once."""
        p_start, p_end = self.t_start[fp], self.t_end[fp]
        length = p_end - p_start
        width = -(-int(length.max()) // 8) * 8
        text = _gather(self.buf, p_start, length, width)
        rep, inverse = distinct_rows(text)
        u = text[rep]
        u_len = length[rep]
        # Structure of each distinct field: "[x,y]" (one comma) or a number (no [ ] ,).
        bracket = u[:, 0] == ord("[")
        closed = u[np.arange(len(u)), u_len - 1] == ord("]")
        n_comma = (u == ord(",")).sum(axis=1)
        n_open = (u == ord("[")).sum(axis=1)
        n_close = (u == ord("]")).sum(axis=1)
        ok = np.where(bracket, closed & (n_comma == 1) & (n_open == 1) & (n_close == 1),
                      (n_comma == 0) & (n_open == 0) & (n_close == 0))
        per = np.where(bracket, 2, 1)
        values = None
        if ok.all():
            flat = np.concatenate([u, np.full((len(u), 1), 32, np.uint8)], axis=1)
            flat = flat.tobytes().replace(b"\0", b"").translate(_BLANK_BRACKETS)
            values = _fromstring(np.frombuffer(flat, np.uint8), np.float64)
        if values is None or len(values) != int(per.sum()):
            self.fail(self.lines[_first_bad(self.raw, p_start, p_end, _probability)],
                      "bad probability in {text!r}: expected [lo,hi] (no spaces) or a number")
        at = np.cumsum(per) - per
        return values[at][inverse], values[at + per - 1][inverse]

    def _labels(self, fl: np.ndarray, has: np.ndarray, names: dict[bytes, int]) -> np.ndarray:
        """Label code of each line, the label at token ``fl`` where ``has`` (see
        :func:`_label_codes`)."""
        l_tok = np.where(has, fl, 0)
        l_start = self.t_start[l_tok]
        l_len = np.where(has, self.t_end[l_tok] - l_start, 0)
        return _label_codes(self.buf, l_start, l_len, names)


# "[" followed by whitespace before any "]": a space inside brackets (or an unclosed bracket).
_SPACE_IN_BRACKETS = re.compile(r"\[[^\]\s]*\s")
_BLANK_BRACKETS = bytes.maketrans(b"[],", b"   ")


def _integer(token: str) -> None:
    """Raise ValueError unless ``token`` is a non-negative decimal integer (error path only)."""
    if not re.fullmatch(r"[0-9]{1,18}", token):
        raise ValueError(token)


def _probability(token: str) -> None:
    """Raise ValueError unless ``token`` is ``[lo,hi]`` or a plain number (error path only)."""
    if token.startswith("[") or token.endswith("]") or "," in token:
        inner = token[1:-1].split(",") if token.startswith("[") and token.endswith("]") else []
        if len(inner) != 2:
            raise ValueError(token)
        float(inner[0])
        float(inner[1])
    else:
        float(token)


def _first_bad(raw: bytes, starts: np.ndarray, ends: np.ndarray, check) -> int:
    """Index of the first field span with a token that ``check`` rejects (error path only, so a
    Python loop is fine)."""
    for i, (s, e) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
        try:
            for token in raw[s:e].decode("utf-8", "replace").split():
                check(token)
        except ValueError:
            return i
    return 0  # pragma: no cover


def _fromstring(text: np.ndarray, dtype) -> np.ndarray:
    """Numbers separated by blanks, parsed in C; stops early on malformed text (the caller
    compares the count)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "could not be read to its end"
        try:
            return np.fromstring(text.astype(np.uint8, copy=False).tobytes(), dtype=dtype,
                                 sep=" ")
        except ValueError:
            return np.zeros(0, dtype)


def _line_text(raw: bytes, line_start: np.ndarray, line_end: np.ndarray, i: int) -> str:
    return raw[int(line_start[i]):int(line_end[i])].decode("utf-8", "replace").strip()


def _gather(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, width: int
            ) -> np.ndarray:
    """(n, width) uint8: the bytes of each token (``lengths <= width``), zero past its end."""
    n = len(starts)
    out = np.zeros((n, width), np.uint8)
    if n == 0:
        return out
    limit = len(buf) - width
    inside = starts <= limit
    if limit >= 0:
        out[inside] = sliding_window_view(buf, width)[starts[inside]]
    for i in np.flatnonzero(~inside).tolist():  # tokens within `width` bytes of the file end
        piece = buf[starts[i]:starts[i] + width]
        out[i, :len(piece)] = piece
    out[np.arange(width)[None, :] >= lengths[:, None]] = 0
    return out


_LAB_HEAD = re.compile(r'\s*(\d+)="([^"]*)"')


def _parse_lab(path: Path, n_states: int) -> tuple[dict[str, np.ndarray], int]:
    """``0="init" 1="goal" ...`` then ``state: idx idx ...`` lines (one Python step per state
    line: a .lab has at most one line per state). Lines starting with ``#`` are comments (PRISM
    writes ``# Labels`` first). Returns the label masks and the line of the declarations."""
    lines = [(no, text) for no, text in enumerate(
        path.read_text(errors="replace").splitlines(), start=1)
        if not text.lstrip().startswith("#")]
    head_no = lines[0][0] if lines else 1
    if not lines or not lines[0][1].strip():
        raise InputError(path, "empty labels file: expected a first line like "
                         '0="init" 1="goal"', line=head_no)
    head = lines[0][1]
    items = _LAB_HEAD.findall(head)
    if not items or _LAB_HEAD.sub("", head).strip():
        raise InputError(path, f'bad label declarations {head.strip()!r}: expected 0="init" '
                         '1="goal" ...', line=head_no)
    by_index: dict[int, str] = {}
    for idx, name in items:
        if int(idx) in by_index or name in by_index.values():
            raise InputError(path, f"label {name!r} / index {idx} declared twice", line=head_no)
        by_index[int(idx)] = name
    masks = {name: np.zeros(n_states, bool) for name in by_index.values()}
    if _lab_body_fast(lines[1:], n_states, by_index, masks):
        return masks, head_no
    for no, text in lines[1:]:
        if not text.strip():
            continue
        state, sep, rest = text.partition(":")
        try:
            s = int(state)
            idxs = [int(v) for v in rest.split()]
        except ValueError:
            s, idxs = -1, []
        if not sep or s < 0:
            raise InputError(path, f"expected 'state: label-index ...', got {text.strip()!r}",
                             line=no)
        if s >= n_states:
            raise InputError(path, f"state {s} out of range: the .tra file has {n_states} "
                             "states", line=no)
        for v in idxs:
            if v not in by_index:
                raise InputError(path, f"label index {v} is not declared on line 1", line=no)
            masks[by_index[v]][s] = True
    return masks, head_no


_LAB_BODY = re.compile(rb"(?:[ \t\r]*\d{1,18}:(?:[ \t\r]+\d{1,18})*[ \t\r]*\n)*")


def _lab_body_fast(lines: list[tuple[int, str]], n_states: int, by_index: dict[int, str],
                   masks: dict[str, np.ndarray]) -> bool:
    """The ``state: idx ...`` lines of a well-formed ``.lab``, with numpy: fills ``masks`` and
    returns True, or returns False (masks untouched) when any line is blank, malformed or out of
    range, for the line-by-line reader to report."""
    body = "".join(text + "\n" for _, text in lines).encode()
    if not _LAB_BODY.fullmatch(body):
        return False
    if not body:
        return True
    buf = np.frombuffer(body, np.uint8)
    digit = (buf >= 48) & (buf <= 57)
    run_start = digit.copy()
    run_start[1:] &= ~digit[:-1]
    n_before = np.cumsum(run_start)  # integers started up to each byte
    values = _fromstring(np.where(buf == ord(":"), 32, buf).astype(np.uint8), np.int64)
    if len(values) != int(n_before[-1]):  # pragma: no cover - the regex vouches for it
        return False
    state_at = n_before[np.flatnonzero(buf == ord(":"))] - 1  # index of each line's state
    is_state = np.zeros(len(values), bool)
    is_state[state_at] = True
    owner = values[state_at][np.cumsum(is_state) - 1]  # the state of every integer
    idx, state = values[~is_state], owner[~is_state]
    declared = np.array(sorted(by_index), np.int64)
    if len(state_at) and values[state_at].max() >= n_states or not np.isin(idx, declared).all():
        return False
    for index, name in by_index.items():
        masks[name][state[idx == index]] = True
    return True


_OWN_LABEL = re.compile(r"a(0|[1-9][0-9]{0,17})")


def _group_checks(d: _Tra, S: int) -> tuple:
    """Per-line checks of the columns and the choices (groups of lines with one source and
    choice index), with numpy.

    Returns
    -------
    first : (6,) int64
        Index of the first line failing each check (T if none): source out of range, successor
        out of range, not sorted, choice index gap, label differing from the choice's first
        line, bounds not an interval inside [0, 1].
    n_groups : int
    g_start : (n_groups,) int64
        First line of each choice.
    slo, shi : (n_groups,) float64
        Sums of the lower and upper bounds of each choice (in line order).
    dst_sorted : bool
        Successors strictly increasing within every choice.
    """
    src, ch, dst, lo, hi, T = d.src, d.choice, d.dst, d.lo, d.hi, len(d.src)

    def at(mask: np.ndarray) -> int:
        return int(np.argmax(mask)) if mask.any() else T

    new_src = np.ones(T, bool)
    new_src[1:] = src[1:] != src[:-1]
    down = np.zeros(T, bool)
    down[1:] = (src[1:] < src[:-1]) | (~new_src[1:] & (ch[1:] < ch[:-1]))
    new_group = new_src.copy()
    new_group[1:] |= ch[1:] != ch[:-1]
    g_start = np.flatnonzero(new_group)
    group = np.cumsum(new_group) - 1
    n_groups = len(g_start)
    g_src, g_ch = src[g_start], ch[g_start]
    expect = np.zeros(n_groups, np.int64)
    if n_groups > 1:
        expect[1:] = np.where(g_src[1:] == g_src[:-1], g_ch[:-1] + 1, 0)
    gap = (g_ch != expect) & ~down[g_start]
    rising = np.ones(T, bool)
    rising[1:] = new_group[1:] | (dst[1:] > dst[:-1])
    first = np.array([
        at((src >= S) | (src < 0)), at((dst >= S) | (dst < 0)), at(down),
        int(g_start[np.argmax(gap)]) if gap.any() else T,
        at(d.label != d.label[g_start][group]),
        at(~np.isfinite(lo) | ~np.isfinite(hi) | (lo < 0) | (hi > 1) | (lo > hi))], np.int64)
    slo = np.bincount(group, lo, minlength=n_groups)
    shi = np.bincount(group, hi, minlength=n_groups)
    return first, n_groups, g_start, slo, shi, bool(rising.all())


def _build(path: Path, d: _Tra, goal: np.ndarray, avoid: np.ndarray
           ) -> tuple[IMDP, dict[int, str], int]:
    """Validate the parsed columns and turn them into an IMDP."""
    S = d.n_states
    checks = prism_fast.group_check(d, S) if d.compiled else _group_checks(d, S)
    group = _validate(path, d, *checks)
    _, _, g_start, _, _, dst_sorted = checks
    return _to_imdp(path, d, g_start, dst_sorted, group, goal, avoid)


def _validate(path: Path, d: _Tra, first_at: np.ndarray, n_groups: int, g_start: np.ndarray,
              slo: np.ndarray, shi: np.ndarray, dst_sorted: bool) -> np.ndarray | None:
    """Raise :class:`InputError` for the first line (in file order) that fails a check of
    :func:`_group_checks` (whose results these are), a duplicate successor or an infeasible
    choice; returns the choice of every line when finding duplicates needed it (else None)."""
    S, T = d.n_states, len(d.src)
    src, ch, dst, lo, hi, line = d.src, d.choice, d.dst, d.lo, d.hi, d.line
    g_src, g_ch = src[g_start], ch[g_start]

    def group_of(i: int) -> int:
        return int(np.searchsorted(g_start, i, side="right")) - 1

    errors: list[tuple[int, str]] = []

    def first(i: int, message) -> None:
        if i < T:
            errors.append((int(line[i]), message(int(i))))

    if T != d.n_transitions:
        errors.append((d.header_line, f"header says {d.n_transitions} transitions, the file "
                       f"has {T} transition lines"))
    f_src, f_dst, f_down, f_gap, f_label, f_bound = first_at.tolist()
    first(f_src, lambda i: f"source state {src[i]} out of range 0..{S - 1} "
          f"(header: {S} states)")
    first(f_dst, lambda i: f"successor state {dst[i]} out of range 0..{S - 1} "
          f"(header: {S} states)")
    if d.dtmc:
        first(f_down, lambda i: f"lines are not sorted by source state: '{src[i]} ...' after "
              f"'{src[i - 1]} ...'")
    else:
        first(f_down, lambda i: f"lines are not sorted by source state then choice: '{src[i]} "
              f"{ch[i]} ...' after '{src[i - 1]} {ch[i - 1]} ...'")
    if n_groups != d.n_choices:
        errors.append((d.header_line, f"header says {d.n_choices} choices, the file has "
                       f"{n_groups}"))

    def expected(i: int) -> int:
        g = group_of(i)
        return int(g_ch[g - 1]) + 1 if g > 0 and g_src[g - 1] == g_src[g] else 0

    first(f_gap, lambda i: f"choice index gap: state {src[i]} has choice {ch[i]}, expected "
          f"{expected(i)}")
    first(f_label, lambda i: f"action label {d.label_names[d.label[i]]!r} differs from the "
          f"choice's first line ({d.label_names[d.label[g_start[group_of(i)]]]!r})")
    group = None
    if not dst_sorted:  # successors are usually listed in increasing order: sort only if not
        group = np.repeat(np.arange(n_groups), np.diff(np.append(g_start, T)))
        order = np.lexsort((dst, group))
        same = (group[order][1:] == group[order][:-1]) & (dst[order][1:] == dst[order][:-1])
        dup = np.zeros(T, bool)
        dup[order[1:][same]] = True
        first(int(np.argmax(dup)) if dup.any() else T, lambda i: f"successor {dst[i]} listed "
              "twice " + (f"for state {src[i]}" if d.dtmc else
                          f"in choice {ch[i]} of state {src[i]}"))
    first(f_bound, lambda i: f"bounds [{float(lo[i])!r},{float(hi[i])!r}] are not an interval "
          "inside [0, 1] " + ("(lower bound > upper bound)" if lo[i] > hi[i] else
                              "(negative bound)" if min(lo[i], hi[i]) < 0 else "(bound > 1)"))
    if not errors:
        bad = (slo > 1 + FEASIBILITY_TOL) | (shi < 1 - FEASIBILITY_TOL)
        first(int(g_start[np.argmax(bad)]) if bad.any() else T, lambda i: (
              "" if d.dtmc else f"choice {ch[i]} of ") + (
              f"state {src[i]} is infeasible: sum of lower bounds {slo[group_of(i)]:.12g}, "
              f"sum of upper bounds {shi[group_of(i)]:.12g} (need sum lo <= 1 <= sum hi)"))
    if errors:
        at, message = min(errors, key=lambda e: e[0])
        raise InputError(path, message, line=at)
    return group


def _to_imdp(path: Path, d: _Tra, g_start: np.ndarray, dst_sorted: bool,
             group: np.ndarray | None, goal: np.ndarray, avoid: np.ndarray
             ) -> tuple[IMDP, dict[int, str], int]:
    """The IMDP of validated columns (choices sorted by action id, successors by state), the
    action labels and the number of absorbing self-loop choices dropped."""
    S, T, n_groups = d.n_states, len(d.src), len(g_start)
    src, ch, dst, lo, hi = d.src, d.choice, d.dst, d.lo, d.hi
    g_src, g_ch = src[g_start], ch[g_start]
    # A state whose only choice is one sure self-loop is absorbing: drop that choice.
    g_len = np.diff(np.append(g_start, T))
    only = np.ones(n_groups, bool)
    if n_groups > 1:
        only[:-1] = g_src[1:] != g_src[:-1]
    only &= g_ch == 0
    e0 = g_start
    loop = only & (g_len == 1) & (dst[e0] == g_src) & (lo[e0] == 1.0) & (hi[e0] == 1.0)
    g_label = d.label[g_start]
    if loop.any():
        keep = np.flatnonzero(~loop)
        k_src, k_ch, k_label, k_len = g_src[keep], g_ch[keep], g_label[keep], g_len[keep]
    else:
        keep = None
        k_src, k_ch, k_label, k_len = g_src, g_ch, g_label, g_len
    names, ids = _action_ids(d, k_src, k_ch, k_label)
    corder = np.lexsort((ids, k_src))  # choices of a state sorted by action id
    C = len(k_src)
    in_order = bool(np.all(corder[1:] > corder[:-1]))
    if keep is None and in_order and dst_sorted:
        e_dst, e_lo, e_hi = dst, lo, hi  # already in (choice, successor) order
        row_len = g_len
    else:
        if group is None:
            group = np.repeat(np.arange(n_groups), g_len)
        pos = np.full(n_groups, -1, np.int64)
        pos[(keep if keep is not None else np.arange(n_groups))[corder]] = np.arange(C)
        e_choice = pos[group]
        e_keep = np.flatnonzero(e_choice >= 0)
        if dst_sorted and in_order:
            e_idx = e_keep
        else:
            e_idx = e_keep[np.lexsort((dst[e_keep], e_choice[e_keep]))]
        e_dst, e_lo, e_hi = dst[e_idx], lo[e_idx], hi[e_idx]
        row_len = k_len[corder]
    state_ptr = np.zeros(S + 1, np.int64)
    np.cumsum(np.bincount(k_src, minlength=S), out=state_ptr[1:])
    row_ptr = np.zeros(C + 1, np.int64)
    np.cumsum(row_len, out=row_ptr[1:])
    choice_row, row_ptr, cols, plo, phi = pool_rows(row_ptr, e_dst, e_lo, e_hi,
                                                    compiled=d.compiled)
    try:
        imdp = IMDP(state_ptr=state_ptr, choice_action=ids[corder], choice_row=choice_row,
                    row_ptr=row_ptr, cols=cols, lo=plo, hi=phi, goal=goal, avoid=avoid)
    except ModelError as exc:  # pragma: no cover - the checks above cover the invariants
        raise InputError(path, str(exc)) from None
    return imdp, names, int(loop.sum())


def _action_ids(d: _Tra, k_src: np.ndarray, k_ch: np.ndarray, k_label: np.ndarray
                ) -> tuple[dict[int, str], np.ndarray]:
    """Action id of each kept choice and the id -> label map (see :class:`PrismModel`)."""
    rep = np.zeros(len(k_src), bool)  # a label already used by an earlier choice of the state
    if len(k_src):
        key = np.lexsort((np.arange(len(k_src)), k_label, k_src))
        rep[key[1:]] = (k_src[key][1:] == k_src[key][:-1]) & (k_label[key][1:] ==
                                                             k_label[key][:-1])
    unlabelled = d.label_names.index("") if "" in d.label_names else -1
    fast = None
    if not rep.any() and not np.any(k_label == unlabelled):
        # Every choice named by its label: work on the label codes, not on strings.
        codes, first_at, inverse = np.unique(k_label, return_index=True, return_inverse=True)
        texts = [d.label_names[c] for c in codes.tolist()]
        if len(set(texts)) == len(texts):  # (two byte strings may decode alike)
            order = np.array(sorted(range(len(texts)), key=texts.__getitem__), np.int64)
            rank = np.empty(len(order), np.int64)
            rank[order] = np.arange(len(order))
            uniq = np.array([texts[o] for o in order.tolist()], dtype=str)
            fast = uniq, first_at[order], rank[inverse.ravel()]
    if fast is not None:
        uniq, first_at, inverse = fast
    else:
        texts = np.array(d.label_names + [""], dtype=object)
        name = texts[k_label].astype(object)
        # Disambiguate unlabelled choices and labels repeated within a state (rare: Python).
        unl = np.flatnonzero(name == "")
        for i in unl.tolist():
            name[i] = f"#{k_ch[i]}"
        rep[unl] = False
        for i in np.flatnonzero(rep).tolist():
            name[i] = f"{name[i]}#{k_ch[i]}"
        uniq, first_at, inverse = np.unique(name.astype(str), return_index=True,
                                            return_inverse=True)
        inverse = inverse.ravel()
    own = [_OWN_LABEL.fullmatch(u) for u in uniq.tolist()]
    if len(uniq) and all(own):
        id_of = np.array([int(m.group(1)) for m in own], np.int64)
    else:
        id_of = np.empty(len(uniq), np.int64)
        id_of[np.argsort(first_at, kind="stable")] = np.arange(len(uniq))
    names = {int(i): str(u) for i, u in zip(id_of.tolist(), uniq.tolist(), strict=True)}
    return names, id_of[inverse]


def pool_rows(row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray, *,
              compiled: bool = False) -> tuple[np.ndarray, ...]:
    """Share identical rows (same successors and bounds, bit for bit).

    Parameters
    ----------
    row_ptr : (R+1,), cols, lo, hi : (T,)
        One row per choice.
    compiled : bool
        Hash the rows with the compiled kernel (:func:`.prism_fast.row_hashes`; numba).

    Returns
    -------
    choice_row : (R,) int64
        Pooled row of each input row.
    row_ptr, cols, lo, hi
        The pool, rows in order of first use (the inputs themselves when no row repeats).
    """
    R = len(row_ptr) - 1
    if R == 0:
        return np.zeros(0, np.int64), row_ptr, cols, lo, hi
    lens = np.diff(row_ptr)
    if compiled:
        row_hash = prism_fast.row_hashes(row_ptr, cols, lo, hi)
    else:
        pos = np.arange(len(cols), dtype=np.int64) - np.repeat(row_ptr[:-1], lens)
        with np.errstate(over="ignore"):
            h = _mix(cols.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
                     + lo.view(np.uint64) * np.uint64(0x243F6A8885A308D3)
                     + (hi.view(np.uint64) ^ np.uint64(0x13198A2E03707344))
                     + pos.astype(np.uint64) * np.uint64(0xA4093822299F31D0))
            row_hash = np.add.reduceat(h, row_ptr[:-1]) ^ _mix(lens.astype(np.uint64))
    _, first_at, inverse = np.unique(row_hash, return_index=True, return_inverse=True)
    rep = first_at[inverse.ravel()]
    # Confirm each row equals its representative (a hash collision keeps the row separate).
    check = np.flatnonzero(rep != np.arange(R))
    if len(check):
        same_len = lens[check] == lens[rep[check]]
        check_ok = check[same_len]
        a = ranges(row_ptr[check_ok], lens[check_ok])
        b = ranges(row_ptr[rep[check_ok]], lens[check_ok])
        eq = (cols[a] == cols[b]) & (lo[a] == lo[b]) & (hi[a] == hi[b])
        seg = np.cumsum(lens[check_ok]) - lens[check_ok]
        row_eq = np.logical_and.reduceat(eq, seg) if len(eq) else np.zeros(0, bool)
        mismatch = np.concatenate([check[~same_len], check_ok[~row_eq]])
        rep[mismatch] = mismatch
    reps = np.flatnonzero(rep == np.arange(R))
    if len(reps) == R:  # nothing shared
        return np.arange(R, dtype=np.int64), row_ptr, cols, lo, hi
    new_index = np.full(R, -1, np.int64)
    new_index[reps] = np.arange(len(reps))
    choice_row = new_index[rep]
    idx = ranges(row_ptr[reps], lens[reps])
    new_ptr = np.zeros(len(reps) + 1, np.int64)
    np.cumsum(lens[reps], out=new_ptr[1:])
    return choice_row, new_ptr, cols[idx], lo[idx], hi[idx]


def distinct_rows(text: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of a (n, width) uint8 text table, width a multiple of 8: ``rep`` (u,)
    the first row of each, ``inverse`` (n,) each row's distinct index. Rows are hashed 8 bytes
    at a time; a hash collision (checked) falls back to every row its own."""
    n = len(text)
    words = text.view(np.uint64)  # (n, width / 8)
    h = np.zeros(n, np.uint64)
    with np.errstate(over="ignore"):
        for j in range(words.shape[1]):
            h = _mix(h ^ words[:, j] ^ np.uint64(j))
    _, rep, inverse = np.unique(h, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    if not np.array_equal(words, words[rep[inverse]]):  # a hash collision: no sharing
        rep, inverse = np.arange(n), np.arange(n)
    return rep, inverse


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser (uint64, wrapping)."""
    x = x ^ (x >> np.uint64(30))
    x = x * np.uint64(0xBF58476D1CE4E5B9)
    x = x ^ (x >> np.uint64(27))
    x = x * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


