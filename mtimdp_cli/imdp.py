"""The interval MDP: one sparse model type shared by every stage after the abstraction.

Layout (CSR, all numpy arrays):

* states ``0 .. n_states-1``; a state's choices are ``state_ptr[s]:state_ptr[s+1]``;
* choice ``c`` carries an action label ``choice_action[c]`` (the target-set id in models built by
  this tool) and points at a *distribution row* ``choice_row[c]``;
* distribution row ``r`` lists successors ``cols[row_ptr[r]:row_ptr[r+1]]`` (strictly increasing)
  with interval bounds ``lo`` and ``hi``.

Several choices may share one row: on a uniform grid every choice that steers to the same
reference point has the same successor intervals (docs/design.md §2), so the pool of rows is much
smaller than the number of choices and solvers evaluate each row once per step.

For multiple-target abstractions the model may also keep, per choice, its sub-region rows
(``sub_ptr``/``sub_rows``: indices into the same row pool, one per sub-region l = 1..L_r).  The
choice's own row is then the interval hull ``[min_l lo_l, max_l hi_l]`` of those rows; solvers can
use either the hull ("imdp") or the exact union of the sub-region sets ("rmdp").

States in ``goal`` are absorbing with value 1, states in ``avoid`` absorbing with value 0; states
without a choice keep value 0 unless they are goal states.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import imdp_check, model_codec
from .arrays import ranges
from .errors import ModelError

#: Slack allowed on the feasibility checks ``sum lo <= 1 <= sum hi`` (floating-point rounding).
FEASIBILITY_TOL = 1e-9

#: Version 2 stores the entries encoded (:mod:`.model_codec`); version 1 files still load.
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)

#: Member of ``abstraction.npz`` with the checksum of every other member (sorted by name).
CHECKSUM = "checksum"

#: Entries checked at once by the hull invariant (bounds its temporaries).
CHECK_CHUNK = 4_000_000


@dataclass(frozen=True, eq=False)
class IMDP:
    """A finite interval MDP with a reach-avoid labelling.

    Parameters
    ----------
    state_ptr : (S+1,) int64
        Choices of state ``s`` are ``state_ptr[s]:state_ptr[s+1]``.
    choice_action : (C,) int64
        Action label of each choice; strictly increasing within a state.
    choice_row : (C,) int64
        Index of the distribution row of each choice.
    row_ptr : (R+1,) int64
        Successors of row ``r`` are ``row_ptr[r]:row_ptr[r+1]``.
    cols : (T,) int64
        Successor states, strictly increasing within a row.
    lo, hi : (T,) float64
        Interval bounds, ``0 <= lo <= hi <= 1``.
    goal, avoid : (S,) bool
        Reach-avoid labelling (absorbing states).
    sub_ptr : (C+1,) int64 or None
        Optional sub-region rows of each choice (multiple-target models).
    sub_rows : (sum L,) int64 or None
        Row indices of the sub-regions, ``sub_rows[sub_ptr[c]:sub_ptr[c+1]]``.
    """

    state_ptr: np.ndarray
    choice_action: np.ndarray
    choice_row: np.ndarray
    row_ptr: np.ndarray
    cols: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    goal: np.ndarray
    avoid: np.ndarray
    sub_ptr: np.ndarray | None = None
    sub_rows: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("state_ptr", "choice_action", "choice_row", "row_ptr", "cols"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), np.int64))
        for name in ("lo", "hi"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), np.float64))
        for name in ("goal", "avoid"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), bool))
        if (self.sub_ptr is None) != (self.sub_rows is None):
            raise ModelError("sub_ptr and sub_rows go together: give both or neither")
        if self.sub_ptr is not None:
            object.__setattr__(self, "sub_ptr", np.ascontiguousarray(self.sub_ptr, np.int64))
            object.__setattr__(self, "sub_rows", np.ascontiguousarray(self.sub_rows, np.int64))
        self._check()
        for name in _ARRAYS + ("sub_ptr", "sub_rows"):  # frozen means the arrays too
            arr = getattr(self, name)
            if arr is not None:
                if not arr.flags.owndata and arr.base is not None:
                    arr = arr.copy()
                    object.__setattr__(self, name, arr)
                arr.flags.writeable = False

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return len(self.state_ptr) - 1

    @property
    def n_choices(self) -> int:
        return len(self.choice_action)

    @property
    def n_rows(self) -> int:
        return len(self.row_ptr) - 1

    @property
    def row_lengths(self) -> np.ndarray:
        return np.diff(self.row_ptr)

    @property
    def n_transitions(self) -> int:
        """Number of (choice, successor) entries, as a PRISM ``.tra`` file would list them."""
        return int(self.row_lengths[self.choice_row].sum())

    @property
    def choice_state(self) -> np.ndarray:
        """(C,) state of each choice."""
        return np.repeat(np.arange(self.n_states), np.diff(self.state_ptr))

    @property
    def has_subregions(self) -> bool:
        return self.sub_ptr is not None

    def choice_entries(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Expand the shared rows into one entry per (choice, successor).

        Returns
        -------
        choice, col, lo, hi : (T_expanded,) arrays, sorted by choice then successor.
        """
        lengths = self.row_lengths[self.choice_row]
        choice = np.repeat(np.arange(self.n_choices), lengths)
        idx = ranges(self.row_ptr[self.choice_row], lengths)
        return choice, self.cols[idx], self.lo[idx], self.hi[idx]

    # -- invariants, checked once ---------------------------------------------------------------
    def _check(self) -> None:
        S, C, R, T = self.n_states, self.n_choices, self.n_rows, len(self.cols)
        if S < 1:
            raise ModelError("model has no state")
        _monotone("state_ptr", self.state_ptr, C)
        _monotone("row_ptr", self.row_ptr, T)
        for name, arr, size in (("choice_row", self.choice_row, C), ("lo", self.lo, T),
                                ("hi", self.hi, T), ("goal", self.goal, S),
                                ("avoid", self.avoid, S)):
            if arr.shape != (size,):
                raise ModelError(f"{name} has shape {arr.shape}, expected ({size},)")
        if C and (self.choice_row.min() < 0 or self.choice_row.max() >= R):
            raise ModelError("choice_row points outside the row pool")
        if self.sub_ptr is not None:  # before anything indexes with them
            problem = self._sub_structure_error()
            if problem is not None:
                raise ModelError(problem)
        with ThreadPoolExecutor(1) as pool:
            # Compiled (large models): the hull pass runs beside the entry pass when the
            # sub-region structure it indexes with is sound; errors are raised in order below.
            hulls = pool.submit(self._first_bad_hull) if (
                self.sub_ptr is not None and imdp_check.usable(T)
                and self._sub_structure_error() is None) else None
            self._check_entries(S, C, R, T, hulls)

    def _check_entries(self, S: int, C: int, R: int, T: int, hulls: Future | None) -> None:
        if imdp_check.usable(T):  # one compiled pass, no temporaries
            first, slo, shi = imdp_check.rows(self.row_ptr, self.cols, self.lo, self.hi, S)
            out_of_range, infinite, not_interval, not_increasing = first.tolist()
        else:
            out_of_range = T if not T or (self.cols.min() >= 0 and self.cols.max() < S) else 0
            infinite = T if np.all(np.isfinite(self.lo)) and np.all(np.isfinite(self.hi)) else 0
            not_interval = T
            if infinite == T and T and (self.lo.min() < 0 or self.hi.max() > 1
                                        or np.any(self.lo > self.hi)):
                not_interval = int(np.flatnonzero((self.lo < 0) | (self.hi > 1)
                                                  | (self.lo > self.hi))[0])
            row_of_entry = np.repeat(np.arange(R), self.row_lengths)
            not_increasing = T
            if T > 1 and np.any((row_of_entry[1:] == row_of_entry[:-1])
                                & (self.cols[1:] <= self.cols[:-1])):
                not_increasing = 0
            slo = np.bincount(row_of_entry, self.lo, minlength=R)
            shi = np.bincount(row_of_entry, self.hi, minlength=R)
        if out_of_range < T:
            raise ModelError("a successor index lies outside 0..n_states-1")
        if infinite < T:
            raise ModelError("interval bounds must be finite")
        if not_interval < T:
            bad = not_interval
            raise ModelError(f"entry {bad}: bounds [{self.lo[bad]}, {self.hi[bad]}] are not "
                             "an interval inside [0, 1]")
        if not_increasing < T:
            raise ModelError("successors of a row must be strictly increasing")
        # Feasibility: a row is a non-empty set of distributions iff sum lo <= 1 <= sum hi.
        used = np.zeros(R, bool)
        used[self.choice_row] = True
        if self.sub_rows is not None:
            used[self.sub_rows] = True
        bad = used & ((slo > 1 + FEASIBILITY_TOL) | (shi < 1 - FEASIBILITY_TOL))
        if np.any(bad):
            r = int(np.flatnonzero(bad)[0])
            raise ModelError(f"row {r} is infeasible: sum of lower bounds {slo[r]:.12g}, "
                             f"sum of upper bounds {shi[r]:.12g} (need sum lo <= 1 <= sum hi)")
        if C:
            cs = self.choice_state
            same = cs[1:] == cs[:-1]
            if np.any(same & (self.choice_action[1:] <= self.choice_action[:-1])):
                raise ModelError("action labels must be strictly increasing within a state")
        if self.sub_ptr is not None:
            problem = self._sub_structure_error()
            if problem is not None:
                raise ModelError(problem)
            bad = hulls.result() if hulls is not None else self._first_bad_hull()
            if bad is not None:
                raise ModelError(f"row {bad[0]} does not contain its sub-region row {bad[1]} "
                                 "(the choice's row must be the interval hull of its "
                                 "sub-regions)")

    def _sub_structure_error(self) -> str | None:
        """The first problem of ``sub_ptr`` / ``sub_rows`` as pointers, or None."""
        ptr, C, R = self.sub_ptr, self.n_choices, self.n_rows
        if ptr.ndim != 1 or len(ptr) < 1 or ptr[0] != 0 or ptr[-1] != len(self.sub_rows) \
                or np.any(np.diff(ptr) < 0):
            return f"sub_ptr must start at 0, never decrease and end at {len(self.sub_rows)}"
        if len(ptr) != C + 1:
            return "sub_ptr must have one entry per choice plus one"
        if np.any(np.diff(ptr) < 1):
            return "every choice needs at least one sub-region row"
        if len(self.sub_rows) and (self.sub_rows.min() < 0 or self.sub_rows.max() >= R):
            return "sub_rows points outside the row pool"
        return None

    def _first_bad_hull(self) -> tuple[int, int] | None:
        """Every sub-region set must lie inside its choice's row: then the hull ("imdp") model
        contains the exact ("rmdp") one, and its value is never above it (soundness of both).

        Row ``s`` lies inside hull row ``h`` iff every successor of ``s`` is a successor of
        ``h`` with ``lo_h <= lo_s`` and ``hi_s <= hi_h``, and every successor of ``h`` that
        ``s`` does not list has ``lo_h = 0``. Checked once per distinct pair; returns the first
        failing pair ``(h, s)`` in that order, or None. Needs sound pointers only (any bounds:
        it runs beside the entry checks)."""
        R = self.n_rows
        hull = np.repeat(self.choice_row, np.diff(self.sub_ptr))
        keep = hull != self.sub_rows
        if R < 1 << 31:  # one int64 key per pair sorts faster than rows of two
            key = np.unique(hull[keep] * R + self.sub_rows[keep])
            pairs = np.ascontiguousarray(np.stack([key // R, key % R], 1))
        else:  # pragma: no cover - beyond 2**31 pooled rows
            pairs = np.unique(np.stack([hull[keep], self.sub_rows[keep]], 1), axis=0)
        if imdp_check.usable(len(self.cols)):
            bad = imdp_check.first_bad_pair(self.row_ptr, self.cols, self.lo, self.hi, pairs)
        else:
            lens = self.row_lengths
            size = np.cumsum(lens[pairs[:, 0]] + lens[pairs[:, 1]])
            cuts = np.searchsorted(size, np.arange(CHECK_CHUNK, size[-1] + CHECK_CHUNK,
                                                   CHECK_CHUNK), side="right") \
                if len(pairs) else []
            bad = -1
            for a, b in zip(np.r_[0, cuts[:-1]] if len(pairs) else [], cuts):
                if b > a:  # chunks of pairs bound the temporaries on fine grids
                    bad = self._first_bad_pair(pairs[a:b])
                    if bad >= 0:
                        bad += int(a)
                        break
        return tuple(pairs[bad].tolist()) if bad >= 0 else None

    def _first_bad_pair(self, pairs: np.ndarray) -> int:
        """Index in ``pairs`` of the first failing pair (-1 if none), with numpy."""
        S, lens = self.n_states, self.row_lengths
        h_idx = ranges(self.row_ptr[pairs[:, 0]], lens[pairs[:, 0]])
        s_idx = ranges(self.row_ptr[pairs[:, 1]], lens[pairs[:, 1]])
        h_pair = np.repeat(np.arange(len(pairs)), lens[pairs[:, 0]])
        s_pair = np.repeat(np.arange(len(pairs)), lens[pairs[:, 1]])
        h_key = h_pair * S + self.cols[h_idx]
        s_key = s_pair * S + self.cols[s_idx]
        pos = np.minimum(np.searchsorted(h_key, s_key), len(h_key) - 1)
        found = h_key[pos] == s_key
        inside = found & (self.lo[h_idx[pos]] <= self.lo[s_idx]) & \
            (self.hi[h_idx[pos]] >= self.hi[s_idx])
        listed = np.zeros(len(h_key), bool)
        listed[pos[found]] = True
        failing = np.concatenate([s_pair[~inside], h_pair[~listed & (self.lo[h_idx] > 0)]])
        return int(failing.min()) if len(failing) else -1

    # -- persistence ----------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the model to one ``.npz`` file (deterministic bytes for equal models), with
        the entries encoded by :func:`.model_codec.encode` (exact, about 5x smaller)."""
        arrays = model_codec.encode({name: getattr(self, name) for name in _ARRAYS})
        if self.sub_ptr is not None:
            arrays["sub_ptr"] = self.sub_ptr
            arrays["sub_rows"] = self.sub_rows
        arrays["format_version"] = np.array(FORMAT_VERSION)
        names = sorted(arrays)
        with ThreadPoolExecutor(1) as pool:  # the checksums while the arrays are written
            sums = [pool.submit(imdp_check.checksum, n, arrays[n]) for n in names]
            save_npz(path, arrays, last=(CHECKSUM, lambda: np.array(
                [f.result() for f in sums], np.uint64)))

    @classmethod
    def load(cls, path: str | Path) -> IMDP:
        """Read a model written by :meth:`save` (or any ``.npz`` with its arrays); every
        invariant is checked again, as for any model."""
        data = read_npz(path)
        version = int(data["format_version"]) if "format_version" in data else None
        if version not in READABLE_VERSIONS:
            raise ModelError(f"{path}: model format version {version}, "
                             f"this mtimdp reads versions 1 to {FORMAT_VERSION}")
        data = model_codec.decode(data, str(path))
        missing = next((name for name in _ARRAYS if name not in data), None)
        if missing is not None:
            raise ModelError(f"{path}: {missing} is missing")
        kwargs = {name: data[name] for name in _ARRAYS}
        if "sub_ptr" in data:
            kwargs["sub_ptr"] = data["sub_ptr"]
            kwargs["sub_rows"] = data["sub_rows"]
        try:
            return cls(**kwargs)
        except ModelError as exc:  # the message names the file it came from
            raise ModelError(f"{path}: {exc}") from None

    def same_as(self, other: IMDP) -> bool:
        """Exact equality of every array (used by round-trip tests)."""
        names = list(_ARRAYS) + ["sub_ptr", "sub_rows"]
        for name in names:
            a, b = getattr(self, name), getattr(other, name)
            if (a is None) != (b is None):
                return False
            if a is not None and not (a.shape == b.shape and np.array_equal(a, b)):
                return False
        return True


_ARRAYS = ("state_ptr", "choice_action", "choice_row", "row_ptr", "cols", "lo", "hi",
           "goal", "avoid")


def save_npz(path: str | Path, arrays: dict[str, np.ndarray], last: tuple | None = None
             ) -> None:
    """``np.savez`` (uncompressed) with fixed zip timestamps, so equal inputs give equal bytes.

    Members in name order, then ``last = (name, make)`` if given (``make()`` gives the array,
    called once the others are written). Each array's bytes go to the zip as they are, with no
    intermediate copy (``np.lib.format.write_array`` copies a zip member through 16 MB chunks).
    Uncompressed by measurement (benchmarks/README.md): at 200x200 zlib took about a third of
    the build, storing is several times faster to write and to read; ``np.load`` reads both.
    """
    import zipfile

    path = Path(path)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as zf:
        items = [(name, lambda name=name: arrays[name]) for name in sorted(arrays)]
        for name, make in items + ([last] if last is not None else []):
            arr = np.asanyarray(make())
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_STORED
            # Members over 2 GiB need zip64 headers, which zipfile must know of beforehand.
            with zf.open(info, "w", force_zip64=arr.nbytes > (1 << 30)) as fh:
                if arr.dtype.hasobject or not arr.flags.c_contiguous:
                    np.lib.format.write_array(fh, arr, allow_pickle=False)
                    continue
                np.lib.format.write_array_header_1_0(
                    fh, np.lib.format.header_data_from_array_1_0(arr))
                fh.write(memoryview(arr.reshape(-1)).cast("B"))


def read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file, each read straight into an array of its own.

    Stored (uncompressed) members of plain dtype, as :func:`save_npz` writes them, are read
    with one ``np.fromfile`` each at their offset in the file (``np.load`` copies every array
    twice through the zip reader, and hands out views that the model would copy once more).
    A damaged file is refused: the arrays must match the ``checksum`` member that
    :meth:`IMDP.save` writes (:func:`.imdp_check.checksum`), or, in files without it, each
    member's CRC-32 in the zip directory. Anything else (compressed members of earlier
    versions, object or Fortran-order arrays) goes through ``np.load``, which checks the
    CRC-32.
    """
    import zipfile
    import zlib

    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (OSError, zipfile.BadZipFile) as exc:
        raise ModelError(f"{path}: not a model file ({exc})") from None
    out: dict[str, np.ndarray] = {}
    crc: dict[str, tuple[int, int]] = {}  # name -> (computed, recorded), checked if needed
    sums: dict[str, Future] = {}  # each member's checksum, computed while the next is read
    has_sum = any(info.filename == f"{CHECKSUM}.npy" for info in infos)
    with open(path, "rb") as fh, ThreadPoolExecutor(1) as pool:
        for info in infos:
            member = _read_member(fh, info) if info.compress_type == zipfile.ZIP_STORED \
                else None
            if member is None:
                break
            body, header = member
            name = info.filename.removesuffix(".npy")
            out[name] = body
            crc[name] = (info.CRC, header)
            if has_sum and name != CHECKSUM:
                sums[name] = pool.submit(imdp_check.checksum, name, body)  # numba: no GIL
        else:
            if "format_version" in out and out["format_version"].tolist() not in READABLE_VERSIONS:
                out.pop(CHECKSUM, None)
                return out  # refused by the caller, whatever else it holds
            if CHECKSUM in out and out[CHECKSUM].dtype == np.uint64:
                names = sorted(n for n in out if n != CHECKSUM)
                want = out.pop(CHECKSUM).tolist()
                got = [sums[n].result() for n in names]
                if len(want) != len(got) or want != got:
                    bad = next((n for n, a, b in zip(names, got, want) if a != b), CHECKSUM)
                    raise ModelError(f"{path}: {bad} is damaged (checksum mismatch)")
                return out
            for name, (recorded, header) in crc.items():  # files without the checksum
                if zlib.crc32(memoryview(out[name]).cast("B"), zlib.crc32(header)) != recorded:
                    raise ModelError(f"{path}: {name} is damaged (CRC-32 mismatch)")
            return out
    _check_members(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files if name != CHECKSUM}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise ModelError(f"{path}: not a model file ({exc})") from None


def _check_members(path: Path) -> None:
    """Refuse, before ``np.load`` allocates anything, a member that is not a ``.npy`` array of
    plain values or whose header claims more elements than the member holds."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                name = info.filename.removesuffix(".npy")
                with zf.open(info) as fh:
                    try:
                        version = np.lib.format.read_magic(fh)
                        read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                                       else np.lib.format.read_array_header_2_0)
                        shape, _, dtype = read_header(fh)
                    except ValueError as exc:
                        raise ModelError(f"{path}: {name} is not a .npy array ({exc})") from None
                    if dtype.hasobject:
                        raise ModelError(f"{path}: {name} is an array of Python objects (not a "
                                         "model file of mtimdp)")
                    header = fh.tell()
                count = math.prod(shape)
                if header + count * dtype.itemsize != info.file_size:
                    raise ModelError(f"{path}: {name}: header says {count} elements of "
                                     f"{dtype.itemsize} bytes, the member holds "
                                     f"{info.file_size - header} bytes")
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ModelError(f"{path}: not a model file ({exc})") from None


def _read_member(fh, info) -> tuple[np.ndarray, bytes] | None:
    """``(array, npy header bytes)`` of a stored ``.npy`` member, or None if it is not a plain
    C-order array."""
    fh.seek(info.header_offset)
    local = fh.read(30)
    if len(local) < 30 or local[:4] != b"PK\x03\x04":
        return None
    start = info.header_offset + 30 + int.from_bytes(local[26:28], "little") \
        + int.from_bytes(local[28:30], "little")
    fh.seek(start)
    try:
        version = np.lib.format.read_magic(fh)
        read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                       else np.lib.format.read_array_header_2_0)
        shape, fortran, dtype = read_header(fh)
    except ValueError:
        return None
    if dtype.hasobject or fortran or len(shape) > 1:
        return None
    end = fh.tell()
    count = math.prod(shape)  # Python integers: a huge shape cannot wrap around
    if end - start + count * dtype.itemsize != info.file_size:
        return None
    body = np.fromfile(fh, dtype=dtype, count=count)
    if len(body) != count:
        return None
    fh.seek(start)
    header = fh.read(end - start)
    return (body if shape else body.reshape(())), header


def _monotone(name: str, ptr: np.ndarray, total: int) -> None:
    if ptr.ndim != 1 or len(ptr) < 1 or ptr[0] != 0 or ptr[-1] != total or np.any(np.diff(ptr) < 0):
        raise ModelError(f"{name} must start at 0, never decrease and end at {total}")


def from_entries(n_states: int, choice_state: np.ndarray, choice_action: np.ndarray,
                 entry_choice: np.ndarray, entry_col: np.ndarray, entry_lo: np.ndarray,
                 entry_hi: np.ndarray, goal: np.ndarray, avoid: np.ndarray) -> IMDP:
    """Build a model with one row per choice from flat entry arrays.

    Choices must be sorted by state then action; entries sorted by choice then successor.
    """
    choice_state = np.asarray(choice_state, np.int64)
    C = len(choice_state)
    state_ptr = np.zeros(n_states + 1, np.int64)
    np.cumsum(np.bincount(choice_state, minlength=n_states), out=state_ptr[1:])
    row_ptr = np.zeros(C + 1, np.int64)
    np.cumsum(np.bincount(np.asarray(entry_choice, np.int64), minlength=C), out=row_ptr[1:])
    return IMDP(state_ptr=state_ptr, choice_action=choice_action, choice_row=np.arange(C),
                row_ptr=row_ptr, cols=entry_col, lo=entry_lo, hi=entry_hi, goal=goal,
                avoid=avoid)
