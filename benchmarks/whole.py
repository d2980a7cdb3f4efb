"""Whole-process timing: a command as a user runs it, with its wall time and peak memory.

``timed(argv)`` runs one command and reads its resource usage with ``os.wait4`` (peak RSS of
the process and of its waited-for descendants, e.g. PRISM's JVM behind its launcher script).
``best_of`` keeps the fastest of a few runs (the machine is shared: the fastest run is the
one least disturbed by other jobs).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MTIMDP = [sys.executable, "-m", "mtimdp_cli"]


def timed(argv: list[str], cwd: str | Path | None = None, env: dict | None = None) -> dict:
    """Run ``argv``; ``{"wall_s", "peak_mb", "rc", "stdout", "stderr"}``."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)  # reaps the child and reads its rusage
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return {"wall_s": round(wall, 3), "peak_mb": round(usage.ru_maxrss / 1024, 1),
                "rc": proc.returncode, "stdout": out.read(), "stderr": err.read()}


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
    """The environment of a benchmarked command: this checkout first on the path."""
    return {**os.environ, "PYTHONPATH": str(ROOT), **extra}
