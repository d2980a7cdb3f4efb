"""Drift expressions of a nonlinear system (``system.f``), parsed without ``eval``.

An expression is Python arithmetic over the state variables ``x1 .. xn``, named constants
(``system.constants``), numbers, ``pi`` and ``e``: ``+ - * /``, ``**`` with a whole exponent
0..16, unary minus, and the functions of :data:`FUNCTIONS`. The text is parsed by ``ast`` and
every node is checked against that grammar; anything else (attributes, calls of other names,
comparisons, lambdas, subscripts, ...) is refused with a message naming it. A parsed expression
evaluates on float arrays (simulation) or on :class:`~mtimdp_cli.interval_arith.Interval`
arrays (validated enclosures over cells) with the same tree.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .interval_arith import Interval

FUNCTIONS = ("sin", "cos", "exp", "log", "sqrt", "tanh", "abs")
CONSTANTS = {"pi": math.pi, "e": math.e}
#: Longest expression text and deepest tree accepted.
MAX_LENGTH = 2000
MAX_DEPTH = 50
MAX_POWER = 16


class ExpressionError(ValueError):
    """An expression outside the grammar; the message says what and where."""


@dataclass(frozen=True)
class Expr:
    """A checked expression tree: ``op`` with ``args`` (sub-expressions), or a leaf (``var``
    index, or ``value``)."""

    op: str
    args: tuple = ()
    value: float = 0.0
    var: int = -1


def parse(text: Any, n: int, constants: dict[str, float]) -> Expr:
    """The tree of one drift expression over ``x1 .. xn`` and the named constants."""
    if not isinstance(text, str) or not text.strip():
        raise ExpressionError("expected an expression (a non-empty string)")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expected at most {MAX_LENGTH} characters, got {len(text)}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError) as exc:
        raise ExpressionError(f"not an expression ({getattr(exc, 'msg', exc)})") from None
    except RecursionError:
        raise ExpressionError("nested too deeply") from None
    return _node(tree.body, n, constants, 0)


_BINARY = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div", ast.Pow: "pow"}


def _node(node: ast.AST, n: int, constants: dict[str, float], depth: int) -> Expr:
    if depth > MAX_DEPTH:
        raise ExpressionError(f"nested more than {MAX_DEPTH} levels")
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and \
            not isinstance(node.value, bool):
        if not math.isfinite(node.value):
            raise ExpressionError(f"a finite number, got {node.value!r}")
        return Expr("const", value=float(node.value))
    if isinstance(node, ast.Name):
        name = node.id
        if name in constants:
            return Expr("const", value=float(constants[name]))
        if name in CONSTANTS:
            return Expr("const", value=CONSTANTS[name])
        if name.startswith("x") and name[1:].isdigit() and 1 <= int(name[1:]) <= n:
            return Expr("var", var=int(name[1:]) - 1)
        known = ", ".join([f"x1..x{n}"] + sorted(constants) + sorted(CONSTANTS))
        raise ExpressionError(f"unknown name {name!r} (known: {known})")
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = _node(node.operand, n, constants, depth + 1)
        return Expr("neg", (inner,)) if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        op = _BINARY[type(node.op)]
        left = _node(node.left, n, constants, depth + 1)
        if op == "pow":
            k = node.right
            if isinstance(k, ast.UnaryOp) or not (isinstance(k, ast.Constant) and isinstance(
                    k.value, int) and not isinstance(k.value, bool) and 0 <= k.value <=
                    MAX_POWER):
                raise ExpressionError(f"'**' needs a whole exponent 0..{MAX_POWER} "
                                      f"(got {ast.unparse(node.right)!r})")
            return Expr("pow", (left,), value=float(k.value))
        return Expr(op, (left, _node(node.right, n, constants, depth + 1)))
    if isinstance(node, ast.Call):
        fn = node.func.id if isinstance(node.func, ast.Name) else None
        if fn not in FUNCTIONS or node.keywords or len(node.args) != 1:
            what = ast.unparse(node.func)
            raise ExpressionError(f"unknown function {what!r} (known: {', '.join(FUNCTIONS)}, "
                                  "each of one argument)")
        return Expr(fn, (_node(node.args[0], n, constants, depth + 1),))
    raise ExpressionError(f"{type(node).__name__} {ast.unparse(node)!r} is not allowed "
                          "(numbers, x1..xn, constants, + - * / **, and "
                          f"{', '.join(FUNCTIONS)})")


_FLOAT = {"sin": np.sin, "cos": np.cos, "exp": np.exp, "log": np.log, "sqrt": np.sqrt,
          "tanh": np.tanh, "abs": np.abs}


def evaluate(e: Expr, x: np.ndarray) -> np.ndarray:
    """Value at states x (..., n), as float64 of shape x.shape[:-1]."""
    if e.op == "const":
        return np.full(x.shape[:-1], e.value)
    if e.op == "var":
        return x[..., e.var]
    a = [evaluate(s, x) for s in e.args]
    if e.op == "neg":
        return -a[0]
    if e.op == "pow":
        return a[0] ** int(e.value)
    if e.op in _FLOAT:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return _FLOAT[e.op](a[0])
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return {"add": np.add, "sub": np.subtract, "mul": np.multiply,
                "div": np.divide}[e.op](a[0], a[1])


def enclose(e: Expr, lo: np.ndarray, hi: np.ndarray) -> Interval:
    """An interval containing the value at every state of the boxes ``lo .. hi`` (P, n)."""
    return _enclose(e, lo, hi, False)[0]


def enclose_with_gradient(e: Expr, lo: np.ndarray, hi: np.ndarray
                          ) -> tuple[Interval, list[Interval | None]]:
    """:func:`enclose` and enclosures of the n partial derivatives over the same boxes
    (forward mode; None for a derivative that is 0 everywhere)."""
    return _enclose(e, lo, hi, True)


def _scale(g: Interval | None, f: Interval) -> Interval | None:
    return None if g is None else g * f


def _plus(a: Interval | None, b: Interval | None, minus: bool = False) -> Interval | None:
    if b is None:
        return a
    if a is None:
        return -b if minus else b
    return a - b if minus else a + b


def _enclose(e: Expr, lo: np.ndarray, hi: np.ndarray, grad: bool):
    n = lo.shape[-1]
    if e.op == "const":
        return Interval.point(np.full(lo.shape[:-1], e.value)), [None] * n
    if e.op == "var":
        g: list[Interval | None] = [None] * n
        if grad:
            g[e.var] = Interval.point(np.ones(lo.shape[:-1]))
        return Interval(lo[..., e.var], hi[..., e.var]), g
    parts = [_enclose(s, lo, hi, grad) for s in e.args]
    (a, ga) = parts[0]
    if e.op == "neg":
        return -a, [None if d is None else -d for d in ga]
    if e.op in ("add", "sub"):
        b, gb = parts[1]
        minus = e.op == "sub"
        return (a - b if minus else a + b), [_plus(x, y, minus) for x, y in zip(ga, gb)]
    if e.op == "mul":
        b, gb = parts[1]
        return a * b, [_plus(_scale(x, b), _scale(y, a)) for x, y in zip(ga, gb)]
    if e.op == "div":
        b, gb = parts[1]
        q = a / b
        if not grad:
            return q, ga
        return q, [_plus(None if x is None else x / b, None if y is None else q * y / b, True)
                   for x, y in zip(ga, gb)]
    if e.op == "pow":
        k = int(e.value)
        out = a.power(k)
        if not grad or k == 0:
            return out, [None] * n
        dk = a.power(k - 1) * Interval.point(np.full(lo.shape[:-1], float(k)))
        return out, [_scale(x, dk) for x in ga]
    out = getattr(a, e.op)()
    if not grad:
        return out, ga
    if e.op == "sin":
        d = a.cos()
    elif e.op == "cos":
        d = -a.sin()
    elif e.op == "exp":
        d = out
    elif e.op == "log":
        d = Interval.point(np.ones(lo.shape[:-1])) / a
    elif e.op == "sqrt":
        if np.any(out.lo <= 0):
            return out, [Interval(np.full(lo.shape[:-1], -np.inf), np.full(lo.shape[:-1], np.inf))
                         if x is not None else None for x in ga]
        d = Interval.point(np.full(lo.shape[:-1], 0.5)) / out
    elif e.op == "tanh":
        d = Interval.point(np.ones(lo.shape[:-1])) - out.power(2)
    else:  # abs
        d = Interval(np.where(a.lo >= 0, 1.0, -1.0), np.where(a.hi <= 0, -1.0, 1.0))
    return out, [_scale(x, d) for x in ga]


def linear_residual(e: Expr, coeffs: np.ndarray) -> Expr:
    """The tree of ``e - sum_j coeffs[j] x_j`` (the part a linear feedback does not cancel)."""
    out = e
    for j, c in enumerate(coeffs):
        if c != 0:
            out = Expr("sub", (out, Expr("mul", (Expr("const", value=float(c)),
                                                  Expr("var", var=j)))))
    return out
