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
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from itertools import product as _product

import numpy as np

#: Operator letters (not usable as region names).
KEYWORDS = frozenset({"U", "R", "W", "X", "N", "F", "G", "true", "false"})

_TOKEN = re.compile(r"\s*(?:(<->|<=>|->|=>|&&|\|\||[!~&|()])|([A-Za-z_][A-Za-z0-9_]*))")


class FormulaError(ValueError):
    """A malformed formula; ``pos`` is the 0-based character position of the problem."""

    def __init__(self, text: str, pos: int, what: str):
        self.text, self.pos, self.what = text, pos, what
        super().__init__(f"{what} at position {pos}")


# AST: ("true",), ("false",), ("ap", name), ("not", f), ("and", a, b), ("or", a, b),
# ("X", f), ("N", f), ("U", a, b), ("R", a, b); F, G, W, ->, <-> are expanded while parsing.
TRUE, FALSE = ("true",), ("false",)


def parse(text: str) -> tuple:
    """Parse an LTLf formula; raises :class:`FormulaError` with the position of the problem."""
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
    p = _Parser(text, tokens)
    f = p.iff()
    if p.i < len(tokens):
        tok, at = tokens[p.i]
        raise FormulaError(text, at, f"unexpected {tok!r}")
    return f


class _Parser:
    def __init__(self, text: str, tokens: list[tuple[str, int]]):
        self.text, self.tokens, self.i = text, tokens, 0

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
            self.take()
            b = self.implies()
            a = ("or", ("and", a, b), ("and", ("not", a), ("not", b)))
        return a

    def implies(self) -> tuple:
        a = self.disj()
        if self.peek() in ("->", "=>"):
            self.take()
            return ("or", ("not", a), self.implies())
        return a

    def disj(self) -> tuple:
        a = self.conj()
        while self.peek() in ("|", "||"):
            self.take()
            a = ("or", a, self.conj())
        return a

    def conj(self) -> tuple:
        a = self.binary()
        while self.peek() in ("&", "&&"):
            self.take()
            a = ("and", a, self.binary())
        return a

    def binary(self) -> tuple:
        a = self.unary()
        op = self.peek()
        if op in ("U", "R", "W"):
            self.take()
            b = self.binary()
            if op == "W":  # a W b == b R (b | a)
                return ("R", b, ("or", b, a))
            return (op, a, b)
        return a

    def unary(self) -> tuple:
        tok, at = self.take()
        if tok in ("!", "~"):
            return ("not", self.unary())
        if tok in ("X", "N"):
            return (tok, self.unary())
        if tok == "F":
            return ("U", TRUE, self.unary())
        if tok == "G":
            return ("R", FALSE, self.unary())
        if tok == "(":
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


def _absorb(clauses: set) -> frozenset:
    cl = sorted(clauses, key=len)
    keep: list[frozenset] = []
    for c in cl:
        if not any(k <= c for k in keep):
            keep.append(c)
    return frozenset(keep)


def _or(a: frozenset, b: frozenset) -> frozenset:
    return _absorb(set(a) | set(b))


def _and(a: frozenset, b: frozenset) -> frozenset:
    return _absorb({x | y for x in a for y in b})


def _prog(f: tuple, letter: frozenset) -> frozenset:
    """What ``f`` (NNF) at the current position leaves for the rest, after reading ``letter``."""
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
    initial one. Returns ``(delta, accepting, initial=0, old_state_of_each_new_state)``."""
    Q, L = delta.shape
    reach = np.zeros(Q, bool)
    frontier = [initial]
    reach[initial] = True
    while frontier:
        nxt = np.unique(delta[frontier].ravel())
        frontier = [int(s) for s in nxt if not reach[s]]
        reach[frontier] = True
    cls = accepting.astype(np.int64)
    while True:
        sig = np.concatenate([cls[:, None], cls[delta]], axis=1)
        _, new = np.unique(sig[reach], axis=0, return_inverse=True)
        full = np.full(Q, -1, np.int64)
        full[reach] = new.ravel()
        n_old = len(np.unique(cls[reach]))
        cls = np.where(reach, full, 0)
        if len(np.unique(new)) == n_old:
            break
    # breadth-first numbering of the classes from the initial state's class
    order: list[int] = []
    rep: dict[int, int] = {}
    queue = [initial]
    while queue:
        s = queue.pop(0)
        c = int(cls[s])
        if c in rep:
            continue
        rep[c] = s
        order.append(c)
        queue.extend(int(t) for t in delta[s])
    num = {c: i for i, c in enumerate(order)}
    reps = np.array([rep[c] for c in order], np.int64)
    new_delta = np.array([[num[int(cls[t])] for t in delta[s]] for s in reps], np.int64)
    return new_delta.reshape(len(reps), L), accepting[reps].copy(), 0, reps


def to_dfa(f: tuple, atom_names: list[str] | None = None, max_states: int = 10000) -> DFA:
    """Translate a parsed formula to a minimal complete DFA over ``2^atoms``.

    Parameters
    ----------
    f : AST from :func:`parse`.
    atom_names : the alphabet's atoms (default: the formula's own, sorted).
    max_states : give up (ValueError) beyond this many obligation states.
    """
    names = tuple(atom_names if atom_names is not None else atoms(f))
    letters = [frozenset(a for i, a in enumerate(names) if (l >> i) & 1)
               for l in range(1 << len(names))]
    g = nnf(f)
    start = frozenset({frozenset({("X", g)})})
    index = {start: 0}
    states = [start]
    rows: list[list[int]] = []
    i = 0
    while i < len(states):
        row = []
        for letter in letters:
            t = _step(states[i], letter)
            if t not in index:
                if len(states) >= max_states:
                    raise ValueError(f"more than {max_states} automaton states")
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


def all_letters(n_atoms: int) -> list[tuple[int, ...]]:
    """Every valuation of ``n_atoms`` atoms as a bit tuple (tests and DFA validation)."""
    return list(_product((0, 1), repeat=n_atoms))
