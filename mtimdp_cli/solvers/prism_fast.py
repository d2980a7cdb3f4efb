"""A compiled fast path for reading PRISM ``.tra`` files (numba, when installed).

One compiled pass over the bytes reads every column: ``src choice dst``, the probability field
(``[lo,hi]`` or ``p``) as two correctly rounded doubles, the label of the line as a code (in
order of first appearance, ``""`` = no label) and the line number. Nothing is done per line in
Python. A large file is read in one piece of whole lines per CPU, in threads (the pass releases
the GIL); a first, cheaper pass counts the lines of the pieces before each one, which tells
where it writes and how its lines are numbered. Two more compiled passes check the columns
(:func:`group_check`) and hash the rows for pooling (:func:`row_hashes`), without the
temporaries of their numpy versions.

Decimal to double, exactly (each number ``m * 10**e``, ``m`` its at most 19 significant digits):

* ``m <= 2**53`` and ``|e| <= 22`` (Clinger's fast path): ``m`` and ``10**|e|`` are exact
  doubles, so the one IEEE multiplication or division rounds correctly.
* otherwise, with a 128-bit ``P = floor(10**e * 2**s)`` (``2**127 <= P < 2**128``, exact
  integers computed by Python, :func:`pow10_table`) and ``w = m * 2**z`` (``2**63 <= w``), the
  exact scaled value ``X = w * 10**e * 2**s`` lies in ``[L, L + w)`` with ``L = w * P`` (a
  192-bit integer, computed exactly), and also ``X / 2**64`` in ``[H, H + w)`` with ``H = w *
  P_hi`` (the top 64 bits of ``P``: ``P_lo + frac < 2**64``). Rounding to nearest even is
  monotone, so when both ends of one of these intervals round to the same 53-bit significand,
  so does ``X``: that is the double (scaled back by a power of two, exact in the normal
  range). The 128-bit interval is tried first; the 192-bit one when it straddles a boundary.
* every other number (more than 19 significant digits, both intervals straddling a rounding
  boundary, i.e. within 2**-74 relative of it, a subnormal or out-of-range result, a long
  exponent) is read by Python's ``float`` (correctly rounded), after the pass.

So every double is what ``float()`` (and the numpy tokenizer of :mod:`.prism_read`) reads,
bit for bit. The pass accepts only plainly well-formed files: on anything else (a malformed
line, a sign, ``inf``, a long integer) it gives up and the numpy tokenizer reads the file,
which also reports the error with its ``FILE:LINE``.
"""

from __future__ import annotations

import functools

import numpy as np

#: Files below this size are read by the numpy tokenizer (where loading the compiled pass from
#: numba's disk cache costs more than it saves; benchmarks/README.md "Parsing").
MIN_BYTES = 16 << 20

#: Decimal exponents of the 128-bit table (outside: ``float()``).
E_MIN, E_MAX = -342, 308


def usable() -> bool:
    """Whether numba is installed (the pass needs nothing else of the platform)."""
    import importlib.util

    return importlib.util.find_spec("numba") is not None


@functools.cache
def pow10_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``P_hi, P_lo`` (uint64) and ``s`` (int64) with ``P = P_hi * 2**64 + P_lo =
    floor(10**e * 2**s)``, ``2**127 <= P < 2**128``, for ``e = E_MIN .. E_MAX``."""
    hi, lo, shift = [], [], []
    for e in range(E_MIN, E_MAX + 1):
        if e >= 0:
            s = 128 - (10 ** e).bit_length()
            p = (10 ** e << s) if s >= 0 else (10 ** e >> -s)
        else:
            s = 127 + (10 ** -e).bit_length()
            p = (1 << s) // 10 ** -e
        assert 1 << 127 <= p < 1 << 128
        hi.append(p >> 64)
        lo.append(p & ((1 << 64) - 1))
        shift.append(s)
    return (np.array(hi, np.uint64), np.array(lo, np.uint64), np.array(shift, np.int64))


def parse(buf: np.ndarray, parts: int | None = None) -> dict | None:
    """Columns of a ``.tra`` file, or None when the fast path does not apply.

    Parameters
    ----------
    buf : (B,) uint8
        The whole file.
    parts : int, optional
        Read the file in this many pieces of whole lines, one thread each (the compiled pass
        releases the GIL). Default: one per usable CPU for files of at least
        ``SPLIT_MIN_BYTES``, else one. The columns are the same whatever the number.

    Returns
    -------
    dict or None
        ``header`` (S, C, T, header line); ``src, choice, dst`` (T,) int64; ``lo, hi`` (T,)
        float64; ``label`` (T,) int64 code into ``label_names`` (list of bytes, ``b""`` = no
        label, in order of first appearance); ``line`` (T,) int64 1-based line numbers. The
        arrays own their data when the header's transition count is right.
    """
    k = _kernels()
    cap = _capacity(buf)
    pieces = _pieces(buf, _parts(len(buf)) if parts is None else parts)
    # Each piece's first slot and line number: every line but blanks, comments and the header
    # is a transition, so counting the lines of the pieces before it tells both.
    counts = _threaded(lambda a, b: k["count"](buf, a, b), pieces[:-1])
    first = np.cumsum([0, *(c for c, _ in counts)]) - (np.arange(len(pieces)) > 0)
    line0 = np.cumsum([0, *(ln for _, ln in counts)])
    limit = np.minimum([*first[1:], cap], cap)
    if np.any(first < 0):  # no header in the first piece
        return parse(buf, 1)
    cols = {name: np.empty(cap, np.int64) for name in ("src", "choice", "dst", "label", "line")}
    cols["lo"], cols["hi"] = np.empty(cap, np.float64), np.empty(cap, np.float64)
    header = np.zeros(4, np.int64)
    results = _threaded(lambda i, a, b: k["scan"](
        buf, a, b, first[i], limit[i], line0[i], i > 0, cols["src"], cols["choice"],
        cols["dst"], cols["lo"], cols["hi"], cols["label"], cols["line"], header),
        [(i, a, b) for i, (a, b) in enumerate(pieces)])
    ends = np.array([r[0] for r in results])
    if ends.min() < 0 or not np.array_equal(ends[:-1], first[1:]):
        del cols, results  # before the columns are allocated again
        return parse(buf, 1) if len(pieces) > 1 else None
    n = int(ends[-1])
    names: dict[bytes, int] = {}
    for a, b, (_, n_lab, lab_start, lab_len, n_redo, redo) in zip(first, ends, results,
                                                                  strict=True):
        # The piece's own label codes to the file's (in order of first appearance).
        code = np.array([names.setdefault(buf[s:s + ln].tobytes(), len(names)) for s, ln in zip(
            lab_start[:n_lab].tolist(), lab_len[:n_lab].tolist(), strict=True)], np.int64)
        if not np.array_equal(code, np.arange(n_lab)):
            cols["label"][a:b] = code[cols["label"][a:b]]
        for s, e, slot in redo[:n_redo].tolist():  # numbers left to float() (rare)
            if slot < cap:
                cols["lo"][slot] = float(buf[s:e].tobytes())
            else:
                cols["hi"][slot - cap] = float(buf[s:e].tobytes())
    if n < cap:  # the header's count was wrong (reported by the caller): views will do
        cols = {name: arr[:n] for name, arr in cols.items()}
    cols["header"] = tuple(int(x) for x in header)
    cols["label_names"] = list(names)
    return cols


#: Files from this size on are read in one piece per usable CPU (at most ``MAX_PARTS``).
SPLIT_MIN_BYTES = 64 << 20
MAX_PARTS = 8


def _parts(size: int) -> int:
    if size < SPLIT_MIN_BYTES:
        return 1
    import os

    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(cpus or 1, MAX_PARTS))


def _pieces(buf: np.ndarray, parts: int) -> list[tuple[int, int]]:
    """``[(0, c_1), (c_1, c_2), ..., (c_(P-1), len(buf))]``: each cut just after the first
    newline at or after ``i * len(buf) / P``, so every piece holds whole lines (fewer pieces
    when there are fewer lines)."""
    B = len(buf)
    cuts = [0]
    for i in range(1, max(parts, 1)):
        at = max(i * B // parts, cuts[-1])
        nl = np.flatnonzero(buf[at:at + (1 << 20)] == 10)  # lines are far shorter than 1 MB
        if len(nl) and at + nl[0] + 1 < B:
            cuts.append(int(at + nl[0] + 1))
    cuts = [*dict.fromkeys(cuts), B]
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def _threaded(fn, jobs: list) -> list:
    """``[fn(*job) for job in jobs]``, one thread per job beyond the first."""
    if len(jobs) <= 1:
        return [fn(*job) for job in jobs]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(jobs) - 1) as pool:
        rest = [pool.submit(fn, *job) for job in jobs[1:]]
        return [fn(*jobs[0]), *(f.result() for f in rest)]


def group_check(d, S: int) -> tuple:
    """``first`` (6,) and ``(n_groups, g_start, slo, shi, dst_sorted)`` of the columns ``d``
    (compiled; the same definitions as :func:`.prism_read._group_checks`)."""
    T = len(d.src)
    g_start = np.empty(T, np.int64)
    slo = np.empty(T, np.float64)
    shi = np.empty(T, np.float64)
    first = np.empty(6, np.int64)
    n_groups, dst_sorted = _kernels()["group_check"](d.src, d.choice, d.dst, d.lo, d.hi,
                                                       d.label, S, g_start, slo, shi, first)
    return first, n_groups, g_start[:n_groups], slo[:n_groups], shi[:n_groups], dst_sorted


def _capacity(buf: np.ndarray) -> int:
    """Room for the transition lines, without counting them: the header's count (then the
    columns come out at their exact size, with no copy; a file with more lines than its header
    says is refused by the numpy tokenizer anyway), at most one per 7 bytes (the shortest
    line, ``0 0 0 1``, has 7 and a newline)."""
    limit = len(buf) // 7 + 2
    for text in buf[:1 << 16].tobytes().split(b"\n")[:-1]:
        fields = text.split()
        if fields and not fields[0].startswith(b"#"):
            if len(fields) == 3 and fields[2].isdigit() and len(fields[2]) <= 18:
                return min(int(fields[2]), limit)
            break
    return limit


def row_hashes(row_ptr: np.ndarray, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray
               ) -> np.ndarray:
    """(R,) uint64 hash of each row's ``(cols, lo bits, hi bits)`` and length (compiled)."""
    out = np.empty(len(row_ptr) - 1, np.uint64)
    _kernels()["row_hash"](row_ptr, cols, lo.view(np.uint64), hi.view(np.uint64), out)
    return out


# ---------------------------------------------------------------------------------------------
# The compiled kernels. Plain Python functions, compiled on first use (numba stays unimported
# for everything else); numba.njit(cache=True) keeps the machine code on disk. Every uint64
# operand is a np.uint64 constant: numba turns uint64 (op) int64 into float64.
# ---------------------------------------------------------------------------------------------

_M32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_ONE = np.uint64(1)
_ZERO = np.uint64(0)
_TWO52 = np.uint64(1 << 52)
_TWO53 = np.uint64(1 << 53)
_TEN = np.uint64(10)
_POW10 = np.array([10.0 ** k for k in range(23)])  # exact doubles
_POW2 = np.array([2.0 ** k for k in range(-1074, 972)])  # exact doubles
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_GOLD = np.uint64(0x9E3779B97F4A7C15)
_FNV = np.uint64(0x100000001B3)
_FNV0 = np.uint64(0xCBF29CE484222325)


def _mul64_py(a, b):  # pragma: no cover - compiled
    """(hi, lo) of the exact 128-bit product of two uint64."""
    a0, a1 = a & _M32, a >> _S32
    b0, b1 = b & _M32, b >> _S32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _S32) + (p01 & _M32) + (p10 & _M32)  # < 3 * 2**32
    return p11 + (p01 >> _S32) + (p10 >> _S32) + (mid >> _S32), (p00 & _M32) | (mid << _S32)


def _round53_py(top, mid, low, t):  # pragma: no cover - compiled
    """Round the integer ``top * 2**(t - 10) + mid * 2**(t - 74) + low * 2**(t - 138)``, whose
    ``top`` has bit 62 or 63 as its leading bit, to 53 significant bits, ties to even: ``(k,
    t')`` with the result ``k * 2**t'``, ``2**52 <= k < 2**53``."""
    if top >> np.uint64(63):
        drop = np.uint64(11)
        t += 1
    else:
        drop = np.uint64(10)
    k = top >> drop
    rem = top & ((_ONE << drop) - _ONE)
    half = _ONE << (drop - _ONE)
    if rem > half or (rem == half and ((mid | low) != _ZERO or (k & _ONE) == _ONE)):
        k += _ONE
        if k == _TWO53:
            k = _TWO52
            t += 1
    return k, t


def _to_double_py(m, e):  # pragma: no cover - compiled
    """``(value, ok)``: ``m * 10**e`` (uint64, int) correctly rounded, or ok False (then the
    caller uses ``float()``)."""
    if m == _ZERO:
        return 0.0, True
    if m <= _TWO53 and -22 <= e <= 22:
        if e >= 0:
            return np.float64(m) * _POW10[e], True
        return np.float64(m) / _POW10[-e], True
    if e < E_MIN or e > E_MAX:
        return 0.0, False
    w = m
    z = 0
    for step in (32, 16, 8, 4, 2, 1):
        if w < (_ONE << np.uint64(64 - step)):
            w <<= np.uint64(step)
            z += step
    i = e - E_MIN
    p_hi, p_lo, p_s = _P_HI, _P_LO, _P_S
    # First the top 128 bits: X / 2**64 lies in [H, H + w), H = w * P_hi.
    b1, b0 = _mul64(w, p_hi[i])
    k1, t1 = _round53(b1, b0, _ZERO, 138)
    u0 = b0 + w
    k2, t2 = _round53(b1 + (_ONE if u0 < b0 else _ZERO), u0, _ZERO, 138)
    if k1 != k2 or t1 != t2:  # near a boundary: all 192 bits, X in [L, L + w)
        a1, a0 = _mul64(w, p_lo[i])
        mid = b0 + a1
        top = b1 + (_ONE if mid < b0 else _ZERO)  # L = (top, mid, a0) < 2**192
        k1, t1 = _round53(top, mid, a0, 138)
        u0 = a0 + w  # U = L + w
        umid = mid + (_ONE if u0 < a0 else _ZERO)
        utop = top + (_ONE if (u0 < a0 and umid == _ZERO) else _ZERO)
        if utop < top:
            return 0.0, False
        k2, t2 = _round53(utop, umid, u0, 138)
        if k1 != k2 or t1 != t2:
            return 0.0, False
    exp2 = t1 - p_s[i] - z
    if exp2 < -1074 or exp2 > 971:  # subnormal or overflow: float()
        return 0.0, False
    return np.float64(k1) * _POW2[exp2 + 1074], True  # exact: a normal double


def _number_py(buf, i, B):  # pragma: no cover - compiled
    """Read ``digits[.digits][(e|E)[+|-]digits]`` from ``buf[i]`` on: ``(next, m, e, exact)``
    with the value ``m * 10**e`` (``next = -1``: not a number). ``exact`` False: more than 19
    significant digits or a long exponent (the caller reads the text with ``float()``)."""
    start = i
    m = _ZERO
    while i < B and 48 <= buf[i] <= 57:  # at most 19 digits fit: checked below
        m = m * _TEN + np.uint64(buf[i] - 48)
        i += 1
    n_digits = i - start
    scale = 0
    if i < B and buf[i] == 46:  # '.'
        i += 1
        f0 = i
        while i < B and 48 <= buf[i] <= 57:
            m = m * _TEN + np.uint64(buf[i] - 48)
            i += 1
        scale = f0 - i
        n_digits += i - f0
    if n_digits == 0:
        return -1, m, 0, False
    exact = True
    if n_digits > 19:  # leading zeros do not count: read the significant digits again
        m, scale, exact = _long_significand(buf, start, i)
    e = 0
    if i < B and (buf[i] == 101 or buf[i] == 69):  # 'e' / 'E'
        i += 1
        sign = 1
        if i < B and (buf[i] == 43 or buf[i] == 45):
            sign = -1 if buf[i] == 45 else 1
            i += 1
        e0 = i
        while i < B and 48 <= buf[i] <= 57:
            if i - e0 < 6:
                e = e * 10 + (buf[i] - 48)
            i += 1
        if i == e0:
            return -1, m, 0, False
        exact = exact and i - e0 <= 5
        e *= sign
    return i, m, e + scale, exact


def _long_significand_py(buf, a, b):  # pragma: no cover - compiled
    """``(m, scale, exact)`` of the digits ``buf[a:b]`` (one optional '.'), skipping leading
    zeros; ``exact`` False beyond 19 significant digits."""
    m = _ZERO
    digits = 0
    scale = 0
    point = False
    for j in range(a, b):
        c = buf[j]
        if c == 46:
            point = True
            continue
        if digits or c != 48:
            digits += 1
            if digits <= 19:
                m = m * _TEN + np.uint64(c - 48)
                if point:
                    scale -= 1
            elif not point:
                scale += 1
        elif point:
            scale -= 1
    return m, scale, digits <= 19


def _redo_py(redo, n_redo, a, b, slot):  # pragma: no cover - compiled
    """Append ``(a, b, slot)`` to the list of numbers left to ``float()``."""
    if n_redo == redo.shape[0]:
        bigger = np.empty((2 * n_redo, 3), np.int64)
        bigger[:n_redo] = redo
        redo = bigger
    redo[n_redo, 0] = a
    redo[n_redo, 1] = b
    redo[n_redo, 2] = slot
    return redo, n_redo + 1


def _row_hash_py(row_ptr, cols, lo_bits, hi_bits, out):  # pragma: no cover - compiled
    for r in range(len(row_ptr) - 1):
        h = np.uint64(row_ptr[r + 1] - row_ptr[r]) * _GOLD
        for j in range(row_ptr[r], row_ptr[r + 1]):
            h = (h ^ np.uint64(cols[j])) * _MIX1
            h = (h ^ lo_bits[j]) * _MIX2
            h = (h ^ hi_bits[j] ^ (h >> _S32)) * _MIX1
        out[r] = h ^ (h >> np.uint64(29))


def _group_check_py(src, ch, dst, lo, hi, label, S, g_start, slo, shi, first):  # pragma: no cover
    """The checks of :func:`.prism_read._group_checks` in one pass (same definitions); writes
    ``first`` (index of the first failing line of each check, T if none), the choice starts
    ``g_start`` and the per-choice sums ``slo, shi``. Returns ``(n_groups, dst_sorted)``."""
    T = src.shape[0]
    for q in range(first.shape[0]):
        first[q] = T
    g = -1
    dst_sorted = True
    g_label = 0
    prev_g_src = -1
    prev_g_ch = 0
    for i in range(T):
        s, c, d = src[i], ch[i], dst[i]
        if (s >= S or s < 0) and first[0] == T:
            first[0] = i
        if (d >= S or d < 0) and first[1] == T:
            first[1] = i
        new_src = i == 0 or s != src[i - 1]
        down = i > 0 and (s < src[i - 1] or (not new_src and c < ch[i - 1]))
        if down and first[2] == T:
            first[2] = i
        if new_src or c != ch[i - 1]:
            g += 1
            g_start[g] = i
            expect = prev_g_ch + 1 if (g > 0 and s == prev_g_src) else 0
            if c != expect and not down and first[3] == T:
                first[3] = i
            prev_g_src, prev_g_ch = s, c
            g_label = label[i]
            slo[g] = 0.0
            shi[g] = 0.0
        elif d <= dst[i - 1]:
            dst_sorted = False
        if label[i] != g_label and first[4] == T:
            first[4] = i
        a, b = lo[i], hi[i]
        if (not (np.isfinite(a) and np.isfinite(b)) or a < 0 or b > 1 or a > b) \
                and first[5] == T:
            first[5] = i
        slo[g] += a
        shi[g] += b
    return g + 1, dst_sorted


def _label_hash_py(buf, a, b):  # pragma: no cover - compiled
    h = _FNV0
    for j in range(a, b):
        h = (h ^ np.uint64(buf[j])) * _FNV
    return h


def _blanks_py(buf, i, B):  # pragma: no cover - compiled
    """Position after the blanks that must separate two fields at ``i``, or -1 when there are
    none or the line ends there."""
    if i >= B or buf[i] == 10 or buf[i] > 32:
        return -1
    while i < B and buf[i] <= 32 and buf[i] != 10:
        i += 1
    if i >= B or buf[i] == 10:
        return -1
    return i


def _scan_py(buf, start, end, n0, limit, lineno0, have_header, src, ch, dst, lo, hi, label,
             line, header):  # pragma: no cover - compiled
    """Fill the columns from the lines of ``buf[start:end]`` (whole lines), writing slots
    ``n0, n0 + 1, ...`` below ``limit``; the first line is number ``lineno0 + 1``, and unless
    ``have_header`` the first line that is neither blank nor a comment is the header. Returns
    ``(n, n_labels, label_start, label_len, n_redo, redo)`` with ``n`` the slot after the last
    one written and label codes of this range's own table; ``n = -1``: give up (the numpy
    tokenizer reads the file)."""
    B = end
    cap = src.shape[0]
    # Distinct labels (open addressing, grown at half load).
    lab_start = np.empty(16, np.int64)
    lab_len = np.empty(16, np.int64)
    lab_hash = np.empty(16, np.uint64)
    table = np.full(64, -1, np.int64)
    n_lab = 0
    prev_a, prev_len, prev_code = 0, -1, -1
    redo = np.empty((64, 3), np.int64)  # start, end, slot: n (lo) or cap + n (hi)
    n_redo = 0
    fail = (-1, 0, lab_start, lab_len, 0, redo)
    pos = start
    lineno = lineno0
    n = n0
    while pos < B:
        lineno += 1
        i = pos
        while i < B and buf[i] <= 32 and buf[i] != 10:
            i += 1
        if i >= B or buf[i] == 10:  # blank line
            pos = i + 1
            continue
        if buf[i] == 35:  # '#' comment (PRISM 4.10 writes '# Transitions (IMDP)')
            while i < B and buf[i] != 10:
                i += 1
            pos = i + 1
            continue
        for t in range(3):
            if t > 0:  # blanks between fields
                i = _blanks(buf, i, B)
                if i < 0:
                    return fail
            v = 0
            start = i
            while i < B and buf[i] > 32:
                c = buf[i]
                if c < 48 or c > 57 or i - start >= 18:  # at most 18 digits: no overflow
                    return fail
                v = v * 10 + (c - 48)
                i += 1
            if have_header:
                if n >= limit:
                    return fail
                if t == 0:
                    src[n] = v
                elif t == 1:
                    ch[n] = v
                else:
                    dst[n] = v
            else:
                header[t] = v
        if not have_header:
            while i < B and buf[i] <= 32 and buf[i] != 10:
                i += 1
            if i < B and buf[i] != 10:  # a fourth field
                return fail
            header[3] = lineno
            have_header = True
            pos = i + 1
            continue
        # The probability field: "[lo,hi]" or "p", followed by a blank.
        i = _blanks(buf, i, B)
        if i < 0:
            return fail
        if buf[i] == 91:  # '['
            a0 = i + 1
            a1, m, e, exact = _number(buf, a0, B)
            if a1 < 0 or a1 >= B or buf[a1] != 44:  # ','
                return fail
            b0 = a1 + 1
            b1, m2, e2, exact2 = _number(buf, b0, B)
            if b1 < 0 or b1 >= B or buf[b1] != 93:  # ']'
                return fail
            i = b1 + 1
        else:
            a0 = i
            a1, m, e, exact = _number(buf, a0, B)
            if a1 < 0:
                return fail
            b0, b1, m2, e2, exact2 = a0, a1, m, e, exact
            i = a1
        if i < B and buf[i] > 32:
            return fail
        value, ok = 0.0, False
        if exact:
            value, ok = _to_double(m, e)
        if not ok:
            redo, n_redo = _redo(redo, n_redo, a0, a1, n)
        lo[n] = value
        if b0 != a0:
            value, ok = 0.0, False
            if exact2:
                value, ok = _to_double(m2, e2)
        if not ok:
            redo, n_redo = _redo(redo, n_redo, b0, b1, cap + n)
        hi[n] = value
        # The optional label, then the end of the line.
        while i < B and buf[i] <= 32 and buf[i] != 10:
            i += 1
        la = i
        while i < B and buf[i] > 32:
            i += 1
        ln = i - la
        while i < B and buf[i] <= 32 and buf[i] != 10:
            i += 1
        if i < B and buf[i] != 10:  # a sixth field
            return fail
        same = ln == prev_len
        if same:
            for q in range(ln):
                if buf[la + q] != buf[prev_a + q]:
                    same = False
                    break
        if not same:
            h = _label_hash(buf, la, la + ln)
            mask = np.uint64(table.shape[0] - 1)
            slot = h & mask
            code = -1
            while table[slot] >= 0:
                c = table[slot]
                if lab_hash[c] == h and lab_len[c] == ln:
                    eq = True
                    for q in range(ln):
                        if buf[la + q] != buf[lab_start[c] + q]:
                            eq = False
                            break
                    if eq:
                        code = c
                        break
                slot = (slot + _ONE) & mask
            if code < 0:
                code = n_lab
                if n_lab == lab_start.shape[0]:
                    g_start = np.empty(2 * n_lab, np.int64)
                    g_len = np.empty(2 * n_lab, np.int64)
                    g_hash = np.empty(2 * n_lab, np.uint64)
                    g_start[:n_lab] = lab_start
                    g_len[:n_lab] = lab_len
                    g_hash[:n_lab] = lab_hash
                    lab_start, lab_len, lab_hash = g_start, g_len, g_hash
                lab_start[code] = la
                lab_len[code] = ln
                lab_hash[code] = h
                table[slot] = code
                n_lab += 1
                if 2 * n_lab > table.shape[0]:  # rehash into a table twice as large
                    table = np.full(2 * table.shape[0], -1, np.int64)
                    mask = np.uint64(table.shape[0] - 1)
                    for c in range(n_lab):
                        s2 = lab_hash[c] & mask
                        while table[s2] >= 0:
                            s2 = (s2 + _ONE) & mask
                        table[s2] = c
            prev_a, prev_len, prev_code = la, ln, code
        label[n] = prev_code
        line[n] = lineno
        n += 1
        pos = i + 1
    if not have_header:
        return fail
    return n, n_lab, lab_start, lab_len, n_redo, redo


def _count_py(buf, start, end):  # pragma: no cover - compiled
    """``(content, lines)`` of the whole lines in ``buf[start:end]``: lines that are neither
    blank nor a ``#`` comment, and all lines."""
    content = 0
    lines = 0
    at_start = True  # no character above a blank yet on this line
    for i in range(start, end):
        c = buf[i]
        if c == 10:
            lines += 1
            at_start = True
        elif at_start and c > 32:
            at_start = False
            if c != 35:
                content += 1
    return content, lines


_P_HI = _P_LO = _P_S = None  # the table, set in _kernels
_mul64 = _mul64_py  # replaced by their compiled versions in _kernels
_round53 = _round53_py
_to_double = _to_double_py
_number = _number_py
_long_significand = _long_significand_py
_redo = _redo_py
_label_hash = _label_hash_py
_blanks = _blanks_py


@functools.cache
def _kernels() -> dict:  # pragma: no cover - compiled
    """Compile the kernels (or load them from numba's on-disk cache). The helpers become
    module globals because the compiled callers look them up there."""
    import numba

    # error_model="numpy": no zero-division checks (10x faster here; no division can be by 0).
    jit = numba.njit(cache=True, nogil=True, error_model="numpy")
    g = globals()
    g["_P_HI"], g["_P_LO"], g["_P_S"] = pow10_table()  # frozen into the compiled code
    for name in ("_mul64", "_round53", "_to_double", "_long_significand", "_number", "_redo",
                 "_label_hash", "_blanks"):
        g[name] = jit(g[name + "_py"])
    return {"scan": jit(_scan_py), "count": jit(_count_py), "row_hash": jit(_row_hash_py),
            "group_check": jit(_group_check_py), "to_double": g["_to_double"]}
