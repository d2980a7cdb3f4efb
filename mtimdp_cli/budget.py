"""Memory and work estimated from the sizes, before anything big is allocated.

A build, a solve or a PRISM file whose sizes would exhaust the machine is refused at once with
the estimate in the message, instead of allocating until ``MemoryError`` or running for hours.
The estimates are upper-bound style counts of the largest arrays of each stage (bytes per
element times the number of elements); they are meant to be right within a small factor, not
exact. The limit defaults to a share of the RAM available when the command starts
(:data:`DEFAULT_SHARE`); ``Budget(None)`` switches every check off.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np

from .errors import MtimdpError

#: Share of the available RAM a command may plan to use by default.
DEFAULT_SHARE = 0.75
#: Elementary operations a stage may plan (several minutes of numpy work).
WORK_LIMIT = 1e11
_UNITS = {"": 1, "b": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


class BudgetError(MtimdpError):
    """A stage would need more memory (or work) than the limit allows."""


def available_memory() -> int:
    """Bytes of RAM available now (``MemAvailable`` of /proc/meminfo, else physical RAM)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (OSError, ValueError, AttributeError):
        return 8 << 30


def parse_size(text: str) -> int | None:
    """``"4g"`` -> bytes; ``"none"`` -> None (no limit). Raises ValueError otherwise."""
    t = text.strip().lower()
    if t in ("none", "off", "0"):
        return None
    m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*([kmgt]?)i?b?", t)
    if not m:
        raise ValueError(f"expected a size like 512m, 4g or none, got {text!r}")
    return int(float(m.group(1)) * _UNITS[m.group(2)])


def human(n: float) -> str:
    """Bytes for people: ``1.5 GB``."""
    for unit, size in (("TB", 1 << 40), ("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


@dataclass(frozen=True)
class Budget:
    """The limits a command runs under; ``memory=None``: no checks at all."""

    memory: int | None
    work: float = WORK_LIMIT
    given: bool = False  # set by --max-memory (the message then says so)

    @classmethod
    def default(cls) -> Budget:
        return cls(int(DEFAULT_SHARE * available_memory()))

    @classmethod
    def of(cls, max_memory: str | int | None) -> Budget:
        """From ``--max-memory`` (None: the default share of the available RAM)."""
        if max_memory is None:
            return cls.default()
        limit = parse_size(max_memory) if isinstance(max_memory, str) else max_memory
        return cls(limit, WORK_LIMIT if limit is not None else float("inf"), given=True)

    def check(self, stage: str, nbytes: float, what: str, ops: float = 0.0) -> None:
        """Raise :class:`BudgetError` when ``nbytes`` (or ``ops``) exceeds the limit."""
        if self.memory is None:
            return
        if nbytes > self.memory:
            origin = "--max-memory" if self.given else \
                f"--max-memory; default {DEFAULT_SHARE:.0%} of the available RAM"
            raise BudgetError(f"{stage}: needs about {human(nbytes)} of memory ({what}), more "
                              f"than the limit of {human(self.memory)} ({origin}): make the "
                              "model smaller, or raise --max-memory")
        if ops > self.work:
            raise BudgetError(f"{stage}: about {ops:.2g} elementary operations ({what}), more "
                              f"than the limit of {self.work:.2g} (many minutes of work): make the "
                              "model smaller, or --max-memory none to run it anyway")


def _reach_cells(config) -> np.ndarray:
    """(n,) cells per axis of the forward reachable box ``A Q + B U + q`` of one cell."""
    w = (config.domain_upper - config.domain_lower) / np.asarray(config.cells, float)
    span = np.abs(config.A) @ w + np.abs(config.B) @ (config.u_upper - config.u_lower)
    return np.minimum(np.floor(span / w) + 1, np.asarray(config.cells, float))


def check_build(config, method: str, budget: Budget, samples_bytes: int | None = None) -> None:
    """Refuse a build whose sizes (cells, samples, window, candidate pairs) are too big.

    ``samples_bytes``: size of the recorded samples file, if the noise comes from one.
    """
    if budget.memory is None:
        return
    n = config.ndim
    cells = np.asarray(config.cells, float)
    N = float(np.prod(cells))
    src = f"{config.source}: "
    budget.check(src + "partition", N * (48 * n + 64),
                 f"{N:.4g} cells = {' x '.join(str(c) for c in config.cells)}, "
                 f"{48 * n + 64} bytes each")
    if config.noise.samples_file is None:
        Z = float(config.noise.count)
        budget.check(src + "noise", Z * n * 8 * 6, f"{Z:.4g} samples x {n} dimensions, with the "
                     "offsets and temporaries")
    elif samples_bytes:
        budget.check(src + "noise", samples_bytes * 6.0, "the samples file and its offsets")
    reach = _reach_cells(config)
    if method == "stp":
        shapes = [(1,) * n]
    else:
        shapes = [tuple(s) for s in config.target_shapes] + ([(1,) * n] if config.singletons
                                                             else [])
    stride = np.asarray(config.lattice or (1,) * n, float)
    pairs = 0.0
    tests = 0.0
    chunk = 0.0
    for s in shapes:
        sh = np.asarray(s, float)
        per_cell = float(np.prod(np.minimum(np.ceil((reach + sh - 1) / stride),
                                            np.ceil((cells - sh + 1) / stride))))
        p = N * max(per_cell, 0.0)
        pairs += p
        m = float(np.prod(sh))
        if m > 1:
            E = (2 * m + 1) ** n  # elementary boxes of one (cell, target set) pair
            tests += p * E * m * n
            chunk = max(chunk, E * m * n * 3 + E * n * 8 * 4)
    budget.check(src + "target sets", pairs * 8 * (3 + 2 * n) + chunk,
                 f"{pairs:.4g} candidate (cell, target set) pairs", ops=tests)
    if config.window is not None:
        W = float(np.prod(config.window[:, 1] - config.window[:, 0] + 1))
        check_rows(N, W, n, budget, src)


def check_rows(refs: float, offsets: float, n: int, budget: Budget, where: str = "") -> None:
    """The PAC rows: ``refs`` reference cells x ``offsets`` window offsets."""
    budget.check(where + "intervals", refs * offsets * (8 * n + 51),
                 f"{refs:.4g} reference cells x {offsets:.4g} window offsets")


def check_solve(n_states: int, n_transitions: int, horizon: int, budget: Budget,
                where: str = "") -> None:
    """Value iteration: the ``K x states`` policy plus per-step arrays over the transitions."""
    budget.check(where + "solve", horizon * n_states * 8.0 + n_transitions * 48.0 + n_states * 64.0,
                 f"policy of {horizon} steps x {n_states} states, {n_transitions} transitions",
                 ops=float(horizon) * n_transitions * 8)
