"""The PRISM backend, and the PRISM file functions of :mod:`.prism_export` and :mod:`.prism_read`.

* :func:`export_prism` writes ``NAME.tra``, ``NAME.sta``, ``NAME.lab``, ``NAME.pctl`` and
  ``run_prism.sh`` for real PRISM (checked with PRISM 4.10.1; interval models are recognised by
  the ``[lo,hi]`` entries, so no model-type flag is needed).
* :func:`read_prism` reads any PRISM explicit MDP / interval MDP ``.tra`` (with its ``.lab``),
  including files other tools wrote (e.g. DynAbs: ``goal_label="reached"``,
  ``avoid_label="failed"``), with strict validation: every malformed input is an
  :class:`~mtimdp_cli.errors.InputError` naming ``FILE:LINE``.
* :func:`solve_prism` runs PRISM on a model and returns a :class:`Solution`.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import BackendError, InputError, ModelError, option
from ..imdp import IMDP
from .explicit import DEFAULT_EPS, MODELS, Explicit, explicit_model
from .prism_export import EXPORT_ROOT, PrismExport, export_build, export_name, export_prism
from .prism_read import _OWN_LABEL, PrismModel, pool_rows, read_prism
from .solution import NO_ACTION, Solution, check_horizon

__all__ = ["DEFAULT_EPS", "EXPORT_ROOT", "Explicit", "PrismExport", "PrismModel", "explicit_model",
           "export_build", "export_name", "export_prism", "find_prism", "pool_rows",
           "read_prism", "solve_prism"]

#: Environment variable naming the PRISM executable.
PRISM_ENV = "MTIMDP_PRISM"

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
    hint = ("install PRISM (>= 4.8, https://www.prismmodelchecker.org) and pass "
            f"{option('prism')}, set {PRISM_ENV}, or put `prism` on PATH")
    for given, source in ((prism, option("prism")), (os.environ.get(PRISM_ENV) or None,
                                                     PRISM_ENV)):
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
        proc, vec, strat = _run_prism(exe, wd, exp.property, javamaxmem)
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


def _run_prism(exe: str, wd: Path, prop: str, javamaxmem: str | None
               ) -> tuple[subprocess.CompletedProcess, Path, Path]:
    """One PRISM run on the model exported in ``wd``: the optimistic property (``printall``)
    then the robust one ``prop``, whose values and strategy are exported; its output goes to
    ``wd/prism.log``. Returns the process and the vector and strategy files."""
    props = wd / "both.props"
    upper_prop = prop.replace("Pmaxmin", "Pmaxmax")
    props.write_text(f"filter(printall, {upper_prop})\n{prop}\n")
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
    return proc, vec, strat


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

