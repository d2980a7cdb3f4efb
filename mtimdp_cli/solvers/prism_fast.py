"""A compiled fast path for reading large PRISM ``.tra`` files (numba, when installed).

One compiled pass over the bytes splits the lines into the columns ``src choice dst`` and the
probability field, whose numbers it reads as an integer significand ``m`` (at most 19 digits)
and a decimal exponent ``e``. The doubles ``m * 10**e`` are then formed exactly with numpy:

* in extended precision (``np.longdouble`` with a 64-bit significand), ``m`` and ``10**|e|``
  (``|e| <= 27``) are exact, so one multiplication or division rounds once, to 64 bits;
* rounding that to a double gives the correctly rounded double unless the 64-bit value lies
  exactly halfway between two doubles (double rounding): a halfway point is itself a 64-bit
  value, so a first rounding that does not land on one cannot cross one. Those few values,
  and every number outside the fast path's range, are read by ``np.fromstring`` (correctly
  rounded). Other platforms (no x87 extended precision) use the numpy tokenizer.

The result is bit for bit what :mod:`.prism_read`'s numpy tokenizer reads (tested on random
files). The fast path accepts only plainly well-formed files: on anything else (a malformed
line, a sign, ``inf``, a long number) it gives up and the numpy tokenizer reads the file, which
also reports the error with its ``FILE:LINE``.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

#: Files below this size are read by the numpy tokenizer (numba's start-up costs ~0.5 s).
MIN_BYTES = 32 << 20

_MAX_EXP = 27  # 5**27 < 2**64: 10**k is exact in a 64-bit significand for k <= 27


def usable() -> bool:
    """Whether this platform has the extended precision the exact conversion needs."""
    import importlib.util

    # x86's 80-bit extended format (64-bit significand, stored in 12 or 16 bytes).
    return (importlib.util.find_spec("numba") is not None
            and np.finfo(np.longdouble).nmant == 63
            and np.dtype(np.longdouble).itemsize == 16)


def parse(buf: np.ndarray) -> dict | None:
    """Columns of a ``.tra`` file, or None when the fast path does not apply.

    Parameters
    ----------
    buf : (B,) uint8
        The whole file.

    Returns
    -------
    dict or None
        ``header`` (S, C, T, header line), ``src, choice, dst`` (T,) int64, ``lo, hi`` (T,)
        float64, ``label_start, label_len`` (T,) int64 byte spans (length 0: no label),
        ``line`` (T,) int64 1-based line numbers.
    """
    kernel = _kernel()
    n_lines = int(np.count_nonzero(buf == 10)) + 1
    ints = np.empty((n_lines, 3), np.int64)
    mant = np.empty((n_lines, 2), np.uint64)
    expo = np.empty((n_lines, 2), np.int64)
    spans = np.empty((n_lines, 4), np.int64)  # label start, label length, prob start, prob end
    line = np.empty(n_lines, np.int64)
    header = np.zeros(4, np.int64)
    n = kernel(buf, ints, mant, expo, spans, line, header)
    if n < 0:
        return None
    lo, hi = _doubles(buf, mant[:n], expo[:n], spans[:n, 2], spans[:n, 3])
    return {"header": tuple(int(x) for x in header), "src": ints[:n, 0].copy(),
            "choice": ints[:n, 1].copy(), "dst": ints[:n, 2].copy(), "lo": lo, "hi": hi,
            "label_start": spans[:n, 0].copy(), "label_len": spans[:n, 1].copy(),
            "line": line[:n].copy()}


def _doubles(buf, mant, expo, p_start, p_end) -> tuple[np.ndarray, np.ndarray]:
    """``mant * 10**expo`` as correctly rounded doubles; (T, 2) inputs, lo and hi out."""
    m = mant.astype(np.longdouble)
    pow10 = np.array([10 ** k for k in range(_MAX_EXP + 1)], np.longdouble)
    neg = expo < 0
    p = pow10[np.minimum(np.abs(expo), _MAX_EXP)]
    q = np.divide(m, p, out=m, where=neg)  # one rounding to 64 bits each
    q = np.multiply(q, p, out=q, where=~neg)
    del p
    d = q.astype(np.float64)
    # x87 layout: the first 8 bytes hold the 64-bit significand; its 11 bits below a double's
    # last bit equal to 0b10000000000 mean "exactly halfway": rounding twice may be wrong.
    low = q.view(np.uint64).reshape(q.shape + (2,))[..., 0] & np.uint64(0x7FF)
    redo = low == np.uint64(0x400)
    redo |= np.abs(expo) > _MAX_EXP
    redo |= (d != 0) & (np.abs(d) < np.finfo(np.float64).tiny)  # subnormal: another grid
    rows = np.flatnonzero(redo.any(axis=1))
    if len(rows):
        d[rows] = _reread(buf, p_start[rows], p_end[rows])
    return d[:, 0].copy(), d[:, 1].copy()


def _reread(buf, starts, ends) -> np.ndarray:
    """(n, 2) the fields ``[lo,hi]`` / ``p`` read by ``np.fromstring`` (correctly rounded)."""
    text = b" ".join(buf[s:e].tobytes() for s, e in zip(starts.tolist(), ends.tolist(),
                                                         strict=True))
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for field in text.split(b" "):
            vals = np.fromstring(field.translate(_BLANK_BRACKETS), dtype=np.float64, sep=" ")
            out.append(vals if len(vals) == 2 else np.repeat(vals, 2))
    return np.array(out, np.float64).reshape(len(starts), 2)


_BLANK_BRACKETS = bytes.maketrans(b"[],", b"   ")


@functools.cache
def _kernel():  # pragma: no cover - compiled
    """Compile the scanner (or load it from numba's on-disk cache). The helper becomes a module
    global because the compiled scanner looks it up there."""
    import numba

    globals()["_number"] = numba.njit(cache=True, nogil=True)(_number_py)
    return numba.njit(cache=True, nogil=True)(_scan_py)


def _number_py(buf, i, end, mant, expo, k):  # pragma: no cover - compiled
    """Read ``digits[.digits][(e|E)[+|-]digits]`` at ``buf[i:end]``; store significand and
    exponent at ``mant[k]``, ``expo[k]``. Returns the position after it, or -1."""
    m = np.uint64(0)
    digits = 0
    scale = 0
    seen = False
    while i < end and 48 <= buf[i] <= 57:
        if digits or buf[i] != 48:
            digits += 1
            m = m * np.uint64(10) + np.uint64(buf[i] - 48)
        seen = True
        i += 1
    if i < end and buf[i] == 46:  # '.'
        i += 1
        while i < end and 48 <= buf[i] <= 57:
            if digits or buf[i] != 48:
                digits += 1
                m = m * np.uint64(10) + np.uint64(buf[i] - 48)
            scale -= 1
            seen = True
            i += 1
    if not seen or digits > 19:
        return -1
    e = 0
    if i < end and (buf[i] == 101 or buf[i] == 69):  # 'e' / 'E'
        i += 1
        sign = 1
        if i < end and (buf[i] == 43 or buf[i] == 45):
            sign = -1 if buf[i] == 45 else 1
            i += 1
        ed = 0
        while i < end and 48 <= buf[i] <= 57:
            e = e * 10 + (buf[i] - 48)
            ed += 1
            i += 1
            if ed > 4:
                return -1
        if ed == 0:
            return -1
        e *= sign
    mant[k] = m
    expo[k] = e + scale
    return i


_number = _number_py  # replaced by its compiled version in _kernel


def _scan_py(buf, ints, mant, expo, spans, line, header):  # pragma: no cover - compiled
    """Fill the columns; returns the number of transition lines, or -1 to give up."""
    n_bytes = buf.shape[0]
    pos = 0
    lineno = 0
    n = 0
    have_header = False
    m2 = np.empty(2, np.uint64)
    e2 = np.empty(2, np.int64)
    starts = np.empty(6, np.int64)
    stops = np.empty(6, np.int64)
    while pos < n_bytes:
        lineno += 1
        end = pos
        while end < n_bytes and buf[end] != 10:
            end += 1
        count = 0  # tokens of the line [pos, end)
        i = pos
        while i < end:
            while i < end and buf[i] <= 32:
                i += 1
            if i >= end:
                break
            if count == 6:
                return -1
            starts[count] = i
            while i < end and buf[i] > 32:
                i += 1
            stops[count] = i
            count += 1
        nxt = end + 1
        if count == 0 or buf[starts[0]] == 35:  # blank or '#' comment
            pos = nxt
            continue
        if not have_header:
            if count != 3:
                return -1
            for t in range(3):
                v = 0
                if stops[t] - starts[t] > 18:
                    return -1
                for j in range(starts[t], stops[t]):
                    c = buf[j]
                    if c < 48 or c > 57:
                        return -1
                    v = v * 10 + (c - 48)
                header[t] = v
            header[3] = lineno
            have_header = True
            pos = nxt
            continue
        if count < 4 or count > 5 or n >= ints.shape[0]:
            return -1
        for t in range(3):
            v = 0
            if stops[t] - starts[t] > 18:
                return -1
            for j in range(starts[t], stops[t]):
                c = buf[j]
                if c < 48 or c > 57:
                    return -1
                v = v * 10 + (c - 48)
            ints[n, t] = v
        a, b = starts[3], stops[3]
        if buf[a] == 91:  # '[lo,hi]'
            if buf[b - 1] != 93:
                return -1
            j = _number(buf, a + 1, b - 1, m2, e2, 0)
            if j < 0 or buf[j] != 44:
                return -1
            j = _number(buf, j + 1, b - 1, m2, e2, 1)
            if j != b - 1:
                return -1
        else:
            j = _number(buf, a, b, m2, e2, 0)
            if j != b:
                return -1
            m2[1] = m2[0]
            e2[1] = e2[0]
        mant[n, 0] = m2[0]
        mant[n, 1] = m2[1]
        expo[n, 0] = e2[0]
        expo[n, 1] = e2[1]
        if count == 5:
            spans[n, 0] = starts[4]
            spans[n, 1] = stops[4] - starts[4]
        else:
            spans[n, 0] = 0
            spans[n, 1] = 0
        spans[n, 2] = a
        spans[n, 3] = b
        line[n] = lineno
        n += 1
        pos = nxt
    if not have_header:
        return -1
    return n
