"""Per-row O-maximization kernels for robust value iteration.

For a distribution row with successors ``j``, bounds ``[lo_j, hi_j]`` and successor values ``v_j``,

* the *pessimistic* value ``min_{p in Gamma} sum_j p_j v_j`` gives every successor its lower bound
  and hands the remaining mass ``1 - sum lo`` to the successors in increasing order of ``v``, each
  up to its gap ``hi - lo`` (docs/design.md §2, "O-maximization" with the order reversed);
* the *optimistic* value ``max_{p in Gamma} sum_j p_j v_j`` does the same in decreasing order.

The value does not depend on how successors of equal value are ordered, so ties need no care.

Two interchangeable kernels evaluate a fixed set of rows for a pair of value vectors (one for the
pessimistic sequence, one for the optimistic sequence) in one call:

* :class:`NumpyKernel` groups the rows by (padded) length once, so each group is a dense
  ``(rows, L)`` matrix; a step is then a handful of whole-array operations per group (sort along
  axis 1, cumulative sum along axis 1). Cumulative sums never run across rows, so no rounding
  error accumulates over the whole model (one global ``cumsum`` over millions of gaps, minus each
  row's offset, would lose ~1e-10 and break the 1e-12 agreement with the other kernel).
* :class:`NumbaKernel` (when numba is importable) runs one compiled parallel loop over rows: rows
  of up to ``_RANK_MAX`` entries filled by ranks (each pair of entries compared once, no sort),
  longer ones by a small per-row sort or a quickselect; it allocates nothing per transition.

Both agree to ~1e-15 (they round differently, not differently in substance).
"""

from __future__ import annotations

import functools
import importlib.util
from typing import Protocol

import numpy as np

from ..errors import BackendError, ModelError

# numba is optional (the ``fast`` extra); the numpy kernel is always available. It is only looked
# up here: importing it costs ~0.3 s, so it is imported when a numba kernel is first made.
_NUMBA = importlib.util.find_spec("numba")

#: Kernel names accepted by :func:`make_kernel`.
KERNELS = ("auto", "numpy", "numba")

# Upper bound on the entries one numpy chunk touches: bounds the temporaries of a step (a few
# float64 arrays of this size) independently of the model size, and keeps them cache-friendly.
_NUMPY_CHUNK_ENTRIES = 1 << 20

# Rows up to this length are sorted by insertion sort in the numba kernel (quadratic, but without
# allocation and fast for the short rows of grid abstractions); longer rows use a quickselect.
_INSERTION_MAX = 32

# Rows up to this length are filled by ranks instead (:func:`_rank_fill_py`): every pair of
# entries compared once, without a branch. The insertion sort of a short row whose values are out
# of order mispredicts most of its branches; on rows already nearly in order it wins from about 10
# entries on. Measured (ms per step, 100k rows of n entries, values random / in order, insertion
# sort -> ranks): n = 8: 11.0 / 4.7 -> 5.3 / 5.3; n = 12: 18.6 / 7.6 -> 9.9 / 10.2; the 5M-entry
# random model (n = 10): 72 -> 39; the DynAbs shuttle (n = 9-10), 2000 steps: 3.5-4.8 s -> 1.7 s.
_RANK_MAX = 10

# Rows per parallel work item of the numba kernel: each item allocates its sort buffers once.
_NUMBA_CHUNK_ROWS = 512

# Below this many entries the numba kernel runs single-threaded: waking the thread pool costs
# from microseconds to milliseconds (on a busy machine), more than a small model's whole step.
_NUMBA_PARALLEL_MIN_ENTRIES = 1 << 17

# "auto" picks numba only for solves of at least this many entry-steps (entries of the evaluated
# rows times the steps K). Below, numba's one-off cost in a fresh process (import ~0.3 s plus
# loading the cached machine code ~0.15 s, measured on the 2-core benchmark machine) exceeds what
# it saves over the numpy kernel (~16M entry-steps/s against ~80M): see benchmarks/README.md.
_NUMBA_MIN_WORK = 8_000_000


def numba_available() -> bool:
    """Whether the numba kernel can be used in this environment."""
    return _NUMBA is not None


def resolve_kernel(kernel: str, work: int | None = None) -> str:
    """Map a kernel option to the kernel that will run.

    Parameters
    ----------
    kernel : str
        ``"auto"`` (numba when importable and the solve is large enough to repay numba's
        start-up, else numpy), ``"numpy"`` or ``"numba"``.
    work : int, optional
        Entry-steps of the solve (entries of the evaluated rows times the steps); ``None``
        counts as large.

    Returns
    -------
    str
        ``"numpy"`` or ``"numba"``.

    Raises
    ------
    ModelError
        For an unknown kernel name.
    BackendError
        If ``"numba"`` is requested but numba is not installed.
    """
    if kernel not in KERNELS:
        raise ModelError(f"unknown kernel {kernel!r}: expected one of {', '.join(KERNELS)}")
    if kernel == "auto":
        large = work is None or work >= _NUMBA_MIN_WORK
        return "numba" if numba_available() and large else "numpy"
    if kernel == "numba" and not numba_available():
        raise BackendError("kernel 'numba' requested but numba is not installed "
                           "(pip install numba, or use kernel 'numpy')")
    return kernel


class Kernel(Protocol):
    """What both kernels offer: the O-maximization of a fixed selection of rows."""

    name: str
    n_rows: int

    def evaluate(self, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pessimistic row values under ``v`` and optimistic row values under ``u``.

        Parameters
        ----------
        v, u : (S,) float64
            Successor values of the pessimistic and of the optimistic sequence.

        Returns
        -------
        lower, upper : (R_sel,) float64
        """
        ...


def make_kernel(row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                rows: np.ndarray, kernel: str = "auto", steps: int | None = None) -> Kernel:
    """Prepare a kernel that evaluates the rows ``rows`` of a CSR row pool.

    Parameters
    ----------
    row_ptr : (R+1,) int64
        Row pointers of the pool.
    cols : (T,) int64
        Successor states.
    lo, hi : (T,) float64
        Interval bounds.
    rows : (R_sel,) int64
        Rows to evaluate (each must be feasible: ``sum lo <= 1 <= sum hi`` up to rounding).
    kernel : str
        ``"auto"``, ``"numpy"`` or ``"numba"`` (see :func:`resolve_kernel`).
    steps : int, optional
        How many times the kernel will be evaluated (lets ``"auto"`` weigh numba's start-up).

    Returns
    -------
    Kernel
        A :class:`NumbaKernel` or a :class:`NumpyKernel`.
    """
    rows = np.asarray(rows, np.int64)
    work = None if steps is None else int((row_ptr[rows + 1] - row_ptr[rows]).sum()) * steps
    name = resolve_kernel(kernel, work)
    cls = NumbaKernel if name == "numba" else NumpyKernel
    return cls(row_ptr, cols, lo, hi, rows)


class NumpyKernel:
    """Vectorized numpy kernel (rows grouped by padded length into dense matrices).

    Parameters
    ----------
    row_ptr, cols, lo, hi, rows
        As in :func:`make_kernel`.

    Notes
    -----
    The set-up copies the selected entries into per-width matrices (``cols``, ``lo``, ``gap``:
    24 bytes per entry, plus padding of at most ~20% for rows longer than 16); a step then needs
    about six float64 temporaries per entry of one chunk.
    """

    name = "numpy"

    def __init__(self, row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 rows: np.ndarray) -> None:
        rows = np.asarray(rows, np.int64)
        self.n_rows = len(rows)
        starts = row_ptr[rows]
        lengths = row_ptr[rows + 1] - starts
        width = _block_widths(lengths)
        # One block per (padded width, chunk of rows): Python loops over these blocks only, and
        # their number grows with the logarithm of the longest row, not with the model size.
        # Padding entries have lo = gap = 0, so they take no mass wherever they sort to.
        self._blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for w in np.unique(width[lengths > 0]):  # empty rows are infeasible: never selected
            w = int(w)
            sel = np.flatnonzero((width == w) & (lengths > 0))
            per_chunk = max(1, _NUMPY_CHUNK_ENTRIES // w)
            for k in range(0, len(sel), per_chunk):
                part = sel[k:k + per_chunk]
                pos = np.arange(w)
                real = pos < lengths[part][:, None]
                ent = np.where(real, starts[part][:, None] + pos, 0)
                blo = np.where(real, lo[ent], 0.0)
                gap = np.where(real, hi[ent] - lo[ent], 0.0)
                rem = 1.0 - blo.sum(axis=1)
                self._blocks.append((part, np.where(real, cols[ent], 0), blo, gap, rem))

    def evaluate(self, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`Kernel.evaluate`."""
        lower = np.zeros(self.n_rows)
        upper = np.zeros(self.n_rows)
        for part, bcols, blo, gap, rem in self._blocks:
            lower[part] = _block_value(v[bcols], blo, gap, rem, descending=False)
            upper[part] = _block_value(u[bcols], blo, gap, rem, descending=True)
        return lower, upper


def _block_widths(lengths: np.ndarray) -> np.ndarray:
    """Padded block width of each row: its length up to 16, then the next of a geometric
    sequence (ratio ~1.2), so padding adds at most ~20% entries to a long row."""
    widths = np.asarray(lengths, np.int64).copy()
    longest = int(widths.max()) if len(widths) else 0
    if longest <= 16:
        return widths
    steps = [16]
    while steps[-1] < longest:
        steps.append(int(np.ceil(steps[-1] * 1.2)))
    steps = np.array(steps, np.int64)
    long_rows = widths > 16
    widths[long_rows] = steps[np.searchsorted(steps, widths[long_rows])]
    return widths


def _block_value(vals: np.ndarray, lo: np.ndarray, gap: np.ndarray, rem: np.ndarray,
                 descending: bool) -> np.ndarray:
    """O-maximization of a dense block of (padded) rows of equal width.

    Parameters
    ----------
    vals, lo, gap : (n, L) float64
        Successor values, lower bounds and gaps ``hi - lo``.
    rem : (n,) float64
        ``1 - sum lo`` per row.
    descending : bool
        False for the pessimistic (min) value, True for the optimistic (max) value.

    Returns
    -------
    (n,) float64
    """
    n, length = vals.shape
    order = np.argsort(-vals if descending else vals, axis=1)
    # Flat positions + np.take: about twice as fast as take_along_axis on short rows.
    order += (np.arange(n, dtype=np.int64) * length)[:, None]
    sv = np.take(vals, order)
    sg = np.take(gap, order)
    before = np.cumsum(sg, axis=1)
    before -= sg
    fill = np.subtract(rem[:, None], before, out=before)
    np.clip(fill, 0.0, sg, out=fill)
    return np.einsum("ij,ij->i", lo, vals) + np.einsum("ij,ij->i", fill, sv)


class NumbaKernel:
    """Compiled kernel: one (parallel) loop over rows; ranks on the shortest rows, insertion sort
    on short rows, an in-place quickselect on long ones.

    Parameters
    ----------
    row_ptr, cols, lo, hi, rows
        As in :func:`make_kernel`. The arrays are referenced, not copied: the kernel adds no
        memory per transition.
    parallel : bool, optional
        Use the thread pool; by default only for rows with at least
        ``_NUMBA_PARALLEL_MIN_ENTRIES`` entries in total.
    """

    name = "numba"

    def __init__(self, row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 rows: np.ndarray, parallel: bool | None = None) -> None:
        if not numba_available():  # pragma: no cover - guarded by resolve_kernel
            raise BackendError("numba is not installed")
        serial, parallel_run = _numba_drivers()
        self._row_ptr = np.ascontiguousarray(row_ptr, np.int64)
        self._cols = np.ascontiguousarray(cols, np.int64)
        self._lo = np.ascontiguousarray(lo, np.float64)
        self._hi = np.ascontiguousarray(hi, np.float64)
        self._rows = np.ascontiguousarray(rows, np.int64)
        self.n_rows = len(self._rows)
        lengths = self._row_ptr[self._rows + 1] - self._row_ptr[self._rows]
        self._maxlen = int(lengths.max()) if self.n_rows else 0
        if parallel is None:
            parallel = int(lengths.sum()) >= _NUMBA_PARALLEL_MIN_ENTRIES
        self._run = parallel_run if parallel else serial

    def evaluate(self, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`Kernel.evaluate`."""
        lower = np.empty(self.n_rows)  # every entry is written
        upper = np.empty(self.n_rows)
        if self.n_rows:
            self._run(self._row_ptr, self._cols, self._lo, self._hi, self._rows,
                      np.ascontiguousarray(v, np.float64), np.ascontiguousarray(u, np.float64),
                      lower, upper, max(self._maxlen, 1))
        return lower, upper


def _sort_pairs_py(n, keys, gaps):  # pragma: no cover - compiled
    """Insertion sort of the first ``n`` (key, gap) pairs by key: no allocation, and fast on the
    short, often nearly sorted rows of grid abstractions (successor values vary smoothly)."""
    for k in range(1, n):
        key = keys[k]
        gap = gaps[k]
        m = k - 1
        while m >= 0 and keys[m] > key:
            keys[m + 1] = keys[m]
            gaps[m + 1] = gaps[m]
            m -= 1
        keys[m + 1] = key
        gaps[m + 1] = gap


def _select_fill_py(n, keys, gaps, left, acc, sign):  # pragma: no cover - compiled
    """The result of sorting the first ``n`` (key, gap) pairs by key and then :func:`_fill`,
    without sorting: a three-way quickselect that only orders the pairs around the point where
    ``left`` runs out. Expected O(n), in place, no allocation (long rows of fine grids)."""
    a = 0
    b = n
    while b > a and left > 0.0:
        pivot = keys[(a + b) // 2]
        lt = a
        i = a
        gt = b
        s_lt = 0.0
        w_lt = 0.0
        while i < gt:  # Dutch flag: [a, lt) < pivot, [lt, i) == pivot, [gt, b) > pivot
            k = keys[i]
            if k < pivot:
                g = gaps[i]
                keys[i] = keys[lt]
                gaps[i] = gaps[lt]
                keys[lt] = k
                gaps[lt] = g
                s_lt += g
                w_lt += g * k
                lt += 1
                i += 1
            elif k > pivot:
                gt -= 1
                g = gaps[i]
                keys[i] = keys[gt]
                gaps[i] = gaps[gt]
                keys[gt] = k
                gaps[gt] = g
            else:
                i += 1
        if s_lt >= left:  # the mass runs out among the smaller keys: look only there
            b = lt
            continue
        acc += sign * w_lt  # exact: sign is +-1
        left -= s_lt
        s_eq = 0.0
        for k in range(lt, gt):
            s_eq += gaps[k]
        if s_eq >= left:
            return acc + left * sign * pivot
        acc += s_eq * sign * pivot
        left -= s_eq
        a = gt
    return acc


def _fill_py(n, keys, gaps, left, acc, sign):  # pragma: no cover - compiled
    """Hand ``left`` to the sorted (key, gap) pairs in order; ``value = sign * key``."""
    for k in range(n):
        g = gaps[k]
        x = sign * keys[k]  # exact: sign is +-1
        if g >= left:
            return acc + left * x
        acc += g * x
        left -= g
    return acc


def _rank_fill_py(n, key_v, key_u, gaps, left, acc_v, acc_u, s_v, s_u):  # pragma: no cover
    """``(acc_v, acc_u)`` after :func:`_sort_pairs` and :func:`_fill` of both key sets (``key_v``
    with sign +1, ``key_u`` with sign -1, the same gaps), without sorting: entry ``j`` receives
    ``min(max(left - s_j, 0), gap_j)``, where ``s_j`` is the gap of the entries that come before
    it in the sorted order (smaller key, or equal key and smaller index). That is what the fill
    hands it, so the value is the same up to rounding (the order of the additions)."""
    for j in range(n):
        s_v[j] = 0.0
        s_u[j] = 0.0
    for j in range(1, n):
        kv, ku, g = key_v[j], key_u[j], gaps[j]
        tv = 0.0
        tu = 0.0
        for i in range(j):  # i before j iff key_i <= key_j (ties: the lower index first)
            gi = gaps[i]
            cv = key_v[i] <= kv
            cu = key_u[i] <= ku
            tv += gi * cv
            tu += gi * cu
            s_v[i] += g * (1 - cv)
            s_u[i] += g * (1 - cu)
        s_v[j] += tv
        s_u[j] += tu
    for j in range(n):
        g = gaps[j]
        acc_v += min(max(left - s_v[j], 0.0), g) * key_v[j]
        acc_u -= min(max(left - s_u[j], 0.0), g) * key_u[j]
    return acc_v, acc_u


def _rows_chunk_py(c, row_ptr, cols, lo, hi, rows, v, u, lower, upper,
                   maxlen):  # pragma: no cover - compiled
    """Pessimistic values under ``v`` and optimistic values under ``u`` of the rows in chunk
    ``c`` (positions ``c * _NUMBA_CHUNK_ROWS ..`` of ``rows``).

    Both are computed in one visit of each row, so its entries are read from memory once; the
    optimistic order (decreasing ``u``) is an increasing sort of ``-u``. Sorting (key, gap) pairs
    rather than entry indices keeps the fill loop free of indirect loads.
    """
    key_v = np.empty(maxlen, np.float64)
    gap_v = np.empty(maxlen, np.float64)
    key_u = np.empty(maxlen, np.float64)
    gap_u = np.empty(maxlen, np.float64)
    s_v = np.empty(min(maxlen, _RANK_MAX), np.float64)
    s_u = np.empty(min(maxlen, _RANK_MAX), np.float64)
    stop = min(rows.shape[0], (c + 1) * _NUMBA_CHUNK_ROWS)
    for i in range(c * _NUMBA_CHUNK_ROWS, stop):
        r = rows[i]
        start = row_ptr[r]
        n = row_ptr[r + 1] - start
        acc_v = 0.0
        acc_u = 0.0
        slo = 0.0
        for k in range(n):
            e = start + k
            col = cols[e]
            low = lo[e]
            gap = hi[e] - low
            x = v[col]
            y = u[col]
            acc_v += low * x
            acc_u += low * y
            slo += low
            key_v[k] = x
            key_u[k] = -y
            gap_v[k] = gap
            gap_u[k] = gap
        left = 1.0 - slo
        if left > 0.0:
            if n <= _RANK_MAX:
                acc_v, acc_u = _rank_fill(n, key_v, key_u, gap_v, left, acc_v, acc_u, s_v, s_u)
            elif n > _INSERTION_MAX:
                acc_v = _select_fill(n, key_v, gap_v, left, acc_v, 1.0)
                acc_u = _select_fill(n, key_u, gap_u, left, acc_u, -1.0)
            else:
                _sort_pairs(n, key_v, gap_v)
                _sort_pairs(n, key_u, gap_u)
                acc_v = _fill(n, key_v, gap_v, left, acc_v, 1.0)
                acc_u = _fill(n, key_u, gap_u, left, acc_u, -1.0)
        lower[i] = acc_v
        upper[i] = acc_u


# Two drivers with distinct source: numba's on-disk cache is keyed by function and signature,
# not by the ``parallel`` flag, so one function compiled both ways would share a cache entry.
def _rows_parallel_py(row_ptr, cols, lo, hi, rows, v, u, lower, upper,
                      maxlen):  # pragma: no cover - compiled
    n_chunks = (rows.shape[0] + _NUMBA_CHUNK_ROWS - 1) // _NUMBA_CHUNK_ROWS
    for c in _prange(n_chunks):
        _rows_chunk(c, row_ptr, cols, lo, hi, rows, v, u, lower, upper, maxlen)


def _rows_serial_py(row_ptr, cols, lo, hi, rows, v, u, lower, upper,
                    maxlen):  # pragma: no cover - compiled
    n_chunks = (rows.shape[0] + _NUMBA_CHUNK_ROWS - 1) // _NUMBA_CHUNK_ROWS
    for c in range(n_chunks):
        _rows_chunk(c, row_ptr, cols, lo, hi, rows, v, u, lower, upper, maxlen)


# The helpers as the drivers call them: the Python functions until _numba_drivers replaces them
# with their compiled versions (numba resolves a compiled function's globals when compiling).
_prange = range
_sort_pairs = _sort_pairs_py
_select_fill = _select_fill_py
_fill = _fill_py
_rank_fill = _rank_fill_py
_rows_chunk = _rows_chunk_py


@functools.cache
def _numba_drivers():  # pragma: no cover - depends on the environment
    """Import numba and compile the kernels (or load them from numba's on-disk cache,
    ``cache=True``: a second process does not recompile). The helpers become module globals
    because the compiled drivers look them up there. Returns ``(serial, parallel)``."""
    import numba

    g = globals()
    g["_prange"] = numba.prange
    g["_sort_pairs"] = numba.njit(cache=True, nogil=True, inline="always")(_sort_pairs_py)
    g["_select_fill"] = numba.njit(cache=True, nogil=True)(_select_fill_py)
    g["_fill"] = numba.njit(cache=True, nogil=True, inline="always")(_fill_py)
    g["_rank_fill"] = numba.njit(cache=True, nogil=True, inline="always")(_rank_fill_py)
    g["_rows_chunk"] = numba.njit(cache=True, nogil=True, inline="always")(_rows_chunk_py)
    return (numba.njit(cache=True, nogil=True)(_rows_serial_py),
            numba.njit(parallel=True, cache=True, nogil=True)(_rows_parallel_py))
