"""LTLf over region names: parser, direct semantics on finite traces, and translation to a DFA
by formula progression.

Syntax (lowest precedence first): ``<->``, ``->``, ``|``, ``&``, the binary temporal operators
``U`` (until), ``R`` (release), ``W`` (weak until) (right-associative), then the unary ``!``,
``X`` (strong next), ``N`` (weak next), ``F`` (eventually), ``G`` (always); atoms are region
names (identifiers that are not one of the operator letters), ``true`` and ``false``;
parentheses group. ``~``, ``&&``, ``||``, ``=>`` and ``<=>`` are accepted as synonyms.

Semantics: LTL on finite, non-empty traces (De Giacomo & Vardi 2013): ``X f`` needs a next
position, ``N f`` holds at the last position; ``G f`` holds at the last position iff ``f`` does.

Translation: the formula is put in negation normal form, and a DFA state is the *obligation* left
for the rest of the trace: a positive boolean combination, in canonical DNF (sets of clauses with
absorption), of ``X g`` / ``N g`` literals over sub-formulas ``g``. Reading a letter progresses
every literal's formula through that letter; a state accepts (the trace may end here) iff one
clause has weak-next literals only. The reachable states over every letter ``2^atoms`` form the
DFA, which is then minimized (Moore's partition refinement) and numbered in breadth-first order.

Hostile input is refused before it can exhaust the stack or the machine: a formula of more than
:data:`MAX_LENGTH` characters, nested deeper than :data:`MAX_DEPTH` levels (parentheses, or
operators inside operators) or of more than :data:`MAX_SIZE` nodes once ``F``, ``G``, ``W``,
``->`` and ``<->`` are expanded, is a :class:`FormulaError`; a translation over more than
:data:`MAX_ATOMS` atoms, to more than :data:`MAX_STATES` states or of more than :data:`MAX_WORK`
elementary steps (e.g. ``F r1 & ... & F r12``: 2^12 states x 2^12 letters) a ``ValueError``.
"""

from __future__ import annotations

import re
from collections import deque
from dataclasses import dataclass

import numpy as np

#: Longest formula text accepted (characters).
MAX_LENGTH = 10000
#: Deepest nesting accepted: brackets, or operators inside operators (the parser and every walk
#: of the tree recurse once per level).
MAX_DEPTH = 100
#: Most nodes of a parsed formula (its tree with ``F``, ``G``, ``W``, ``->``, ``<->`` expanded).
MAX_SIZE = 10000
#: Most atoms of an automaton: its letters are the 2^atoms valuations.
MAX_ATOMS = 16
#: Most states of an automaton (translated, or given explicitly).
MAX_STATES = 1000
#: Most entries of an automaton's transition table (states x 2^atoms letters).
MAX_TABLE = 1 << 20
#: Most elementary steps of one translation (progressions and clause comparisons), a few seconds.
MAX_WORK = 1_000_000

#: Operator letters (not usable as region names).
KEYWORDS = frozenset({"U", "R", "W", "X", "N", "F", "G", "true", "false"})

_TOKEN = re.compile(r"\s*(?:(<->|<=>|->|=>|&&|\|\||[!~&|()])|([A-Za-z_][A-Za-z0-9_]*))")


class FormulaError(ValueError):
    """A malformed formula; ``pos`` is the 0-based character position of the problem (None: the
    formula as a whole, e.g. too long)."""

    def __init__(self, text: str, pos: int | None, what: str):
        self.text, self.pos, self.what = text, pos, what
        super().__init__(what if pos is None else f"{what} at position {pos}")


# AST: ("true",), ("false",), ("ap", name), ("not", f), ("and", a, b), ("or", a, b),
# ("X", f), ("N", f), ("U", a, b), ("R", a, b); F, G, W, ->, <-> are expanded while parsing.
TRUE, FALSE = ("true",), ("false",)


def parse(text: str) -> tuple:
    """Parse an LTLf formula; raises :class:`FormulaError` with the position of the problem
    (also for a formula longer than :data:`MAX_LENGTH`, deeper than :data:`MAX_DEPTH` or larger
    than :data:`MAX_SIZE`)."""
    if len(text) > MAX_LENGTH:
        raise FormulaError(text, None, f"longer than {MAX_LENGTH} characters")
    tokens: list[tuple[str, int]] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            if text[pos:].strip() == "":
                break
            bad = pos + len(text[pos:]) - len(text[pos:].lstrip())
            raise FormulaError(text, bad, f"unexpected character {text[bad]!r}")
        tok = m.group(1) or m.group(2)
        tokens.append((tok, m.start(1) if m.group(1) else m.start(2)))
        pos = m.end()
    depth = 0
    for tok, at in tokens:  # brackets first: the parser recurses at each one
        depth += (tok == "(") - (tok == ")")
        if depth > MAX_DEPTH:
            raise FormulaError(text, at, f"nested deeper than {MAX_DEPTH} levels")
    p = _Parser(text, tokens)
    f = p.iff()
    if p.i < len(tokens):
        tok, at = tokens[p.i]
        raise FormulaError(text, at, f"unexpected {tok!r}")
    return f


class _Parser:
    """Recursive descent; every recursion (brackets, prefix operators, right-associative ones)
    and every node built is checked against MAX_DEPTH (and the tree against MAX_SIZE), so
    neither the parse nor a later walk of the tree can exhaust the stack."""

    def __init__(self, text: str, tokens: list[tuple[str, int]]):
        self.text, self.tokens, self.i = text, tokens, 0
        self.level = 0
        self._shape: dict[int, tuple[int, int, tuple]] = {}  # id -> (depth, size, node)

    def nested(self, at: int):
        """Enter one level of recursion (a context manager), refused beyond MAX_DEPTH."""
        return _Level(self, at)

    def node(self, built: tuple, at: int) -> tuple:
        """Record the depth and size of a new node, refusing it beyond MAX_DEPTH / MAX_SIZE."""
        depth, size = 1, 1
        for c in built[1:]:
            if isinstance(c, tuple):
                d, z, _ = self._shape.get(id(c), (1, 1, c))
                depth, size = max(depth, d + 1), size + z
        if depth > MAX_DEPTH:
            raise FormulaError(self.text, at, f"nested deeper than {MAX_DEPTH} levels")
        if size > MAX_SIZE:
            raise FormulaError(self.text, at, f"more than {MAX_SIZE} nodes once expanded")
        self._shape[id(built)] = (depth, size, built)  # keeps the node alive: ids stay unique
        return built

    def peek(self) -> str | None:
        return self.tokens[self.i][0] if self.i < len(self.tokens) else None

    def take(self) -> tuple[str, int]:
        if self.i >= len(self.tokens):
            raise FormulaError(self.text, len(self.text), "unexpected end of formula")
        self.i += 1
        return self.tokens[self.i - 1]

    def iff(self) -> tuple:
        a = self.implies()
        while self.peek() in ("<->", "<=>"):
            _, at = self.take()
            b = self.implies()
            n = self.node
            a = n(("or", n(("and", a, b), at), n(("and", n(("not", a), at), n(("not", b), at)),
                                                  at)), at)
        return a

    def implies(self) -> tuple:
        a = self.disj()
        if self.peek() in ("->", "=>"):
            _, at = self.take()
            with self.nested(at):
                b = self.implies()
            return self.node(("or", self.node(("not", a), at), b), at)
        return a

    def disj(self) -> tuple:
        a = self.conj()
        while self.peek() in ("|", "||"):
            _, at = self.take()
            a = self.node(("or", a, self.conj()), at)
        return a

    def conj(self) -> tuple:
        a = self.binary()
        while self.peek() in ("&", "&&"):
            _, at = self.take()
            a = self.node(("and", a, self.binary()), at)
        return a

    def binary(self) -> tuple:
        a = self.unary()
        op = self.peek()
        if op in ("U", "R", "W"):
            _, at = self.take()
            with self.nested(at):
                b = self.binary()
            if op == "W":  # a W b == b R (b | a)
                return self.node(("R", b, self.node(("or", b, a), at)), at)
            return self.node((op, a, b), at)
        return a

    def unary(self) -> tuple:
        tok, at = self.take()
        if tok in ("!", "~", "X", "N", "F", "G"):
            with self.nested(at):
                f = self.unary()
            built = {"F": ("U", TRUE, f), "G": ("R", FALSE, f)}.get(
                tok, ("not" if tok in ("!", "~") else tok, f))
            return self.node(built, at)
        if tok == "(":
            with self.nested(at):
                f = self.iff()
            close, where = (self.tokens[self.i] if self.i < len(self.tokens)
                            else (None, len(self.text)))
            if close != ")":
                raise FormulaError(self.text, where, "expected ')'")
            self.i += 1
            return f
        if tok == "true":
            return TRUE
        if tok == "false":
            return FALSE
        if tok in KEYWORDS or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", tok):
            raise FormulaError(self.text, at, f"expected a region name or '(', got {tok!r}")
        return ("ap", tok)


class _Level:
    """One level of the parser's recursion (see :meth:`_Parser.nested`)."""

    def __init__(self, parser: _Parser, at: int):
        self.parser, self.at = parser, at

    def __enter__(self) -> None:
        self.parser.level += 1
        if self.parser.level > MAX_DEPTH:
            raise FormulaError(self.parser.text, self.at, f"nested deeper than {MAX_DEPTH} levels")

    def __exit__(self, *exc: object) -> None:
        self.parser.level -= 1


def atoms(f: tuple) -> list[str]:
    """Region names used by a formula, sorted."""
    out: set[str] = set()

    def walk(g: tuple) -> None:
        if g[0] == "ap":
            out.add(g[1])
        for sub in g[1:]:
            if isinstance(sub, tuple):
                walk(sub)
    walk(f)
    return sorted(out)


def holds(f: tuple, trace: list[frozenset], i: int = 0) -> bool:
    """Direct LTLf semantics: does ``trace[i:]`` satisfy ``f`` (``trace``: sets of atoms)?"""
    n = len(trace)
    op = f[0]
    if op == "true":
        return True
    if op == "false":
        return False
    if op == "ap":
        return f[1] in trace[i]
    if op == "not":
        return not holds(f[1], trace, i)
    if op == "and":
        return holds(f[1], trace, i) and holds(f[2], trace, i)
    if op == "or":
        return holds(f[1], trace, i) or holds(f[2], trace, i)
    if op == "X":
        return i + 1 < n and holds(f[1], trace, i + 1)
    if op == "N":
        return i + 1 >= n or holds(f[1], trace, i + 1)
    if op == "U":
        for j in range(i, n):
            if holds(f[2], trace, j):
                return True
            if not holds(f[1], trace, j):
                return False
        return False
    if op == "R":
        for j in range(i, n):
            if not holds(f[2], trace, j):
                return False
            if holds(f[1], trace, j):
                return True
        return True
    raise AssertionError(op)  # pragma: no cover


def nnf(f: tuple, neg: bool = False) -> tuple:
    """Negation normal form: negations only on atoms (``("nap", name)``)."""
    op = f[0]
    if op == "true":
        return FALSE if neg else TRUE
    if op == "false":
        return TRUE if neg else FALSE
    if op == "ap":
        return ("nap", f[1]) if neg else f
    if op == "not":
        return nnf(f[1], not neg)
    if op in ("and", "or"):
        dual = {"and": "or", "or": "and"}[op] if neg else op
        return (dual, nnf(f[1], neg), nnf(f[2], neg))
    if op in ("X", "N"):
        return ({"X": "N", "N": "X"}[op] if neg else op, nnf(f[1], neg))
    if op in ("U", "R"):
        return ({"U": "R", "R": "U"}[op] if neg else op, nnf(f[1], neg), nnf(f[2], neg))
    raise AssertionError(op)  # pragma: no cover


# Obligations: frozenset of clauses, a clause a frozenset of ("X"|"N", formula) literals.
_TOP = frozenset({frozenset()})
_BOT: frozenset = frozenset()


#: Elementary steps of the translation under way (progressions, clause comparisons): what
#: :func:`to_dfa` holds against MAX_WORK.
_WORK = [0]


def _absorb(clauses: set) -> frozenset:
    cl = sorted(clauses, key=len)
    keep: list[frozenset] = []
    for c in cl:
        if not any(k <= c for k in keep):
            keep.append(c)
    _WORK[0] += len(cl) * (len(keep) + 1)
    return frozenset(keep)


def _or(a: frozenset, b: frozenset) -> frozenset:
    return _absorb(set(a) | set(b))


def _and(a: frozenset, b: frozenset) -> frozenset:
    return _absorb({x | y for x in a for y in b})


def _prog(f: tuple, letter: frozenset) -> frozenset:
    """What ``f`` (NNF) at the current position leaves for the rest, after reading ``letter``."""
    _WORK[0] += 1
    op = f[0]
    if op == "true":
        return _TOP
    if op == "false":
        return _BOT
    if op == "ap":
        return _TOP if f[1] in letter else _BOT
    if op == "nap":
        return _BOT if f[1] in letter else _TOP
    if op == "and":
        return _and(_prog(f[1], letter), _prog(f[2], letter))
    if op == "or":
        return _or(_prog(f[1], letter), _prog(f[2], letter))
    if op in ("X", "N"):
        return frozenset({frozenset({(op, f[1])})})
    if op == "U":
        return _or(_prog(f[2], letter),
                   _and(_prog(f[1], letter), frozenset({frozenset({("X", f)})})))
    if op == "R":
        return _and(_prog(f[2], letter),
                    _or(_prog(f[1], letter), frozenset({frozenset({("N", f)})})))
    raise AssertionError(op)  # pragma: no cover


def _step(state: frozenset, letter: frozenset) -> frozenset:
    out: frozenset = _BOT
    for clause in state:
        acc = _TOP
        for _, g in clause:
            acc = _and(acc, _prog(g, letter))
            if not acc:
                break
        out = _or(out, acc)
    return out


def _accepting(state: frozenset) -> bool:
    return any(all(kind == "N" for kind, _ in clause) for clause in state)


@dataclass(frozen=True, eq=False)
class DFA:
    """A complete deterministic automaton over the letters ``2^atoms``.

    Parameters
    ----------
    atoms : tuple of str
        Region names; letter ``l`` has atom ``i`` true iff bit ``i`` of ``l`` is set.
    delta : (Q, 2^len(atoms)) int64
        Successor of each state on each letter.
    initial : int
    accepting : (Q,) bool
    names : tuple of str
        A name per state (for reports and the controller file).
    """

    atoms: tuple[str, ...]
    delta: np.ndarray
    initial: int
    accepting: np.ndarray
    names: tuple[str, ...]

    @property
    def n_states(self) -> int:
        return len(self.accepting)

    def letter(self, true_atoms: frozenset | set) -> int:
        return sum(1 << i for i, a in enumerate(self.atoms) if a in true_atoms)

    def run(self, trace: list) -> int:
        """State after reading a word (sets of atoms), from the initial state."""
        q = self.initial
        for letter in trace:
            q = int(self.delta[q, self.letter(letter)])
        return q

    def accepts(self, trace: list) -> bool:
        return bool(self.accepting[self.run(trace)])

    def live(self) -> np.ndarray:
        """(Q,) bool: states from which an accepting state is reachable."""
        live = self.accepting.copy()
        while True:
            new = live | live[self.delta].any(axis=1)
            if np.array_equal(new, live):
                return live
            live = new

    def to_dict(self) -> dict:
        return {"atoms": list(self.atoms), "states": list(self.names), "initial": self.initial,
                "accepting": self.accepting.tolist(), "delta": self.delta.tolist()}


def minimize(delta: np.ndarray, accepting: np.ndarray, initial: int
             ) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """Moore minimization of the reachable part; states renumbered breadth-first from the
    initial one. Returns ``(delta, accepting, initial=0, old_state_of_each_new_state)``.

    Each round is O(states x letters) array work (rows classed by a hash, checked exactly), so
    a chain of :data:`MAX_STATES` states takes that many cheap rounds."""
    Q, L = delta.shape
    reach = np.zeros(Q, bool)
    frontier = np.array([initial], np.int64)
    reach[initial] = True
    while len(frontier):
        nxt = np.unique(delta[frontier].ravel())
        frontier = nxt[~reach[nxt]]
        reach[frontier] = True
    cls = _moore(delta, reach, accepting, exact=False)
    if not _stable(delta, reach, accepting, cls):  # a hash collision merged states: redo
        cls = _moore(delta, reach, accepting, exact=True)
    # breadth-first numbering of the classes from the initial state's class: a state is
    # queued only when its class is not numbered yet (first occurrence per row), which numbers
    # the classes exactly as queueing every successor would
    order: list[int] = []
    rep: dict[int, int] = {}
    seen = np.zeros(int(cls.max()) + 1, bool)
    queue = deque([initial])
    while queue:
        s = queue.popleft()
        c = int(cls[s])
        if seen[c]:
            continue
        seen[c] = True
        rep[c] = s
        order.append(c)
        row = delta[s]
        fresh = row[~seen[cls[row]]]
        if len(fresh):
            _, first = np.unique(cls[fresh], return_index=True)
            queue.extend(fresh[np.sort(first)].tolist())
    num = np.full(len(seen), -1, np.int64)
    num[order] = np.arange(len(order))
    reps = np.array([rep[c] for c in order], np.int64)
    new_delta = num[cls[delta[reps]]]
    return new_delta.reshape(len(reps), L), accepting[reps].copy(), 0, reps


def _moore(delta: np.ndarray, reach: np.ndarray, accepting: np.ndarray, exact: bool
           ) -> np.ndarray:
    """Moore's partition refinement of the reachable states: (Q,) class per state (0 for the
    unreachable ones). ``exact=False`` classes each round's signatures (own class, successors'
    classes) by a hash, random odd weights mod 2^64, one pass over the table: never finer than
    the exact rounds, so the result is the minimal partition whenever it is stable (checked by
    :func:`_stable`)."""
    dr = delta[reach]
    weights = np.random.default_rng(0x5EED).integers(1, 1 << 62, dr.shape[1] + 1,
                                                     dtype=np.uint64) * np.uint64(2) + np.uint64(1)
    cls = accepting.astype(np.int64)
    while True:
        if exact:
            sig = np.concatenate([cls[reach, None], cls[dr]], axis=1)
            new = np.unique(sig, axis=0, return_inverse=True)[1].ravel()
        else:
            cu = cls.astype(np.uint64)
            h = cu[dr] @ weights[1:] + cu[reach] * weights[0]
            new = np.unique(h, return_inverse=True)[1].ravel()
        n_old = len(np.unique(cls[reach]))
        cls = np.zeros(len(cls), np.int64)
        cls[reach] = new
        if int(new.max()) + 1 == n_old:
            return cls


def _stable(delta: np.ndarray, reach: np.ndarray, accepting: np.ndarray, cls: np.ndarray
            ) -> bool:
    """Whether the classes ``cls`` of the reachable states respect acceptance and the
    transitions (every state moves like the first state of its class)."""
    r = np.flatnonzero(reach)
    first = np.full(int(cls.max()) + 1, -1, np.int64)
    first[cls[r][::-1]] = r[::-1]
    rep = first[cls[r]]
    return bool(np.array_equal(accepting[r], accepting[rep])
                and np.array_equal(cls[delta[r]], cls[delta[rep]]))


def to_dfa(f: tuple, atom_names: list[str] | None = None, max_states: int = MAX_STATES) -> DFA:
    """Translate a parsed formula to a minimal complete DFA over ``2^atoms``.

    Parameters
    ----------
    f : AST from :func:`parse`.
    atom_names : the alphabet's atoms (default: the formula's own, sorted).
    max_states : give up (ValueError) beyond this many obligation states.

    Raises
    ------
    ValueError
        More than :data:`MAX_ATOMS` atoms (refused before any letter is made), more than
        ``max_states`` states or :data:`MAX_TABLE` table entries, more than :data:`MAX_WORK`
        elementary steps: the message says which.
    """
    names = tuple(atom_names if atom_names is not None else atoms(f))
    if len(names) > MAX_ATOMS:
        raise ValueError(f"{len(names)} regions, more than {MAX_ATOMS} (an automaton reads "
                         f"2^{len(names)} valuations of them)")
    L = 1 << len(names)
    cap = min(max_states, MAX_TABLE // L)
    letters = [frozenset(a for i, a in enumerate(names) if (l >> i) & 1) for l in range(L)]
    g = nnf(f)
    start = frozenset({frozenset({("X", g)})})
    index = {start: 0}
    states = [start]
    rows: list[list[int]] = []
    i = 0
    _WORK[0] = 0
    while i < len(states):
        row = []
        for letter in letters:
            t = _step(states[i], letter)
            if _WORK[0] > MAX_WORK:
                raise ValueError(f"more than {MAX_WORK:.2g} steps to translate ({len(states)} "
                                 f"states so far x {L} valuations)")
            if t not in index:
                if len(states) >= cap:
                    raise ValueError(f"more than {cap} automaton states" + (
                        "" if cap == max_states else f" over {L} valuations"))
                index[t] = len(states)
                states.append(t)
            row.append(index[t])
        rows.append(row)
        i += 1
    delta = np.array(rows, np.int64).reshape(len(states), len(letters))
    acc = np.array([_accepting(s) for s in states], bool)
    delta, acc, init, _ = minimize(delta, acc, 0)
    return DFA(atoms=names, delta=delta, initial=init, accepting=acc,
               names=tuple(f"q{i}" for i in range(len(acc))))

