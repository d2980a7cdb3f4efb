"""Per-row O-maximization kernels for robust value iteration.

For a distribution row with successors ``j``, bounds ``[lo_j, hi_j]`` and successor values ``v_j``,

* the *pessimistic* value ``min_{p in Gamma} sum_j p_j v_j`` gives every successor its lower bound
  and hands the remaining mass ``1 - sum lo`` to the successors in increasing order of ``v``, each
  up to its gap ``hi - lo`` (DESIGN.md §2, "O-maximization" with the order reversed);
* the *optimistic* value ``max_{p in Gamma} sum_j p_j v_j`` does the same in decreasing order.

The value does not depend on how successors of equal value are ordered, so ties need no care.

Two interchangeable kernels evaluate a fixed set of rows for a pair of value vectors (one for the
pessimistic sequence, one for the optimistic sequence) in one call:

* :class:`NumpyKernel` groups the rows by length once, so each group is a dense ``(rows, L)``
  matrix; a step is then a handful of whole-array operations per group (sort along axis 1,
  cumulative sum along axis 1).  Cumulative sums never run across rows, so no rounding error
  accumulates over the whole model (a global ``cumsum`` over millions of gaps would lose ~1e-10).
* :class:`NumbaKernel` (when numba is importable) runs one compiled parallel loop over rows with a
  small per-row sort and allocates nothing per transition.

Both agree to ~1e-15 (they round differently, not differently in substance).
"""

from __future__ import annotations

import numpy as np

from ..errors import BackendError, ModelError

try:  # numba is optional (the ``fast`` extra); the numpy kernel is always available
    import numba as _numba
except ImportError:  # pragma: no cover - depends on the environment
    _numba = None

#: Kernel names accepted by :func:`make_kernel`.
KERNELS = ("auto", "numpy", "numba")

# Upper bound on the entries one numpy chunk touches: bounds the temporaries of a step (a few
# float64 arrays of this size) independently of the model size, and keeps them cache-friendly.
_NUMPY_CHUNK_ENTRIES = 1 << 20

# Rows up to this length are sorted by insertion sort in the numba kernel (no allocation, fast for
# the short rows of grid abstractions); longer rows fall back to ``np.argsort``.
_INSERTION_MAX = 32

# Rows per parallel work item of the numba kernel: each item allocates its sort buffers once.
_NUMBA_CHUNK_ROWS = 512


def numba_available() -> bool:
    """Whether the numba kernel can be used in this environment."""
    return _numba is not None


def resolve_kernel(kernel: str) -> str:
    """Map a kernel option to the kernel that will run.

    Parameters
    ----------
    kernel : str
        ``"auto"`` (numba when importable, else numpy), ``"numpy"`` or ``"numba"``.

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
        return "numba" if numba_available() else "numpy"
    if kernel == "numba" and not numba_available():
        raise BackendError("kernel 'numba' requested but numba is not installed "
                           "(pip install numba, or use kernel 'numpy')")
    return kernel


def make_kernel(row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                rows: np.ndarray, kernel: str = "auto") -> NumpyKernel | NumbaKernel:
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

    Returns
    -------
    NumpyKernel or NumbaKernel
        Object whose ``evaluate(v, u)`` returns the ``(R_sel,)`` pessimistic values of the
        rows under ``v`` and the ``(R_sel,)`` optimistic values under ``u``.
    """
    name = resolve_kernel(kernel)
    cls = NumbaKernel if name == "numba" else NumpyKernel
    return cls(row_ptr, cols, lo, hi, rows)


class NumpyKernel:
    """Vectorized numpy kernel (rows grouped by length into dense matrices).

    Parameters
    ----------
    row_ptr, cols, lo, hi, rows
        As in :func:`make_kernel`.

    Notes
    -----
    The set-up copies the selected entries into per-length matrices (``cols``, ``lo``, ``gap``:
    24 bytes per entry); a step then needs about six float64 temporaries per entry of one chunk.
    """

    name = "numpy"

    def __init__(self, row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 rows: np.ndarray) -> None:
        rows = np.asarray(rows, np.int64)
        self.n_rows = len(rows)
        starts = row_ptr[rows]
        lengths = row_ptr[rows + 1] - starts
        # One block per (row length, chunk of rows): Python loops over these blocks only,
        # whose number depends on the spread of row lengths, not on the model size.
        self._blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for length in np.unique(lengths):
            length = int(length)
            if length == 0:
                continue  # an empty row is infeasible and never selected; its value stays 0
            sel = np.flatnonzero(lengths == length)
            per_chunk = max(1, _NUMPY_CHUNK_ENTRIES // length)
            for k in range(0, len(sel), per_chunk):
                part = sel[k:k + per_chunk]
                ent = starts[part][:, None] + np.arange(length)
                blo = lo[ent]
                gap = hi[ent] - blo
                rem = 1.0 - blo.sum(axis=1)
                self._blocks.append((part, cols[ent], blo, gap, rem))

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
        lower = np.zeros(self.n_rows)
        upper = np.zeros(self.n_rows)
        for part, bcols, blo, gap, rem in self._blocks:
            lower[part] = _block_value(v[bcols], blo, gap, rem, descending=False)
            upper[part] = _block_value(u[bcols], blo, gap, rem, descending=True)
        return lower, upper


def _block_value(vals: np.ndarray, lo: np.ndarray, gap: np.ndarray, rem: np.ndarray,
                 descending: bool) -> np.ndarray:
    """O-maximization of a dense block of equally long rows.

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
    order = np.argsort(-vals if descending else vals, axis=1)
    sv = np.take_along_axis(vals, order, axis=1)
    sg = np.take_along_axis(gap, order, axis=1)
    before = np.cumsum(sg, axis=1)
    before -= sg
    fill = np.subtract(rem[:, None], before, out=before)
    np.clip(fill, 0.0, sg, out=fill)
    return np.einsum("ij,ij->i", lo, vals) + np.einsum("ij,ij->i", fill, sv)


class NumbaKernel:
    """Compiled parallel kernel (one loop over rows, per-row insertion sort).

    Parameters
    ----------
    row_ptr, cols, lo, hi, rows
        As in :func:`make_kernel`. The arrays are referenced, not copied: the kernel adds no
        memory per transition.
    """

    name = "numba"

    def __init__(self, row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 rows: np.ndarray) -> None:
        if _numba is None:  # pragma: no cover - guarded by resolve_kernel
            raise BackendError("numba is not installed")
        self._row_ptr = np.ascontiguousarray(row_ptr, np.int64)
        self._cols = np.ascontiguousarray(cols, np.int64)
        self._lo = np.ascontiguousarray(lo, np.float64)
        self._hi = np.ascontiguousarray(hi, np.float64)
        self._rows = np.ascontiguousarray(rows, np.int64)
        self.n_rows = len(self._rows)
        lengths = self._row_ptr[self._rows + 1] - self._row_ptr[self._rows]
        self._maxlen = int(lengths.max()) if self.n_rows else 0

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
        lower = np.zeros(self.n_rows)
        upper = np.zeros(self.n_rows)
        if self.n_rows:
            _numba_rows(self._row_ptr, self._cols, self._lo, self._hi, self._rows,
                        np.ascontiguousarray(v, np.float64), np.ascontiguousarray(u, np.float64),
                        lower, upper, max(self._maxlen, 1))
        return lower, upper


def _row_value_py(start, n, cols, lo, hi, v, sign, keys, idx):  # pragma: no cover - compiled
    """O-maximization of one row; ``sign`` +1 for the min (ascending), -1 for the max.

    ``keys``/``idx`` are scratch buffers of at least ``n`` entries.
    """
    acc = 0.0
    slo = 0.0
    for k in range(n):
        e = start + k
        x = v[cols[e]]
        acc += lo[e] * x
        slo += lo[e]
        keys[k] = sign * x
        idx[k] = e
    left = 1.0 - slo
    if left <= 0.0:
        return acc
    if n <= _INSERTION_MAX:
        for k in range(1, n):
            key = keys[k]
            ent = idx[k]
            m = k - 1
            while m >= 0 and keys[m] > key:
                keys[m + 1] = keys[m]
                idx[m + 1] = idx[m]
                m -= 1
            keys[m + 1] = key
            idx[m + 1] = ent
        for k in range(n):
            e = idx[k]
            g = hi[e] - lo[e]
            x = sign * keys[k]  # exact: sign is +-1
            if g >= left:
                return acc + left * x
            acc += g * x
            left -= g
        return acc
    perm = np.argsort(keys[:n])
    for k in range(n):
        e = idx[perm[k]]
        g = hi[e] - lo[e]
        x = v[cols[e]]
        if g >= left:
            return acc + left * x
        acc += g * x
        left -= g
    return acc


def _numba_rows_py(row_ptr, cols, lo, hi, rows, v, u, lower, upper,
                   maxlen):  # pragma: no cover - compiled
    n_rows = rows.shape[0]
    n_chunks = (n_rows + _NUMBA_CHUNK_ROWS - 1) // _NUMBA_CHUNK_ROWS
    for c in _prange(n_chunks):
        keys = np.empty(maxlen, np.float64)
        idx = np.empty(maxlen, np.int64)
        stop = min(n_rows, (c + 1) * _NUMBA_CHUNK_ROWS)
        for i in range(c * _NUMBA_CHUNK_ROWS, stop):
            r = rows[i]
            start = row_ptr[r]
            n = row_ptr[r + 1] - start
            lower[i] = _row_value(start, n, cols, lo, hi, v, 1.0, keys, idx)
            upper[i] = _row_value(start, n, cols, lo, hi, u, -1.0, keys, idx)


if _numba is not None:
    _prange = _numba.prange
    _row_value = _numba.njit(cache=True, nogil=True)(_row_value_py)
    _numba_rows = _numba.njit(parallel=True, cache=True, nogil=True)(_numba_rows_py)
