"""The task of a run (the config's ``spec:`` section): what is certified, over which horizon.

Types:

* ``reach_avoid`` (default): reach a goal cell within K steps (or eventually), never entering an
  unsafe cell or leaving the domain first;
* ``reach``: the same without an avoid set (``unsafe`` must be empty);
* ``safety``: stay inside the domain and outside the unsafe set for K steps (or forever);
* ``temporal``: a co-safe task over named regions, given as an LTLf formula (``ltlf``) or an
  explicit automaton (``dfa``); the config's unsafe set, if any, is avoided as well.

A validated :class:`Spec` carries the automaton of a temporal task (built once, at load time, so
that every malformed formula or automaton is a config error naming the key).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import Text
from .ltlf import (
    DFA,
    MAX_ATOMS,
    MAX_STATES,
    MAX_TABLE,
    FormulaError,
    atoms,
    minimize,
    parse,
    to_dfa,
)

TYPES = ("reach_avoid", "reach", "safety", "temporal")
DEFAULT_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Spec:
    """A validated task.

    Parameters
    ----------
    type : one of :data:`TYPES`.
    infinite : bool, ``horizon: inf`` (solved by interval iteration).
    tolerance : float > 0, stopping gap of interval iteration.
    max_iterations : int, cap on interval-iteration steps.
    regions : dict name -> (k, 2, n) boxes (temporal tasks).
    ltlf : str or None, the formula as written.
    dfa_raw : dict or None, the explicit automaton as written.
    dfa : DFA or None, the automaton of a temporal task.
    every_step : bool, certify the state at every time step of a lumped abstraction, not only
        at the lumped times.
    """

    type: str = "reach_avoid"
    infinite: bool = False
    tolerance: float = DEFAULT_TOLERANCE
    max_iterations: int = 100000
    steps: int = 200
    regions: dict = field(default_factory=dict)
    ltlf: str | None = None
    dfa_raw: dict | None = None
    dfa: DFA | None = None
    every_step: bool = False  # lumped systems: certify every time step (module every_step)

    def to_raw(self) -> dict:
        out: dict[str, Any] = {"type": self.type, "tolerance": self.tolerance,
                               "max_iterations": self.max_iterations, "steps": self.steps}
        if self.every_step:
            out["every_step"] = True
        if self.regions:
            out["regions"] = {k: [{"lower": b[0].tolist(), "upper": b[1].tolist()} for b in v]
                              for k, v in self.regions.items()}
        if self.ltlf is not None:
            out["ltlf"] = self.ltlf
        if self.dfa_raw is not None:
            out["dfa"] = self.dfa_raw
        return out

    def describe(self) -> str:
        if self.type == "temporal":
            what = f"ltlf {self.ltlf!r}" if self.ltlf is not None else "dfa"
            return f"temporal ({what}, {self.dfa.n_states} automaton states)"
        return self.type


def make_spec(v: Any, values: dict, horizon: Any, goal_given: bool, goal: np.ndarray,
              unsafe: np.ndarray, regions: dict | None) -> Spec:
    """Cross-field checks of the ``spec`` section (``v``: the config validator).

    Parameters
    ----------
    v : config._Validator (its ``error`` builds the one-line ConfigError).
    values : the section's table-validated values.
    horizon : int or math.inf.
    goal_given : whether the config has a ``goal`` section.
    goal, unsafe : (k, 2, n) boxes.
    regions : validated regions (name -> boxes) or None.
    """
    typ = values["type"]
    infinite = horizon == math.inf
    if typ in ("reach_avoid", "reach"):
        if not goal_given:
            raise v.error("goal", "a value (list of {lower, upper} boxes)", Text("nothing"))
        if len(goal) == 0:
            raise v.error("goal", "at least one box", [])
    elif len(goal):
        raise v.error("goal", f"no goal boxes for spec.type {typ} (its task has no goal set"
                      + ("; name regions in spec.regions" if typ == "temporal" else "") + ")",
                      Text(f"{len(goal)} boxes"))
    if typ == "reach" and len(unsafe):
        raise v.error("unsafe", "no unsafe boxes for spec.type reach (use reach_avoid to avoid "
                      "a set)", Text(f"{len(unsafe)} boxes"))
    temporal_keys = [k for k in ("regions", "ltlf", "dfa") if values.get(k) is not None]
    if typ != "temporal":
        if temporal_keys:
            raise v.error(f"spec.{temporal_keys[0]}", "no automaton keys unless spec.type is "
                          "temporal", Text(f"spec.type {typ}"))
        return Spec(type=typ, infinite=infinite, tolerance=values["tolerance"],
                    max_iterations=values["max_iterations"], steps=values["steps"],
                    every_step=bool(values.get("every_step")))
    if values.get("every_step"):
        raise v.error("spec.every_step", "false for a temporal task (its regions are read at the "
                      "lumped times)", True)
    if not regions:
        raise v.error("spec.regions", "at least one named region {name: [boxes]} for a temporal "
                      "task", Text("nothing"))
    if (values.get("ltlf") is None) == (values.get("dfa") is None):
        raise v.error("spec", "exactly one of ltlf or dfa for a temporal task",
                      Text("both" if values.get("ltlf") is not None else "neither"))
    names = sorted(regions)
    if values.get("ltlf") is not None:
        text = values["ltlf"]
        try:
            f = parse(text)
        except FormulaError as exc:
            raise v.error("spec.ltlf", "an LTLf formula over the region names",
                          _problem(text, exc, f" (here: {text[:exc.pos]!r} ^ "
                                   f"{text[exc.pos:]!r})")) from None
        unknown = [a for a in atoms(f) if a not in regions]
        if unknown:
            raise v.error("spec.ltlf", "region names from spec.regions (" + ", ".join(names)
                          + ")", Text(f"unknown region {unknown[0]!r} in {text!r}"))
        try:
            dfa = to_dfa(f, atoms(f))
        except ValueError as exc:
            raise v.error("spec.ltlf", "a formula with a small automaton", Text(str(exc))) from None
        return Spec(type=typ, infinite=infinite, tolerance=values["tolerance"],
                    max_iterations=values["max_iterations"], steps=values["steps"],
                    regions=regions, ltlf=text,
                    dfa=dfa)
    dfa = dfa_from_config(v, values["dfa"], regions)
    return Spec(type=typ, infinite=infinite, tolerance=values["tolerance"],
                max_iterations=values["max_iterations"], steps=values["steps"],
                regions=regions, dfa_raw=values["dfa"], dfa=dfa)


def dfa_from_config(v: Any, raw: Any, regions: dict) -> DFA:
    """An explicit ``spec.dfa`` (states, initial, accepting, transitions with guards over region
    names) -> a complete deterministic :class:`DFA`; every defect is a one-line error."""
    key = "spec.dfa"
    want = "a mapping {states, initial, accepting, transitions}"
    if not isinstance(raw, dict) or set(raw) - {"states", "initial", "accepting",
                                                "transitions"}:
        raise v.error(key, want, raw if not isinstance(raw, dict) else
                      Text("unknown keys " + ", ".join(sorted(set(raw) - {"states", "initial",
                                                                          "accepting",
                                                                          "transitions"}))))
    for k in ("states", "initial", "accepting", "transitions"):
        if k not in raw:
            raise v.error(f"{key}.{k}", "a value", Text("nothing"))
    states = raw["states"]
    if not isinstance(states, list) or not states or \
            not all(isinstance(s, str) and s for s in states) or len(set(states)) != len(states):
        raise v.error(f"{key}.states", "a list of distinct state names", states)
    if len(states) > MAX_STATES:
        raise v.error(f"{key}.states", f"at most {MAX_STATES} states",
                      Text(f"{len(states)} states"))
    index = {s: i for i, s in enumerate(states)}
    if raw["initial"] not in index:
        raise v.error(f"{key}.initial", "one of the states (" + ", ".join(states) + ")",
                      raw["initial"])
    acc = raw["accepting"]
    if not isinstance(acc, list) or any(a not in index for a in acc):
        raise v.error(f"{key}.accepting", "a list of states (" + ", ".join(states) + ")", acc)
    trans = raw["transitions"]
    if not isinstance(trans, list):
        raise v.error(f"{key}.transitions", "a list of {from, to, guard}", trans)
    if len(trans) > MAX_TABLE:
        raise v.error(f"{key}.transitions", f"at most {MAX_TABLE} transitions",
                      Text(f"{len(trans)} transitions"))
    used: set[str] = set()
    parsed = []
    for i, t in enumerate(trans):
        where = f"{key}.transitions[{i}]"
        if not isinstance(t, dict) or set(t) - {"from", "to", "guard"} or \
                not {"from", "to"} <= set(t):
            raise v.error(where, "a mapping {from: STATE, to: STATE, guard: FORMULA}", t)
        for k in ("from", "to"):
            if t[k] not in index:
                raise v.error(f"{where}.{k}", "one of the states (" + ", ".join(states) + ")",
                              t[k])
        guard = t.get("guard", "true")
        if not isinstance(guard, str):
            raise v.error(f"{where}.guard", "a boolean formula over region names", guard)
        try:
            g = parse(guard)
        except FormulaError as exc:
            raise v.error(f"{where}.guard", "a boolean formula over region names",
                          _problem(guard, exc)) from None
        if _temporal(g):
            raise v.error(f"{where}.guard", "a boolean formula (no temporal operator)",
                          Text(repr(guard)))
        unknown = [a for a in atoms(g) if a not in regions]
        if unknown:
            raise v.error(f"{where}.guard", "region names from spec.regions ("
                          + ", ".join(sorted(regions)) + ")",
                          Text(f"unknown region {unknown[0]!r}"))
        used.update(atoms(g))
        parsed.append((index[t["from"]], index[t["to"]], g))
    names = tuple(sorted(used))
    if len(names) > MAX_ATOMS:  # refused before any of the 2^atoms letters is made
        raise v.error(f"{key}.transitions", f"guards over at most {MAX_ATOMS} regions (the "
                      "automaton reads every valuation of them)",
                      Text(f"{len(names)} regions, 2^{len(names)} valuations"))
    L = 1 << len(names)
    work = L * sum(_size(g) for _, _, g in parsed)
    if len(states) * L > MAX_TABLE or work > GUARD_WORK:
        raise v.error(key, f"an automaton of at most {MAX_TABLE} table entries (states x "
                      f"2^regions) and guards of at most {GUARD_WORK:.3g} evaluations",
                      Text(f"{len(states)} states x {L} valuations, {work:.3g} evaluations"))
    delta = np.full((len(states), L), -1, np.int64)
    letters = np.arange(L)
    bits = {a: (letters >> b) & 1 == 1 for b, a in enumerate(names)}
    clash = None  # (letter, state, successor so far, other successor): the first, by letter
    for src, dst, g in parsed:  # every valuation at once; the same first clash as one by one
        row = delta[src]
        hit = _eval_all(g, bits, L)
        bad = hit & (row >= 0) & (row != dst)
        if bad.any() and (clash is None or int(np.argmax(bad)) < clash[0]):
            letter = int(np.argmax(bad))
            clash = (letter, src, int(row[letter]), dst)
        row[hit & (row < 0)] = dst
    if clash is not None:
        letter, src, old, dst = clash
        raise v.error(f"{key}.transitions", "a deterministic automaton (one "
                      "successor per state and valuation)",
                      Text(f"state {states[src]} on {_show(names, letter)} goes to "
                           f"{states[old]} and {states[dst]}"))
    missing = np.argwhere(delta < 0)
    if len(missing):
        s, letter = missing[0]
        raise v.error(f"{key}.transitions", "a complete automaton (a transition for every state "
                      "and valuation)", Text(f"state {states[s]} has no transition for "
                                             f"{_show(names, int(letter))}"))
    accepting = np.zeros(len(states), bool)
    accepting[[index[a] for a in acc]] = True
    delta, accepting, init, old = minimize(delta, accepting, index[raw["initial"]])
    return DFA(atoms=names, delta=delta, initial=init, accepting=accepting,
               names=tuple(states[i] for i in old))


#: Most guard evaluations of an explicit automaton: guard nodes x valuations, each an array
#: element (well under a second).
GUARD_WORK = 1 << 28


def _problem(text: str, exc: FormulaError, here: str = "") -> Text:
    """What a malformed formula is, shown whole when short, else by position and length (a
    one-line message shows at most 80 characters of it)."""
    at = "" if exc.pos is None else f" at position {exc.pos}"
    full = f"{text!r}: {exc.what}{at}{here}"
    if len(full) <= 80:
        return Text(full)
    return Text(f"a {len(text)}-character formula: {exc.what}{at}")


def _size(f: tuple) -> int:
    """Nodes of a parsed formula (as a tree)."""
    return 1 + sum(_size(g) for g in f[1:] if isinstance(g, tuple))


def _eval_all(f: tuple, bits: dict, L: int) -> np.ndarray:
    """(L,) bool: the boolean formula ``f`` under each valuation (``bits[atom]``: (L,) bool)."""
    op = f[0]
    if op in ("true", "false"):
        return np.full(L, op == "true")
    if op == "ap":
        return bits[f[1]]
    if op == "not":
        return ~_eval_all(f[1], bits, L)
    a, b = _eval_all(f[1], bits, L), _eval_all(f[2], bits, L)
    return a & b if op == "and" else a | b


def _show(names: tuple, letter: int) -> str:
    if not names:
        return "any valuation"
    return "{" + ", ".join(a if (letter >> b) & 1 else f"!{a}" for b, a in enumerate(names)) + "}"


def _temporal(f: tuple) -> bool:
    if f[0] in ("X", "N", "U", "R"):
        return True
    return any(isinstance(g, tuple) and _temporal(g) for g in f[1:])

