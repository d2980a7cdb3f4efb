"""The explicit encoding of a model for PRISM and Storm (shared by both backends).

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

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from ..imdp import IMDP

#: Default lower bound written instead of 0 (PRISM rejects 0); see the module docstring.
DEFAULT_EPS = 1e-12
#: Action labels of the choices the encoding adds.
ABSORB_LABEL = "absorb"
SUB_LABEL = "sub"
#: ``choice_action`` of added choices in :class:`Explicit` (model actions are >= 0).
ABSORB_ACTION = -1
SUB_ACTION = -2
MODELS = ("imdp", "rmdp")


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


def entry_texts(m: IMDP, entry: str) -> list[str]:
    """Text of every pooled row entry that some choice uses (``""`` for the others).

    Parameters
    ----------
    m : IMDP
        An encoded model.
    entry : str
        Format of one successor entry, fields ``{c}``, ``{lo}``, ``{hi}``; numbers as
        :func:`_fmt` writes them. Each pooled entry is formatted once, however many choices
        list its row.

    Returns
    -------
    list of str, one per pooled entry (length ``len(m.cols)``).
    """
    used = np.zeros(m.n_rows, bool)
    used[m.choice_row] = True
    e_used = np.repeat(used, m.row_lengths)
    texts = [entry.format(c=c, lo=a, hi=b) for c, a, b in zip(
        map(str, m.cols[e_used].tolist()), _fmt(m.lo[e_used]), _fmt(m.hi[e_used]), strict=True)]
    out = np.full(len(m.cols), "", dtype=object)
    out[e_used] = texts
    return out.tolist()


def choice_text(m: IMDP, entries: list[str], pre: list[str] | str, post: list[str] | str,
                first: list[str] | None = None, chunk_entries: int = 1 << 14) -> Iterator[str]:
    """The text of every choice, in order, in pieces of about ``chunk_entries`` transitions.

    Choice ``c`` is written as ``first[c]``, then one line ``pre[c] + entry + post[c]`` per
    entry of its row: the work per transition is one string copy inside ``str.join``.

    Parameters
    ----------
    m : IMDP
        An encoded model (C choices).
    entries : list of str
        Text of each pooled entry (:func:`entry_texts`).
    pre, post : list of C str, or one str for every choice
        What goes before and after each entry of a choice.
    first : list of C str, optional
        Written once before the lines of each choice.
    chunk_entries : int
        A piece ends once it holds this many transitions. Pieces of about 1 MB are reused by
        the allocator; pieces of 8 MB (``1 << 17``) cost a fresh process twice the time
        (0.45-0.56 s against 0.17-0.25 s for the 2.3M-transition .tra of the 44x44 STP model),
        in page faults of freshly mapped memory.

    Yields
    ------
    str
    """
    C = m.n_choices
    starts = m.row_ptr[m.choice_row]
    ends = m.row_ptr[m.choice_row + 1]
    done = np.cumsum(ends - starts) // max(chunk_entries, 1)
    bounds = [0, *(np.flatnonzero(np.diff(done)) + 1).tolist(), C]
    starts, ends = starts.tolist(), ends.tolist()
    first = first or [""] * C
    pre = [pre] * C if isinstance(pre, str) else pre
    post = [post] * C if isinstance(post, str) else post
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if a < b:
            yield "".join([f + p + (q + p).join(entries[i:j]) + q for f, p, q, i, j in zip(
                first[a:b], pre[a:b], post[a:b], starts[a:b], ends[a:b], strict=True)])


def choice_local(m: IMDP) -> np.ndarray:
    """(C,) index of each choice among its state's choices (PRISM's choice column)."""
    return np.arange(m.n_choices) - m.state_ptr[m.choice_state]
