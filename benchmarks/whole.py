"""Whole-process timing: a command as a user runs it, with its wall time and peak memory.

``timed(argv)`` runs one command and reads its resource usage with ``os.wait4`` (peak RSS of
the process and of its waited-for descendants, e.g. PRISM's JVM behind its launcher script).
``best_of`` keeps the fastest of a few runs (the machine is shared: the fastest run is the
one least disturbed by other jobs).
"""

from __future__ import annotations

import functools
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MTIMDP = [sys.executable, "-m", "mtimdp_cli"]


# Runs the command as its own child and reports that child's wall time and peak RSS. The
# extra level matters: a child forked from a large process inherits its peak-RSS mark (Linux
# records the pre-exec memory in ru_maxrss), so the benchmark process, which holds models,
# must not be the direct parent of the timed command.
_LAUNCH = """import json, os, subprocess, sys, time
t0 = time.perf_counter()
p = subprocess.Popen(sys.argv[2:])
_, status, usage = os.wait4(p.pid, 0)
wall = time.perf_counter() - t0
with open(sys.argv[1], "w") as fh:
    json.dump({"wall_s": wall, "peak_kb": usage.ru_maxrss,
               "cpu_s": usage.ru_utime + usage.ru_stime,
               "rc": os.waitstatus_to_exitcode(status)}, fh)
"""


def timed(argv: list[str], cwd: str | Path | None = None, env: dict | None = None) -> dict:
    """Run ``argv``; ``{"wall_s", "cpu_s", "peak_mb", "rc", "stdout", "stderr"}`` of that command
    alone (the launcher's own start-up is not counted; CPU seconds are user + system of the
    command and its waited-for descendants)."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "usage.json"
        proc = subprocess.run([sys.executable, "-c", _LAUNCH, str(report), *map(str, argv)],
                              cwd=cwd, env=env, capture_output=True, text=True)
        if not report.exists():
            return {"wall_s": None, "peak_mb": None, "rc": proc.returncode or 1,
                    "stdout": proc.stdout, "stderr": proc.stderr}
        u = json.loads(report.read_text())
    return {"wall_s": round(u["wall_s"], 3), "cpu_s": round(u["cpu_s"], 3),
            "peak_mb": round(u["peak_kb"] / 1024, 1), "rc": u["rc"], "stdout": proc.stdout,
            "stderr": proc.stderr}


def best_of(n: int, argv: list[str], **kw) -> dict:
    """The fastest of ``n`` runs (each must succeed)."""
    runs = []
    for _ in range(n):
        r = timed(argv, **kw)
        if r["rc"] != 0:
            raise RuntimeError(f"{' '.join(map(str, argv))} failed ({r['rc']}): "
                               f"{r['stderr'].strip()[-500:]}")
        runs.append(r)
    best = min(runs, key=lambda r: r["wall_s"])
    return {**best, "runs": [r["wall_s"] for r in runs]}


def load_note() -> str:
    """``uptime``'s load averages, recorded beside every whole-process figure."""
    try:
        return "load average " + " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:  # pragma: no cover - not Linux
        return "load unknown"


def prism_check_seconds(log: str) -> float | None:
    """PRISM's own 'Time for model checking: X seconds' (the solver-only figure)."""
    m = re.search(r"Time for model checking: ([0-9.]+) seconds", log)
    return float(m.group(1)) if m else None


def prism_import_seconds(log: str) -> float | None:
    """PRISM's 'Time for model construction: X seconds' (reading the explicit files)."""
    m = re.search(r"Time for model construction: ([0-9.]+) seconds", log)
    return float(m.group(1)) if m else None


def child_env(**extra: str) -> dict:
    """The environment of a benchmarked command: this checkout first on the path, its
    bytecode compiled (:func:`compile_bytecode`)."""
    compile_bytecode()
    return {**os.environ, "PYTHONPATH": str(ROOT), **extra}


@functools.cache
def compile_bytecode() -> None:
    """Compile the package's bytecode once, as ``pip install`` does for an installed package
    and the first run does for an editable one. Where ``PYTHONDONTWRITEBYTECODE`` is set (it is
    on the benchmark machine) nothing else writes it, and every command would compile the
    package's sources again: about 0.1 s of each start-up (benchmarks/README.md)."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "mtimdp_cli")],
                   check=True)
