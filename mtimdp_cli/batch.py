"""Many configs at once: one run folder each, a summary (JSON and CSV) and a JUnit report.

Each config is an independent task, :func:`mtimdp_cli.pipeline.run_config` into
``OUT/<name>-<method>/``, run in worker processes (``jobs``) or on any
``concurrent.futures``-style executor (a Dask or Ray cluster, see :func:`run_batch`). A config
that cannot be run is recorded with a one-line message and never stops the others; records come
back in input order whatever the order the tasks finish in, so that the reports are
deterministic. Where tasks run is :mod:`executor`, a task and its record :mod:`records`; this
module plans the batch and writes its reports.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import io
import json
import re
import time
import xml.etree.ElementTree as ET
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .budget import Budget
from .config import load_config
from .errors import BackendError
from .executor import (  # noqa: F401 - process_pool, single_threaded_children: re-exported
    init_worker,
    process_pool,
    progress_bar,
    run_tasks,
    single_threaded_children,
)
from .output import check_reports, to_jsonable, write_reports_marked
from .records import (  # noqa: F401 - Task, run_task, run_record and one_line: re-exported
    STATUSES,
    Task,
    check_text,
    error_record,
    one_line,
    run_record,
    run_task,
    safe_name,
    unique_label,
    verdict,
)

SUMMARY_JSON = "summary.json"
SUMMARY_CSV = "summary.csv"
JUNIT_FILE = "junit.xml"
SUITE_NAME = "mtimdp batch"
CASE_CLASS = "mtimdp.batch"
#: Columns of summary.csv, in order (``checks`` is the expect checks as ``NAME ok|FAILED; ...``).
CSV_COLUMNS = ("config", "name", "method", "out", "status", "message", "reach_fraction",
               "mean_lower", "alpha_union", "state_actions", "transitions", "violations",
               "checks", "seconds")
# Characters XML 1.0 cannot carry at all (not even escaped); exception text may contain them.
_XML_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


@dataclass(frozen=True)
class BatchResult:
    """The outcome of :func:`run_batch`.

    Attributes
    ----------
    records : list of dict
        One per config, in input order (the rows of ``summary.json``).
    out : Path
        The batch folder (run folders, ``summary.json``, ``summary.csv``).
    junit : Path
        The JUnit XML report.
    jobs : int
        Worker processes used (1: the calling process; 0: a caller's executor).
    seconds : float
        Wall time of the whole batch.
    """

    records: list[dict]
    out: Path
    junit: Path
    jobs: int
    seconds: float

    @property
    def counts(self) -> dict[str, int]:
        """Configs per status: ``{"passed": ., "failed": ., "error": .}``."""
        c = Counter(r["status"] for r in self.records)
        return {s: c.get(s, 0) for s in STATUSES}

    @property
    def ok(self) -> bool:
        """Every config ran and met its ``expect`` block."""
        return all(r["status"] == "passed" for r in self.records)

    def to_dict(self) -> dict:
        return {"ok": self.ok, "configs": len(self.records), **self.counts, "jobs": self.jobs,
                "seconds": round(self.seconds, 4), "out": str(self.out),
                "summary": str(self.out / SUMMARY_JSON), "junit": str(self.junit),
                "runs": self.records}




def run_batch(configs: Sequence[Path], out: Path, jobs: int = 1, *, method: str | None = None,
              backend: str = "bundled", runs: int | None = None, simulate: bool = True,
              progress: bool = False, junit: Path | None = None,
              executor: cf.Executor | None = None, force: bool = False,
              budget: Budget | None = None, noise: str | None = None) -> BatchResult:
    """Build, solve and simulate every config; write the summary and the JUnit report.

    Parameters
    ----------
    configs : sequence of Path
        YAML configs. Each runs into ``out/<name>-<method>/``; a repeated folder name gets
        ``-2``, ``-3``, ... in input order.
    out : Path
        The batch folder; receives the run folders, ``summary.json`` and ``summary.csv``.
    jobs : int
        Worker processes, each single-threaded (numba, OpenMP and BLAS set to one thread), so
        that ``jobs`` workers use ``jobs`` cores: on a 2-core machine use 2. With 1 (or a
        single config) everything runs in the calling process, whose solver keeps its threads.
    method, backend, runs, simulate, force
        As for :func:`mtimdp_cli.pipeline.run_config` (``simulate`` is its
        ``simulate_starts``; without ``force`` a folder in ``out`` that is not a run folder of
        mtimdp is not replaced: that config's record is an error).
    noise : str, optional
        The simulations' noise for every config (``config`` or ``file:PATH``); default each
        config's ``simulate.noise``, else its generator (see ``run_config``).
    budget : Budget, optional
        Memory limit of each run; default: a share of the available RAM divided among the
        ``jobs`` workers.
    progress : bool
        A progress bar over the configs (the runs themselves show none).
    junit : Path, optional
        Where the JUnit XML report goes; default ``out/junit.xml``.
    executor : concurrent.futures.Executor, optional
        Run the tasks there instead (``jobs`` is then ignored), e.g.
        ``dask.distributed.Client(...).get_executor()``: anything with
        ``submit(fn, *args)`` returning futures with ``result()``. Its workers need
        mtimdp-cli installed and a file system shared with the caller; their thread counts
        are theirs to set. The executor is not shut down. An executor with a ``check``
        method (:mod:`mtimdp_cli.cluster`) is watched while the configs run, as in
        :func:`mtimdp_cli.sweep.run_sweep`.

    Returns
    -------
    BatchResult
        Records in input order; ``ok`` is false when any config failed its ``expect`` block
        ("failed") or could not be run at all ("error").

    Raises
    ------
    BackendError
        The executor's cluster was lost (its scheduler, or every worker for longer than its
        wait): the configs not finished are error records with the reason, the reports are
        written, then this one-line error names the reason and the summary.
    """
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, got {jobs}")
    t0 = time.perf_counter()
    out = Path(out)
    junit = Path(junit) if junit is not None else out / JUNIT_FILE
    check_reports([out / SUMMARY_JSON, out / SUMMARY_CSV, junit], force)
    if budget is None:
        whole = Budget.default()
        budget = Budget(whole.memory // max(1, jobs)) if whole.memory else whole
    slots = plan(configs, out, method=method, backend=backend, runs=runs, simulate=simulate,
                 force=force, budget=budget, noise=noise)
    todo = [(i, s) for i, s in enumerate(slots) if isinstance(s, Task)]
    bar = progress_bar(len(slots), progress)
    bar.update(len(slots) - len(todo))
    done: dict[int, dict] = {}
    try:
        ran = run_tasks(todo, run_task, done, _failed, jobs=jobs, executor=executor, bar=bar)
    finally:
        bar.close()
    records = [done[i] if isinstance(s, Task) else s for i, s in enumerate(slots)]
    write_reports(records, out, junit)
    if ran.lost is not None:  # the cluster went away: its reason, once the finished work is kept
        kept = sum(r["status"] in ("passed", "failed") for r in records)
        raise BackendError(f"{one_line(ran.lost)}; {kept} of {len(records)} configs finished, "
                           f"summary -> {out / SUMMARY_JSON}") from None
    return BatchResult(records=records, out=out, junit=junit, jobs=ran.workers,
                       seconds=time.perf_counter() - t0)


def plan(configs: Sequence[Path], out: Path, *, method: str | None = None,
         backend: str = "bundled", runs: int | None = None,
         simulate: bool = True, force: bool = False,
         budget: Budget | None = None, noise: str | None = None) -> list[Task | dict]:
    """A :class:`Task` per config, or its error record when the config does not load.

    Loading here (cheap) fixes each run folder's name before anything runs, so that repeated
    names are told apart in input order, whatever the order the runs finish in.
    """
    used: set[str] = set()
    slots: list[Task | dict] = []
    for path in configs:
        path = Path(path)
        t0 = time.perf_counter()
        try:
            cfg = load_config(path)
        except Exception as exc:  # any config problem is this config's error, not the batch's
            task = Task(config=str(path), name=path.stem, method=method or "", out="",
                        path=str(path), folder="")
            slots.append(error_record(task, exc, time.perf_counter() - t0))
            continue
        m = method or cfg.method
        label = unique_label(f"{safe_name(cfg.name)}-{m}", used)
        slots.append(Task(config=str(path), name=cfg.name, method=m, out=str(out / label),
                          path=str(path.resolve()), folder=str((out / label).resolve()),
                          backend=backend, runs=runs, simulate=simulate, force=force,
                          budget=budget, noise=noise))
    return slots
























# ---------------------------------------------------------------------------------------------
# Workers


def _failed(task: Task, exc: BaseException) -> dict:
    """The record of a task whose worker died or whose executor failed."""
    return error_record(task, exc, None)






# ---------------------------------------------------------------------------------------------
# Reports


def write_reports(records: list[dict], out: Path, junit: Path | None = None) -> None:
    """Write ``out/summary.json``, ``out/summary.csv`` and the JUnit report, each atomically.

    Usable on records gathered elsewhere (e.g. :func:`run_task` results from a cluster).
    """
    out = Path(out)
    junit = Path(junit) if junit is not None else out / JUNIT_FILE
    files = {out / SUMMARY_JSON: summary_json(records), out / SUMMARY_CSV: summary_csv(records),
             junit: junit_xml(records)}
    by_dir: dict[Path, dict[str, str]] = defaultdict(dict)
    for path, text in files.items():
        by_dir[path.parent][path.name] = text
    for folder, named in by_dir.items():
        write_reports_marked(folder, named)


def summary_json(records: list[dict]) -> str:
    """The records as ``summary.json`` text."""
    return json.dumps(to_jsonable(records), indent=2) + "\n"


def summary_csv(records: list[dict]) -> str:
    """One row per config, columns :data:`CSV_COLUMNS`; empty cells for missing values."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in records:
        row = {**r, "checks": "; ".join(f"{e['check']} {verdict(e)}" for e in r["expect"])}
        w.writerow(["" if row.get(c) is None else row[c] for c in CSV_COLUMNS])
    return buf.getvalue()


def junit_xml(records: list[dict]) -> str:
    """The JUnit XML report: one ``<testsuite>``, one ``<testcase>`` per config.

    A missed expect block is one ``<failure>`` listing every failed check; a config that could
    not run is an ``<error>``. Attributes are set in a fixed order, so equal records give equal
    text.
    """
    counts = Counter(r["status"] for r in records)
    total = sum(r["seconds"] or 0.0 for r in records)
    root = ET.Element("testsuites")
    suite = ET.SubElement(root, "testsuite")
    for key, val in (("name", SUITE_NAME), ("tests", len(records)),
                     ("failures", counts["failed"]), ("errors", counts["error"]),
                     ("skipped", 0), ("time", f"{total:.3f}")):
        suite.set(key, str(val))
    for r, name in zip(records, case_names(records)):
        case = ET.SubElement(suite, "testcase")
        case.set("classname", CASE_CLASS)
        case.set("name", _xml(name))
        case.set("time", f"{r['seconds'] or 0.0:.3f}")
        if r["status"] == "failed":
            failed = [check_text(e) for e in r["expect"] if e["ok"] is False]
            el = ET.SubElement(case, "failure")
            el.set("message", _xml("; ".join(failed)))
            el.set("type", "expect")
            el.text = _xml("\n".join(failed))
        elif r["status"] == "error":
            el = ET.SubElement(case, "error")
            el.set("message", _xml(r["message"]))
            el.set("type", _xml(r["error_type"] or "error"))
            el.text = _xml(r["traceback"] or r["message"])
        ET.SubElement(case, "system-out").text = _xml(_case_out(r))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def case_names(records: list[dict]) -> list[str]:
    """Config names told apart: a name seen before gets -2, -3, ... (test reports merge test
    cases of the same name)."""
    seen: Counter = Counter()
    names = []
    for r in records:
        seen[r["name"]] += 1
        k = seen[r["name"]]
        names.append(r["name"] if k == 1 else f"{r['name']}-{k}")
    return names


def _case_out(r: dict) -> str:
    lines = [f"config: {r['config']}", f"run folder: {r['out'] or '(none)'}"]
    if r["reach_fraction"] is not None:
        lines.append(f"reach fraction {r['reach_fraction']:.4f}, mean lower bound "
                     f"{r['mean_lower']:.4f}, alpha_union {r['alpha_union']:.3g}, "
                     f"{r['state_actions']} state-actions, {r['transitions']} transitions")
    if r.get("guarantee") not in (None, "covered"):  # vacuous, or not covered (paper mode)
        lines.append(f"guarantee: {r['guarantee']}")
    if r["violations"] is not None:
        lines.append(f"simulation: {r['violations']} violations of the bound")
    lines += [f"{check_text(e)} -> {verdict(e)}" for e in r["expect"]]
    lines += [f"warning: {w}" for w in r["warnings"]]
    return "\n".join(lines)


def _xml(text: str) -> str:
    return _XML_INVALID.sub("\ufffd", str(text))
