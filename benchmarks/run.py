"""``make bench``: run every case in its own process, record it in benchmarks/results.json.

Usage::

    python -m benchmarks.run                 # every case of benchmarks/cases.py
    python -m benchmarks.run di22_mtp growth # some cases (the others keep their stored figures)

Each case's figures are stored with ``measured``: its UTC start, its duration, the load
averages before and after it, the machine and the commit (:mod:`benchmarks.machine`). After
measuring, the tables are printed and the documents' generated sections are rewritten from
results.json (``python -m benchmarks.report`` does the latter without measuring). A case that
is skipped because its peer is missing here (``MTIMDP_DYNABS``, ``MTIMDP_PRISM``) keeps its
stored figures.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import report
from benchmarks.cases import CASES
from benchmarks.machine import load_average, snapshot

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results.json"


def run_case(name: str, env: dict) -> dict:
    """One case in a fresh interpreter, with its ``measured`` record."""
    when = snapshot()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "benchmarks.cases", name], cwd=HERE.parent,
                          env=env, capture_output=True, text=True, timeout=3600)
    when.update(seconds=round(time.perf_counter() - t0, 1), load_avg_after=load_average())
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1:] or ["failed"], "measured": when}
    return {**json.loads(proc.stdout.strip().splitlines()[-1]), "measured": when}


def printed_tables(results: dict) -> list[str]:
    """What a run prints: the tables of the documents, by section."""
    parts = report.sections(res=results)
    out = []
    for name in ("targets", "growth", "solver", "whole_process", "like_for_like", "unbounded",
                 "dynabs_di", "parse_sizes", "npz_200", "estimate"):
        out += [f"## {name}", "", parts[name]]
    return out


def main(argv: list[str], results_path: Path = RESULTS, regenerate: bool = True) -> None:
    names = argv or list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        raise SystemExit(f"unknown case(s) {', '.join(unknown)}; cases: {', '.join(CASES)}")
    out_dir = tempfile.mkdtemp(prefix="mtimdp-bench-")
    env = {**os.environ, "MTIMDP_BENCH_OUT": out_dir, "PYTHONPATH": str(HERE.parent)}
    results = json.loads(results_path.read_text()) if results_path.exists() else {}
    try:
        for name in names:
            print(f"running {name} ...", file=sys.stderr, flush=True)
            new = run_case(name, env)
            old = results.get(name, {"skipped": "never measured"})
            if set(new) == {"skipped", "measured"} and "skipped" not in old:
                # a peer is missing on this machine: the stored figures stay, with their date
                print(f"{name}: {new['skipped']}; kept the figures of "
                      f"{old.get('measured', {}).get('utc', 'the stored run')}",
                      file=sys.stderr)
                continue
            results[name] = new
            results_path.write_text(json.dumps(results, indent=2) + "\n")
    finally:  # the cases' files (about 1 GB): this run's own folder only
        shutil.rmtree(out_dir, ignore_errors=True)
    print("\n".join(printed_tables(results)))
    if regenerate:
        stale = report.regenerate()
        print(f"tables rewritten: {', '.join(stale) or 'none changed'}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
