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
from typing import TYPE_CHECKING

import numpy as np

from .errors import MtimdpError, option

if TYPE_CHECKING:
    from .counting import CandidateCount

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

    def check(self, stage: str, nbytes: float, what: str, ops: float = 0.0,
              rate: float | None = None) -> None:
        """Raise :class:`BudgetError` when ``nbytes`` (or ``ops``) exceeds the limit; ``rate``
        (operations per second) puts the work in minutes."""
        if self.memory is None:
            return
        if nbytes > self.memory:
            origin = option("budget") if self.given else \
                f"{option('budget')}; default {DEFAULT_SHARE:.0%} of the available RAM"
            raise BudgetError(f"{stage}: needs about {human(nbytes)} of memory ({what}), more "
                              f"than the limit of {human(self.memory)} ({origin}): make the "
                              f"model smaller, or raise {option('budget')}")
        if ops > self.work:
            if rate:
                took = f", about {_minutes(ops / rate)} at {rate:.2g}/s"
                limit = f"about {_minutes(self.work / rate)}"
            else:
                took, limit = "", "many minutes of work"
            raise BudgetError(f"{stage}: about {ops:.2g} elementary operations{took} ({what}), "
                              f"more than the limit of {self.work:.2g} ({limit}): make the "
                              f"model smaller, or {option('no_budget')} to run it anyway")


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.2g} min" if seconds < 6000 else f"{seconds / 3600:.2g} h"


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
    # target boxes count their own candidates (target_boxes.target_box_actions)
    if getattr(config, "target_size", None) is None:
        _check_actions(config, method, budget, src, N)
    if config.window is not None:
        W = float(np.prod(config.window[:, 1] - config.window[:, 0] + 1))
        check_rows(N, W, n, budget, src)


def _check_actions(config, method: str, budget: Budget, src: str, N: float) -> None:
    """The enabled-actions stage: a far too big model is refused from a sample of its cells,
    in well under a second; closer to the limits, the exact count decides."""
    if N > SAMPLE_CELLS:
        quick = actions_estimate(config, method, sample=SAMPLE_CELLS)
        mem = quick.nbytes > SAMPLE_MARGIN * budget.memory
        work = quick.ops > SAMPLE_MARGIN * budget.work
        if mem or work:
            budget.check(src + "target sets", quick.nbytes if mem else 0.0,
                         f"about {quick.pairs:.2g} candidate (cell, target set) pairs, "
                         f"estimated from {quick.sampled} sampled cells of {N:.4g}",
                         ops=quick.ops if work else 0.0, rate=OPS_PER_SECOND)
    est = actions_estimate(config, method)
    budget.check(src + "target sets", est.nbytes,
                 f"{est.pairs:.4g} candidate (cell, target set) pairs in chunks, up to "
                 f"{est.enabled:.4g} enabled", ops=est.ops, rate=OPS_PER_SECOND)


#: Cells whose candidates :func:`check_build` counts first (a seeded random sample, labelled
#: from the boxes): the exact count visits every cell (over 2 minutes and 2 GB for a 3000 x 3000
#: partition), the sample's takes a fraction of a second.
SAMPLE_CELLS = 512
#: A sampled estimate (scaled to all the cells) refuses a build only when it exceeds a limit this
#: many times over; closer to the limits, the exact count decides.
SAMPLE_MARGIN = 4.0


#: Elementary operations per second of the enabled-action stage, measured on an idle machine
#: (benchmarks/README.md, "Build estimate"): converts the work estimate to minutes.
OPS_PER_SECOND = 2e8
#: Elementary operations charged per single-cell candidate and coordinate (the box test, the
#: index arithmetic and the chunk bookkeeping), calibrated with OPS_PER_SECOND.
OPS_PER_STP_COORD = 17.0


#: Bytes per template offset under test in one chunk of the candidate generation
#: (:func:`~mtimdp_cli.enabled_actions.candidate_anchors`): its z coordinates and the query
#: bounds (8 each per axis, plus the comparisons), its cell and row indices and their ranges.
SCAN_BYTES_PER_AXIS = 24
SCAN_BYTES = 64


@dataclass(frozen=True)
class ActionsEstimate:
    """What the enabled-action stage of a build holds and does (:func:`actions_estimate`).

    ``pairs``: candidate pairs (exact); ``enabled``: upper bound on the enabled pairs;
    ``nbytes``: upper bound on the bytes held at once; ``ops``: elementary operations;
    ``count``: the :class:`~mtimdp_cli.enabled_actions.CandidateCount` it comes from.
    """

    pairs: int
    enabled: float
    nbytes: float
    ops: float
    count: CandidateCount
    sampled: int = 0  # cells the count was made on (scaled to all of them); 0: every cell


def actions_estimate(config, method: str, sample: int | None = None) -> ActionsEstimate:
    """Memory and work of :func:`~mtimdp_cli.enabled_actions.enabled_actions` for a config.

    The candidates are counted by the build's own code
    (:func:`~mtimdp_cli.enabled_actions.count_candidates`) on the model the build abstracts
    (A^T, B_T, U^T for ``system.lump`` T). The bytes held at once are the per-cell arrays, the
    enabled pairs kept (bounded by ``enabled_per_cell``) with the final sort, and the largest
    ONE chunk of temporaries (candidates ``CHUNK_CANDIDATES`` at a time, each decided in pieces
    of ``CHUNK_ELEMENTS`` elementary tests), never the candidates times their temporaries.

    ``sample``: count the candidates of that many cells only (:func:`sampled_count`, seeded),
    scaled to the whole partition: an estimate, not a bound, for refusing at once what is far
    beyond the limits.
    """
    from . import candidates, counting, cover, tolerance  # noqa: PLC0415 - heavy
    from .config_model import grid_of, system_of  # noqa: PLC0415
    from .partition import label_cells  # noqa: PLC0415
    from .target_sets import TargetSets  # noqa: PLC0415

    grid, system = grid_of(config), system_of(config)
    targets = TargetSets.for_method(grid, method, config.target_shapes, config.singletons,
                                    config.lattice)
    sampled = sample if sample is not None and sample < grid.n_cells else 0
    if sampled:
        count = sampled_count(config, grid, system, targets, sampled)
    else:
        labels = label_cells(grid, config.goal, config.unsafe, config.goal_rule)
        count = counting.count_candidates(grid, system, targets, ~(labels.goal | labels.unsafe))
    n = grid.ndim
    half_in = grid.width * (0.5 - tolerance.SHRINK)
    solid = np.abs(system.G) @ half_in > 0  # the build drops the axes of zero rows of G
    K, Ks = len(system.G), int(solid.sum())
    n_normals = len(cover.facet_normals(system.G[solid], half_in))
    m_max = max(int(np.prod(s)) for s in targets.shapes)
    enabled = float(sum(count.enabled_max))
    # per-cell arrays: centre, z0, the index boxes and their temporaries, one family's anchors
    per_cell = count.cells * (16.0 + 16 * K + 128 * n)
    kept = 0.0
    chunk = 0.0
    ops = 0.0
    for f, shape in enumerate(targets.shapes):
        m = int(np.prod(shape))
        pairs = count.pairs[f]
        kept += count.enabled_max[f] * (16 + 9 * m)
        lp, step, sub = cover.decision_plan(m, Ks, n, n_normals)
        closed = m == 2 and Ks == K and cover._closed_form_pairs(system)  # pair_cover
        if closed:
            step = cover.closed_form_step(K)
        cand = min(pairs, max(candidates.CHUNK_CANDIDATES, count.per_cell_max[f]))
        piece = min(cand, step)
        pre = piece * m * (56.0 * n + 56 * K + 16)  # members, reference points, Pre boxes
        if m == 1:
            ops += pairs * OPS_PER_STP_COORD * (n + K)
            decide = pre
        elif closed:  # memory: at worst 2K crossed facets per pair, 2K (K + 1) greedy steps each
            decide = pre + piece * (2 * K) ** 2 * (K + 1) * 8.0 * 3 + piece * K * 8.0 * 12
            ops += pairs * cover.closed_form_ops(K)
        else:
            E = (2 * m + 1) ** Ks
            vert = piece * 2 ** n * (16.0 * K + 4 * m * K + 8)  # the vertex filter
            # elementary boxes x (their corners, the first cover, the interior test per
            # normal): per-test bytes fitted to tracemalloc peaks of cover_and_subregions
            boxes = 0.0 if lp else min(piece, sub) * E * (28.0 * n_normals + 4 * m * Ks
                                                          + 24 * Ks + 32) + E * Ks * 8
            decide = pre + vert + boxes
            ops += pairs * (m * n * 1e5 if lp else E * m * Ks)
        # the generation's own temporaries (template offsets under test, candidate_anchors)
        scan = count.scan_max[f] * (SCAN_BYTES_PER_AXIS * n + SCAN_BYTES) if count.scan_max \
            else 0.0
        chunk = max(chunk, cand * (56.0 + 32 * n) + decide, scan)
    kept += enabled * (40 + 27 * m_max)  # concatenated, padded, sorted copies
    return ActionsEstimate(pairs=sum(count.pairs), enabled=enabled,
                           nbytes=per_cell + kept + chunk, ops=ops, count=count, sampled=sampled)


def sampled_count(config, grid, system, targets, size: int) -> CandidateCount:
    """:func:`~mtimdp_cli.enabled_actions.count_candidates` on ``size`` cells drawn at random
    (seed 0), scaled to the whole partition: the pairs and enabled pairs times
    ``cells / size``, the active cells from the sample's share (a sampled cell is inactive when
    its box overlaps an unsafe box or, by the labelling rule, lies inside or overlaps a goal
    box), the per-cell and per-chunk maxima as the sample's (lower bounds)."""
    from . import counting  # noqa: PLC0415 - heavy

    N = grid.n_cells
    pick = np.sort(np.random.default_rng(0).choice(N, size, replace=False))
    lo = grid.lower + grid.multi_index(pick) * grid.width
    hi = lo + grid.width
    tol = 1e-9 * grid.width

    def meets(boxes: np.ndarray, inside: bool = False) -> np.ndarray:
        hit = np.zeros(len(pick), bool)
        for b in boxes:
            hit |= np.all((lo >= b[0] - tol) & (hi <= b[1] + tol), axis=1) if inside else \
                np.all((lo < b[1] - tol) & (hi > b[0] + tol), axis=1)
        return hit

    inactive = meets(config.unsafe) | meets(config.goal, inside=config.goal_rule == "inner")
    active = np.zeros(N, bool)
    active[pick[~inactive]] = True
    c = counting.count_candidates(grid, system, targets, active)
    scale = N / size
    return counting.CandidateCount(cells=int(round(c.cells * scale)),
                             pairs=tuple(int(round(p * scale)) for p in c.pairs),
                             per_cell_max=c.per_cell_max,
                             enabled_max=tuple(e * scale for e in c.enabled_max),
                             scan_max=c.scan_max)


def check_rows(refs: float, offsets: float, n: int, budget: Budget, where: str = "") -> None:
    """The PAC rows: ``refs`` reference cells x ``offsets`` window offsets."""
    budget.check(where + "intervals", refs * offsets * (8 * n + 51),
                 f"{refs:.4g} reference cells x {offsets:.4g} window offsets")


#: Bytes per policy entry a solve writes (``written``): the int64 copy saved as policy.npy, the
#: controller's int64 table, its Python list and its JSON text (measured about 32 per entry on a
#: temporal task, ids above 256 add a Python int each).
WRITE_BYTES_PER_ENTRY = 64.0


def check_solve(imdp, horizon: int, budget: Budget, where: str = "", backend: str = "bundled",
                model: str = "imdp", layers: int = 2, written: int = 0) -> None:
    """Value iteration on a loaded model: what the solve adds to the model already in memory.

    The bundled solver works on the pooled rows (``len(imdp.cols)`` entries, shared by many
    choices), never on the listed transitions: it holds the ``K x states`` policy, per-choice
    (or per sub-region pair) arrays, per-row values and, for the numpy kernel, a padded copy of
    the entries (24 bytes each, at most ~20 % padding) plus one chunk of temporaries; a task
    with ``layers`` automaton layers holds ``K x layers x states`` int32 policy entries and
    value arrays per layer (reach-avoid: two layers, the memory of one int64 table). PRISM and
    Storm get the model expanded into listed transitions (``imdp.n_transitions``), about 48 bytes
    each on our side, and the bundled solver still runs for the policy. ``written``: policy
    entries per step the solve writes (policy.npy and controller.json, e.g. ``layers x states``
    for a temporal task), :data:`WRITE_BYTES_PER_ENTRY` each.
    """
    from .solvers.kernels import _NUMPY_CHUNK_ENTRIES

    S, R, E = imdp.n_states, imdp.n_rows, len(imdp.cols)
    pairs = imdp.n_choices
    if model == "rmdp" and imdp.has_subregions:
        pairs += len(imdp.sub_rows)
    nbytes = (horizon * layers * S * 4.0 + layers * S * 32.0 + pairs * 72.0 + R * 40.0
              + E * 32.0 + _NUMPY_CHUNK_ENTRIES * 6 * 8.0)
    ops = float(horizon) * (E + pairs) * 8 * max(layers - 1, 1)
    grid = f"{horizon} steps x {S} states" if layers <= 2 else \
        f"{horizon} steps x {layers} automaton layers x {S} states"
    what = f"policy of {grid}, {E} pooled entries, {pairs} choices"
    if written:
        nbytes += float(horizon) * written * WRITE_BYTES_PER_ENTRY
        what += f", {horizon} x {written} policy entries written"
    if backend != "bundled":
        T = imdp.n_transitions
        nbytes += T * 48.0
        ops += float(horizon) * T * 8
        what += f", {T} transitions for {backend}"
    budget.check(where + "solve", nbytes, what, ops=ops)
