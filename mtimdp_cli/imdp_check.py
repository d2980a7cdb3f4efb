"""The IMDP invariants over the entries, compiled (numba) for large models.

:class:`~mtimdp_cli.imdp.IMDP` checks its invariants once, in its constructor. Over the
entries (successor range, finite bounds inside [0, 1], strictly increasing successors, the
feasibility sums of every used row, sub-region rows inside their choice's row) the numpy
version makes a dozen passes and as many entry-sized temporaries; at 200x200 (41M pooled
entries, 340k sub-region rows) that was ~8 s of loading ``abstraction.npz``. Here one
compiled pass checks the rows and one merge per distinct (hull row, sub-region row) pair
checks the hulls, with no temporaries. Both versions use the same definitions and report the
same first violation (tests/test_imdp_check.py compares them on random models).
"""

from __future__ import annotations

import functools
import importlib.util

import numpy as np

#: Models with at least this many pooled entries are checked by the compiled passes. Below,
#: the numpy passes (~0.2 us per entry) cost less than numba's start-up (~0.8 s) in a process
#: that has not loaded it yet.
MIN_ENTRIES = 1 << 22


def usable(n_entries: int) -> bool:
    return n_entries >= MIN_ENTRIES and importlib.util.find_spec("numba") is not None


def rows(row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray, S: int
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One pass over the entries.

    Returns
    -------
    first : (4,) int64
        First entry (T if none) with a successor outside ``0..S-1``; with a non-finite bound;
        with bounds not an interval inside [0, 1]; that is not above its row's previous
        successor.
    slo, shi : (R,) float64
        Sums of the lower and upper bounds of each row, in entry order (as ``np.bincount``).
    """
    R = len(row_ptr) - 1
    first = np.empty(4, np.int64)
    slo = np.empty(R, np.float64)
    shi = np.empty(R, np.float64)
    _kernels()["rows"](row_ptr, cols, lo, hi, S, first, slo, shi)
    return first, slo, shi


def first_bad_pair(row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                   pairs: np.ndarray) -> int:
    """Index of the first ``(hull row, sub-region row)`` pair whose sub-region row does not lie
    inside the hull row (-1 if none); see :meth:`.IMDP._check_hulls` for the definition."""
    return int(_kernels()["hulls"](row_ptr, cols, lo, hi, pairs))


def checksum(name: str, arr: np.ndarray) -> int:
    """64-bit checksum of one saved array: its name, dtype, shape and bytes.

    ``sum_i (w_i ^ k_i) * (k_i | 1)``, ``k_i = (i + 1) * G``, over the little-endian 64-bit
    words ``w_i`` of the bytes (zero-padded), wrapping, plus the CRC-32 of
    ``name|dtype|shape``. One changed word always changes the sum (its odd multiplier is
    invertible mod 2**64); swapped or shifted words meet different multipliers. One
    multiplication per word: compiled when numba is installed, else numpy (the same value).
    :meth:`.IMDP.save` writes it beside the arrays and :meth:`.IMDP.load` compares, instead
    of the zip's CRC-32 (about 3x slower, benchmarks/README.md).
    """
    import zlib

    arr = np.ascontiguousarray(arr)
    raw = arr.reshape(-1).view(np.uint8)
    pad = (-len(raw)) % 8
    if pad:
        raw = np.concatenate([raw, np.zeros(pad, np.uint8)])
    words = raw.view("<u8")
    seed = np.uint64(zlib.crc32(f"{name}|{arr.dtype.str}|{arr.shape}".encode()))
    if len(words) >= 1 << 16 and importlib.util.find_spec("numba") is not None:
        return int(_kernels()["checksum"](words, seed))
    total = seed
    with np.errstate(over="ignore"):
        for a in range(0, len(words), 1 << 22):
            w = words[a:a + (1 << 22)]
            k = np.arange(a + 1, a + 1 + len(w), dtype=np.uint64) * _GOLD
            total += ((w ^ k) * (k | _ONE)).sum(dtype=np.uint64)
    return int(total)


_GOLD = np.uint64(0x9E3779B97F4A7C15)
_ONE = np.uint64(1)


def _checksum_py(words, seed):  # pragma: no cover - compiled
    total = seed
    k = np.uint64(0)
    for j in range(words.shape[0]):
        k += _GOLD
        total += (words[j] ^ k) * (k | _ONE)
    return total


def _rows_py(row_ptr, cols, lo, hi, S, first, slo, shi):  # pragma: no cover - compiled
    T = cols.shape[0]
    for q in range(4):
        first[q] = T
    for r in range(row_ptr.shape[0] - 1):
        a = 0.0
        b = 0.0
        for j in range(row_ptr[r], row_ptr[r + 1]):
            c = cols[j]
            x = lo[j]
            y = hi[j]
            if (c < 0 or c >= S) and first[0] == T:
                first[0] = j
            if not (np.isfinite(x) and np.isfinite(y)):
                if first[1] == T:
                    first[1] = j
            elif (x < 0 or y > 1 or x > y) and first[2] == T:
                first[2] = j
            if j > row_ptr[r] and c <= cols[j - 1] and first[3] == T:
                first[3] = j
            a += x
            b += y
        slo[r] = a
        shi[r] = b


def _hulls_py(row_ptr, cols, lo, hi, pairs):  # pragma: no cover - compiled
    for p in range(pairs.shape[0]):
        h, s = pairs[p, 0], pairs[p, 1]
        i, i_end = row_ptr[h], row_ptr[h + 1]
        j, j_end = row_ptr[s], row_ptr[s + 1]
        ok = True
        while j < j_end and ok:
            c = cols[j]
            while i < i_end and cols[i] < c:
                if lo[i] > 0:  # the hull puts mass where the sub-region has no successor
                    ok = False
                i += 1
            if i == i_end or cols[i] != c or lo[i] > lo[j] or hi[i] < hi[j]:
                ok = False  # a sub-region successor missing from the hull, or not inside
            i += 1
            j += 1
        while ok and i < i_end:
            if lo[i] > 0:
                ok = False
            i += 1
        if not ok:
            return p
    return -1


@functools.cache
def _kernels() -> dict:  # pragma: no cover - compiled
    import numba

    jit = numba.njit(cache=True, nogil=True, error_model="numpy")
    return {"rows": jit(_rows_py), "hulls": jit(_hulls_py), "checksum": jit(_checksum_py)}

