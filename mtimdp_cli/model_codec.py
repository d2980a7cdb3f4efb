"""A compact, exact encoding of the model's entry arrays for ``abstraction.npz``.

The entries (``cols``, ``lo``, ``hi``: 24 bytes each) are almost all of the file: 1 GB at
200x200, and writing it was a third of the build. Two facts of the models make them small:

* successors are strictly increasing within a row, and on a grid most steps between them are
  short: ``cols`` is stored as each row's first successor (``cols_first``, one per row) and
  the steps within the row in the smallest unsigned type that holds the largest
  (``cols_step``: usually one byte);
* the bounds come from a PAC table over counts, so a model holds few distinct ``(lo, hi)``
  pairs (332 at 200x200): they are stored once (``bound_lo``, ``bound_hi``, sorted by their
  bit patterns) with one code per entry (``bound_code``: one or two bytes).

Both are exact (``decode(encode(x))`` gives the same bits; -0.0 stays -0.0). A model with
more than ``MAX_PAIRS`` distinct pairs keeps ``lo``/``hi`` as they are. The encoding depends
on the model only, so equal models give equal files; compiled (numba) on large models, numpy
otherwise, with the same output (tests/test_model_codec.py).
"""

from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import imdp_check
from .errors import ModelError

#: Distinct (lo, hi) pairs a code can name (uint16).
MAX_PAIRS = 1 << 16

#: Members that replace ``cols`` and ``lo``/``hi``.
COLS_MEMBERS = ("cols_first", "cols_step")
BOUND_MEMBERS = ("bound_code", "bound_lo", "bound_hi")


def encode(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The model's arrays with ``cols``, ``lo`` and ``hi`` replaced by their encodings.

    Parameters
    ----------
    arrays : dict with at least ``row_ptr`` (R+1,), ``cols`` (T,) int64 strictly increasing
        within rows, and ``lo``, ``hi`` (T,) float64: a model that passed its invariants.

    Returns
    -------
    A new dict: ``cols_first`` (R,) int64 and ``cols_step`` (T,) uint8/16/32/64 instead of
    ``cols``; ``bound_code`` (T,) uint8/16 and ``bound_lo``, ``bound_hi`` (P,) float64
    instead of ``lo``, ``hi`` (unless there are more than ``MAX_PAIRS`` pairs).
    """
    out = dict(arrays)
    del out["cols"]
    with ThreadPoolExecutor(1) as pool:  # compiled passes release the GIL: side by side
        steps = pool.submit(_encode_cols, arrays["row_ptr"], arrays["cols"])
        pairs = _encode_bounds(arrays["lo"], arrays["hi"])
        out["cols_first"], out["cols_step"] = steps.result()
    if pairs is not None:
        del out["lo"], out["hi"]
        out["bound_code"], out["bound_lo"], out["bound_hi"] = pairs
    return out


def decode(arrays: dict[str, np.ndarray], where: str) -> dict[str, np.ndarray]:
    """Inverse of :func:`encode`; arrays without encoded members pass unchanged.

    Inconsistent members (lengths, types, a code without its pair) raise
    :class:`~mtimdp_cli.errors.ModelError` naming ``where``; the model's own invariants are
    checked afterwards by :class:`~mtimdp_cli.imdp.IMDP`, as for any model.
    """
    out = dict(arrays)
    cols = bounds = None
    if any(name in out for name in COLS_MEMBERS):
        first, step = (_member(out, name, where) for name in COLS_MEMBERS)
        row_ptr = np.ascontiguousarray(_member(out, "row_ptr", where), np.int64)
        if step.dtype.kind != "u" or first.dtype.kind not in "iu":
            raise ModelError(f"{where}: cols_step must be unsigned and cols_first integer")
        if (len(row_ptr) != len(first) + 1 or row_ptr[0] != 0 or row_ptr[-1] != len(step)
                or np.any(np.diff(row_ptr) < 0)):
            raise ModelError(f"{where}: cols_first and cols_step do not match row_ptr")
        cols = (row_ptr, np.ascontiguousarray(first, np.int64), step)
    if any(name in out for name in BOUND_MEMBERS):
        code, blo, bhi = (_member(out, name, where) for name in BOUND_MEMBERS)
        if code.dtype.kind != "u" or blo.dtype != np.float64 or bhi.dtype != np.float64 \
                or blo.shape != bhi.shape:
            raise ModelError(f"{where}: bound_code must be unsigned and bound_lo, bound_hi "
                             "float64 of one length")
        if len(code) and int(code.max()) >= len(blo):
            raise ModelError(f"{where}: bound_code names pair {int(code.max())}, "
                             f"the file has {len(blo)}")
        bounds = (code, blo, bhi)
    for names in (COLS_MEMBERS, BOUND_MEMBERS):
        for name in names:
            out.pop(name, None)
    with ThreadPoolExecutor(1) as pool:  # compiled passes release the GIL: side by side
        steps = pool.submit(_decode_cols, *cols) if cols is not None else None
        if bounds is not None:
            out["lo"], out["hi"] = _decode_bounds(*bounds)
        if steps is not None:
            out["cols"] = steps.result()
    return out


def _member(arrays: dict, name: str, where: str) -> np.ndarray:
    if name not in arrays:
        raise ModelError(f"{where}: {name} is missing")
    arr = arrays[name]
    if arr.ndim != 1:
        raise ModelError(f"{where}: {name} has shape {arr.shape}, expected one axis")
    return arr


def _unsigned(top: int) -> np.dtype:
    """The smallest unsigned type that holds ``0..top``."""
    return next(np.dtype(t) for t in (np.uint8, np.uint16, np.uint32, np.uint64)
                if top <= np.iinfo(t).max)


def _encode_cols(row_ptr: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    R, T = len(row_ptr) - 1, len(cols)
    first = np.zeros(R, np.int64)
    full = np.diff(row_ptr) > 0
    first[full] = cols[row_ptr[:-1][full]]
    if imdp_check.usable(T):
        k = _kernels()
        step = np.empty(T, _unsigned(int(k["max_step"](row_ptr, cols))))
        k["steps"](row_ptr, cols, step)
        return first, step
    step = np.diff(cols, prepend=0)
    step[row_ptr[:-1][full]] = 0
    return first, step.astype(_unsigned(int(step.max(initial=0))))


def _decode_cols(row_ptr: np.ndarray, first: np.ndarray, step: np.ndarray) -> np.ndarray:
    T = len(step)
    if imdp_check.usable(T):
        cols = np.empty(T, np.int64)
        _kernels()["cols"](row_ptr, first, step, cols)
        return cols
    # cols[i] = first[row] + (steps after the row's start up to i); the start's own step
    # does not count (it is 0 in files this tool writes).
    lens = np.diff(row_ptr)
    cs = np.cumsum(step, dtype=np.int64)
    start = row_ptr[:-1][lens > 0]
    base = np.repeat(first[lens > 0] - cs[start], lens[lens > 0])
    return cs + base


def _decode_bounds(code: np.ndarray, blo: np.ndarray, bhi: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    if not imdp_check.usable(len(code)):
        return blo[code], bhi[code]
    lo, hi = np.empty(len(code)), np.empty(len(code))
    _kernels()["bounds"](code, blo, bhi, lo, hi)
    return lo, hi


def _encode_bounds(lo: np.ndarray, hi: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(code, table_lo, table_hi)`` with the pairs sorted by (lo bits, hi bits), or None
    if there are more than ``MAX_PAIRS``."""
    a = np.ascontiguousarray(lo, np.float64).view(np.uint64)
    b = np.ascontiguousarray(hi, np.float64).view(np.uint64)
    if imdp_check.usable(len(a)):
        k = _kernels()
        # a power of two (the probe wraps by masking), load <= 1/4: short probes
        slots = np.zeros(1 << (4 * MAX_PAIRS - 1).bit_length(), np.int64)
        keys = np.empty((MAX_PAIRS, 2), np.uint64)
        code = np.empty(len(a), np.uint16)
        n = int(k["pairs"](a, b, slots, keys, code))
        if n < 0:
            return None
        keys = keys[:n]
        order = np.lexsort((keys[:, 1], keys[:, 0]))
        rank = np.empty(n, np.int64)
        rank[order] = np.arange(n)
        out = np.empty(len(a), _unsigned(max(n - 1, 0)))
        k["remap"](code, rank, out)
        table = keys[order]
    else:
        ua, ia = np.unique(a, return_inverse=True)
        ub, ib = np.unique(b, return_inverse=True)
        key, out = np.unique(ia.reshape(-1) * len(ub) + ib.reshape(-1), return_inverse=True)
        if len(key) > MAX_PAIRS:
            return None
        out = out.reshape(-1).astype(_unsigned(max(len(key) - 1, 0)))
        table = np.stack([ua[key // max(len(ub), 1)], ub[key % max(len(ub), 1)]], axis=1)
    table = np.ascontiguousarray(table).view(np.float64)
    return out, table[:, 0].copy(), table[:, 1].copy()


_MUL_A = np.uint64(0x9E3779B97F4A7C15)
_MUL_B = np.uint64(0xC2B2AE3D27D4EB4F)
_SHIFT = np.uint64(64 - 18)  # the top 18 bits: the slot count for MAX_PAIRS = 2**16
_ONE = np.uint64(1)


def _max_step_py(row_ptr, cols):  # pragma: no cover - compiled
    top = 0
    for r in range(row_ptr.shape[0] - 1):
        for j in range(row_ptr[r] + 1, row_ptr[r + 1]):
            top = max(top, cols[j] - cols[j - 1])
    return top


def _steps_py(row_ptr, cols, step):  # pragma: no cover - compiled
    for r in range(row_ptr.shape[0] - 1):
        a = row_ptr[r]
        if a < row_ptr[r + 1]:
            step[a] = 0
        for j in range(a + 1, row_ptr[r + 1]):
            step[j] = cols[j] - cols[j - 1]


def _cols_py(row_ptr, first, step, cols):  # pragma: no cover - compiled
    for r in range(row_ptr.shape[0] - 1):
        c = first[r]
        for j in range(row_ptr[r], row_ptr[r + 1]):
            if j > row_ptr[r]:
                c += np.int64(step[j])
            cols[j] = c


def _pairs_py(a, b, slots, keys, code):  # pragma: no cover - compiled
    """Open addressing on the bit patterns; codes in order of first appearance. Returns the
    number of distinct pairs, or -1 beyond ``keys``' capacity."""
    mask = slots.shape[0] - 1
    n = 0
    last = -1
    for i in range(a.shape[0]):
        x, y = a[i], b[i]
        if last >= 0 and keys[last, 0] == x and keys[last, 1] == y:
            code[i] = last
            continue
        h = np.int64(((x * _MUL_A) ^ (y * _MUL_B)) >> _SHIFT) & mask
        while True:
            s = slots[h]
            if s == 0:
                if n == keys.shape[0]:
                    return -1
                keys[n, 0] = x
                keys[n, 1] = y
                n += 1
                slots[h] = n
                last = n - 1
                break
            if keys[s - 1, 0] == x and keys[s - 1, 1] == y:
                last = s - 1
                break
            h = (h + 1) & mask
        code[i] = last
    return n


def _bounds_py(code, blo, bhi, lo, hi):  # pragma: no cover - compiled
    for i in range(code.shape[0]):
        lo[i] = blo[code[i]]
        hi[i] = bhi[code[i]]


def _remap_py(code, rank, out):  # pragma: no cover - compiled
    for i in range(code.shape[0]):
        out[i] = rank[code[i]]


@functools.cache
def _kernels() -> dict:  # pragma: no cover - compiled
    import numba

    jit = numba.njit(cache=True, nogil=True, error_model="numpy")
    return {"max_step": jit(_max_step_py), "steps": jit(_steps_py), "cols": jit(_cols_py),
            "pairs": jit(_pairs_py), "remap": jit(_remap_py), "bounds": jit(_bounds_py)}
