"""PRISM explicit files and the PRISM backend.

* :func:`export_prism` writes ``NAME.tra``, ``NAME.sta``, ``NAME.lab``, ``NAME.pctl`` and
  ``run_prism.sh`` for real PRISM (checked with PRISM 4.10.1; interval models are recognised by
  the ``[lo,hi]`` entries, so no model-type flag is needed).
* :func:`read_prism` reads any PRISM explicit MDP / interval MDP ``.tra`` (with its ``.lab``),
  including files other tools wrote (e.g. DynAbs: ``goal_label="reached"``,
  ``avoid_label="failed"``), with strict validation: every malformed input is an
  :class:`~mtimdp_cli.errors.InputError` naming ``FILE:LINE``.
* :func:`solve_prism` runs PRISM on a model and returns a :class:`Solution`.

The explicit encoding (:func:`explicit_model`, shared with the Storm backend)
------------------------------------------------------------------------------
PRISM and Storm need at least one choice per state, so every state without a choice (goal,
avoid, the sink, cells without enabled action) gets one sure self-loop, action ``absorb``. That
does not change any value: such a state keeps its value (1 if goal, else 0) in both semantics.
A choice's action label is ``a<action id>`` (the target-set id in models this tool builds).

``model="rmdp"`` (multiple-target models with sub-region rows): nature first picks the
sub-region ``l`` of a choice, then a distribution of that sub-region's interval set. The encoding
adds one intermediate state ``m_r`` per distinct sub-region row ``r`` (numbered after the model's
states); choice ``(s, a)`` goes to the states ``m_r`` of its sub-regions with interval ``[0, 1]``
each (``[1,1]`` when it has one sub-region), and ``m_r`` has a single choice (action ``sub``)
with row ``r``'s intervals. A mixture over ``l`` is never below the worst single ``l``, so
``min over p of sum_l p_l W(m_l) = min_l W(m_l)``: one system step is two model steps and the
pessimistic (optimistic) value is exactly the min (max) over the sub-regions. Intermediate states
are neither goal nor unsafe, so a goal is only ever reached at an even model step and the
``2K``-step bounded until at the model's own states equals the ``K``-step rmdp value (tested
against the bundled solver). Only the values of the model's own states are reported back.
A model without sub-regions is exported as ``"imdp"`` for either choice.

Zero lower bounds
-----------------
PRISM rejects an interval with lower bound 0 (it prints ``Error: Transition probability has
lower bound of 0`` and still exits with status 0). The export therefore raises every zero lower
bound of a row to ``delta = min(eps, hi, slack / n0)``, where ``n0`` is the number of zero lower
bounds in the row and ``slack = 1 - sum(lo)`` (so the row stays feasible); entries that cannot be
raised (``hi = 0``, or ``slack <= 0``: then every distribution of the row gives them probability
0) are left out, which is exact. The intermediate choices of the rmdp encoding get
``[min(eps, 1/L), 1]``. Storm accepts zero lower bounds and gets the exact model (``eps = 0``).

Effect of the raise: raising lower bounds shrinks each interval set ``Gamma`` to
``Gamma' ⊆ Gamma``. For any ``p`` in ``Gamma`` the entries below their new lower bounds miss at
most ``D = sum(raises of the row)`` mass, and the other entries hold at least ``D`` above theirs
(``sum p = 1 >= sum lo'``), so moving that mass gives ``p'`` in ``Gamma'`` with
``|p.V - p'.V| <= D`` for any ``V`` in ``[0, 1]``. Both the robust and the optimistic Bellman
operators therefore move by at most ``D_max`` (the largest row raise) per model step, and both are
non-expansive, so after ``K`` system steps every value moves by at most
``K * (D_max at the choices + D_max at the intermediate states)`` — at most
``K * (max zero lower bounds per row) * eps`` for the imdp model. PRISM's robust values can only
be higher (and its optimistic values lower) than the exact model's, by at most that amount:
:attr:`Explicit.raise_bound` and :attr:`PrismExport.value_bound` report it (about 1e-10 for the
default ``eps = 1e-12``), :func:`solve_prism` moves PRISM's values outwards by it so that they
bound the exact model's values, and the tests check the bound against the bundled solver on
models with many zero lower bounds.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..arrays import ranges
from ..errors import BackendError, InputError, ModelError
from ..imdp import FEASIBILITY_TOL, IMDP
from ..output import atomic_files
from .solution import NO_ACTION, Solution, check_horizon

#: Default lower bound written instead of 0 (PRISM rejects 0); see the module docstring.
DEFAULT_EPS = 1e-12
#: Action labels of the choices the encoding adds.
ABSORB_LABEL = "absorb"
SUB_LABEL = "sub"
#: ``choice_action`` of added choices in :class:`Explicit` (model actions are >= 0).
ABSORB_ACTION = -1
SUB_ACTION = -2
MODELS = ("imdp", "rmdp")
#: Environment variable naming the PRISM executable.
PRISM_ENV = "MTIMDP_PRISM"
SCRIPT_NAME = "run_prism.sh"


# ---------------------------------------------------------------------------------------------
# The explicit encoding (shared with the Storm backend)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Explicit:
    """A model as PRISM / Storm list it: every state has at least one choice.

    Parameters
    ----------
    model : IMDP
        S' = ``n_states`` + I states; states ``0..n_states-1`` are the original ones (same
        indices), the I others are the intermediate states of the rmdp encoding. Choice actions
        are the original labels (>= 0), ``ABSORB_ACTION`` for added self-loops and
        ``SUB_ACTION`` for the single choice of an intermediate state.
    n_states : int
        States of the original model.
    steps : int
        Model steps per system step (2 for the rmdp encoding, else 1).
    model_kind : str
        ``"imdp"`` or ``"rmdp"`` (what was encoded; "imdp" when there are no sub-regions).
    eps : float
        The lower bound written instead of 0 (0: none raised).
    raise_bound : float
        Per system step, the largest total raise of lower bounds in one row, summed over the
        (one or two) levels: values after K steps move by at most ``K * raise_bound``.
    """

    model: IMDP
    n_states: int
    steps: int
    model_kind: str
    eps: float
    raise_bound: float

    def value_bound(self, horizon: int) -> float:
        """Largest possible change of any value over ``horizon`` system steps."""
        return float(horizon) * self.raise_bound

    def property_text(self, horizon: int, quantifier: str) -> str:
        """``<quantifier>=? [ !"unsafe" U<=K' "goal" ]`` with ``K' = steps * horizon``."""
        return f'{quantifier}=? [ !"unsafe" U<={self.steps * int(horizon)} "goal" ]'


def explicit_model(imdp: IMDP, model: str = "imdp", eps: float = 0.0) -> Explicit:
    """Encode a model for PRISM / Storm (see the module docstring).

    Parameters
    ----------
    imdp : IMDP
        S states.
    model : str
        ``"imdp"`` (each choice's own row) or ``"rmdp"`` (nature picks the sub-region first).
    eps : float
        ``0`` keeps zero lower bounds (Storm); ``> 0`` raises them (PRISM), at most ``1e-3``.

    Returns
    -------
    Explicit
    """
    if model not in MODELS:
        raise ModelError(f"unknown model {model!r}: expected one of {', '.join(MODELS)}")
    eps = float(eps)
    if not 0.0 <= eps <= 1e-3:
        raise ModelError(f"eps must lie in [0, 1e-3], got {eps!r}")
    S, C = imdp.n_states, imdp.n_choices
    use_sub = model == "rmdp" and imdp.has_subregions
    row_ptr, cols, lo, hi, row_raise = _raise_zero_bounds(imdp.row_ptr, imdp.cols, imdp.lo,
                                                          imdp.hi, eps)
    R = len(row_ptr) - 1
    n_choices = np.diff(imdp.state_ptr)
    absorbing = np.flatnonzero(n_choices == 0)
    A = len(absorbing)
    # Added rows, appended to the pool: one sure self-loop per absorbing state, then (rmdp) one
    # "pick the sub-region" row per choice.
    add_ptr = [np.arange(1, A + 1, dtype=np.int64)]
    add_cols, add_lo, add_hi = [absorbing], [np.ones(A)], [np.ones(A)]
    I = 0
    used = np.zeros(0, np.int64)
    if use_sub:
        choice_of_sub = np.repeat(np.arange(C), np.diff(imdp.sub_ptr))
        key = np.unique(choice_of_sub * R + imdp.sub_rows)  # sorted, one entry per (c, row)
        sub_choice, sub_row = key // R, key % R
        used, inter = np.unique(sub_row, return_inverse=True)
        I = len(used)
        L = np.bincount(sub_choice, minlength=C)
        pick_lo = np.where(L == 1, 1.0, np.minimum(eps, 1.0 / np.maximum(L, 1)))
        add_ptr.append(A + np.cumsum(L))
        add_cols.append(S + inter.ravel())
        add_lo.append(pick_lo[sub_choice])
        add_hi.append(np.ones(len(key)))
        pick_raise = np.where(L > 1, L * pick_lo, 0.0)
        level1 = float(pick_raise.max(initial=0.0))
        level2 = float(row_raise[used].max(initial=0.0))
    else:
        level1 = float(row_raise[imdp.choice_row].max(initial=0.0))
        level2 = 0.0
    new_row_ptr = np.concatenate([row_ptr, row_ptr[-1] + np.concatenate(add_ptr)])
    new_cols = np.concatenate([cols, *add_cols])
    new_lo = np.concatenate([lo, *add_lo])
    new_hi = np.concatenate([hi, *add_hi])

    # Choices, sorted by state (stable: original choices keep their order).
    orig_row = R + A + np.arange(C) if use_sub else imdp.choice_row
    c_state = np.concatenate([imdp.choice_state, absorbing, S + np.arange(I)])
    c_action = np.concatenate([imdp.choice_action, np.full(A, ABSORB_ACTION, np.int64),
                               np.full(I, SUB_ACTION, np.int64)])
    c_row = np.concatenate([orig_row, R + np.arange(A), used])
    order = np.argsort(c_state, kind="stable")
    n_total = S + I
    state_ptr = np.zeros(n_total + 1, np.int64)
    np.cumsum(np.bincount(c_state, minlength=n_total), out=state_ptr[1:])
    goal = np.concatenate([imdp.goal, np.zeros(I, bool)])
    avoid = np.concatenate([imdp.avoid, np.zeros(I, bool)])
    enc = IMDP(state_ptr=state_ptr, choice_action=c_action[order], choice_row=c_row[order],
               row_ptr=new_row_ptr, cols=new_cols, lo=new_lo, hi=new_hi, goal=goal, avoid=avoid)
    return Explicit(model=enc, n_states=S, steps=2 if use_sub else 1,
                    model_kind="rmdp" if use_sub else "imdp", eps=eps,
                    raise_bound=level1 + level2)


def _raise_zero_bounds(row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                       eps: float) -> tuple[np.ndarray, ...]:
    """Raise zero lower bounds to ``min(eps, hi, slack / n0)`` per row; drop the entries that
    cannot be raised (exact, see the module docstring).

    Returns
    -------
    row_ptr, cols, lo, hi : the new pool (same rows); raise : (R,) total raise per row.
    """
    R = len(row_ptr) - 1
    if eps == 0.0:
        return row_ptr, cols, lo, hi, np.zeros(R)
    lens = np.diff(row_ptr)
    row = np.repeat(np.arange(R), lens)
    zero = lo == 0.0
    n0 = np.bincount(row, weights=zero, minlength=R)
    slack = 1.0 - np.bincount(row, weights=lo, minlength=R)
    delta = np.minimum(eps, np.maximum(slack, 0.0) / np.maximum(n0, 1.0))
    new_lo = np.where(zero, np.minimum(delta[row], hi), lo)
    keep = ~zero | (new_lo > 0.0)
    row_raise = np.bincount(row, weights=np.where(keep, new_lo - lo, 0.0), minlength=R)
    new_ptr = np.zeros(R + 1, np.int64)
    np.cumsum(np.bincount(row[keep], minlength=R), out=new_ptr[1:])
    return new_ptr, cols[keep], new_lo[keep], hi[keep], row_raise


def choice_labels(actions: np.ndarray) -> list[str]:
    """Action label text of each choice: ``a<id>``, ``absorb`` or ``sub``."""
    names = np.char.add("a", np.asarray(actions).astype(str))
    names = np.where(actions == ABSORB_ACTION, ABSORB_LABEL, names)
    return np.where(actions == SUB_ACTION, SUB_LABEL, names).tolist()


def _fmt(x: np.ndarray) -> list[str]:
    """Python's ``repr`` of each number (shortest text that reads back as the same double;
    deterministic). Each distinct value is formatted once: built models repeat few values."""
    x = np.asarray(x)
    if x.size == 0:
        return []
    uniq, inverse = np.unique(x, return_inverse=True)
    texts = np.array([repr(v) for v in uniq.tolist()], dtype=object)
    return texts[inverse.ravel()].tolist()


def choice_blocks(m: IMDP, labels: list[str], line: str, entry: str = "{c} [{lo},{hi}]",
                  choice_head: str = "", chunk: int = 65536
                  ) -> Iterator[list[tuple[int, str]]]:
    """Text of every choice, one string per choice, in chunks of choices.

    Parameters
    ----------
    m : IMDP
        An encoded model.
    labels : list of str
        Action label text of each choice.
    line : str
        Format of one transition line with fields ``{s}`` (state), ``{k}`` (choice index within
        the state), ``{label}`` and ``{entry}``.
    entry : str
        Format of a successor entry with fields ``{c}``, ``{lo}``, ``{hi}``. It is formatted
        once per pooled row entry, so the work per transition is one string copy.
    choice_head : str
        Format written once before the lines of each choice (fields ``{s}``, ``{k}``,
        ``{label}``).

    Yields
    ------
    list of (state, text)
    """
    head, tail = line.split("{entry}")
    # Entries of the rows some choice uses (other pooled rows are never written).
    used = np.zeros(m.n_rows, bool)
    used[m.choice_row] = True
    e_used = np.repeat(used, m.row_lengths)
    texts = [entry.format(c=c, lo=a, hi=b) for c, a, b in zip(
        map(str, m.cols[e_used].tolist()), _fmt(m.lo[e_used]), _fmt(m.hi[e_used]), strict=True)]
    entries = np.empty(len(m.cols), dtype=object)
    entries[e_used] = texts
    entries = entries.tolist()
    cs = m.choice_state
    local = (np.arange(m.n_choices) - m.state_ptr[cs]).tolist()
    starts = m.row_ptr[m.choice_row].tolist()
    ends = m.row_ptr[m.choice_row + 1].tolist()
    states = cs.tolist()
    for lo_c in range(0, m.n_choices, chunk):
        out = []
        for c in range(lo_c, min(lo_c + chunk, m.n_choices)):
            s, k, lab = states[c], local[c], labels[c]
            pre = head.format(s=s, k=k, label=lab)
            post = tail.format(s=s, k=k, label=lab)
            first = choice_head.format(s=s, k=k, label=lab) + pre if choice_head else pre
            out.append((s, first + (post + pre).join(entries[starts[c]:ends[c]]) + post))
        yield out


# ---------------------------------------------------------------------------------------------
# Export
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PrismExport:
    """What :func:`export_prism` wrote.

    ``value_bound``: the largest change of any value that raising zero lower bounds to ``eps``
    can cause over the horizon (see the module docstring).
    """

    folder: Path
    name: str
    tra: Path
    sta: Path
    lab: Path
    pctl: Path
    script: Path
    model: str
    horizon: int
    steps: int
    states: int
    choices: int
    transitions: int
    original_states: int
    eps: float
    value_bound: float
    property: str

    @property
    def paths(self) -> list[Path]:
        return [self.tra, self.sta, self.lab, self.pctl, self.script]


_NAME_RE = re.compile(r"[A-Za-z0-9_.+-]+")


def export_prism(imdp: IMDP, folder: str | Path, name: str, horizon: int, *,
                 model: str = "imdp", eps: float = DEFAULT_EPS) -> PrismExport:
    """Write the PRISM explicit files of a model (all at once: a failure leaves none).

    Parameters
    ----------
    imdp : IMDP
        The model (S states).
    folder : path
        Created if missing; existing other files stay.
    name : str
        Base name of the files (letters, digits, ``_ . + -``).
    horizon : int
        K: the property is ``Pmaxmin=? [ !"unsafe" U<=K' "goal" ]`` with ``K' = K`` (imdp) or
        ``2K`` (rmdp encoding).
    model : str
        ``"imdp"`` or ``"rmdp"``.
    eps : float
        Written instead of a zero lower bound, ``0 < eps <= 1e-3`` (default ``1e-12``).

    Returns
    -------
    PrismExport
        Paths, sizes and the bound on the effect of ``eps``.

    Notes
    -----
    ``.tra``: header ``states choices transitions``, then ``src choice dst [lo,hi] label``
    sorted by src, choice, dst; numbers in shortest round-trip form. ``.lab``: ``init`` = every
    state of the model (not the intermediate states), ``goal``, ``unsafe`` = the avoid states
    (unsafe cells and the sink in built models). ``.sta``: one variable ``s`` = state index.
    """
    K = check_horizon(horizon)
    if not _NAME_RE.fullmatch(name or ""):
        raise ModelError(f"export name {name!r}: use letters, digits and '_', '.', '+', '-'")
    if not float(eps) > 0:
        raise ModelError(f"eps must be > 0 for PRISM (it rejects a lower bound of 0), got {eps!r}")
    ex = explicit_model(imdp, model, eps)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    prop = ex.property_text(K, "Pmaxmin")
    with atomic_files(folder) as tmp:
        write_tra(ex.model, tmp / f"{name}.tra")
        write_sta(ex.model.n_states, tmp / f"{name}.sta")
        write_lab(ex, tmp / f"{name}.lab")
        (tmp / f"{name}.pctl").write_text(prop + "\n")
        script = tmp / SCRIPT_NAME
        script.write_text(_script(ex, name, K, prop))
        script.chmod(0o755)
    m = ex.model
    return PrismExport(folder=folder, name=name, tra=folder / f"{name}.tra",
                       sta=folder / f"{name}.sta", lab=folder / f"{name}.lab",
                       pctl=folder / f"{name}.pctl", script=folder / SCRIPT_NAME,
                       model=ex.model_kind, horizon=K, steps=ex.steps, states=m.n_states,
                       choices=m.n_choices, transitions=m.n_transitions,
                       original_states=ex.n_states, eps=float(eps),
                       value_bound=ex.value_bound(K), property=prop)


#: Default folder of exported models, relative to the current directory.
EXPORT_ROOT = "prism_models"


def export_name(name: str, method: str) -> str:
    """``<name>-<method>`` with characters PRISM's ``-importmodel`` list cannot take replaced
    (the STP and MTP builds of one config must not overwrite each other's files)."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", f"{name}-{method}")


def export_build(imdp: IMDP, name: str, method: str, horizon: int, *,
                 root: str | Path = EXPORT_ROOT, model: str | None = None,
                 eps: float = DEFAULT_EPS) -> PrismExport:
    """The PRISM files of a build: ``<root>/<name>-<method>/<name>-<method>.tra`` etc.

    ``model`` defaults to ``"rmdp"`` for models with sub-regions (the exact multiple-target
    model, what ``mtimdp solve`` solves by default) and ``"imdp"`` otherwise.
    """
    base = export_name(name, method)
    if model is None:
        model = "rmdp" if imdp.has_subregions else "imdp"
    return export_prism(imdp, Path(root) / base, base, horizon, model=model, eps=eps)


def write_tra(m: IMDP, path: Path) -> None:
    """The ``.tra`` file of an encoded model (every state has a choice)."""
    labels = choice_labels(m.choice_action)
    with open(path, "w", newline="\n") as fh:
        fh.write(f"{m.n_states} {m.n_choices} {m.n_transitions}\n")
        for chunk in choice_blocks(m, labels, "{s} {k} {entry} {label}\n"):
            fh.write("".join(text for _, text in chunk))


def write_sta(n_states: int, path: Path) -> None:
    with open(path, "w", newline="\n") as fh:
        fh.write("(s)\n")
        fh.write("".join(f"{i}:({i})\n" for i in range(n_states)))


def write_lab(ex: Explicit, path: Path) -> None:
    """``0="init" 1="goal" 2="unsafe"``; one line per original state (all are init)."""
    m = ex.model
    S = ex.n_states
    code = m.goal[:S].astype(np.int64) + 2 * m.avoid[:S]
    texts = np.array(["", " 1", " 2", " 1 2"])[code].tolist()
    with open(path, "w", newline="\n") as fh:
        fh.write('0="init" 1="goal" 2="unsafe"\n')
        fh.write("".join(f"{s}: 0{t}\n" for s, t in enumerate(texts)))


def _script(ex: Explicit, name: str, horizon: int, prop: str) -> str:
    m = ex.model
    if ex.steps == 2:
        layout = (f"# Model: rmdp encoding; states 0..{ex.n_states - 1} are the iMDP's states, "
                  f"{ex.n_states}..{m.n_states - 1} intermediate\n"
                  f"# sub-region states; one system step is two PRISM steps (K = {horizon} -> "
                  f"U<={2 * horizon}); strategy step 2t = system time t.\n")
    else:
        layout = (f"# Model: imdp, {m.n_states} states, K = {horizon}; strategy step t = "
                  "system time t.\n")
    return (
        "#!/bin/sh\n"
        f"# Robust reach-avoid values of {name} with PRISM, written by mtimdp.\n"
        + layout +
        f"# Zero lower bounds were written as {ex.eps!r}: values move by at most "
        f"{ex.value_bound(horizon):.3g}.\n"
        f"# Output: {name}.lower.txt (one value per state), {name}.strategy.txt "
        "(state,step=action).\n"
        "# PRISM reports some errors with exit status 0: check the output for 'Error:'.\n"
        "# Set PRISM=/path/to/prism to choose the executable; extra arguments are passed on\n"
        "# (e.g. -javamaxmem 4g).\n"
        'cd "$(dirname "$0")" || exit 1\n'
        f'exec "${{PRISM:-prism}}" -importmodel {name}.tra,sta,lab -ex -pf \'{prop}\' '
        f"-exportvector {name}.lower.txt -exportstrat {name}.strategy.txt:states=false "
        '"$@"\n')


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
    """

    imdp: IMDP
    action_names: dict[int, str]
    labels: dict[str, np.ndarray]
    path: Path
    absorbing: int = 0
    timings: dict = field(default_factory=dict)


def read_prism(tra_path: str | Path, *, goal_label: str = "goal",
               avoid_label: str | None = "unsafe") -> PrismModel:
    """Read a PRISM explicit MDP or interval MDP (``.tra`` + ``.lab`` beside it).

    Parameters
    ----------
    tra_path : path
        ``NAME.tra``; ``NAME.lab`` must exist beside it (``NAME.sta`` is not needed).
    goal_label : str
        Label of the goal states (``"reached"`` in DynAbs files).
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
    unless goal), as in PRISM; so is a state whose only choice is a sure self-loop.
    """
    t0 = time.perf_counter()
    tra = Path(tra_path)
    if not tra.is_file():
        raise InputError(tra, "no such file")
    lab = tra.with_suffix(".lab")
    if not lab.is_file():
        raise InputError(tra, f"the labels file {lab.name} is missing (it must lie beside the "
                         ".tra file)")
    data = _parse_tra(tra, tra.read_bytes())
    t1 = time.perf_counter()
    labels = _parse_lab(lab, data.n_states)
    for role, want in (("--goal", goal_label), ("--avoid", avoid_label)):
        if want is not None and want not in labels:
            raise InputError(lab, f"no label {want!r} ({role}); labels in this file: "
                             + ", ".join(labels), line=1)
    goal = labels[goal_label]
    avoid = labels[avoid_label] if avoid_label is not None else np.zeros(data.n_states, bool)
    imdp, names, n_absorbing = _build(tra, data, goal, avoid)
    t2 = time.perf_counter()
    return PrismModel(imdp=imdp, action_names=names, labels=labels, path=tra,
                      absorbing=n_absorbing, timings={"parse": t1 - t0, "model": t2 - t1})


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


_LINES_PER_CHUNK = 1 << 19


def _parse_tra(path: Path, raw: bytes) -> _Tra:
    """Tokenize and parse a ``.tra`` file with numpy, in chunks of lines (bounded memory)."""
    buf = np.frombuffer(raw, np.uint8)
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
        if chunk.blank:
            continue
        if header is None:
            header = chunk.header()
        body = chunk.body(names)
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
    label_names = [""] * len(names)
    for text, code in names.items():
        label_names[code] = text.decode("utf-8", "replace")
    return _Tra(S, C, T, hline, src, ch, dst, lo, hi, lab, label_names, line)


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
        self.blank = len(edges) == 0
        self.seg = seg
        self.t_start, self.t_end = edges[0::2] + bs, edges[1::2] + bs  # tokens, file offsets
        first = np.searchsorted(self.t_start, line_start[a:b])  # first token of each line
        self.first = first
        self.count = np.diff(np.append(first, len(self.t_start)))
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
        """The first non-blank line (of the file): ``states choices transitions``."""
        h = int(self.lines[0])
        self.lines = self.lines[1:]
        toks = self.first[h] + np.arange(min(int(self.count[h]), 3))
        text = b" ".join(self.raw[s:e] for s, e in zip(self.t_start[toks].tolist(),
                                                       self.t_end[toks].tolist(), strict=True))
        vals = [int(t) for t in text.split() if re.fullmatch(rb"[0-9]{1,18}", t)]
        if self.count[h] != 3 or len(vals) != 3:
            self.fail(h, "bad header: expected 'states choices transitions' (3 integers), got "
                      "{text!r}")
        return vals[0], vals[1], vals[2], self.a + h + 1

    def body(self, names: dict[bytes, int]) -> tuple[np.ndarray, ...] | None:
        """Columns ``src, choice, dst, lo, hi, label code, line number`` of the body lines."""
        lines = self.lines
        if len(lines) == 0:
            return None
        n_tok = self.count[lines]
        bad = (n_tok < 4) | (n_tok > 5)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            self.fail(lines[i], "expected 'src choice dst [lo,hi] action' (4 or 5 fields), got "
                      f"{int(n_tok[i])} fields: {{text!r}}")
        f0 = self.first[lines]
        ints = self._integers(f0)
        lo, hi = self._probabilities(f0)
        labels = self._labels(f0, n_tok == 5, names)
        lineno = (self.a + lines + 1).astype(np.int64)
        return ints[:, 0], ints[:, 1], ints[:, 2], lo, hi, labels, lineno

    def _integers(self, f0: np.ndarray) -> np.ndarray:
        """(n, 3) int64: the first three fields, from a compacted copy of their bytes."""
        bs, n = self.bs, len(f0)
        i_start = self.t_start[f0] - bs
        i_end = self.t_end[f0 + 2] - bs + 1  # keep the blank after the third as a separator
        nxt = np.append(i_start[1:], self.n_bytes)
        keep = np.repeat(np.tile(np.array([True, False]), n),
                         np.stack([i_end - i_start, nxt - i_end], axis=1).ravel())
        keep = np.concatenate([np.zeros(i_start[0], bool), keep])
        values = _fromstring(self.seg[keep], np.int64)
        if len(values) != 3 * n:
            spans = (self.t_start[f0], self.t_end[f0 + 2])
            self.fail(self.lines[_first_bad(self.raw, *spans, _integer)], "expected "
                      "non-negative integers for source, choice and successor state: {text!r}")
        return values.reshape(n, 3)

    def _probabilities(self, f0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``[lo,hi]`` or ``p`` (read as ``[p,p]``), each distinct field text parsed once."""
        p_start, p_end = self.t_start[f0 + 3], self.t_end[f0 + 3]
        length = p_end - p_start
        width = -(-int(length.max()) // 8) * 8
        text = _gather(self.buf, p_start, length, width)
        words = text.view(np.uint64)  # (n, width / 8)
        h = np.zeros(len(f0), np.uint64)
        with np.errstate(over="ignore"):
            for j in range(words.shape[1]):
                h = _mix(h ^ words[:, j] ^ np.uint64(j))
        _, rep, inverse = np.unique(h, return_index=True, return_inverse=True)
        inverse = inverse.ravel()
        if not np.array_equal(words, words[rep[inverse]]):  # a hash collision: no sharing
            rep, inverse = np.arange(len(f0)), np.arange(len(f0))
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

    def _labels(self, f0: np.ndarray, has: np.ndarray, names: dict[bytes, int]) -> np.ndarray:
        """Label code of each line. A choice's lines share one label, so only the lines where
        the label text changes need a dictionary look-up."""
        l_tok = np.where(has, f0 + 4, 0)
        l_start = self.t_start[l_tok]
        l_len = np.where(has, self.t_end[l_tok] - l_start, 0)
        width = max(int(l_len.max(initial=0)), 1)
        texts = _gather(self.buf, l_start, l_len, width).view(f"S{width}").ravel()
        run = np.ones(len(texts), bool)
        run[1:] = texts[1:] != texts[:-1]
        run_idx = np.flatnonzero(run)
        codes = np.empty(len(run_idx), np.int64)
        for j, label_text in enumerate(texts[run_idx].tolist()):
            codes[j] = names.setdefault(label_text, len(names))
        return codes[np.cumsum(run) - 1]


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


def _parse_lab(path: Path, n_states: int) -> dict[str, np.ndarray]:
    """``0="init" 1="goal" ...`` then ``state: idx idx ...`` lines (one Python step per state
    line: a .lab has at most one line per state)."""
    lines = path.read_text(errors="replace").splitlines()
    if not lines or not lines[0].strip():
        raise InputError(path, "empty labels file: expected a first line like "
                         '0="init" 1="goal"', line=1)
    head = lines[0]
    items = _LAB_HEAD.findall(head)
    if not items or _LAB_HEAD.sub("", head).strip():
        raise InputError(path, f'bad label declarations {head.strip()!r}: expected 0="init" '
                         '1="goal" ...', line=1)
    by_index: dict[int, str] = {}
    for idx, name in items:
        if int(idx) in by_index or name in by_index.values():
            raise InputError(path, f"label {name!r} / index {idx} declared twice", line=1)
        by_index[int(idx)] = name
    masks = {name: np.zeros(n_states, bool) for name in by_index.values()}
    for no, text in enumerate(lines[1:], start=2):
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
    return masks


_OWN_LABEL = re.compile(r"a(0|[1-9][0-9]{0,17})")


def _build(path: Path, d: _Tra, goal: np.ndarray, avoid: np.ndarray
           ) -> tuple[IMDP, dict[int, str], int]:
    """Validate the parsed columns and turn them into an IMDP."""
    S, T = d.n_states, len(d.src)
    src, ch, dst, lo, hi, line = d.src, d.choice, d.dst, d.lo, d.hi, d.line
    errors: list[tuple[int, str]] = []

    def first(mask: np.ndarray, message) -> None:
        if mask.any():
            i = int(np.flatnonzero(mask)[0])
            errors.append((int(line[i]), message(i)))

    if T != d.n_transitions:
        errors.append((d.header_line, f"header says {d.n_transitions} transitions, the file "
                       f"has {T} transition lines"))
    first(src >= S, lambda i: f"source state {src[i]} out of range 0..{S - 1} (header: {S} "
          "states)")
    first(dst >= S, lambda i: f"successor state {dst[i]} out of range 0..{S - 1} (header: {S} "
          "states)")
    new_src = np.ones(T, bool)
    new_src[1:] = src[1:] != src[:-1]
    same_src = ~new_src
    down = np.zeros(T, bool)
    down[1:] = (src[1:] < src[:-1]) | (same_src[1:] & (ch[1:] < ch[:-1]))
    first(down, lambda i: f"lines are not sorted by source state then choice: '{src[i]} "
          f"{ch[i]} ...' after '{src[i - 1]} {ch[i - 1]} ...'")
    new_group = new_src.copy()
    new_group[1:] |= ch[1:] != ch[:-1]
    g_start = np.flatnonzero(new_group)
    group = np.cumsum(new_group) - 1
    n_groups = len(g_start)
    if n_groups != d.n_choices:
        errors.append((d.header_line, f"header says {d.n_choices} choices, the file has "
                       f"{n_groups}"))
    g_src, g_ch = src[g_start], ch[g_start]
    expect = np.zeros(n_groups, np.int64)
    if n_groups > 1:
        cont = g_src[1:] == g_src[:-1]
        expect[1:] = np.where(cont, g_ch[:-1] + 1, 0)
    gap = np.zeros(T, bool)
    gap[g_start] = (g_ch != expect) & ~down[g_start]
    first(gap, lambda i: f"choice index gap: state {src[i]} has choice {ch[i]}, expected "
          f"{expect[group[i]]}")
    g_label = d.label[g_start]
    first(d.label != g_label[group], lambda i: f"action label {d.label_names[d.label[i]]!r} "
          f"differs from the choice's first line ({d.label_names[g_label[group[i]]]!r})")
    # Successors are usually listed in increasing order; sort only when they are not.
    rising = np.ones(T, bool)
    rising[1:] = new_group[1:] | (dst[1:] > dst[:-1])
    dst_sorted = bool(rising.all())
    dup = np.zeros(T, bool)
    if not dst_sorted:
        order = np.lexsort((dst, group))
        same = (group[order][1:] == group[order][:-1]) & (dst[order][1:] == dst[order][:-1])
        dup[order[1:][same]] = True
    first(dup, lambda i: f"successor {dst[i]} listed twice in choice {ch[i]} of state {src[i]}")
    first(~np.isfinite(lo) | ~np.isfinite(hi) | (lo < 0) | (hi > 1) | (lo > hi),
          lambda i: f"bounds [{float(lo[i])!r},{float(hi[i])!r}] are not an interval inside [0, 1] "
          + ("(lower bound > upper bound)" if lo[i] > hi[i] else
             "(negative bound)" if min(lo[i], hi[i]) < 0 else "(bound > 1)"))
    if not errors:
        slo = np.bincount(group, lo, minlength=n_groups)
        shi = np.bincount(group, hi, minlength=n_groups)
        bad = (slo > 1 + FEASIBILITY_TOL) | (shi < 1 - FEASIBILITY_TOL)
        fmask = np.zeros(T, bool)
        fmask[g_start[bad]] = True
        first(fmask, lambda i: f"choice {ch[i]} of state {src[i]} is infeasible: sum of lower "
              f"bounds {slo[group[i]]:.12g}, sum of upper bounds {shi[group[i]]:.12g} (need "
              "sum lo <= 1 <= sum hi)")
    if errors:
        at, message = min(errors, key=lambda e: e[0])
        raise InputError(path, message, line=at)

    # A state whose only choice is one sure self-loop is absorbing: drop that choice.
    g_len = np.diff(np.append(g_start, T))
    only = np.ones(n_groups, bool)
    if n_groups > 1:
        only[:-1] = g_src[1:] != g_src[:-1]
    only &= g_ch == 0
    e0 = g_start
    loop = only & (g_len == 1) & (dst[e0] == g_src) & (lo[e0] == 1.0) & (hi[e0] == 1.0)
    keep = np.flatnonzero(~loop)
    names, ids = _action_ids(d, g_src[keep], g_ch[keep], g_label[keep])
    k_src = g_src[keep]
    corder = np.lexsort((ids, k_src))  # choices of a state sorted by action id
    pos = np.full(n_groups, -1, np.int64)
    pos[keep[corder]] = np.arange(len(keep))
    e_choice = pos[group]
    e_keep = np.flatnonzero(e_choice >= 0)
    if dst_sorted and np.all(corder[1:] > corder[:-1]):
        e_idx = e_keep  # already in (choice, successor) order
    else:
        e_idx = e_keep[np.lexsort((dst[e_keep], e_choice[e_keep]))]
    C = len(keep)
    state_ptr = np.zeros(S + 1, np.int64)
    np.cumsum(np.bincount(k_src, minlength=S), out=state_ptr[1:])
    row_ptr = np.zeros(C + 1, np.int64)
    np.cumsum(np.bincount(e_choice[e_idx], minlength=C), out=row_ptr[1:])
    choice_row, row_ptr, cols, plo, phi = pool_rows(row_ptr, dst[e_idx], lo[e_idx], hi[e_idx])
    try:
        imdp = IMDP(state_ptr=state_ptr, choice_action=ids[corder], choice_row=choice_row,
                    row_ptr=row_ptr, cols=cols, lo=plo, hi=phi, goal=goal, avoid=avoid)
    except ModelError as exc:  # pragma: no cover - the checks above cover the invariants
        raise InputError(path, str(exc)) from None
    return imdp, names, int(loop.sum())


def _action_ids(d: _Tra, k_src: np.ndarray, k_ch: np.ndarray, k_label: np.ndarray
                ) -> tuple[dict[int, str], np.ndarray]:
    """Action id of each kept choice and the id -> label map (see :class:`PrismModel`)."""
    texts = np.array(d.label_names + [""], dtype=object)
    name = texts[k_label].astype(object)
    # Disambiguate unlabelled choices and labels repeated within a state (rare: Python is fine).
    unl = np.flatnonzero(name == "")
    for i in unl.tolist():
        name[i] = f"#{k_ch[i]}"
    if len(k_src):
        key = np.lexsort((np.arange(len(k_src)), k_label, k_src))
        rep = np.zeros(len(k_src), bool)
        rep[key[1:]] = (k_src[key][1:] == k_src[key][:-1]) & (k_label[key][1:] ==
                                                             k_label[key][:-1])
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


def pool_rows(row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray
              ) -> tuple[np.ndarray, ...]:
    """Share identical rows (same successors and bounds, bit for bit).

    Parameters
    ----------
    row_ptr : (R+1,), cols, lo, hi : (T,)
        One row per choice.

    Returns
    -------
    choice_row : (R,) int64
        Pooled row of each input row.
    row_ptr, cols, lo, hi
        The pool, rows in order of first use.
    """
    R = len(row_ptr) - 1
    if R == 0:
        return np.zeros(0, np.int64), row_ptr, cols, lo, hi
    lens = np.diff(row_ptr)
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
    new_index = np.full(R, -1, np.int64)
    new_index[reps] = np.arange(len(reps))
    choice_row = new_index[rep]
    idx = ranges(row_ptr[reps], lens[reps])
    new_ptr = np.zeros(len(reps) + 1, np.int64)
    np.cumsum(lens[reps], out=new_ptr[1:])
    return choice_row, new_ptr, cols[idx], lo[idx], hi[idx]


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser (uint64, wrapping)."""
    x = x ^ (x >> np.uint64(30))
    x = x * np.uint64(0xBF58476D1CE4E5B9)
    x = x ^ (x >> np.uint64(27))
    x = x * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


# ---------------------------------------------------------------------------------------------
# Running PRISM
# ---------------------------------------------------------------------------------------------

def find_prism(prism: str | Path | None = None) -> str:
    """The PRISM executable: ``prism`` argument, else ``$MTIMDP_PRISM``, else ``prism`` on PATH.

    Raises
    ------
    BackendError
        Not found, with what to do about it.
    """
    hint = ("install PRISM (>= 4.8, https://www.prismmodelchecker.org) and pass --prism PATH, "
            f"set {PRISM_ENV}, or put `prism` on PATH")
    for given, source in ((prism, "--prism"), (os.environ.get(PRISM_ENV) or None, PRISM_ENV)):
        if given is not None:
            found = shutil.which(str(given))
            if found is None:
                raise BackendError(f"PRISM not found: {str(given)!r} (from {source}) is not an "
                                   f"executable file; {hint}")
            return found
    found = shutil.which("prism")
    if found is None:
        raise BackendError(f"PRISM not found: no `prism` on PATH; {hint}")
    return found


def solve_prism(target: IMDP | str | Path, horizon: int, *, model: str = "imdp",
                prism: str | Path | None = None, javamaxmem: str | None = None,
                eps: float = DEFAULT_EPS, goal_label: str = "goal",
                avoid_label: str | None = "unsafe", workdir: str | Path | None = None
                ) -> Solution:
    """Robust and optimistic reach-avoid values (and PRISM's strategy) from real PRISM.

    One PRISM run checks ``filter(printall, Pmaxmax=? [...])`` (the optimistic values, read from
    the log) and then ``Pmaxmin=? [ !"unsafe" U<=K' "goal" ]`` (the robust values and strategy,
    exported with ``-exportvector`` / ``-exportstrat``; both exports are overwritten per
    property, so the robust one comes last).

    Parameters
    ----------
    target : IMDP, or a ``.tra`` path, or a folder holding exactly one ``.tra``
        A path is read with :func:`read_prism` (``goal_label`` / ``avoid_label``) and
        re-exported, so zero lower bounds and absorbing states are handled as for any model.
    horizon : int
        K (system steps).
    model : str
        ``"imdp"`` or ``"rmdp"`` (sub-region encoding, 2K PRISM steps).
    prism : path, optional
        PRISM executable; default ``$MTIMDP_PRISM``, then ``prism`` on PATH.
    javamaxmem : str, optional
        PRISM's ``-javamaxmem`` (e.g. ``"4g"``).
    eps : float
        Lower bound written instead of 0: PRISM's values may differ from the exact model's by
        at most :attr:`PrismExport.value_bound` (about ``K * eps * zero bounds per row``).
    workdir : path, optional
        Keep PRISM's files and log there (default: a temporary folder, removed).

    Returns
    -------
    Solution
        ``backend="prism"``, ``lower`` / ``upper`` (S,) for the model's states: PRISM's values
        moved outwards by the eps bound (:attr:`PrismExport.value_bound`, e.g. 1e-10), so that
        they bound the exact model's values (PRISM's robust value of the raised model is never
        below the exact one); ``policy``
        (K, S) from PRISM's strategy (``NO_ACTION`` where PRISM lists none: goal, unsafe and
        absorbing states), ``timings`` with ``export``, ``prism``, ``read`` seconds.

    Raises
    ------
    BackendError
        PRISM missing, or it reported an error (also with exit status 0), or wrote no output.
    """
    K = check_horizon(horizon)
    exe = find_prism(prism)
    t0 = time.perf_counter()
    if not isinstance(target, IMDP):
        target = read_prism(_tra_of(target), goal_label=goal_label,
                            avoid_label=avoid_label).imdp
    if model not in MODELS:
        raise ModelError(f"unknown model {model!r}: expected one of {', '.join(MODELS)}")
    with _workdir(workdir) as wd:
        exp = export_prism(target, wd, "model", K, model=model, eps=eps)
        t1 = time.perf_counter()
        props = wd / "both.props"
        upper_prop = exp.property.replace("Pmaxmin", "Pmaxmax")
        props.write_text(f"filter(printall, {upper_prop})\n{exp.property}\n")
        vec, strat = wd / "lower.txt", wd / "strategy.txt"
        for f in (vec, strat):
            f.unlink(missing_ok=True)
        cmd = [exe]
        if javamaxmem:
            cmd += ["-javamaxmem", str(javamaxmem)]
        cmd += ["-importmodel", "model.tra,sta,lab", "-ex", props.name, "-exportvector",
                vec.name, "-exportstrat", f"{strat.name}:states=false"]
        try:
            proc = subprocess.run(cmd, cwd=wd, capture_output=True, text=True, check=False)
        except OSError as exc:
            raise BackendError(f"could not run PRISM ({exe}): {exc}") from None
        (wd / "prism.log").write_text(proc.stdout + proc.stderr)
        t2 = time.perf_counter()
        _check_prism_output(proc, exe, [vec, strat], wd if workdir is not None else None)
        n = exp.states
        S = target.n_states
        lower_all = _read_vector(vec, n)
        upper_all = _read_printall(proc.stdout, n)
        policy = _read_strategy(strat, K, S, exp.steps)
    t3 = time.perf_counter()
    # PRISM solved the model with raised lower bounds: its robust values are at least the exact
    # model's and at most `bound` above them, its optimistic values at most the exact ones and at
    # most `bound` below. Shifting by the bound keeps both certified for the exact model (and a
    # state of exact value 0 at 0).
    bound = exp.value_bound
    lower = np.clip(lower_all[:S] - bound, 0.0, 1.0)
    upper = np.maximum(np.clip(upper_all[:S] + bound, 0.0, 1.0), lower)
    return Solution(backend="prism", model=model, horizon=K, lower=lower, upper=upper,
                    policy=policy,
                    policy_source="optimal (PRISM strategy)",
                    timings={"export": t1 - t0, "prism": t2 - t1, "read": t3 - t2,
                             "solve": t3 - t0})


def _tra_of(target: str | Path) -> Path:
    p = Path(target)
    if p.is_dir():
        tras = sorted(p.glob("*.tra"))
        if len(tras) != 1:
            raise InputError(p, f"expected exactly one .tra file in the folder, found "
                             f"{len(tras)}")
        return tras[0]
    return p


class _workdir:
    """A given folder (kept) or a temporary one (removed)."""

    def __init__(self, path: str | Path | None):
        self.path = Path(path) if path is not None else None
        self._tmp: tempfile.TemporaryDirectory | None = None

    def __enter__(self) -> Path:
        if self.path is not None:
            self.path.mkdir(parents=True, exist_ok=True)
            return self.path
        self._tmp = tempfile.TemporaryDirectory(prefix="mtimdp-prism-")
        return Path(self._tmp.name)

    def __exit__(self, *exc) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()


def _check_prism_output(proc: subprocess.CompletedProcess, exe: str, outputs: list[Path],
                        kept: Path | None) -> None:
    where = f" (log: {kept / 'prism.log'})" if kept is not None else ""
    # PRISM reports some input errors (e.g. a zero lower bound) with exit status 0.
    errors = [ln.strip() for ln in (proc.stdout + "\n" + proc.stderr).splitlines()
              if ln.startswith("Error:")]
    if errors:
        raise BackendError(f"PRISM failed: {errors[0]}{where}")
    if proc.returncode != 0:
        tail = (proc.stderr.strip() or proc.stdout.strip()).splitlines()[-1:] or [""]
        raise BackendError(f"PRISM ({exe}) exited with status {proc.returncode}: "
                           f"{tail[0]}{where}")
    missing = [p.name for p in outputs if not p.is_file()]
    if missing:
        raise BackendError(f"PRISM wrote no {', '.join(missing)}{where}")


def _read_vector(path: Path, n: int) -> np.ndarray:
    values = np.array(path.read_text().split(), dtype=np.float64)
    if len(values) != n:
        raise BackendError(f"PRISM's value vector has {len(values)} entries, expected {n}")
    return values


_PRINTALL = re.compile(r"^(\d+):\(.*\)=(\S+)$", re.M)


def _read_printall(stdout: str, n: int) -> np.ndarray:
    """The values printed by ``filter(printall, ...)`` (the first such block in the log)."""
    start = stdout.find("Results (including zeros)")
    block = stdout[start:] if start >= 0 else ""
    end = block.find("\n\n")
    found = _PRINTALL.findall(block if end < 0 else block[:end])
    values = np.zeros(n)
    seen = np.zeros(n, bool)
    if found:
        idx = np.array([int(i) for i, _ in found])
        if idx.max() < n:
            values[idx] = np.array([float(v) for _, v in found])
            seen[idx] = True
    if not seen.all():
        raise BackendError(f"PRISM's log lists {int(seen.sum())} optimistic values, expected "
                           f"{n}")
    return values


_STRAT = re.compile(r"^(\d+),(\d+)=(\S+)$", re.M)


def _read_strategy(path: Path, horizon: int, n_states: int, steps: int) -> np.ndarray:
    """``state,step=label`` lines (step 0 = the full horizon left) -> (K, S) action ids."""
    policy = np.full((horizon, n_states), NO_ACTION, np.int64)
    found = _STRAT.findall(path.read_text())
    if not found:
        return policy
    state = np.array([int(s) for s, _, _ in found])
    step = np.array([int(t) for _, t, _ in found])
    action = np.array([int(a[1:]) if _OWN_LABEL.fullmatch(a) else NO_ACTION
                       for _, _, a in found], np.int64)
    keep = (state < n_states) & (step % steps == 0) & (step < steps * horizon)
    policy[step[keep] // steps, state[keep]] = action[keep]
    return policy
