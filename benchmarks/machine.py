"""The machine and its load at measurement time, recorded beside every benchmark figure.

``snapshot()`` is what a measurement stores under ``measured``: the UTC time, the load averages
(1, 5, 15 minutes; the machine is shared, so a figure means little without them), the CPUs the
process may use, the memory, the Python / numpy / numba versions and the commit measured.
"""

from __future__ import annotations

import functools
import os
import platform
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def utc_now() -> str:
    return time.strftime("%Y-%m-%d %H:%M", time.gmtime())


def load_average() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not Unix
        return []


@functools.cache
def static() -> dict:
    """What does not change during a run: CPUs, memory, versions, commit."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        usable = os.cpu_count()
    info = {"cpus": os.cpu_count(), "usable_cpus": usable, "cpu_model": _cpu_model(),
            "memory_gb": _memory_gb(), "system": f"{platform.system()} {platform.machine()}",
            "python": platform.python_version(), "numpy": _version("numpy"),
            "numba": _version("numba"), "commit": _commit()}
    return info


def snapshot() -> dict:
    """``{"utc", "load_avg", **static()}`` now."""
    return {"utc": utc_now(), "load_avg": load_average(), **static()}


def _version(module: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(module)
    except metadata.PackageNotFoundError:
        return None


def _cpu_model() -> str | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:  # pragma: no cover - not Linux
        pass
    return None


def _memory_gb() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:  # pragma: no cover - not Linux
        pass
    return None


def _commit() -> str | None:
    """The checkout's commit, ``+dirty`` when tracked files differ from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=ROOT,
                              capture_output=True, text=True, timeout=10)
        if head.returncode:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=ROOT, capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None
