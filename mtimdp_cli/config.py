"""YAML config: one constraint table per section, validated once, at load time.

Every problem raises :class:`ConfigError` with one message shape::

    FILE: SECTION.KEY: expected WHAT IS ALLOWED, got WHAT WAS RECEIVED

The tables below are also what the invalid-config tests are generated from.

Numbers follow one rule, in a YAML file and in ``--set`` alike (:meth:`_Validator.value`):

* a number written in scientific notation is a number wherever a number is expected
  (``1e-6``, ``2e4``: YAML 1.1 reads them as strings without a dot and a signed exponent);
* an integer key takes a whole number in any notation (``2e4``, ``20000.0``) as that integer;
  ``2.5e0`` is refused;
* a single number for a per-axis list (one entry per state axis ``n`` or input axis ``m``:
  ``partition.cells: 22``, ``domain.lower: -10``, a box's ``lower``) stands for that number on
  every axis.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import ConfigError, Text
from .horizon import Horizon
from .nonlinear import Drift
from .paper_mode import PaperMode
from .spec.model import DEFAULT_TOLERANCE, Spec, make_spec
from .spec.model import TYPES as SPEC_TYPES
from .uncertainty import ModelSet, true_model_allowed


@dataclass(frozen=True)
class Field:
    """One config key: its kind, shape (symbolic dims) and allowed values."""

    kind: str  # float, int, bool, str, token, choice, starts, noise_source, vector, matrix, ...
    required: bool = False
    default: Any = None
    shape: tuple = ()  # symbols "n" (state dim), "m" (input dim), "k" (mixture size)
    low: float | None = None  # inclusive unless low_open
    high: float | None = None
    low_open: bool = False
    choices: tuple = ()
    doc: str = ""


F = Field
NAME_MAX = 100
#: Names system.constants may not take (system.f's own).
RESERVED_NAMES = ("pi", "e", "sin", "cos", "exp", "log", "sqrt", "tanh", "abs")
#: Most vertex models in system.models.
MAX_MODELS = 64
NAME_RE = re.compile(rf"[A-Za-z0-9_-][A-Za-z0-9._-]{{0,{NAME_MAX - 1}}}")
SCHEMA: dict[str, dict[str, Field]] = {
    "": {
        "name": F("token", doc="run name (letters, digits, '._-', at most 100 characters, "
                  "not starting with a dot); default: the file name without extension"),
        "seed": F("int", default=0, low=0, doc="master seed for everything random"),
        "horizon": F("horizon", required=True, low=0, high=100000,
                     doc="K, time steps to reach the goal (a multiple of system.lump); inf: no "
                         "bound (see spec.tolerance)"),
        "method": F("choice", default="mtp", choices=("stp", "mtp"),
                    doc="single-target (STP) or multiple-target (MTP) abstraction"),
    },
    "system": {
        "A": F("matrix", required=True, shape=("n", "n"), doc="state matrix"),
        "B": F("matrix", required=True, shape=("n", "m"),
               doc="input matrix, n x m; B_T of the lumped model must have full row rank n"),
        "q": F("vector", shape=("n",), doc="constant drift, default 0"),
        "state_names": F("names", shape=("n",),
                         doc="a name per state axis for figures, units included, e.g. "
                             "['position [m]', 'velocity [m/s]']; default x1, x2, ..."),
        "lump": F("lump", default=1, low=1, high=1000,
                  doc="T, time steps per abstraction step (an integer, or auto: the smallest T "
                      "with B_T of full row rank)"),
        "models": F("models", doc="vertex models [{A, B, q}, ...] (each key optional: the "
                    "nominal one) whose convex hull holds the true model; the controller acts "
                    "on system.A, B, q; the intervals hold for every model of the hull"),
        "q_uncertain": F("box", doc="{lower, upper}: a bounded additive term eta in this box "
                         "at every step (true drift q + eta)"),
        "f": F("drift", doc="nonlinear drift: x+ = f(x) + B u + q + w, one expression per state "
               "over x1..xn, system.constants, pi, e, + - * / ** (whole exponents) and sin, "
               "cos, exp, log, sqrt, tanh, abs; system.A is then the linear part the feedback "
               "cancels, and the bounds hold for the rest over each cell (lump 1)"),
        "constants": F("constants", doc="named numbers for system.f, e.g. {g: 9.81, l: 1.0}"),
        "target_size": F("vector", shape=("n",), low=0.0, low_open=True,
                         doc="one-input systems without lumping: full widths of the box around "
                             "each target cell's centre that an action steers the mean into "
                             "(method stp, lump 1); the intervals hold for every mean in it"),
    },
    "domain": {
        "lower": F("vector", required=True, shape=("n",)),
        "upper": F("vector", required=True, shape=("n",)),
    },
    "partition": {
        "cells": F("intvector", required=True, shape=("n",), low=1, high=10**6,
                   doc="cells per axis"),
    },
    "inputs": {
        "lower": F("vector", required=True, shape=("m",)),
        "upper": F("vector", required=True, shape=("m",)),
    },
    "goal": {"boxes": F("boxes", doc="list of {lower, upper} boxes")},
    "unsafe": {"boxes": F("boxes", default=(), doc="list of {lower, upper} boxes")},
    "noise": {
        "samples_file": F("str", doc=".npy or .csv file of recorded noise samples, Z x n"),
        "generator": F("choice", choices=("gaussian", "uniform", "laplace", "gaussian_mixture",
                                          "student_t"), doc="synthetic noise for experiments"),
        "count": F("int", low=1, high=10**8, doc="Z, number of samples to generate"),
        "seed": F("int", low=0, doc="seed of the generator; default: top-level seed"),
        "mean": F("vector", shape=("n",)),
        "cov": F("matrix", shape=("n", "n")),
        "lower": F("vector", shape=("n",)),
        "upper": F("vector", shape=("n",)),
        "scale": F("vector", shape=("n",), low=0.0, low_open=True),
        "df": F("float", low=0.0, low_open=True),
        "weights": F("vector", shape=("k",), low=0.0),
        "means": F("matrix", shape=("k", "n")),
        "covs": F("tensor", shape=("k", "n", "n")),
    },
    "confidence": {
        "beta": F("float", default=1e-8, low=0.0, high=1.0, low_open=True,
                  doc="confidence parameter of each PAC interval"),
    },
    "targets": {
        "shapes": F("shapes", default=(), doc="block shapes of multiple-target sets, e.g. [[2,1]]"),
        "singletons": F("bool", default=False, doc="MTP: also keep single-cell targets"),
        "lattice": F("intvector", shape=("n",), low=1, high=10**6,
                     doc="anchor target sets only every k-th cell per axis (fine grids)"),
        "max_per_cell": F("int", low=1, high=10**6,
                          doc="keep per cell the k enabled actions nearest to the goal"),
    },
    "unseen": {
        "rule": F("choice", default="window", choices=("window", "drop"),
                  doc="window: sound; drop: the paper's rule (not covered by the guarantee)"),
        "window": F("window", doc="offset window per axis, [[lo, hi], ...] in cells"),
        "pilot": F("int", low=1,
                   doc="samples set aside to choose the window when none is given; default "
                       "min(1000, max(100, Z / 10)) of the Z (lumped) samples, at most Z / 2"),
        "margin": F("int", default=1, low=0, high=1000,
                    doc="cells added on each side of the pilot's offset range"),
    },
    "labelling": {
        "goal": F("choice", default="inner", choices=("inner", "overlap"),
                  doc="inner: cells inside G (sound); overlap: cells touching G (paper's code)"),
    },
    "paper": {  # the paper's Table I reading (mtimdp_cli/paper_mode.py); NOT covered
        "mtp_rows": F("choice", default="c_star", choices=("c_star", "both"),
                      doc="MTP sub-regions: the c* rule's (sound) or every cell of the target set"),
        "lower_floor": F("float", default=0.0, low=0.0, high=0.01,
                         doc="lower bound of every listed successor at least this (DynAbs: 1e-4;"
                             " NOT sound); 0: off"),
        "count": F("choice", default="model", choices=("model", "dynabs"),
                   doc="transitions as the model has them or as DynAbs writes them"),
        "alpha": F("choice", default="theorem2", choices=("theorem2", "enabled_pairs"),
                   doc="reported confidence: beta N M L_max or beta N (enabled pairs) 2"),
    },
    "expect": {
        "min_reach_fraction": F("float", low=0.0, high=1.0),
        "min_lower_bound": F("float", low=0.0, high=1.0),
        "at": F("vector", shape=("n",), doc="state where min_lower_bound must hold"),
        "max_violations": F("int", low=0, doc="simulated starts allowed below their bound"),
    },
    "simulate": {
        "runs": F("int", default=1000, low=1, high=10**7),
        "delta": F("float", default=1e-3, low=0.0, high=1.0, low_open=True,
                   doc="level of each start's confidence interval (1 - delta)"),
        "starts": F("starts", default="centres",
                    doc="'centres': the centre of every cell with an action; an integer k: k of "
                        "them, drawn without replacement with the simulation seed"),
        "noise": F("noise_source",
                   doc="held-out noise of the simulation: a samples file (.npy/.csv, relative "
                       "to the config) or 'config' (the noise generator, fresh seed)"),
        "model": F("true_model", default="nominal",
                   doc="the true system simulated: nominal, vertex:I (system.models[I], eta at "
                       "the corner given by the bits of I) or random (a member of the hull and "
                       "an eta drawn with the simulation seed)"),
    },
    "spec": {
        "type": F("choice", default="reach_avoid", choices=SPEC_TYPES,
                  doc="the task: reach_avoid, reach, safety or temporal (regions + ltlf/dfa)"),
        "tolerance": F("float", default=DEFAULT_TOLERANCE, low=0.0, high=1.0, low_open=True,
                       doc="horizon inf: stop when the lower and upper sequences are this close"),
        "max_iterations": F("int", default=100000, low=1, high=10**8,
                            doc="horizon inf: cap on interval-iteration steps"),
        "steps": F("int", default=200, low=1, high=10**6,
                   doc="horizon inf: steps per simulated trajectory"),
        "every_step": F("bool", default=False,
                        doc="lumped systems (system.lump > 1): certify that no intermediate "
                            "time step leaves the domain or enters an unsafe cell, not only the "
                            "lumped times (default false: the paper's event; true costs a PAC "
                            "event per boundary state-action and lowers bounds near the "
                            "boundary)"),
        "regions": F("regions", doc="temporal: {name: [boxes]}"),
        "ltlf": F("str", doc="temporal: co-safe LTLf formula over the region names"),
        "dfa": F("dfa", doc="temporal: {states, initial, accepting, transitions}"),
    },
}
#: Sections whose YAML value is a list rather than a mapping (stored under one pseudo-key).
LIST_SECTIONS = {"goal": "boxes", "unsafe": "boxes"}
NOISE_PARAMS = {
    "gaussian": ("mean", "cov"),
    "uniform": ("lower", "upper"),
    "laplace": ("mean", "scale"),
    "gaussian_mixture": ("weights", "means", "covs"),
    "student_t": ("df", "mean", "cov"),
}


@dataclass(frozen=True)
class NoiseSpec:
    """Where the noise samples come from."""

    samples_file: Path | None
    generator: str | None
    count: int
    seed: int
    params: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Config:
    """A validated run description (arrays are float64, dims consistent)."""

    name: str
    source: str
    seed: int
    A: np.ndarray
    B: np.ndarray
    q: np.ndarray
    domain_lower: np.ndarray
    domain_upper: np.ndarray
    cells: tuple[int, ...]
    u_lower: np.ndarray
    u_upper: np.ndarray
    goal: np.ndarray  # (k, 2, n): lower/upper corners
    unsafe: np.ndarray
    horizon: int | None  # None: horizon inf (spec.infinite)
    method: str
    noise: NoiseSpec
    beta: float
    target_shapes: tuple[tuple[int, ...], ...]
    singletons: bool
    lattice: tuple[int, ...] | None
    max_per_cell: int | None
    unseen: str
    window: np.ndarray | None  # (n, 2) int or None
    pilot: int | None  # None: pilot_size(Z) of the Z samples (unseen.pilot not given)
    margin: int
    goal_rule: str
    expect: dict
    simulate: dict
    paper: PaperMode = PaperMode()
    lump: int = 1  # T: time steps per step of the abstraction (module lumping)
    spec: Spec = field(default_factory=Spec)  # the task (default: finite reach-avoid)
    state_names: tuple[str, ...] | None = None  # axis names for figures (system.state_names)
    models: ModelSet | None = None  # the set the true model lies in (module uncertainty)
    target_size: np.ndarray | None = None  # (n,) target boxes of a one-input system
    drift: Drift | None = None  # nonlinear f of x+ = f(x) + B u + q + w (module nonlinear)

    @property
    def ndim(self) -> int:
        return len(self.cells)

    @property
    def task_horizon(self) -> Horizon:
        """The horizon of the task: ``horizon`` time steps, ``horizon / lump`` steps of the
        abstraction, or infinite."""
        return Horizon.from_steps(self.horizon, self.lump)

    def replace(self, **changes: Any) -> Config:
        from dataclasses import replace

        return replace(self, **changes)

    def to_raw(self) -> dict:
        """The YAML mapping of this (validated, possibly modified) config.

        ``parse_config(cfg.to_raw())`` gives the same config back; run folders store this, so a
        run records the config it was actually built from.
        """
        nz = self.noise
        if nz.samples_file is not None:
            noise: dict[str, Any] = {"samples_file": str(Path(nz.samples_file).resolve())}
        else:
            noise = {"generator": nz.generator, **{k: _plain(v) for k, v in nz.params.items()},
                     "count": nz.count, "seed": nz.seed}
        unseen: dict[str, Any] = {"rule": self.unseen, "pilot": self.pilot, "margin": self.margin}
        if self.pilot is None:  # the default: chosen from the samples' number
            del unseen["pilot"]
        if self.window is not None:
            unseen["window"] = _plain(self.window)
        # a config without a spec section stays without one
        extra = {} if self.spec.to_raw() == Spec().to_raw() else {"spec": self.spec.to_raw()}
        return {
            "name": self.name, "seed": self.seed,
            "horizon": "inf" if self.horizon is None else self.horizon, "method": self.method,
            "system": {"A": _plain(self.A), "B": _plain(self.B), "q": _plain(self.q),
                       **({"lump": self.lump} if self.lump != 1 else {}),
                       **({"state_names": list(self.state_names)} if self.state_names
                          else {}),
                       **(self.models.to_raw() if self.models else {}),
                       **({"target_size": _plain(self.target_size)}
                          if self.target_size is not None else {}),
                       **({"f": list(self.drift.texts), "constants": dict(self.drift.constants)}
                          if self.drift is not None else {})},
            "domain": {"lower": _plain(self.domain_lower), "upper": _plain(self.domain_upper)},
            "partition": {"cells": list(self.cells)},
            "inputs": {"lower": _plain(self.u_lower), "upper": _plain(self.u_upper)},
            "goal": [{"lower": _plain(b[0]), "upper": _plain(b[1])} for b in self.goal],
            "unsafe": [{"lower": _plain(b[0]), "upper": _plain(b[1])} for b in self.unsafe],
            "noise": noise,
            "confidence": {"beta": self.beta},
            "targets": {"shapes": [list(t) for t in self.target_shapes],
                        "singletons": self.singletons,
                        **({"lattice": list(self.lattice)} if self.lattice else {}),
                        **({"max_per_cell": self.max_per_cell} if self.max_per_cell else {})},
            "unseen": unseen,
            "labelling": {"goal": self.goal_rule},
            "expect": {k: _plain(v) for k, v in self.expect.items()},
            "simulate": dict(self.simulate),
            **({"paper": self.paper.to_dict()} if self.paper.active else {}),
            **extra,
        }


#: The default pilot (``unseen.pilot`` not given): ``PILOT_SHARE`` of the Z samples, at least
#: ``PILOT_MIN`` (a window estimated from fewer is loose at its ends) and at most ``PILOT_MAX``
#: (more changes the window little), never more than half of them (the rest are counted).
PILOT_SHARE, PILOT_MIN, PILOT_MAX = 0.1, 100, 1000


def pilot_size(z: int) -> int:
    """Samples of ``z`` set aside by default to choose the window:
    ``min(PILOT_MAX, max(PILOT_MIN, z / 10), z / 2)`` (0 when ``z < 2``)."""
    return min(PILOT_MAX, max(PILOT_MIN, int(z * PILOT_SHARE)), z // 2)


def _plain(x: Any) -> Any:
    return np.asarray(x).tolist() if isinstance(x, np.ndarray) else x


def load_config(path: str | Path, overrides: Sequence[tuple[str, Any]] = ()) -> Config:
    """Read and validate a YAML config file, with ``overrides`` applied first (see
    :func:`apply_overrides`)."""
    path = Path(path)
    raw = apply_overrides(read_config_file(path), overrides)
    return parse_config(raw, source=str(path), base_dir=path.parent,
                        default_name=default_name(path))


def read_config_file(path: str | Path) -> Any:
    """The YAML contents of a config file, not yet validated (what :func:`parse_config` takes)."""
    path = Path(path)
    src = str(path)
    from .errors import InputError
    from .files import read_bytes

    try:
        data = read_bytes(path, "config file")
    except InputError as exc:
        raise ConfigError("file", "a readable YAML file", Text(exc.message), source=src) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError("file", "a UTF-8 text file", Text(f"byte 0x{data[exc.start]:02x} at "
                          f"offset {exc.start}"), source=src) from None
    try:
        raw = load_yaml(text)
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f"line {line + 1}" if line is not None else "the file"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError("yaml", f"valid YAML ({where})", Text(problem), source=src) from None
    except YamlLimitError as exc:
        raise ConfigError("yaml", exc.allowed, Text(exc.got), source=src) from None
    return raw


#: Deepest nesting of collections in a YAML config (the deepest key of the tables is 5 levels
#: down: spec.dfa.transitions[i].guard) and most nodes once aliases are expanded: a deeply nested
#: document or an alias bomb is refused from its events, before anything is built.
YAML_MAX_DEPTH = 100
YAML_MAX_NODES = 1_000_000


class YamlLimitError(ValueError):
    """A YAML text beyond :data:`YAML_MAX_DEPTH` / :data:`YAML_MAX_NODES` (or with an alias to
    a node that contains it); ``allowed`` and ``got`` say so in a ConfigError's words."""

    def __init__(self, allowed: str, got: str):
        self.allowed, self.got = allowed, got
        super().__init__(f"expected {allowed}, got {got}")


def load_yaml(text: str) -> Any:
    """``yaml.safe_load(text)`` once the text's events show it small enough: nested at most
    :data:`YAML_MAX_DEPTH` levels, at most :data:`YAML_MAX_NODES` nodes with every alias
    expanded (an alias counts the nodes of its anchor), no alias inside its own anchor.

    Raises ``yaml.YAMLError`` (malformed) or :class:`YamlLimitError`.
    """
    count = 0
    size: dict[str, int] = {}  # anchor -> nodes of its node, aliases expanded
    open_: list[tuple[str | None, int]] = []  # (anchor, count before) of the open collections
    for ev in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(ev, yaml.AliasEvent):
            if ev.anchor in (a for a, _ in open_):
                raise YamlLimitError("no alias inside its own anchor",
                                     f"*{ev.anchor} at line {ev.start_mark.line + 1}")
            count += size.get(ev.anchor, 1)
        elif isinstance(ev, yaml.ScalarEvent):
            count += 1
            if ev.anchor is not None:
                size[ev.anchor] = 1
        elif isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            open_.append((ev.anchor, count))
            count += 1
            if len(open_) > YAML_MAX_DEPTH:
                raise YamlLimitError(f"at most {YAML_MAX_DEPTH} levels of nesting",
                                     f"more at line {ev.start_mark.line + 1}")
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            anchor, before = open_.pop()
            if anchor is not None:
                size[anchor] = count - before
        if count > YAML_MAX_NODES:
            raise YamlLimitError(f"at most {YAML_MAX_NODES} values with aliases expanded",
                                 f"more by line {ev.start_mark.line + 1}")
    try:
        return yaml.safe_load(text)
    except RecursionError:  # not expected after the depth check: still one line
        raise YamlLimitError(f"at most {YAML_MAX_DEPTH} levels of nesting",
                             "nesting beyond Python's recursion limit") from None


def default_name(path: Path) -> str:
    """The run name of a config without ``name``: its file name, made a valid name token."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", path.stem).lstrip(".")[:NAME_MAX]
    return name or "run"


#: Where override-key errors point (the command-line option that carries them).
OVERRIDE_SOURCE = "--set"


def override_field(key: str) -> tuple[str, str, Field]:
    """The section, key and :class:`Field` an override key names.

    ``SECTION.KEY`` (``partition.cells``, ``noise.seed``), a top-level key (``seed``,
    ``horizon``) or a list section (``goal``, ``unsafe``: the whole list of boxes).
    Raises :class:`ConfigError` (source ``--set``) for a key the tables do not have.
    """
    if key in SCHEMA[""]:
        return "", key, SCHEMA[""][key]
    if key in LIST_SECTIONS:
        return key, LIST_SECTIONS[key], SCHEMA[key][LIST_SECTIONS[key]]
    sec, _, name = key.partition(".")
    if sec in SCHEMA and sec and sec not in LIST_SECTIONS:
        if name in SCHEMA[sec]:
            return sec, name, SCHEMA[sec][name]
        known = ", ".join(f"{sec}.{k}" for k in SCHEMA[sec])
        raise ConfigError(key, f"a known key (one of {known})", Text("unknown key"),
                          source=OVERRIDE_SOURCE)
    sections = sorted([*SCHEMA[""], *(f"{s}.KEY" for s in SCHEMA if s and s not in LIST_SECTIONS),
                       *LIST_SECTIONS])
    raise ConfigError(key, "a config key (one of " + ", ".join(sections) + ")",
                      Text("unknown key"), source=OVERRIDE_SOURCE)


def apply_overrides(raw: Any, overrides: Sequence[tuple[str, Any]]) -> Any:
    """A copy of the YAML mapping ``raw`` with each ``(key, value)`` set, in order.

    Keys as for :func:`override_field`. Values are validated afterwards, with the rest of
    the config, by :func:`parse_config`, under the rule for numbers of a YAML file (module
    docstring): ``partition.cells=20`` is 20 on every axis, ``noise.count=2e4`` is 20000.
    The returned mapping already has the state-axis lists and integers that rule makes
    (``partition.cells: [20, 20]``, ``noise.count: 20000``).
    """
    if not overrides or not isinstance(raw, dict):
        return raw
    out = copy.deepcopy(raw)
    for key, value in overrides:
        sec, name, f = override_field(key)
        value = _coerce_override(f, value, out)
        if not sec:
            out[name] = value
        elif sec in LIST_SECTIONS:
            out[sec] = value
        else:
            section = out.get(sec)
            out[sec] = {**(section if isinstance(section, dict) else {}), name: value}
    return out


def _coerce_override(f: Field, value: Any, raw: dict) -> Any:
    # The validator's rule (module docstring), applied early for the raw mapping's sake.
    def whole(x: Any) -> Any:
        if isinstance(x, float) and f.kind in ("int", "intvector") and x.is_integer():
            return int(x)
        return x

    if f.shape == ("n",) and isinstance(value, (int, float)) and not isinstance(value, bool):
        A = raw.get("system", {}).get("A") if isinstance(raw.get("system"), dict) else None
        if isinstance(A, list) and A:
            return [whole(value)] * len(A)
    if isinstance(value, list):
        return [whole(x) for x in value]
    return whole(value)


def parse_config(raw: Any, *, source: str = "<config>", base_dir: Path | None = None,
                 default_name: str = "run") -> Config:
    """Validate a config already parsed from YAML (a dict)."""
    v = _Validator(source)
    if not isinstance(raw, dict):
        raise v.error("config", "a mapping of sections", type(raw).__name__)
    sections = _split_sections(raw, v)
    dims: dict[str, int] = {}
    A = sections["system"].get("A")
    lower = sections["domain"].get("lower")
    if isinstance(A, list) and A:  # n is fixed by A; every other n-sized value is checked
        dims["n"] = len(A)
    elif isinstance(lower, list) and lower:
        dims["n"] = len(lower)
    B = sections["system"].get("B")
    if isinstance(B, list) and B and isinstance(B[0], list):
        dims["m"] = len(B[0])
        _check_input_box_size(v, sections["inputs"], dims["m"])
    weights = sections["noise"].get("weights")
    if isinstance(weights, list):
        dims["k"] = len(weights)
    vals = {sec: v.section(sec, sections[sec], dims) for sec in SCHEMA}
    top, sysv, dom = vals[""], vals["system"], vals["domain"]
    n = dims.get("n", 0)

    A, B = sysv["A"], sysv["B"]
    target_size = sysv["target_size"]
    if target_size is not None:
        _check_target_boxes(v, B, sysv["lump"], top["method"], vals["targets"])
        lump = 1
    else:
        lump = _lump(v, A, B, sysv["lump"], "lump" in sections["system"])
    if top["horizon"] != math.inf and top["horizon"] % lump:
        raise v.error("horizon", f"a multiple of system.lump = {lump} (the horizon counts time "
                      f"steps, {lump} per step of the abstraction)", top["horizon"])
    q = sysv["q"] if sysv["q"] is not None else np.zeros(n)
    lo, hi = dom["lower"], dom["upper"]
    if np.any(hi <= lo):
        raise v.error("domain", "lower < upper on every axis (a non-empty box)",
                      Text(f"lower {lo.tolist()}, upper {hi.tolist()}"))
    ulo, uhi = vals["inputs"]["lower"], vals["inputs"]["upper"]
    if np.any(uhi < ulo):
        raise v.error("inputs", "lower <= upper on every axis",
                      Text(f"lower {ulo.tolist()}, upper {uhi.tolist()}"))
    if np.any(uhi - ulo <= 0):
        raise v.error("inputs", "a box with non-empty interior (Assumption 1: Pre sets must "
                      "have volume)", Text(f"lower {ulo.tolist()}, upper {uhi.tolist()}"))
    goal_boxes = vals["goal"]["boxes"]
    goal = v.boxes_inside("goal", np.zeros((0, 2, n)) if goal_boxes is None else goal_boxes, lo,
                          hi, allow_empty=True)
    unsafe = v.boxes_inside("unsafe", vals["unsafe"]["boxes"], lo, hi, allow_empty=True)
    regions = vals["spec"]["regions"]
    for name, boxes in (regions or {}).items():
        v.boxes_inside(f"spec.regions.{name}", boxes, lo, hi, allow_empty=False)
    spec = make_spec(v, vals["spec"], top["horizon"], goal_boxes is not None, goal, unsafe,
                     regions)
    noise = _noise_spec(v, vals["noise"], top["seed"], base_dir, n)
    tg = vals["targets"]
    if top["method"] == "mtp" and not tg["shapes"] and not tg["singletons"]:
        raise v.error("targets.shapes", "at least one block shape for method mtp (e.g. [[2, 1]])",
                      [])
    for s in tg["shapes"]:
        if len(s) != n:
            raise v.error("targets.shapes", f"shapes with {n} entries (one per axis)", list(s))
    un = vals["unseen"]
    window = un["window"]
    if window is not None and window.shape != (n, 2):
        raise v.error("unseen.window", f"{n} pairs [lo, hi] (one per axis)", window.tolist())
    if un["rule"] == "window" and window is None and noise.samples_file is None:
        if un["pilot"] is not None and un["pilot"] >= noise.count:
            raise v.error("unseen.pilot", f"fewer than noise.count = {noise.count} samples",
                          un["pilot"])
        if un["pilot"] is None and pilot_size(noise.count) < 1:
            raise v.error("noise.count", "at least 2 samples (the default unseen.pilot sets "
                          "half of them aside to choose the window), or an unseen.window",
                          noise.count)
    models = _model_set(v, sysv, A, B, q, lump, un["rule"], vals["simulate"]["model"])
    if spec.every_step and lump > 1 and models is not None:
        raise v.error("spec.every_step", "false with system.models or q_uncertain (the "
                      "intermediate states of a model set are not bounded yet)", True)
    drift = _drift(v, sysv, n, lump, models is not None and sysv["models"] is not None)
    ex = vals["expect"]
    if ex.get("min_lower_bound") is not None and ex.get("at") is None:
        raise v.error("expect.at", "a state where expect.min_lower_bound must hold", None)
    if ex.get("at") is not None and ex.get("min_lower_bound") is None:
        raise v.error("expect.min_lower_bound", "a bound to check at expect.at",
                      Text("nothing"))
    return Config(
        name=top["name"] or default_name, source=source, seed=top["seed"], A=A, B=B, q=q,
        domain_lower=lo, domain_upper=hi, cells=tuple(int(c) for c in vals["partition"]["cells"]),
        u_lower=ulo, u_upper=uhi, goal=goal, unsafe=unsafe,
        horizon=None if spec.infinite else top["horizon"],
        method=top["method"], noise=noise, beta=vals["confidence"]["beta"],
        target_shapes=tuple(tuple(s) for s in tg["shapes"]), singletons=tg["singletons"],
        lattice=None if tg["lattice"] is None else tuple(int(v) for v in tg["lattice"]),
        max_per_cell=tg["max_per_cell"],
        unseen=un["rule"], window=window, pilot=un["pilot"], margin=un["margin"],
        goal_rule=vals["labelling"]["goal"],
        expect={k: val for k, val in ex.items() if val is not None},
        simulate=_simulate(vals["simulate"], base_dir),
        paper=PaperMode(**vals["paper"]), lump=lump, spec=spec,
        state_names=None if sysv["state_names"] is None else tuple(sysv["state_names"]),
        models=models, target_size=target_size, drift=drift,
    )


def _drift(v: _Validator, sysv: dict, n: int, lump: int, has_models: bool) -> Drift | None:
    """system.f parsed (module expressions): never evaluated as Python."""
    from .expressions import ExpressionError, parse

    texts, consts = sysv["f"], sysv["constants"] or {}
    if texts is None:
        if sysv["constants"] is not None:
            raise v.error("system.constants", "system.f to use them", Text("no system.f"))
        return None
    if lump != 1:
        raise v.error("system.lump", "1 with system.f (the lumped map of a nonlinear drift is "
                      "not linear)", lump)
    if has_models:
        raise v.error("system.models", "no vertex models with system.f (a nonlinear drift's "
                      "uncertainty: system.q_uncertain)", Text("both given"))
    exprs = []
    for i, text in enumerate(texts):
        try:
            exprs.append(parse(text, n, consts))
        except ExpressionError as exc:
            raise v.error(f"system.f[{i}]", str(exc), text) from None
    return Drift(texts=tuple(texts), exprs=tuple(exprs), constants=tuple(consts.items()))


def _check_target_boxes(v: _Validator, B: np.ndarray, lump: Any, method: str,
                        targets: dict) -> None:
    """Target boxes (module target_boxes): one input, no lumping, single-cell targets."""
    if B.shape[1] != 1:
        raise v.error("system.target_size", "a system with one input (B with one column; with "
                      "more inputs, lump time steps with system.lump instead)",
                      Text(f"B with {B.shape[1]} columns"))
    if lump != 1:
        raise v.error("system.lump", "1 with system.target_size (target boxes replace lumping)",
                      lump)
    if method != "stp":
        raise v.error("method", "stp with system.target_size (each action aims at one cell's "
                      "box)", method)
    if targets.get("lattice") is not None:
        raise v.error("targets.lattice", "no lattice with system.target_size (every cell is a "
                      "target)", targets["lattice"].tolist())


def _model_set(v: _Validator, sysv: dict, A: np.ndarray, B: np.ndarray, q: np.ndarray,
               lump: int, rule: str, sim_model: str) -> ModelSet | None:
    """The set the true model lies in (None: the nominal model is exact)."""
    vertices, box = sysv["models"], sysv["q_uncertain"]
    if vertices is None and box is None:
        allowed = true_model_allowed(sim_model, 0)
        if allowed:
            raise v.error("simulate.model", allowed, sim_model)
        return None
    if rule != "window":
        raise v.error("unseen.rule", "window (the paper's drop rule has no meaning for a set of "
                      "models)", rule)
    vertices = vertices or [{}]
    n = len(A)
    lo, hi = box if box is not None else (np.zeros(n), np.zeros(n))
    ms = ModelSet(A=np.array([m.get("A", A) for m in vertices]),
                  B=np.array([m.get("B", B) for m in vertices]),
                  q=np.array([m.get("q", q) for m in vertices]), eta_lower=lo, eta_upper=hi)
    from .uncertainty import MAX_SEQUENCES

    if ms.n_vertices ** lump > MAX_SEQUENCES:
        raise v.error("system.models", f"at most {MAX_SEQUENCES} lumped vertex sequences "
                      f"(models ** lump)", Text(f"{ms.n_vertices} models, lump {lump}: "
                                                f"{ms.n_vertices ** lump}"))
    allowed = true_model_allowed(sim_model, ms.n_vertices)
    if allowed:
        raise v.error("simulate.model", allowed, sim_model)
    return ms


def _check_input_box_size(v: _Validator, inputs: dict, m: int) -> None:
    """inputs.lower/upper give the per-step box U (m numbers), whatever the lump."""
    for key in ("lower", "upper"):
        x = inputs.get(key)
        if isinstance(x, list) and len(x) != m:
            raise v.error(f"inputs.{key}", f"{m} numbers: the per-step input box U, one bound "
                          f"per column of system.B (lumping forms U^T itself)", x)


def _lump(v: _Validator, A: np.ndarray, B: np.ndarray, lump: int | str, given: bool) -> int:
    """Resolve ``system.lump`` (auto: smallest T <= n with B_T of full row rank) and check that
    B_T has full row rank. A singular A^T is fine: the cells' images are then flat, which the
    cover test of :mod:`enabled_actions` decides exactly (``_point_axes_cover``)."""
    from .lumping import MAX_LUMP_PER_AXIS, auto_lump, lumped_matrices, row_rank

    n, m = B.shape
    if lump == "auto":
        T = auto_lump(A, B)
        if T is None:
            rank = row_rank(lumped_matrices(A, B, np.zeros(n), n)[1])
            raise v.error("system.lump", f"a lump T <= n = {n} with B_T = [A^(T-1) B, ..., A B, "
                          f"B] of full row rank {n}", Text(f"auto, but rank B_T = {rank} at T = "
                                                           f"{n}: (A, B) is not controllable"))
    else:
        T = int(lump)
        if T > MAX_LUMP_PER_AXIS * n:  # B_T has T m columns: every cover test grows with them
            raise v.error("system.lump", f"an integer >= 1, <= {MAX_LUMP_PER_AXIS} n = "
                          f"{MAX_LUMP_PER_AXIS * n} (B_T = [A^(T-1) B, ..., B] has T m columns, "
                          "and the build's cover tests grow with them) or auto", T)
        A_T, B_T, _ = lumped_matrices(A, B, np.zeros(n), T)
        rank = row_rank(B_T)
        if rank < n:
            if m == n and T == 1:
                raise v.error("system.B", "an invertible matrix (Assumption 1 of the paper; "
                              "or set system.lump to lump time steps)", B.tolist())
            hint = auto_lump(A, B)
            fix = f"system.lump: {hint} or auto" if hint else "a controllable pair (A, B)"
            if m == 1 and T == 1:
                fix += ", or system.target_size"
            raise v.error("system.lump" if given else "system.B",
                          f"B_T = [A^(T-1) B, ..., A B, B] of full row rank {n} (needs {fix})",
                          Text(f"rank {rank} with B {n} x {m} and lump {T}"))
    return T


def _simulate(sim: dict, base_dir: Path | None) -> dict:
    """The simulate section, with a held-out samples file as ``file:ABSOLUTE_PATH``."""
    noise = sim.get("noise")
    if noise is None or noise == "config":
        return sim
    p = Path(noise[len("file:"):] if noise.startswith("file:") else noise)
    if not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    return {**sim, "noise": f"file:{p.resolve()}"}


def _split_sections(raw: dict, v: _Validator) -> dict[str, dict]:
    sections: dict[str, dict] = {sec: {} for sec in SCHEMA}
    for key, value in raw.items():
        if key in SCHEMA[""]:
            sections[""][key] = value
        elif key in LIST_SECTIONS:
            sections[key] = {LIST_SECTIONS[key]: value}
        elif key in SCHEMA and key:
            if value is None:
                value = {}
            if not isinstance(value, dict):
                raise v.error(key, "a mapping of " + ", ".join(sorted(SCHEMA[key])),
                              type(value).__name__)
            sections[key] = value
        else:
            valid = sorted([k for k in SCHEMA if k] + list(SCHEMA[""]))
            raise v.error(str(key), "a known key (one of " + ", ".join(valid) + ")",
                          Text("unknown key"))
    return sections


def _noise_spec(v: _Validator, nz: dict, seed: int, base_dir: Path | None, n: int) -> NoiseSpec:
    if (nz["samples_file"] is None) == (nz["generator"] is None):
        raise v.error("noise", "exactly one of samples_file or generator", None)
    if nz["samples_file"] is not None:
        extra = [k for k in NOISE_PARAMS_ALL if nz.get(k) is not None] + \
            [k for k in ("count",) if nz.get(k) is not None]
        if extra:
            raise v.error(f"noise.{extra[0]}", "no generator parameter next to samples_file",
                          nz[extra[0]])
        p = Path(nz["samples_file"])
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        return NoiseSpec(samples_file=p, generator=None, count=0, seed=seed)
    gen = nz["generator"]
    needed = NOISE_PARAMS[gen]
    for k in needed:
        if nz.get(k) is None:
            raise v.error(f"noise.{k}", f"a value (required by generator {gen})", Text("nothing"))
    for k in NOISE_PARAMS_ALL:
        if k not in needed and nz.get(k) is not None:
            raise v.error(f"noise.{k}", f"only {', '.join(needed)} for generator {gen}",
                          Text("unexpected key"))
    if nz["count"] is None:
        raise v.error("noise.count", "the number of samples to generate (e.g. 20000)", None)
    params = {k: nz[k] for k in needed}
    for k in ("cov",) if "cov" in needed else ():
        _check_psd(v, f"noise.{k}", params[k])
    if gen == "gaussian_mixture":
        w = params["weights"]
        if not math.isclose(float(w.sum()), 1.0, rel_tol=1e-9) or np.any(w < 0):
            raise v.error("noise.weights", "non-negative weights summing to 1", w.tolist())
        for i, c in enumerate(params["covs"]):
            _check_psd(v, f"noise.covs[{i}]", c)
    if gen == "uniform" and np.any(params["upper"] <= params["lower"]):
        raise v.error("noise.upper", "upper > lower on every axis", params["upper"].tolist())
    seed_ = nz["seed"] if nz["seed"] is not None else seed
    return NoiseSpec(samples_file=None, generator=gen, count=nz["count"], seed=seed_,
                     params=params)


NOISE_PARAMS_ALL = ("mean", "cov", "lower", "upper", "scale", "df", "weights", "means", "covs")


def _check_psd(v: _Validator, key: str, m: np.ndarray) -> None:
    if not np.allclose(m, m.T, atol=1e-12) or np.linalg.eigvalsh((m + m.T) / 2).min() < -1e-12:
        raise v.error(key, "a symmetric positive semi-definite matrix", m.tolist())


#: A number as YAML 1.1 may leave it a string (``1e-6``, ``2e4``, ``1.0e6``).
_NUMBER_TEXT = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def number(x: Any) -> Any:
    """``x`` as a number when it is one written as text (scientific notation included; a whole
    one as an int when exact), else unchanged (booleans too: they are refused as numbers)."""
    if not isinstance(x, str) or not _NUMBER_TEXT.fullmatch(x.strip()):
        return x
    text = x.strip()
    value = float(text)
    if math.isfinite(value) and value.is_integer() and abs(value) < 2**63:
        from decimal import Decimal

        if Decimal(text) == int(value):  # exact: 2e4, not 1.00000000000000001e4
            return int(value)
    return value


def _whole(x: Any) -> Any:
    """A number for an integer key: a whole float (``2e4`` read as 20000.0) as that int."""
    x = number(x)
    if isinstance(x, float) and math.isfinite(x) and x.is_integer():
        return int(x)
    return x


def _is_scalar_number(x: Any) -> bool:
    x = number(x)
    return isinstance(x, (int, float)) and not isinstance(x, bool)


class _Validator:
    def __init__(self, source: str):
        self.source = source

    def error(self, key: str, allowed: str, received: Any) -> ConfigError:
        return ConfigError(key, allowed, received, source=self.source)

    def section(self, sec: str, values: dict, dims: dict[str, int]) -> dict:
        table = SCHEMA[sec]
        prefix = f"{sec}." if sec else ""
        if sec not in LIST_SECTIONS:
            for key in values:
                if key not in table:
                    raise self.error(f"{prefix}{key}", "a known key (one of "
                                     + ", ".join(sorted(table)) + ")", Text("unknown key"))
        out = {}
        for key, f in table.items():
            name = f"{prefix}{key}" if sec not in LIST_SECTIONS else sec
            if key not in values or values[key] is None:
                if f.required:
                    raise self.error(name, f"a value ({f.doc or f.kind})", Text("nothing"))
                out[key] = f.default
                continue
            out[key] = self.value(name, f, values[key], dims)
        return out

    def value(self, name: str, f: Field, x: Any, dims: dict[str, int]) -> Any:
        if f.kind == "str":
            if not isinstance(x, str) or not x:
                raise self.error(name, "a non-empty string", x)
            return x
        if f.kind == "token":
            # It names folders (runs/<name>-<method>): no separators, no '..', no hidden files.
            if not isinstance(x, str) or not NAME_RE.fullmatch(x):
                raise self.error(name, f"a name of letters, digits, '.', '_', '-' (at most "
                                 f"{NAME_MAX} characters, not starting with a dot)", x)
            return x
        if f.kind == "names":
            n = dims.get("n", -1)
            if not isinstance(x, list) or len(x) != n or not all(
                    isinstance(t, str) and t.strip() and len(t) <= 80 for t in x):
                raise self.error(name, f"a list of {n} names (non-empty strings, at most 80 "
                                 "characters)", x)
            return tuple(x)
        if f.kind == "starts":
            if x == "centres":
                return x
            if isinstance(_whole(x), int) and not isinstance(x, bool) and _whole(x) >= 1:
                return _whole(x)
            raise self.error(name, "'centres' or a number of starts >= 1", x)
        if f.kind == "noise_source":
            if not isinstance(x, str) or not x.strip():
                raise self.error(name, "a samples file (.npy or .csv) or 'config'", x)
            path = x[len("file:"):] if x.startswith("file:") else x
            if x != "config" and Path(path).suffix not in (".npy", ".csv", ".txt"):
                raise self.error(name, "a samples file (.npy or .csv) or 'config'", x)
            return x
        if f.kind == "bool":
            if not isinstance(x, bool):
                raise self.error(name, "true or false", x)
            return x
        if f.kind == "choice":
            if x not in f.choices:
                raise self.error(name, "one of " + ", ".join(f.choices), x)
            return x
        if f.kind == "lump":
            if x == "auto":
                return x
            k = _whole(x)
            if isinstance(x, bool) or not isinstance(k, int) or not f.low <= k <= f.high:
                raise self.error(name, "an integer" + _range_text(f) + " or auto", x)
            return int(k)
        if f.kind == "int":
            k = _whole(x)
            if isinstance(x, bool) or not isinstance(k, int):
                raise self.error(name, "an integer" + _range_text(f), x)
            self.in_range(name, f, k, whole=x)
            return int(k)
        if f.kind == "float":
            num = number(x)
            if isinstance(x, bool) or not isinstance(num, (int, float)) or \
                    not math.isfinite(num):
                raise self.error(name, "a finite number" + _range_text(f), x)
            self.in_range(name, f, float(num), whole=x if isinstance(x, str) else None)
            return float(num)
        if f.kind in ("vector", "matrix", "tensor", "intvector"):
            arr = self.array(name, f, x, dims)
            if f.kind == "intvector":
                if not np.all(arr == np.round(arr)):
                    raise self.error(name, "whole numbers", x)
                arr = arr.astype(np.int64)
            for val in arr.ravel():
                self.in_range(name, f, float(val), whole=x)
            return arr
        if f.kind == "boxes":
            return self.boxes(name, x, dims)
        if f.kind == "box":
            if not isinstance(x, dict) or set(x) != {"lower", "upper"}:
                raise self.error(name, "a box {lower: [..], upper: [..]}", x)
            vec = Field("vector", shape=("n",))
            lo = self.array(f"{name}.lower", vec, x["lower"], dims)
            hi = self.array(f"{name}.upper", vec, x["upper"], dims)
            if np.any(hi < lo):
                raise self.error(name, "lower <= upper on every axis",
                                 {"lower": lo.tolist(), "upper": hi.tolist()})
            return lo, hi
        if f.kind == "models":
            return self.models(name, x, dims)
        if f.kind == "constants":
            if not isinstance(x, dict) or len(x) > 100 or not all(
                    isinstance(k, str) and k.isidentifier() and _is_scalar_number(val)
                    and math.isfinite(float(number(val))) for k, val in x.items()):
                raise self.error(name, "a mapping of at most 100 {identifier: finite number}",
                                 x)
            clash = [k for k in x if k in RESERVED_NAMES or re.fullmatch(r"x\d+", k)]
            if clash:
                raise self.error(f"{name}.{clash[0]}", "a name that is not a state variable "
                                 "x1..xn, pi, e or a function", Text(clash[0]))
            return {k: float(number(val)) for k, val in x.items()}
        if f.kind == "drift":
            n = dims.get("n", -1)
            if not isinstance(x, list) or len(x) != n:
                raise self.error(name, f"a list of {n} expressions (one per state)", x)
            return list(x)
        if f.kind == "true_model":
            if x in ("nominal", "random") or (isinstance(x, str) and re.fullmatch(
                    r"vertex:\d{1,4}", x)):
                return x
            raise self.error(name, "nominal, random or vertex:I (I an index into "
                             "system.models)", x)
        if f.kind == "horizon":  # a step count K, or inf (YAML .inf or the word inf)
            if x == math.inf or (isinstance(x, str) and x.strip().lower() in ("inf", ".inf")):
                return math.inf
            k = _whole(x)
            if isinstance(x, bool) or not isinstance(k, int) or not f.low <= k <= f.high:
                raise self.error(name, "an integer" + _range_text(f) + ", or inf", x)
            return int(k)
        if f.kind == "regions":
            if not isinstance(x, dict) or not x or not all(
                    isinstance(k, str) and k.isidentifier() for k in x):
                raise self.error(name, "a mapping {name: [boxes]} with identifier names", x)
            return {k: self.boxes(f"{name}.{k}", b, dims) for k, b in sorted(x.items())}
        if f.kind == "dfa":
            if not isinstance(x, dict):
                raise self.error(name, "a mapping {states, initial, accepting, transitions}", x)
            return x
        if f.kind == "shapes":
            if not isinstance(x, list) or not all(
                    isinstance(s, list) and s and all(isinstance(i, int) and not isinstance(i, bool)
                                                      and i >= 1 for i in s) for s in x):
                raise self.error(name, "a list of block shapes, each a list of positive "
                                 "integers (cells per axis), e.g. [[2, 1]]", x)
            return tuple(tuple(s) for s in x)
        if f.kind == "window":
            arr = self.array(name, Field("matrix", shape=("n", 2)), x, dims)
            if not np.all(arr == np.round(arr)) or np.any(arr[:, 0] > arr[:, 1]):
                raise self.error(name, "integer pairs [lo, hi] with lo <= hi", x)
            return arr.astype(np.int64)
        raise AssertionError(f.kind)  # pragma: no cover - tables are static

    def array(self, name: str, f: Field, x: Any, dims: dict[str, int]) -> np.ndarray:
        want = tuple(dims.get(s, -1) if isinstance(s, str) else s for s in f.shape)
        shape_text = " x ".join(str(w) if w >= 0 else str(s) for w, s in zip(want, f.shape))
        what = {1: "a list of {} numbers", 2: "a {} matrix (list of rows)",
                3: "a {} array (list of matrices)"}[len(f.shape)].format(shape_text)
        if len(want) == 1 and f.shape[0] in ("n", "m") and want[0] >= 0 and \
                _is_scalar_number(x):
            x = [number(x)] * want[0]  # one number for a per-axis list: every axis
        elif isinstance(x, list):
            x = [number(e) for e in x] if len(want) == 1 else x
        try:
            arr = np.array(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.error(name, what, x) from None
        if arr.ndim != len(want) or any(w >= 0 and a != w for a, w in zip(arr.shape, want)) \
                or arr.size == 0:
            raise self.error(name, what, x)
        if not np.all(np.isfinite(arr)):
            raise self.error(name, "finite numbers (no NaN or inf)", x)
        return arr

    def boxes(self, name: str, x: Any, dims: dict[str, int]) -> np.ndarray:
        n = dims.get("n", -1)
        what = "a list of boxes, each {lower: [..], upper: [..]}"
        if not isinstance(x, list):
            raise self.error(name, what, x)
        out = []
        for i, b in enumerate(x):
            if not isinstance(b, dict) or set(b) != {"lower", "upper"}:
                raise self.error(f"{name}[{i}]", "a box {lower: [..], upper: [..]}", b)
            vec = Field("vector", shape=("n",))
            lo = self.array(f"{name}[{i}].lower", vec, b["lower"], dims)
            hi = self.array(f"{name}[{i}].upper", vec, b["upper"], dims)
            if np.any(hi <= lo):
                raise self.error(f"{name}[{i}]", "lower < upper on every axis",
                                 {"lower": lo.tolist(), "upper": hi.tolist()})
            out.append(np.stack([lo, hi]))
        return np.array(out).reshape(len(out), 2, max(n, 0) if not out else out[0].shape[1])

    def models(self, name: str, x: Any, dims: dict[str, int]) -> list[dict]:
        """system.models: 1..MAX_MODELS mappings of optional A, B, q (validated shapes)."""
        keys = {"A": Field("matrix", shape=("n", "n")), "B": Field("matrix", shape=("n", "m")),
                "q": Field("vector", shape=("n",))}
        if not isinstance(x, list) or not 1 <= len(x) <= MAX_MODELS:
            raise self.error(name, f"a list of 1 to {MAX_MODELS} vertex models {{A, B, q}}",
                             x if not isinstance(x, list) else Text(f"{len(x)} entries"))
        out = []
        for i, mdl in enumerate(x):
            if not isinstance(mdl, dict) or not mdl or not set(mdl) <= set(keys):
                raise self.error(f"{name}[{i}]", "a mapping of A, B and/or q (a missing one is "
                                 "the nominal system's)", mdl)
            out.append({k: self.array(f"{name}[{i}].{k}", keys[k], v, dims)
                        for k, v in mdl.items()})
        return out

    def boxes_inside(self, name: str, boxes: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                     allow_empty: bool) -> np.ndarray:
        if len(boxes) == 0 and not allow_empty:
            raise self.error(name, "at least one box", [])
        for i, b in enumerate(boxes):
            if np.any(b[1] <= lo) or np.any(b[0] >= hi):
                raise self.error(f"{name}[{i}]", f"a box that intersects the domain "
                                 f"{lo.tolist()}..{hi.tolist()}",
                                 {"lower": b[0].tolist(), "upper": b[1].tolist()})
        return boxes

    def in_range(self, name: str, f: Field, x: float, whole: Any = None) -> None:
        bad = (f.low is not None and (x < f.low or (f.low_open and x == f.low))) or \
              (f.high is not None and x > f.high)
        if bad:
            raise self.error(name, "a value" + _range_text(f), x if whole is None else whole)


def _range_text(f: Field) -> str:
    if f.low is None and f.high is None:
        return ""
    lo = "" if f.low is None else (f" > {f.low:g}" if f.low_open else f" >= {f.low:g}")
    hi = "" if f.high is None else f" <= {f.high:g}"
    return lo + ("," if lo and hi else "") + hi
