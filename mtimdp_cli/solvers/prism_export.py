"""PRISM explicit files: ``.tra``, ``.sta``, ``.lab``, ``.pctl`` and ``run_prism.sh``.

Checked with PRISM 4.10.1: interval models are recognised by the ``[lo,hi]`` entries, so no
model-type flag is needed. The encoding is :mod:`.explicit`.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..imdp import IMDP
from ..output import check_reports, marked_files
from . import EXPORT_ROOT
from .explicit import (
    DEFAULT_EPS,
    MODELS,
    SUB_LABEL,
    Explicit,
    choice_labels,
    choice_local,
    choice_text,
    entry_texts,
    explicit_model,
)
from .solution import check_horizon

SCRIPT_NAME = "run_prism.sh"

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


def export_files(folder: str | Path, name: str) -> list[Path]:
    """The files :func:`export_prism` writes into ``folder`` (as :attr:`PrismExport.paths`)."""
    folder = Path(folder)
    return [folder / f"{name}.{ext}" for ext in ("tra", "sta", "lab", "pctl")] + [
        folder / SCRIPT_NAME]


def export_prism(imdp: IMDP, folder: str | Path, name: str, horizon: int, *,
                 model: str = "imdp", eps: float = DEFAULT_EPS,
                 cells: tuple[int, ...] | None = None, force: bool = False,
                 progress: bool = False) -> PrismExport:
    """Write the PRISM explicit files of a model (all at once: a failure leaves none).

    Parameters
    ----------
    imdp : IMDP
        The model (S states).
    folder : path
        Created if missing; existing other files stay. Files of the same names are replaced
        only if mtimdp wrote them (a marker stands beside them) or ``force``; else
        :class:`~mtimdp_cli.output.OutputError`, before any work.
    name : str
        Base name of the files (letters, digits, ``_ . + -``).
    horizon : int
        K: the property is ``Pmaxmin=? [ !"unsafe" U<=K' "goal" ]`` with ``K' = K`` (imdp) or
        ``2K`` (rmdp encoding).
    model : str
        ``"imdp"`` or ``"rmdp"``.
    eps : float
        Written instead of a zero lower bound, ``0 < eps <= 1e-3`` (default ``1e-12``).
    cells : tuple of int, optional
        Cells per axis of the grid (states ``0 .. prod(cells)-1`` are its cells, C order):
        the ``.sta`` then gives every state its cell coordinates ``(cell1,...,celln)``, -1 for
        the sink and the intermediate states (see :func:`write_sta`).
    progress : bool
        A progress bar of the ``.tra`` file on stderr (lines written).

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
    folder = Path(folder)
    check_reports(export_files(folder, name), force)
    ex = explicit_model(imdp, model, eps)
    prop = ex.property_text(K, "Pmaxmin")
    with marked_files(folder) as tmp:
        tra, sta, lab, pctl, script = export_files(tmp, name)
        write_tra(ex.model, tra, progress=progress)
        write_sta(ex.model.n_states, sta, cells)
        write_lab(ex, lab)
        pctl.write_text(prop + "\n")
        script.write_text(_script(ex, name, K, prop))
        script.chmod(0o755)
    m = ex.model
    tra, sta, lab, pctl, script = export_files(folder, name)
    return PrismExport(folder=folder, name=name, tra=tra, sta=sta, lab=lab, pctl=pctl,
                       script=script, model=ex.model_kind, horizon=K, steps=ex.steps,
                       states=m.n_states, choices=m.n_choices, transitions=m.n_transitions,
                       original_states=ex.n_states, eps=float(eps),
                       value_bound=ex.value_bound(K), property=prop)


def export_name(name: str, method: str) -> str:
    """``<name>-<method>`` with characters PRISM's ``-importmodel`` list cannot take replaced
    (the STP and MTP builds of one config must not overwrite each other's files)."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", f"{name}-{method}")


def export_build(imdp: IMDP, name: str, method: str, horizon: int, *,
                 root: str | Path = EXPORT_ROOT, model: str | None = None,
                 eps: float = DEFAULT_EPS, folder: str | Path | None = None,
                 cells: tuple[int, ...] | None = None, force: bool = False,
                 progress: bool = False) -> PrismExport:
    """The PRISM files of a build: ``<root>/<name>-<method>/<name>-<method>.tra`` etc.
    (or ``<folder>/<name>-<method>.tra`` when ``folder`` is given).

    ``model`` defaults to ``"rmdp"`` for models with sub-regions (the exact multiple-target
    model, what ``mtimdp solve`` solves by default) and ``"imdp"`` otherwise.
    """
    base = export_name(name, method)
    if model is None:
        model = "rmdp" if imdp.has_subregions else "imdp"
    where = Path(folder) if folder is not None else Path(root) / base
    return export_prism(imdp, where, base, horizon, model=model, eps=eps, cells=cells,
                        force=force, progress=progress)


#: Transition lines :func:`export_size` formats to measure their mean length (seeded sample).
SIZE_SAMPLE_LINES = 4000


def export_size(imdp: IMDP, model: str | None = None, cells: tuple[int, ...] | None = None,
                eps: float = DEFAULT_EPS) -> tuple[int, int]:
    """The size of the files :func:`export_build` would write, before writing them (a few
    array passes, no text of the whole model).

    The ``.tra`` lines are counted exactly from the encoding (:mod:`.explicit`): the choices'
    rows, or for ``rmdp`` one line per (choice, sub-region row) and the sub-region rows'
    entries once each; one self-loop per absorbing state. The mean length of each kind of line
    is measured on ``SIZE_SAMPLE_LINES`` of them drawn at random (seed 0) and formatted as
    :func:`write_tra` does; ``.sta`` and ``.lab`` are bounded from their widest line. Within a
    few per cent of the files written (tests/test_big_stages.py).

    Returns
    -------
    (bytes, transitions) : int, int
        Estimated bytes of the files; lines of the ``.tra`` (exact, as its header).
    """
    if model is None:
        model = "rmdp" if imdp.has_subregions else "imdp"
    if model not in MODELS:
        raise ModelError(f"unknown model {model!r}: expected one of {', '.join(MODELS)}")
    S, C = imdp.n_states, imdp.n_choices
    lengths = imdp.row_lengths
    rng = np.random.default_rng(0)
    state = imdp.choice_state
    absorbing = np.flatnonzero(np.diff(imdp.state_ptr) == 0)
    size = float(np.sum(2 * _digits(absorbing) + 21))  # "s 0 s [1.0,1.0] absorb\n"
    T = len(absorbing)

    def mean_line(src, local, dst, lo, hi, label) -> float:
        lo = np.where(lo == 0.0, eps, lo)
        text = "".join(f"{s} {k} {d} [{a!r},{b!r}] {lab}\n" for s, k, d, a, b, lab in zip(
            src.tolist(), local.tolist(), dst.tolist(), lo.tolist(), hi.tolist(), label,
            strict=True))
        return len(text) / max(len(src), 1)

    def draw(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lines drawn among groups of ``weights`` lines: (group, position in the group)."""
        ends = np.cumsum(weights)
        t = np.sort(rng.integers(0, ends[-1], min(SIZE_SAMPLE_LINES, int(ends[-1]))))
        g = np.searchsorted(ends, t, side="right")
        return g, t - (ends[g] - weights[g])

    inter = 0
    if model == "rmdp" and imdp.has_subregions:
        L = np.diff(imdp.sub_ptr)
        owner = np.repeat(np.arange(C, dtype=np.int64), L)
        rows = imdp.sub_rows
        same = owner[1:] == owner[:-1]
        if np.any((np.diff(rows) < 0) & same):  # not sorted within a choice: sort the pairs
            key = np.sort(owner * imdp.n_rows + rows)
            pairs = 1 + int(np.count_nonzero(np.diff(key))) if len(key) else 0
        else:
            pairs = len(rows) - int(np.count_nonzero((np.diff(rows) == 0) & same))
        used = np.zeros(imdp.n_rows, bool)
        used[rows] = True
        rank = np.cumsum(used) - 1
        used = np.flatnonzero(used)
        inter = len(used)
        if pairs:  # a choice to its sub-region states: "s k m [lo,1.0] aX"
            j = np.sort(rng.integers(0, len(rows), min(SIZE_SAMPLE_LINES, len(rows))))
            c = owner[j]
            pick = np.where(L[c] == 1, 1.0, np.minimum(eps, 1.0 / np.maximum(L[c], 1)))
            size += pairs * mean_line(state[c], c - imdp.state_ptr[state[c]], S + rank[rows[j]],
                                      pick, np.ones(len(j)), choice_labels(imdp.choice_action[c]))
        entries = int(lengths[used].sum())
        if entries:  # a sub-region state's row: "m 0 d [lo,hi] sub"
            g, k = draw(lengths[used])
            e = imdp.row_ptr[used[g]] + k
            size += entries * mean_line(S + g, np.zeros(len(g), np.int64), imdp.cols[e],
                                        imdp.lo[e], imdp.hi[e], [SUB_LABEL] * len(g))
        T += pairs + entries
    else:
        per_choice = lengths[imdp.choice_row]
        listed = int(per_choice.sum())
        if listed:
            c, k = draw(per_choice)
            e = imdp.row_ptr[imdp.choice_row[c]] + k
            size += listed * mean_line(state[c], c - imdp.state_ptr[state[c]], imdp.cols[e],
                                       imdp.lo[e], imdp.hi[e],
                                       choice_labels(imdp.choice_action[c]))
        T += listed
    states = S + inter
    digits = len(str(states))
    width = len(cells) * (len(str(max(cells))) + 2) if cells else digits + 2
    sta = states * (digits + 2 + width) + 64  # "i:(c1,...,cn)\n"
    lab = S * (len(str(S)) + 8) + 64  # "s: 0 1 2\n" at most
    header = len(f"{states} {C} {T}\n")
    return int(size) + header + sta + lab + 4096, T  # + .pctl and run_prism.sh


def _digits(x: np.ndarray) -> np.ndarray:
    """Decimal digits of non-negative integers."""
    x = np.asarray(x, np.int64)
    return 1 + sum((x >= 10 ** k).astype(np.int64) for k in range(1, 19))


def check_export_build(root: str | Path, name: str, method: str, force: bool = False) -> None:
    """Refuse early (before the build) what :func:`export_build` into ``root`` would refuse."""
    base = export_name(name, method)
    check_reports(export_files(Path(root) / base, base), force, folder="prism_dir")


def write_tra(m: IMDP, path: Path, progress: bool = False) -> None:
    """The ``.tra`` file of an encoded model (every state has a choice); ``progress``: a bar
    on stderr, in transitions (lines) written."""
    from tqdm import tqdm

    labels = choice_labels(m.choice_action)
    pre = [f"{s} {k} " for s, k in zip(m.choice_state.tolist(), choice_local(m).tolist(),
                                       strict=True)]
    post = [f" {label}\n" for label in labels]
    T = m.n_transitions
    with open(path, "w", newline="\n") as fh, tqdm(
            total=T, desc=f"PRISM {path.name}", unit="line", unit_scale=True, leave=False,
            delay=0.5, file=sys.stderr, disable=not progress) as bar:
        fh.write(f"{m.n_states} {m.n_choices} {T}\n")
        for text in choice_text(m, entry_texts(m, "{c} [{lo},{hi}]"), pre, post):
            fh.write(text)
            if progress:
                bar.update(text.count("\n"))


#: The .sta variables of a grid's cell coordinates: ``cell1, ..., celln``.
STA_CELL = "cell"


def write_sta(n_states: int, path: Path, cells: tuple[int, ...] | None = None) -> None:
    """``(s)`` and ``i:(i)`` per state; with ``cells``, PRISM's variable header
    ``(cell1,...,celln)`` and each cell's integer coordinates (C order), -1 on every axis for
    the states that are not cells (the sink, intermediate sub-region states)."""
    with open(path, "w", newline="\n") as fh:
        if cells is None:
            fh.write("(s)\n")
            fh.write("".join(f"{i}:({i})\n" for i in range(n_states)))
            return
        N = int(np.prod(cells))
        coords = np.full((n_states, len(cells)), -1, np.int64)
        coords[:N] = np.stack(np.unravel_index(np.arange(N), cells), axis=1)
        fh.write("(" + ",".join(f"{STA_CELL}{a + 1}" for a in range(len(cells))) + ")\n")
        fh.write("".join(f"{i}:({','.join(map(str, row))})\n"
                         for i, row in enumerate(coords.tolist())))


def write_lab(ex: Explicit, path: Path) -> None:
    """``0="init" 1="goal" 2="unsafe"``; one line per labelled original state.

    ``init`` marks the states where the question means something: those neither goal nor
    avoid (so not the sink; intermediate states never); every original state if there is none.
    """
    m = ex.model
    S = ex.n_states
    goal, avoid = m.goal[:S], m.avoid[:S]
    init = ~goal & ~avoid
    if not init.any():
        init = np.ones(S, bool)
    code = init.astype(np.int64) + 2 * goal + 4 * avoid
    names = np.array(["", "0", " 1", "0 1", " 2", "0 2", " 1 2", "0 1 2"])
    texts = names[code].tolist()
    with open(path, "w", newline="\n") as fh:
        fh.write('0="init" 1="goal" 2="unsafe"\n')
        fh.write("".join(f"{s}: {t.strip()}\n" for s, t in enumerate(texts) if t))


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


