"""The Storm backend (stormpy, in memory) and DRN export.

The model is the explicit encoding of :func:`mtimdp_cli.solvers.prism.explicit_model` with
``eps = 0`` (Storm accepts zero lower bounds for bounded properties, so the model is exact): every
state without a choice gets a sure self-loop, and ``model="rmdp"`` uses the intermediate-state
encoding (one system step = two model steps, ``U<=2K``).

Values: ``Pmax=? [ !"unsafe" U<=K' "goal" ]`` checked twice, with
``UncertaintyResolutionMode.ROBUST`` (nature against the controller: the certified lower bound)
and ``COOPERATIVE`` (the optimistic upper value).

Policy: Storm returns no scheduler for step-bounded properties (``res.has_scheduler()`` is
False), and recovering a time-dependent policy from ``V_0`` alone is impossible (the greedy step
needs every ``V_t``; running Storm once per ``k = 1..K`` would cost K model checks). So
:func:`solve_storm` returns ``policy=None`` with ``policy_source`` saying so; ``mtimdp solve
--backend storm`` then takes the controller's policy from the bundled solver and says so in
``solution.json``.

A model file's property (:func:`check_problem`, for ``mtimdp solve FILE --property TEXT
--backend storm``): an engine :class:`~mtimdp_cli.spec.solve.Problem` with a reach-avoid or safety
product is given to Storm as the file's model with two labels, ``goal`` (the product's goal
states) and ``avoid`` (its fail states), both made absorbing, and checked as ``Pmax`` / ``Pmin``
with robust (nature against the controller) or cooperative resolution (:func:`storm_query`);
``G`` is ``1 - P[F "avoid"]`` with both directions flipped, as Storm parses no bounded ``G``.
Unbounded properties need a model without zero lower bounds (Storm: "requires graph
preservation"): they are refused before Storm runs, with the count of those bounds.

Construction: the model reaches Storm through a UMB archive written straight from the CSR arrays
(``build_model_from_umb``: about 10x faster than the matrix builder on millions of transitions).
That layout is a reconstruction of what Storm's own UMB export writes, not a documented format,
so the tests check that it gives the same values as the ``SparseMatrixBuilder`` path bit for
bit, and :func:`storm_model` falls back to the builder if the archive is rejected.
"""

from __future__ import annotations

import io
import json
import tarfile
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..arrays import ranges
from ..errors import BackendError, ModelError, option
from ..imdp import IMDP, from_entries
from ..output import check_reports, marked_files
from .explicit import Explicit, choice_labels, choice_text, entry_texts, explicit_model
from .solution import Solution, check_horizon

POLICY_UNAVAILABLE = "unavailable: Storm gives no scheduler for bounded properties"
CONSTRUCTIONS = ("auto", "umb", "builder")


def import_stormpy() -> Any:
    """``stormpy``, or a BackendError saying how to install it."""
    try:
        import stormpy
        import stormpy.io  # noqa: F401  (UMB import lives here)
    except ImportError:
        raise BackendError("stormpy is not installed: pip install 'mtimdp-cli[storm]'") from None
    return stormpy


def solve_storm(imdp: IMDP, horizon: int, *, model: str = "imdp",
                construction: str = "auto") -> Solution:
    """Robust and optimistic finite-horizon reach-avoid values from Storm.

    Parameters
    ----------
    imdp : IMDP
        S states.
    horizon : int
        K >= 0 (system steps).
    model : str
        ``"imdp"`` or ``"rmdp"``.
    construction : str
        ``"auto"`` (UMB archive, builder if Storm rejects it), ``"umb"`` or ``"builder"``.

    Returns
    -------
    Solution
        ``lower`` / ``upper`` (S,), ``policy=None``, ``policy_source=POLICY_UNAVAILABLE``,
        ``timings`` with ``build`` and ``check`` seconds.

    Raises
    ------
    BackendError
        stormpy missing, or Storm failed.
    """
    K = check_horizon(horizon)
    import_stormpy()  # a clear error before any work
    t0 = time.perf_counter()
    ex = explicit_model(imdp, model, eps=0.0)
    sm, _ = storm_model(ex, construction)
    t1 = time.perf_counter()
    lower = check(sm, ex, K, "robust")
    upper = check(sm, ex, K, "cooperative")
    t2 = time.perf_counter()
    S = ex.n_states
    lower = np.minimum(lower[:S], 1.0)
    upper = np.maximum(np.minimum(upper[:S], 1.0), lower)
    return Solution(backend="storm", model=model, horizon=K, lower=lower, upper=upper,
                    policy=None, policy_source=POLICY_UNAVAILABLE,
                    timings={"build": t1 - t0, "check": t2 - t1, "solve": t2 - t0})


def check(sm: Any, ex: Explicit, horizon: int, mode: str) -> np.ndarray:
    """Values of every encoded state for ``Pmax=? [ !"unsafe" U<=K' "goal" ]``.

    ``mode``: ``"robust"`` (nature minimises) or ``"cooperative"`` (nature maximises).
    """
    import stormpy

    resolution = {"robust": stormpy.UncertaintyResolutionMode.ROBUST,
                  "cooperative": stormpy.UncertaintyResolutionMode.COOPERATIVE}[mode]
    prop = stormpy.parse_properties(ex.property_text(horizon, "Pmax"))[0]
    try:
        res = stormpy.model_checking(sm, prop, uncertainty_resolution_mode=resolution)
    except RuntimeError as exc:
        raise BackendError(f"Storm failed: {exc}") from None
    values = np.asarray(res.get_value_vector(), dtype=np.float64)
    if values.shape != (ex.model.n_states,):
        raise BackendError(f"Storm returned {values.shape} values for {ex.model.n_states} "
                           "states")
    return values


# ---------------------------------------------------------------------------------------------
# A problem of the engine (a model file's property) checked by Storm
# ---------------------------------------------------------------------------------------------

#: Storm's label of the product's fail states in :func:`check_problem`'s model.
AVOID_LABEL = "avoid"
#: Storm's absolute stopping precision of value iteration (unbounded properties).
PROPERTY_PRECISION = 1e-12
_FLIP = {"max": "min", "min": "max"}


@dataclass(frozen=True, eq=False)
class PropertyCheck:
    """Storm's values of a :class:`~mtimdp_cli.spec.solve.Problem` at the model's states.

    Parameters
    ----------
    property : str
        The text given to Storm, e.g. ``Pmax=? [ !"avoid" U<=5 "goal" ]`` (safety: ``Pmin=? [
        F<=5 "avoid" ]`` with both directions flipped, value ``1 -`` Storm's).
    resolution : str
        Storm's ``uncertainty_resolution_mode`` of :attr:`value`: ``"robust"`` or
        ``"cooperative"``.
    complement : bool
        Whether the values are ``1 -`` Storm's results (safety).
    value, lower, upper : (S,) float64
        The requested directions' values; nature pessimistic / optimistic for the controller's
        direction (finite horizon: two Storm checks; infinite horizon: one, ``lower = upper =
        value``).
    goal_states, avoid_states : int
        States labelled ``goal`` / ``avoid`` for Storm.
    timings : dict
        Seconds: ``build``, ``check``.
    """

    property: str
    resolution: str
    complement: bool
    value: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    goal_states: int
    avoid_states: int
    timings: dict

    def summary(self, engine_value: np.ndarray, engine_lower: np.ndarray,
                engine_upper: np.ndarray, finite: bool) -> dict:
        """``storm_check`` of solution.json: the check and its largest difference from the
        engine (finite horizon: over value, lower and upper; infinite: over the value, and how
        far Storm's value lies outside the engine's bracket ``[lower, upper]``)."""
        diff = np.abs(self.value - engine_value)
        if finite:
            diff = np.maximum(diff, np.maximum(np.abs(self.lower - engine_lower),
                                               np.abs(self.upper - engine_upper)))
        out = {"property": self.property, "uncertainty_resolution": self.resolution,
               "value": "1 - Storm's result" if self.complement else "Storm's result",
               "labels": {"goal": self.goal_states, AVOID_LABEL: self.avoid_states},
               "max_abs_diff": float(diff.max(initial=0.0))}
        if not finite:
            outside = np.maximum(np.maximum(engine_lower - self.value,
                                            self.value - engine_upper), 0.0)
            out["max_outside_engine_bracket"] = float(outside.max(initial=0.0))
        return {**out, "seconds": dict(self.timings)}


def storm_query(controller: str, nature: str, objective: str) -> tuple[str, str, bool]:
    """How Storm asks for a pair of directions: ``(quantifier, resolution, complement)``.

    ``Pmaxmin`` is ``Pmax`` with robust resolution (nature against the controller),
    ``Pmaxmax`` ``Pmax`` cooperative, ``Pminmax`` ``Pmin`` robust, ``Pminmin`` ``Pmin``
    cooperative. Safety (``G``, which Storm parses only unbounded) is ``1 - P[F !phi]`` with
    both directions flipped: the resolution is the same, the quantifier the other one.
    """
    if controller not in _FLIP or nature not in _FLIP:
        raise BackendError(f"unknown directions {controller!r}, {nature!r}")
    resolution = "robust" if (controller == "max") == (nature == "min") else "cooperative"
    if objective == "safety":
        controller = _FLIP[controller]
    return ("Pmax" if controller == "max" else "Pmin"), resolution, objective == "safety"


def product_labels(product: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(goal, avoid)`` (S,) bool of a plain reach-avoid or safety product (avoid: its fail
    states; safety has no goal); BackendError for any other product."""
    S = product.succ.shape[1]
    plain_uncertain = product.uncertain is None or not np.any(product.uncertain)
    if product.dfa is None and plain_uncertain:
        if product.objective == "safety" and product.n_layers == 1:
            if product.stuck != "absorb":
                raise BackendError("Storm checks a safety property of a model whose states "
                                   "without a choice stay where they are (a model file)")
            return np.zeros(S, bool), np.asarray(product.fail, bool).copy()
        if (product.objective == "reach" and product.n_layers == 2 and product.initial == 0
                and product.accept.tolist() == [False, True] and product.succ[1, :, 1].all()):
            goal = product.succ[0, :, 1].copy()
            if np.array_equal(product.succ[0, :, 0], ~goal):
                return goal, np.asarray(product.fail, bool) & ~goal
    raise BackendError("Storm checks reach-avoid (U, F) and safety (G) properties only, not a "
                       "temporal task's automaton product: use the bundled engine")


def property_model(imdp: IMDP, goal: np.ndarray, avoid: np.ndarray) -> IMDP:
    """The model Storm gets for a property: ``goal`` / ``avoid`` states without a choice
    (absorbing: the encoding gives them a sure self-loop; neither ``U`` nor ``F`` looks past
    them), and the entries ``[0, 0]`` left out (no distribution of the row gives them mass),
    so that only the zero lower bounds that matter are left. Values are unchanged."""
    goal, avoid = np.asarray(goal, bool), np.asarray(avoid, bool)
    choice, col, lo, hi = imdp.choice_entries()
    keep_choice = ~(goal | avoid)[imdp.choice_state]
    keep = keep_choice[choice] & (hi > 0)
    new_index = np.cumsum(keep_choice) - 1
    return from_entries(imdp.n_states, imdp.choice_state[keep_choice],
                        imdp.choice_action[keep_choice], new_index[choice[keep]], col[keep],
                        lo[keep], hi[keep], goal.copy(), avoid & ~goal)


def zero_lower_bounds(ex: Explicit) -> int:
    """Transitions with lower bound 0 that Storm sees (its unbounded check refuses them)."""
    _, _, lo, _ = _expanded(ex.model)
    return int(np.count_nonzero(lo == 0))


def check_problem(problem: Any, *, precision: float = PROPERTY_PRECISION,
                  construction: str = "auto") -> PropertyCheck:
    """Storm's values of an engine problem (a model file's property): see :class:`PropertyCheck`.

    The model gets two labels computed by our own state-formula evaluation (``goal``: the
    product's goal states, ``avoid``: its fail states), a sure self-loop on every state without
    a choice (PRISM's and Storm's deadlock semantics, the engine's ``stuck="absorb"``), and is
    checked with ``Pmax`` / ``Pmin`` and robust / cooperative resolution (:func:`storm_query`).

    Raises
    ------
    BackendError
        stormpy missing; a product other than reach-avoid or safety; the rmdp model of a model
        with sub-regions; an unbounded property on a model with zero lower bounds (Storm
        requires graph preservation: refused before Storm runs, naming their count); Storm
        failed.
    """
    stormpy = import_stormpy()
    if problem.model == "rmdp" and problem.imdp.has_subregions:
        raise BackendError("Storm checks a property on the interval hull only: use "
                           + option("model_imdp"))
    t0 = time.perf_counter()
    goal, avoid = product_labels(problem.product)
    K = problem.horizon.lumped
    ex = explicit_model(property_model(problem.imdp, goal, avoid), "imdp", eps=0.0)
    zero = zero_lower_bounds(ex)
    if K is None and zero:
        raise BackendError(f"Storm checks unbounded properties of interval models only without "
                           f"zero lower bounds (it requires graph preservation); this model has "
                           f"{zero} outside the property's goal and avoid states: "
                           f"{option('bundled')} answers it")
    objective = problem.product.objective
    quantifier, resolution, complement = storm_query(problem.controller, problem.nature,
                                                     objective)
    bound = "" if K is None else f"<={K}"
    if objective == "safety":
        text = f'{quantifier}=? [ F{bound} "{AVOID_LABEL}" ]'
    elif avoid.any():
        text = f'{quantifier}=? [ !"{AVOID_LABEL}" U{bound} "goal" ]'
    else:
        text = f'{quantifier}=? [ F{bound} "goal" ]'
    sm, _ = storm_model(ex, construction, avoid_label=AVOID_LABEL)
    prop = stormpy.parse_properties(text)[0]
    t1 = time.perf_counter()
    S = problem.imdp.n_states

    def values(nature: str) -> np.ndarray:
        _, mode, _ = storm_query(problem.controller, nature, objective)
        v = _check_text(stormpy, sm, prop, mode, precision)[:S]
        return np.clip(1.0 - v if complement else v, 0.0, 1.0)

    if K is None:
        value = lower = upper = values(problem.nature)
    else:
        lower, upper = values("min"), values("max")
        upper = np.maximum(upper, lower)
        value = lower if problem.nature == "min" else upper
    t2 = time.perf_counter()
    return PropertyCheck(property=text, resolution=resolution, complement=complement,
                         value=value, lower=lower, upper=upper,
                         goal_states=int(goal.sum()), avoid_states=int(avoid.sum()),
                         timings={"build": t1 - t0, "check": t2 - t1})


def _check_text(stormpy: Any, sm: Any, prop: Any, mode: str, precision: float) -> np.ndarray:
    """Storm's value vector of one property (value iteration to ``precision``, absolute: the
    robust value iteration, the one method Storm has for interval models)."""
    env = stormpy.Environment()
    mm = env.solver().min_max()  # references into env (pybind)
    mm.method = type(mm.method).VALUE_ITERATION  # chosen, not fallen back to (no warning)
    mm.precision = stormpy.Rational(precision)
    mm.relative_termination_criterion = False
    resolution = {"robust": stormpy.UncertaintyResolutionMode.ROBUST,
                  "cooperative": stormpy.UncertaintyResolutionMode.COOPERATIVE}[mode]
    try:
        res = stormpy.model_checking(sm, prop, environment=env,
                                     uncertainty_resolution_mode=resolution)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        raise BackendError(f"Storm failed: {first[0] if first else type(exc).__name__}") from None
    values = np.asarray(res.get_value_vector(), dtype=np.float64)
    if values.shape != (sm.nr_states,):
        raise BackendError(f"Storm returned {values.shape} values for {sm.nr_states} states")
    return values


def storm_model(ex: Explicit, construction: str = "auto", avoid_label: str = "unsafe"
                ) -> tuple[Any, str]:
    """The encoded model as a stormpy ``SparseMdp[Interval]``, labelled ``init`` (every
    original state), ``goal`` and ``avoid_label`` (the model's avoid states).

    Returns
    -------
    model, str
        The model and the construction used (``"umb"`` or ``"builder"``).
    """
    if construction not in CONSTRUCTIONS:
        raise ModelError(f"unknown construction {construction!r}: expected one of "
                         f"{', '.join(CONSTRUCTIONS)}")
    if construction in ("auto", "umb"):
        try:
            return _from_umb(ex, avoid_label), "umb"
        except (RuntimeError, OSError, ValueError) as exc:
            if construction == "umb":
                raise BackendError(f"Storm rejected the UMB archive: {exc}") from None
    return _from_builder(ex, avoid_label), "builder"


def _expanded(m: IMDP) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per choice, its row's entries: ``(choice_ptr (C+1,), cols, lo, hi)``."""
    lens = m.row_lengths[m.choice_row]
    choice_ptr = np.zeros(m.n_choices + 1, np.int64)
    np.cumsum(lens, out=choice_ptr[1:])
    idx = ranges(m.row_ptr[m.choice_row], lens)
    return choice_ptr, m.cols[idx], m.lo[idx], m.hi[idx]


def _bits(mask: np.ndarray) -> bytes:
    """Bit vector as UMB stores it: little-endian bits packed in uint64 words."""
    raw = np.packbits(np.asarray(mask, bool), bitorder="little").tobytes()
    return raw + b"\0" * (((len(mask) + 63) // 64) * 8 - len(raw))


def _labels(ex: Explicit, avoid_label: str = "unsafe") -> dict[str, np.ndarray]:
    """``init`` (every original state), ``goal`` and ``avoid_label`` (the model's avoid)."""
    m = ex.model
    init = np.zeros(m.n_states, bool)
    init[:ex.n_states] = True
    return {"init": init, "goal": m.goal & True, avoid_label: m.avoid & True}


def write_umb(ex: Explicit, path: str | Path, avoid_label: str = "unsafe") -> None:
    """An uncompressed UMB archive of the encoded model (see the module docstring)."""
    m = ex.model
    choice_ptr, cols, lo, hi = _expanded(m)
    labels = _labels(ex, avoid_label)
    prob = np.empty((len(cols), 2), "<f8")
    prob[:, 0] = lo
    prob[:, 1] = hi
    aps = {k: v for k, v in labels.items() if k != "init"}
    index = {
        "format-version": 1, "format-revision": 0, "file-data": {"tool": "mtimdp"},
        "transition-system": {
            "time": "discrete", "#players": 1, "#states": m.n_states, "#choices": m.n_choices,
            "#branches": len(cols), "#initial-states": int(labels["init"].sum()),
            "#observations": 0, "#choice-actions": 0, "#branch-actions": 0,
            "branch-probability-type": {"type": "double-interval", "size": 128}},
        "annotations": {"aps": {k: {"alias": k, "applies-to": ["states"],
                                    "type": {"type": "bool", "size": 1}} for k in aps}},
    }
    files = {
        "index.json": json.dumps(index).encode(),
        "state-to-choices.bin": m.state_ptr.astype("<u8").tobytes(),
        "state-is-initial.bin": _bits(labels["init"]),
        "choice-to-branches.bin": choice_ptr.astype("<u8").tobytes(),
        "branch-to-target.bin": cols.astype("<u8").tobytes(),
        "branch-to-probability.bin": prob.tobytes(),
    }
    for k, mask in aps.items():
        files[f"annotations/aps/{k}/states/values.bin"] = _bits(mask)
    with tarfile.open(path, "w") as tf:
        for name, data in files.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))


def _from_umb(ex: Explicit, avoid_label: str = "unsafe") -> Any:
    import stormpy
    import stormpy.io

    with tempfile.TemporaryDirectory(prefix="mtimdp-storm-") as tmp:
        path = Path(tmp) / "model.umb"
        write_umb(ex, path, avoid_label)
        opts = stormpy.io.UmbImportOptions()
        opts.build_state_valuations = False  # there are none (and it avoids a warning)
        sm = stormpy.build_model_from_umb(str(path), options=opts)
    m = ex.model
    if (sm.nr_states, sm.nr_choices, sm.nr_transitions) != (m.n_states, m.n_choices,
                                                            m.n_transitions):
        raise ValueError(f"UMB model has {sm.nr_states} states, {sm.nr_choices} choices, "
                         f"{sm.nr_transitions} transitions; expected {m.n_states}, "
                         f"{m.n_choices}, {m.n_transitions}")
    return sm


def _from_builder(ex: Explicit, avoid_label: str = "unsafe") -> Any:
    """The documented path: ``SparseMatrixBuilder[Interval]`` (one Interval object per
    transition, hence slower)."""
    from stormpy import Interval
    from stormpy.datastructures import BitVector, SparseMatrixBuilder
    from stormpy.models import SparseMdp, SparseModelComponents, StateLabeling

    m = ex.model
    choice_ptr, cols, lo, hi = _expanded(m)
    rows = np.repeat(np.arange(m.n_choices), np.diff(choice_ptr))
    b = SparseMatrixBuilder[Interval](rows=m.n_choices, columns=m.n_states, entries=len(cols),
                                      force_dimensions=True, has_custom_row_grouping=True,
                                      row_groups=m.n_states)
    values = [Interval(a, c) for a, c in zip(lo.tolist(), hi.tolist(), strict=True)]
    b.add_next_values(rows.tolist(), cols.tolist(), values, m.state_ptr[:-1].tolist())
    matrix = b.build()
    labeling = StateLabeling(m.n_states)
    for name, mask in _labels(ex, avoid_label).items():
        labeling.add_label(name)
        labeling.set_states(name, BitVector(m.n_states, np.flatnonzero(mask).tolist()))
    comps = SparseModelComponents[Interval](transition_matrix=matrix, state_labeling=labeling)
    return SparseMdp[Interval](comps)


def export_drn(imdp: IMDP, path: str | Path, horizon: int | None = None, *,
               model: str = "imdp", force: bool = False) -> Path:
    """Write the encoded model as Storm's explicit DRN text (``@value_type: double-interval``).

    Parameters
    ----------
    imdp : IMDP
    path : path
        The ``.drn`` file (its folder is created). It and the ``.props`` file are written
        together, and replace files of those names only if mtimdp wrote them (a marker stands
        beside them) or ``force``; else :class:`~mtimdp_cli.output.OutputError`, before any work.
    horizon : int, optional
        If given, also write ``<path>.props`` beside it with
        ``Pmax=? [ !"unsafe" U<=K' "goal" ]`` (check it with robust uncertainty resolution for
        the lower bound, cooperative for the upper).
    model : str
        ``"imdp"`` or ``"rmdp"`` (intermediate-state encoding, ``K' = 2K``).

    Returns
    -------
    Path
        The ``.drn`` file. Deterministic text: states in order, labels after the state number
        (``init`` on every original state, ``goal``, ``unsafe``), ``action a<id>`` (``absorb``
        for added self-loops, ``sub`` for intermediate states), successors ``dst : [lo, hi]``
        in increasing order, numbers in shortest round-trip form.
    """
    path = Path(path)
    props = path.with_suffix(".props")
    check_reports([path] if horizon is None else [path, props], force)
    K = None if horizon is None else check_horizon(horizon)
    ex = explicit_model(imdp, model, eps=0.0)
    m = ex.model
    labels = _labels(ex)
    names = np.array(["", " init", " goal", " init goal", " unsafe", " init unsafe",
                      " goal unsafe", " init goal unsafe"])
    code = labels["init"] + 2 * labels["goal"] + 4 * labels["unsafe"]
    state_text = names[code].tolist()
    with marked_files(path.parent) as tmp, open(tmp / path.name, "w", newline="\n") as fh:
        fh.write("// written by mtimdp\n@type: MDP\n@value_type: double-interval\n@parameters\n\n"
                 f"@reward_models\n\n@nr_states\n{m.n_states}\n@nr_choices\n{m.n_choices}\n"
                 "@model\n")
        first = [f"\taction {label}\n" for label in choice_labels(m.choice_action)]
        for s in np.flatnonzero(np.diff(m.state_ptr) > 0).tolist():
            c = int(m.state_ptr[s])
            first[c] = f"state {s}{state_text[s]}\n" + first[c]
        for text in choice_text(m, entry_texts(m, "{c} : [{lo}, {hi}]"), "\t\t", "\n", first):
            fh.write(text)
        if K is not None:
            (tmp / props.name).write_text(ex.property_text(K, "Pmax") + "\n")
    return path


__all__ = ["AVOID_LABEL", "POLICY_UNAVAILABLE", "PropertyCheck", "check", "check_problem",
           "export_drn", "import_stormpy", "product_labels", "property_model", "solve_storm",
           "storm_model", "storm_query", "write_umb", "zero_lower_bounds"]
