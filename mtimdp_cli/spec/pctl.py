"""PRISM / Storm probability queries on interval models: ``Pmaxmin=? [ F<=K "goal" ]``.

The fragment read (PRISM's syntax):

* the query ``P<dir>=? [ path ]``, ``<dir>`` one of ``maxmin``, ``maxmax``, ``minmax``,
  ``minmin`` (controller first, nature second; also written ``P max min=?``), ``max``, ``min``
  or nothing;
* the path formula ``F phi``, ``F<=K phi``, ``phi1 U phi2``, ``phi1 U<=K phi2``, ``G phi``,
  ``G<=K phi`` (``<K`` reads as ``<=K-1``; a step bound is an integer up to 10^8);
* state formulas: ``true``, ``false``, labels ``"goal"``, comparisons of variables (of the
  ``.sta`` file) with integers or other variables (``s=2``, ``s!=1``, ``x>=3``, ``x<-1``,
  ``x=y``), a bare boolean variable, ``!``, ``&``, ``|``, ``=>``, ``<=>`` and parentheses.
  PRISM's precedence, loosest first: ``=>`` (right-associative), ``<=>``, ``|``, ``&``, ``!``,
  then ``=`` / ``!=``, then ``<`` ``<=`` ``>`` ``>=``. So ``!s=2`` is ``!(s=2)`` and
  ``a | b & c`` is ``a | (b & c)``.

Directions. The value is the probability of the path formula; the controller (the choices)
optimises it in the first direction, nature (the transition probabilities inside their
intervals) in the second: ``min`` is pessimistic (robust), ``max`` optimistic. One direction
only is read as Storm's robust default: ``Pmax=?`` is ``Pmaxmin=?`` and ``Pmin=?`` is
``Pminmax=?``. (PRISM itself reads ``Pmax=?`` on an interval MDP as ``Pmaxmax``, and on an
interval DTMC as "nature max": write the two directions to be unambiguous; the written form is
kept in :attr:`Property.operator`.) ``P=?`` is meant for models with one choice per state and
reads as nature pessimistic (``min``); the controller is then recorded as ``max`` (it has
nothing to choose).

Not supported, each a clear :class:`PropertyError`: bounds instead of queries (``P>=0.5``),
nested ``P``, the ``R`` / ``S`` / ``E`` / ``A`` operators, ``X``, ``W``, ``R`` (release),
lower or interval time bounds, filters, constants, arithmetic. Hostile text is refused before
it is parsed: more than :data:`MAX_LENGTH` characters, or nested deeper than :data:`MAX_DEPTH`
levels (parentheses, or operators inside operators), so no recursion limit is ever reached.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MtimdpError
from ..files import read_bytes

__all__ = [
    "MAX_BOUND", "MAX_DEPTH", "MAX_FILE", "MAX_LENGTH", "And", "Compare", "Const", "Formula",
    "Iff", "Implies", "Label", "Not", "Or", "Property", "PropertyError", "Var", "evaluate",
    "format_formula", "format_property", "parse_property", "read_properties",
]

#: Longest property text read (characters).
MAX_LENGTH = 10_000
#: Deepest nesting read (parentheses or operators inside operators).
MAX_DEPTH = 100
#: Largest step bound ``K``.
MAX_BOUND = 100_000_000
#: Longest properties file read (characters).
MAX_FILE = 100 * MAX_LENGTH

#: Directions of each query form: (controller, nature).
DIRECTIONS = {"maxmin": ("max", "min"), "maxmax": ("max", "max"), "minmax": ("min", "max"),
              "minmin": ("min", "min"), "max": ("max", "min"), "min": ("min", "max"),
              "": ("max", "min")}


class PropertyError(MtimdpError):
    """A property text that is malformed or outside the supported fragment.

    Message: ``property 'TEXT': WHAT at position P`` (P counts characters of TEXT from 1), with
    ``FILE:LINE: `` before it for a property of a file.
    """

    def __init__(self, text: str, what: str, position: int, *, path: object = None,
                 line: int | None = None):
        self.text, self.what, self.position = text, what, position
        self.path, self.line = path, line
        where = "" if path is None else f"{path}:{line}: " if line is not None else f"{path}: "
        super().__init__(f"{where}property '{_shown(text)}': {what} at position {position}")

    def __reduce__(self):  # picklable (errors cross process boundaries)
        return (_property_error, (self.text, self.what, self.position, self.path, self.line))


def _property_error(text, what, position, path, line) -> PropertyError:
    return PropertyError(text, what, position, path=path, line=line)


def _shown(text: str, limit: int = 80) -> str:
    """The text on one line (blanks for line breaks), shortened."""
    one = re.sub(r"\s", " ", text).strip()
    return one if len(one) <= limit else one[: limit - 3] + "..."


# ---------------------------------------------------------------------------------------------
# State formulas (the AST)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Const:
    """``true`` or ``false``."""

    value: bool


@dataclass(frozen=True)
class Label:
    """A label, ``"name"``. ``pos`` / ``source``: where it was written (for errors)."""

    name: str
    pos: int = field(default=0, compare=False, repr=False)
    source: str = field(default="", compare=False, repr=False)


@dataclass(frozen=True)
class Var:
    """A boolean variable used as a formula (its values must be 0 / 1)."""

    name: str
    pos: int = field(default=0, compare=False, repr=False)
    source: str = field(default="", compare=False, repr=False)


@dataclass(frozen=True)
class Compare:
    """``left op right``: each side a variable name (str) or an integer; op one of
    ``= != < <= > >=``."""

    left: str | int
    op: str
    right: str | int
    pos: tuple[int, int] = field(default=(0, 0), compare=False, repr=False)
    source: str = field(default="", compare=False, repr=False)


@dataclass(frozen=True)
class Not:
    arg: Formula


@dataclass(frozen=True)
class And:
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class Or:
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class Implies:
    left: Formula
    right: Formula


@dataclass(frozen=True)
class Iff:
    left: Formula
    right: Formula


Formula = Const | Label | Var | Compare | Not | And | Or | Implies | Iff

TRUE = Const(True)


@dataclass(frozen=True)
class Property:
    """A parsed query.

    Parameters
    ----------
    text : str
        The property as written (stripped).
    controller, nature : str
        ``"max"`` or ``"min"`` (see the module notes for one-direction and ``P=?`` forms).
    kind : str
        ``"until"`` (``F`` and ``U``) or ``"globally"`` (``G``).
    left : Formula
        Until: the states allowed before the target (``true`` for ``F``); globally: the
        invariant.
    right : Formula or None
        Until: the target; None for globally.
    bound : int or None
        Step bound ``K``; None: unbounded.
    name : str or None
        The name of a named property ``"name": P...``.
    operator : str
        The direction as written: ``"maxmin"`` ... ``"max"``, ``"min"``, or ``""`` for ``P=?``.
    """

    text: str
    controller: str
    nature: str
    kind: str
    left: Formula
    right: Formula | None
    bound: int | None
    name: str | None = None
    operator: str = ""


# Internal nodes of the parse (never in a Property).
@dataclass(frozen=True)
class _Int:
    value: int
    pos: int


@dataclass(frozen=True)
class _Temporal:
    op: str  # "F" | "G" | "X"
    bound: int | None
    arg: object
    pos: int


@dataclass
class _Chain:
    """``a | b | ...`` or ``a & b & ...`` while it is being parsed (one n-ary node)."""

    op: str
    args: list
    pos: int


@dataclass(frozen=True)
class _Binary:
    op: str  # "U" | "W" | "R"
    left: object
    bound: int | None
    right: object
    pos: int


# ---------------------------------------------------------------------------------------------
# Tokens
# ---------------------------------------------------------------------------------------------

_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<comment>//[^\n]*)
  | (?P<num>[0-9]+(?:\.[0-9]+)?(?:[eE][-+]?[0-9]+)?)
  | (?P<str>"[^"\n]*")
  | (?P<ident>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op><=>|<=|>=|!=|=>|[-+*/<>=!&|()\[\]{}?:;,.'])
""", re.VERBOSE)

_OPEN, _CLOSE = "([{", ")]}"


@dataclass(frozen=True)
class _Tok:
    kind: str  # "num" | "str" | "ident" | "op" | "end"
    text: str
    pos: int  # 0-based offset in the source text


def _tokenize(source: str, fail) -> list[_Tok]:
    """Tokens of ``source`` (comments and blanks dropped), then an ``end`` token."""
    toks, pos = [], 0
    while pos < len(source):
        m = _TOKEN.match(source, pos)
        if m is None:
            if source[pos] == '"':
                fail("unterminated label (a double quote without its closing one)", pos)
            fail(f"unexpected character {source[pos]!r}", pos)
        kind = m.lastgroup
        if kind not in ("ws", "comment"):
            toks.append(_Tok(kind, m.group(), pos))
        pos = m.end()
    toks.append(_Tok("end", "", len(source)))
    return toks


def _check_depth(toks: list[_Tok], fail) -> None:
    """Refuse bracket nesting deeper than MAX_DEPTH before any recursive parsing."""
    depth = 0
    for t in toks:
        if t.kind == "op" and t.text in _OPEN:
            depth += 1
            if depth > MAX_DEPTH:
                fail(f"nested deeper than {MAX_DEPTH} levels", t.pos)
        elif t.kind == "op" and t.text in _CLOSE:
            depth = max(depth - 1, 0)


# ---------------------------------------------------------------------------------------------
# Parser
# ---------------------------------------------------------------------------------------------

_P_FORMS = {"P": None, "Pmax": "max", "Pmin": "min", "Pmaxmin": "maxmin", "Pmaxmax": "maxmax",
            "Pminmax": "minmax", "Pminmin": "minmin"}
_DIR_WORDS = ("max", "min", "maxmin", "maxmax", "minmax", "minmin")
_TEMPORAL_UNARY = ("F", "G", "X")
_TEMPORAL_BINARY = ("U", "W", "R")
_UNSUPPORTED_START = {
    "R": "reward properties (R) are not supported",
    "S": "steady-state properties (S) are not supported",
    "E": "path quantifiers (E) are not supported",
    "A": "path quantifiers (A) are not supported",
    "filter": "filter(...) is not supported",
    "multi": "multi-objective queries are not supported",
    "const": "constants ('const') are not supported: write the value into the property",
    "label": "label definitions ('label') are not supported: use the model's labels",
    "formula": "formula definitions ('formula') are not supported",
}
_REL_OPS = ("<", "<=", ">", ">=")
_EQ_OPS = ("=", "!=")
#: Binary operators: (precedence, right-associative); the prefix "!" binds at 5.
_BINARY = {"=>": (1, True), "<=>": (2, False), "|": (3, False), "&": (4, False),
           "=": (6, False), "!=": (6, False), "<": (7, False), "<=": (7, False),
           ">": (7, False), ">=": (7, False)}
_PREC = {op: prec for op, (prec, _) in _BINARY.items()} | {"!": 5}


class _Parser:
    """Recursive descent over the tokens of one property; recursion happens only at brackets
    (depth checked before) and every node's depth is checked as it is built, so neither the
    parse nor any later walk of the tree can go deeper than MAX_DEPTH."""

    def __init__(self, source: str, toks: list[_Tok], i: int, fail):
        self.source, self.toks, self.i, self.fail = source, toks, i, fail
        self._depth: dict[int, tuple[int, object]] = {}

    # -- helpers -------------------------------------------------------------------------
    @property
    def tok(self) -> _Tok:
        return self.toks[self.i]

    def take(self) -> _Tok:
        t = self.toks[self.i]
        self.i += 1
        return t

    def is_op(self, *texts: str) -> bool:
        return self.tok.kind == "op" and self.tok.text in texts

    def is_ident(self, *texts: str) -> bool:
        return self.tok.kind == "ident" and self.tok.text in texts

    def expect(self, text: str, what: str) -> _Tok:
        if not self.is_op(text):
            self.unexpected(what)
        return self.take()

    def unexpected(self, what: str) -> None:
        t = self.tok
        got = "the end of the property" if t.kind == "end" else repr(t.text)
        self.fail(f"expected {what}, got {got}", t.pos)

    def node(self, built, pos: int, *children):
        """Record the depth of a new node (refusing one deeper than MAX_DEPTH)."""
        depth = 1 + max((self._depth.get(id(c), (1, c))[0] for c in children), default=0)
        if depth > MAX_DEPTH:
            self.fail(f"nested deeper than {MAX_DEPTH} levels", pos)
        self._depth[id(built)] = (depth, built)  # keeps the node alive: ids stay unique
        return built

    # -- property ------------------------------------------------------------------------
    def prop(self) -> tuple[str | None, str, object, int, int]:
        """``["name":] P<dir>=? [ path ]``: (name, operator, path node, start position, path
        position)."""
        name = None
        start = self.tok.pos
        if self.tok.kind == "str" and self.toks[self.i + 1].kind == "op" and \
                self.toks[self.i + 1].text == ":":
            name = self.take().text[1:-1]
            self.take()
        t = self.tok
        if t.kind == "ident" and t.text not in _P_FORMS:
            for word, message in _UNSUPPORTED_START.items():
                if t.text == word or (word == "R" and re.fullmatch(r"R(min|max)*", t.text)):
                    self.fail(message, t.pos)
        if t.kind != "ident" or t.text not in _P_FORMS:
            self.unexpected('a query like Pmaxmin=? [ F "goal" ]')
        self.take()
        operator = _P_FORMS[t.text]
        if operator is None:  # "P", then optionally "min" / "max" words (PRISM: "P max min=?")
            words, at = "", self.tok.pos
            while self.is_ident(*_DIR_WORDS) and len(words) < 6:
                words += self.take().text
            if words not in DIRECTIONS:
                self.fail(f"unknown direction {words!r}: expected maxmin, maxmax, minmax, "
                          "minmin, max or min", at)
            operator = words
        if self.is_op("(") or self.is_op("{"):
            self.fail("P with a modifier or reward structure is not supported", self.tok.pos)
        if self.is_op(*_REL_OPS) or (self.is_op("=") and self.toks[self.i + 1].text != "?"):
            self.fail("only queries P...=? are supported, not a probability bound "
                      f"(P{self.tok.text}...)", self.tok.pos)
        self.expect("=", "'=?'")
        self.expect("?", "'=?'")
        self.expect("[", "'[' before the path formula")
        path_pos = self.tok.pos
        path = self.path()
        if self.is_op("{"):
            self.fail("filters { } are not supported", self.tok.pos)
        self.expect("]", "']' after the path formula")
        return name, operator, path, start, path_pos

    # -- path formulas -------------------------------------------------------------------
    def path(self):
        """``unary [U|W|R bound unary]``."""
        left = self.unary()
        if self.is_ident(*_TEMPORAL_BINARY):
            t = self.take()
            bound = self.bound(t)
            right = self.unary()
            return self.node(_Binary(t.text, left, bound, right, t.pos), t.pos, left, right)
        return left

    def unary(self):
        """``F|G|X bound unary`` (prefixes collected in a loop) or a state formula."""
        prefixes = []
        while self.is_ident(*_TEMPORAL_UNARY):
            t = self.take()
            prefixes.append((t, self.bound(t)))
        node = self.close(self.expr())
        for t, bound in reversed(prefixes):
            node = self.node(_Temporal(t.text, bound, node, t.pos), t.pos, node)
        return node

    def bound(self, op: _Tok) -> int | None:
        """An optional step bound ``<=K`` / ``<K`` right after a temporal operator."""
        if self.is_op(">=", ">", "=", "["):
            self.fail(f"only upper step bounds ({op.text}<=K) are supported", self.tok.pos)
        if not self.is_op("<=", "<"):
            return None
        strict = self.take().text == "<"
        t = self.tok
        if t.kind == "ident":
            self.fail(f"the step bound must be an integer, got {t.text!r} (constants are not "
                      "supported)", t.pos)
        if t.kind != "num" or not t.text.isdigit():
            self.unexpected("an integer step bound")
        self.take()
        digits = t.text.lstrip("0") or "0"
        if len(digits) > len(str(MAX_BOUND)) or int(digits) > MAX_BOUND:
            self.fail(f"step bound {_shown(t.text, 30)} is too large (at most {MAX_BOUND})",
                      t.pos)
        k = int(digits) - strict
        if k < 0:
            self.fail(f"the step bound {op.text}<0 is empty (use {op.text}<=K)", t.pos)
        return k

    # -- state formulas ------------------------------------------------------------------
    def expr(self):
        """A state formula, by operator precedence with explicit stacks (shunting-yard): no
        recursion for operator chains (``!!!a``, ``a => b => ...``), only for parentheses."""
        operands: list = []
        ops: list[tuple[str, int]] = []  # (operator, position); "!" is the prefix not
        while True:
            while self.is_op("!"):
                ops.append(("!", self.take().pos))
            operands.append(self.basic())
            if self.is_op("+", "-", "*", "/"):
                self.fail("arithmetic is not supported (compare a variable with an integer)",
                          self.tok.pos)
            if self.is_op("?"):
                self.fail("the conditional operator ? : is not supported", self.tok.pos)
            if not (self.tok.kind == "op" and self.tok.text in _BINARY):
                break
            op = self.take()
            prec, right_assoc = _BINARY[op.text]
            while ops and (_PREC[ops[-1][0]] > prec or (_PREC[ops[-1][0]] == prec
                                                        and not right_assoc)):
                self.reduce(operands, ops)
            ops.append((op.text, op.pos))
        while ops:
            self.reduce(operands, ops)
        return operands[0]

    def reduce(self, operands: list, ops: list) -> None:
        """Apply the operator on top of ``ops`` to the operands on top of ``operands``."""
        op, pos = ops.pop()
        if op == "!":
            arg = self.formula(operands.pop())
            operands.append(self.node(Not(arg), pos, arg))
            return
        right = operands.pop()
        left = operands.pop()
        if op in ("|", "&"):
            # a | b | c is one Or of three (a chain); (a | b) | c keeps its parentheses: only a
            # chain built here, not a parenthesised node, is extended.
            if isinstance(left, _Chain) and left.op == op:
                left.args.append(self.formula(right))
                operands.append(left)
            else:
                operands.append(_Chain(op, [self.formula(left), self.formula(right)], pos))
        elif op == "=>":
            a, b = self.formula(left), self.formula(right)
            operands.append(self.node(Implies(a, b), pos, a, b))
        elif op == "<=>":
            a, b = self.formula(left), self.formula(right)
            operands.append(self.node(Iff(a, b), pos, a, b))
        else:
            operands.append(self.compare(self.close(left), _Tok("op", op, pos),
                                         self.close(right)))

    def close(self, node):
        """A finished chain as its And / Or node (depth checked); anything else as it is."""
        if isinstance(node, _Chain):
            args = tuple(node.args)
            built = And(args) if node.op == "&" else Or(args)
            return self.node(built, node.pos, *args)
        return node

    def basic(self):
        t = self.tok
        if t.kind == "num":
            if not t.text.isdigit():
                self.fail(f"only integer constants are supported, got {t.text!r}", t.pos)
            self.take()
            return _Int(self._int(t), t.pos)
        if self.is_op("-"):
            self.take()
            n = self.tok
            if n.kind != "num" or not n.text.isdigit():
                self.fail("arithmetic is not supported (compare a variable with an integer)",
                          t.pos)
            self.take()
            return _Int(-self._int(n), t.pos)
        if t.kind == "str":
            self.take()
            if len(t.text) == 2:
                self.fail('empty label ""', t.pos)
            return Label(t.text[1:-1], t.pos, self.source)
        if self.is_op("("):
            self.take()
            inner = self.path()
            self.expect(")", "')'")
            return inner
        if t.kind == "ident":
            if t.text in ("true", "false"):
                self.take()
                return Const(t.text == "true")
            if t.text in _P_FORMS or t.text in _UNSUPPORTED_START or re.fullmatch(
                    r"R(min|max)*", t.text):
                self.fail(f"nested {t.text} operators are not supported", t.pos)
            if t.text in _TEMPORAL_UNARY or t.text in _TEMPORAL_BINARY:
                self.fail(f"temporal operator {t.text} inside a state formula is not supported "
                          "(nested temporal operators)", t.pos)
            self.take()
            if self.is_op("("):
                self.fail(f"functions are not supported ({t.text}(...))", self.tok.pos)
            return Var(t.text, t.pos, self.source)
        self.unexpected("a state formula")
        raise AssertionError  # pragma: no cover - unexpected() raises

    def _int(self, t: _Tok) -> int:
        digits = t.text.lstrip("0") or "0"
        if len(digits) > 18:  # int() of a huge digit string is itself refused by Python
            self.fail(f"integer {_shown(t.text, 30)} is too large", t.pos)
        return int(digits)

    def compare(self, left, op: _Tok, right):
        """``left op right``: numeric sides compared; boolean sides with = / != as iff."""
        numeric = (_Int, Var)
        if isinstance(left, Const) and isinstance(right, Var) or \
                isinstance(right, Const) and isinstance(left, Var):
            if op.text not in _EQ_OPS:
                self.fail(f"cannot order booleans with {op.text!r}", op.pos)
            var, const = (left, right) if isinstance(left, Var) else (right, left)
            value = int(const.value)
            return self.node(Compare(var.name, op.text, value, (var.pos, var.pos), self.source)
                             if var is left else
                             Compare(value, op.text, var.name, (var.pos, var.pos), self.source),
                             op.pos)
        if isinstance(left, numeric) and isinstance(right, numeric):
            if isinstance(left, _Int) and isinstance(right, _Int):
                return Const(bool(_OPS[op.text](left.value, right.value)))
            lv = left.value if isinstance(left, _Int) else left.name
            rv = right.value if isinstance(right, _Int) else right.name
            return self.node(Compare(lv, op.text, rv, (left.pos, right.pos), self.source),
                             op.pos)
        if isinstance(left, _Int) or isinstance(right, _Int):
            self.fail(f"cannot compare a number with a formula ({op.text!r})", op.pos)
        if op.text not in _EQ_OPS:
            self.fail(f"cannot order formulas with {op.text!r}", op.pos)
        a, b = self.formula(left), self.formula(right)
        node = self.node(Iff(a, b), op.pos, a, b)
        return node if op.text == "=" else self.node(Not(node), op.pos, node)

    def formula(self, node) -> Formula:
        """``node`` as a state formula: a number or a temporal operator is refused here."""
        node = self.close(node)
        if isinstance(node, _Int):
            self.fail("a number is not a formula (compare it, e.g. s=2)", node.pos)
        if isinstance(node, (_Temporal, _Binary)):
            self.fail(f"temporal operator {node.op} inside a state formula is not supported "
                      "(nested temporal operators)", node.pos)
        return node


_OPS = {"=": np.equal, "!=": np.not_equal, "<": np.less, "<=": np.less_equal,
        ">": np.greater, ">=": np.greater_equal}


def _to_property(text: str, name, operator: str, path, path_pos: int, fail) -> Property:
    """Check the path formula's shape and build the Property."""
    controller, nature = DIRECTIONS[operator]
    if isinstance(path, _Temporal):
        if path.op == "X":
            fail("the next operator X is not supported", path.pos)
        arg = _state(path.arg, fail)
        if path.op == "F":
            return Property(text, controller, nature, "until", TRUE, arg, path.bound, name,
                            operator)
        return Property(text, controller, nature, "globally", arg, None, path.bound, name,
                        operator)
    if isinstance(path, _Binary):
        if path.op != "U":
            fail({"W": "weak until W is not supported",
                  "R": "release R is not supported"}[path.op], path.pos)
        left, right = _state(path.left, fail), _state(path.right, fail)
        return Property(text, controller, nature, "until", left, right, path.bound, name,
                        operator)
    fail("expected a path formula (F, G or U) inside [ ]", path_pos)
    raise AssertionError  # pragma: no cover


def _state(node, fail) -> Formula:
    if isinstance(node, (_Temporal, _Binary)):
        fail(f"nested temporal operators are not supported ({node.op} inside another)",
             node.pos)
    if isinstance(node, _Int):
        fail("a number is not a formula (compare it, e.g. s=2)", node.pos)
    return node


# ---------------------------------------------------------------------------------------------
# Entry points
# ---------------------------------------------------------------------------------------------

def parse_property(text: str) -> Property:
    """Parse one query, e.g. ``Pmaxmin=? [ !"unsafe" U<=10 "goal" ]``.

    Parameters
    ----------
    text : str
        The property; a name ``"name":`` before it and ``;`` after it are allowed.

    Returns
    -------
    Property

    Raises
    ------
    PropertyError
        ``property 'TEXT': WHAT at position P`` for a syntax error or an unsupported form (see
        the module notes), text longer than :data:`MAX_LENGTH` or nested deeper than
        :data:`MAX_DEPTH`, a step bound above :data:`MAX_BOUND`.
    """
    if not isinstance(text, str):
        raise PropertyError(str(text), "expected a text", 1)

    def fail(what: str, pos: int) -> None:
        raise PropertyError(text, what, pos + 1)

    if len(text) > MAX_LENGTH:
        fail(f"longer than {MAX_LENGTH} characters", MAX_LENGTH)
    toks = _tokenize(text, fail)
    _check_depth(toks, fail)
    parser = _Parser(text, toks, 0, fail)
    if parser.tok.kind == "end":
        fail("empty property", 0)
    name, operator, path, _, path_pos = parser.prop()
    while parser.is_op(";"):
        parser.take()
    if parser.tok.kind != "end":
        parser.unexpected("the end of the property")
    return _to_property(text.strip(), name, operator, path, path_pos, fail)


def read_properties(path: str | Path) -> list[Property]:
    """The queries of a PRISM properties file (``.props``, ``.pctl``).

    Properties follow each other, each optionally ended by ``;`` (PRISM's semicolon-less
    form: one per line, or separated by blank lines, or spread over lines); ``//`` comments
    run to the end of the line; named properties ``"name": P...`` keep their name.

    Raises
    ------
    InputError
        The file cannot be read (missing, not a regular file).
    PropertyError
        ``FILE:LINE: property 'TEXT': WHAT at position P`` (P within the property), e.g. for a
        ``const`` or ``label`` definition (not supported), a bound instead of a query, a syntax
        error; a file without any property, or longer than :data:`MAX_FILE` characters.
    """
    path = Path(path)
    source = read_bytes(path, "properties file").decode("utf-8", "replace")
    if len(source) > MAX_FILE:
        raise PropertyError(source[:80], f"properties file longer than {MAX_FILE} characters",
                            MAX_FILE + 1, path=path, line=source.count("\n", 0, MAX_FILE) + 1)
    start = [0]  # where the current property starts (errors are relative to it)

    def fail(what: str, pos: int) -> None:
        base = start[0]
        end = source.find("\n", max(pos, base))
        end = len(source) if end < 0 else end
        text = source[base:end] if pos - base <= MAX_LENGTH else source[base:base + 80]
        line = source.count("\n", 0, pos) + 1
        raise PropertyError(text.strip(), what, pos - base + 1, path=path, line=line)

    toks = _tokenize(source, fail)
    _check_depth(toks, fail)
    props: list[Property] = []
    i = 0
    while toks[i].kind != "end":
        start[0] = toks[i].pos
        parser = _Parser(source, toks, i, fail)
        name, operator, node, begin, path_pos = parser.prop()
        end_pos = toks[parser.i - 1].pos + len(toks[parser.i - 1].text)
        if end_pos - begin > MAX_LENGTH:
            fail(f"longer than {MAX_LENGTH} characters", begin + MAX_LENGTH)
        while parser.is_op(";"):
            parser.take()
        _to_property(source[begin:end_pos], name, operator, node, path_pos, fail)  # FILE:LINE
        # Parsed again on its own, so that its labels and variables point into its own text
        # (the positions of evaluate()'s errors).
        props.append(parse_property(source[begin:end_pos]))
        i = parser.i
    if not props:
        raise PropertyError("", "no property in the file", 1, path=path, line=1)
    return props


# ---------------------------------------------------------------------------------------------
# Evaluation and formatting
# ---------------------------------------------------------------------------------------------

def evaluate(formula: Formula, labels: dict[str, np.ndarray], variables: dict[str, np.ndarray],
             n_states: int) -> np.ndarray:
    """The states satisfying a state formula.

    Parameters
    ----------
    formula : Formula
    labels : dict[str, (S,) bool]
    variables : dict[str, (S,) int]
        The ``.sta`` variables (``{}`` without one).
    n_states : int

    Returns
    -------
    (S,) bool

    Raises
    ------
    PropertyError
        A label or variable the model does not have (the message lists those it has), a bare
        variable that is not boolean (values other than 0 / 1).
    """
    def fail(node, what: str, pos: int) -> None:
        raise PropertyError(node.source, what, pos + 1)

    def value(node: Compare, side: str | int, pos: int) -> np.ndarray | int:
        if isinstance(side, int):
            return side
        if side not in variables:
            have = ", ".join(variables) if variables else "none (no .sta file)"
            hint = f'; write "{side}" for the label' if side in labels else ""
            fail(node, f"unknown variable {side!r} (variables: {have}){hint}", pos)
        return np.asarray(variables[side])

    def ev(f) -> np.ndarray:
        if isinstance(f, Const):
            return np.full(n_states, f.value, bool)
        if isinstance(f, Label):
            if f.name not in labels:
                have = ", ".join(f'"{k}"' for k in labels) if labels else "none"
                fail(f, f'unknown label "{f.name}" (labels: {have})', f.pos)
            return np.array(labels[f.name], bool)  # a copy: the caller's array is not ours
        if isinstance(f, Var):
            v = value(Compare(f.name, "=", 1, (f.pos, f.pos), f.source), f.name, f.pos)
            if np.any((v != 0) & (v != 1)):
                fail(f, f"variable {f.name!r} is not boolean (values {int(v.min())}.."
                     f"{int(v.max())}): compare it, e.g. {f.name}=1", f.pos)
            return v == 1
        if isinstance(f, Compare):
            a = value(f, f.left, f.pos[0])
            b = value(f, f.right, f.pos[1])
            return np.broadcast_to(_OPS[f.op](a, b), (n_states,)).copy()
        if isinstance(f, Not):
            return ~ev(f.arg)
        if isinstance(f, And):
            out = ev(f.args[0])
            for a in f.args[1:]:
                out &= ev(a)
            return out
        if isinstance(f, Or):
            out = ev(f.args[0])
            for a in f.args[1:]:
                out |= ev(a)
            return out
        if isinstance(f, Implies):
            return ~ev(f.left) | ev(f.right)
        if isinstance(f, Iff):
            return ev(f.left) == ev(f.right)
        raise TypeError(f"not a state formula: {f!r}")

    return ev(formula)


def format_formula(f: Formula) -> str:
    """PRISM text of a state formula (parsed back to an equal formula)."""
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Label):
        return f'"{f.name}"'
    if isinstance(f, Var):
        return f.name
    if isinstance(f, Compare):
        return f"{f.left}{f.op}{f.right}"
    if isinstance(f, Not):
        return "!" + _wrap(f.arg)
    if isinstance(f, And):
        return " & ".join(_wrap(a) for a in f.args)
    if isinstance(f, Or):
        return " | ".join(_wrap(a) for a in f.args)
    if isinstance(f, Implies):
        return f"{_wrap(f.left)} => {_wrap(f.right)}"
    if isinstance(f, Iff):
        return f"{_wrap(f.left)} <=> {_wrap(f.right)}"
    raise TypeError(f"not a state formula: {f!r}")


def _wrap(f: Formula) -> str:
    text = format_formula(f)
    return text if isinstance(f, (Const, Label, Var, Compare)) else f"({text})"


def format_property(p: Property) -> str:
    """PRISM text of a property, directions spelled out (``Pmaxmin=? [ F<=5 "goal" ]``)."""
    bound = "" if p.bound is None else f"<={p.bound}"
    if p.kind == "globally":
        path = f"G{bound} {_wrap(p.left)}"
    elif p.left == TRUE:
        path = f"F{bound} {_wrap(p.right)}"
    else:
        path = f"{_wrap(p.left)} U{bound} {_wrap(p.right)}"
    name = f'"{p.name}": ' if p.name else ""
    return f"{name}P{p.controller}{p.nature}=? [ {path} ]"
