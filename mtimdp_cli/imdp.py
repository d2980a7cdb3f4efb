"""The interval MDP: one sparse model type shared by every stage after the abstraction.

Layout (CSR, all numpy arrays):

* states ``0 .. n_states-1``; a state's choices are ``state_ptr[s]:state_ptr[s+1]``;
* choice ``c`` carries an action label ``choice_action[c]`` (the target-set id in models built by
  this tool) and points at a *distribution row* ``choice_row[c]``;
* distribution row ``r`` lists successors ``cols[row_ptr[r]:row_ptr[r+1]]`` (strictly increasing)
  with interval bounds ``lo`` and ``hi``.

Several choices may share one row: on a uniform grid every choice that steers to the same reference
point has the same successor intervals (DESIGN.md §2), so the pool of rows is much smaller than the
number of choices and solvers evaluate each row once per step.

For multiple-target abstractions the model may also keep, per choice, its sub-region rows
(``sub_ptr``/``sub_rows``: indices into the same row pool, one per sub-region l = 1..L_r).  The
choice's own row is then the interval hull ``[min_l lo_l, max_l hi_l]`` of those rows; solvers can
use either the hull ("imdp") or the exact union of the sub-region sets ("rmdp").

States in ``goal`` are absorbing with value 1, states in ``avoid`` absorbing with value 0; states
without a choice keep value 0 unless they are goal states.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arrays import ranges
from .errors import ModelError

#: Slack allowed on the feasibility checks ``sum lo <= 1 <= sum hi`` (floating-point rounding).
FEASIBILITY_TOL = 1e-9

FORMAT_VERSION = 1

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
        if T and (self.cols.min() < 0 or self.cols.max() >= S):
            raise ModelError("a successor index lies outside 0..n_states-1")
        if not (np.all(np.isfinite(self.lo)) and np.all(np.isfinite(self.hi))):
            raise ModelError("interval bounds must be finite")
        if T and (self.lo.min() < 0 or self.hi.max() > 1 or np.any(self.lo > self.hi)):
            bad = int(np.flatnonzero((self.lo < 0) | (self.hi > 1) | (self.lo > self.hi))[0])
            raise ModelError(f"entry {bad}: bounds [{self.lo[bad]}, {self.hi[bad]}] are not "
                             "an interval inside [0, 1]")
        row_of_entry = np.repeat(np.arange(R), self.row_lengths)
        if T > 1:
            same_row = row_of_entry[1:] == row_of_entry[:-1]
            if np.any(same_row & (self.cols[1:] <= self.cols[:-1])):
                raise ModelError("successors of a row must be strictly increasing")
        # Feasibility: a row is a non-empty set of distributions iff sum lo <= 1 <= sum hi.
        used = np.zeros(R, bool)
        used[self.choice_row] = True
        if self.sub_rows is not None:
            used[self.sub_rows] = True
        slo = np.bincount(row_of_entry, self.lo, minlength=R)
        shi = np.bincount(row_of_entry, self.hi, minlength=R)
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
            _monotone("sub_ptr", self.sub_ptr, len(self.sub_rows))
            if len(self.sub_ptr) != C + 1:
                raise ModelError("sub_ptr must have one entry per choice plus one")
            if np.any(np.diff(self.sub_ptr) < 1):
                raise ModelError("every choice needs at least one sub-region row")
            if len(self.sub_rows) and (self.sub_rows.min() < 0 or self.sub_rows.max() >= R):
                raise ModelError("sub_rows points outside the row pool")
            self._check_hulls()

    def _check_hulls(self) -> None:
        """Every sub-region set must lie inside its choice's row: then the hull ("imdp") model
        contains the exact ("rmdp") one, and its value is never above it (soundness of both)."""
        hull = np.repeat(self.choice_row, np.diff(self.sub_ptr))
        pairs = np.unique(np.stack([hull, self.sub_rows], 1)[hull != self.sub_rows], axis=0)
        lens = self.row_lengths
        size = np.cumsum(lens[pairs[:, 0]] + lens[pairs[:, 1]])
        cuts = np.searchsorted(size, np.arange(CHECK_CHUNK, size[-1] + CHECK_CHUNK, CHECK_CHUNK),
                               side="right") if len(pairs) else []
        for a, b in zip(np.r_[0, cuts[:-1]] if len(pairs) else [], cuts):
            if b > a:  # chunks of pairs bound the temporaries on fine grids
                self._check_hull_pairs(pairs[a:b])

    def _check_hull_pairs(self, pairs: np.ndarray) -> None:
        S, lens = self.n_states, self.row_lengths
        h_idx = ranges(self.row_ptr[pairs[:, 0]], lens[pairs[:, 0]])
        s_idx = ranges(self.row_ptr[pairs[:, 1]], lens[pairs[:, 1]])
        h_key = np.repeat(np.arange(len(pairs)), lens[pairs[:, 0]]) * S + self.cols[h_idx]
        s_key = np.repeat(np.arange(len(pairs)), lens[pairs[:, 1]]) * S + self.cols[s_idx]
        pos = np.minimum(np.searchsorted(h_key, s_key), len(h_key) - 1)
        found = h_key[pos] == s_key
        inside = found & (self.lo[h_idx[pos]] <= self.lo[s_idx]) & \
            (self.hi[h_idx[pos]] >= self.hi[s_idx])
        listed = np.zeros(len(h_key), bool)
        listed[pos[found]] = True
        if not inside.all() or np.any(~listed & (self.lo[h_idx] > 0)):
            bad = pairs[int(s_key[~inside][0] // S) if not inside.all() else
                        int(h_key[~listed & (self.lo[h_idx] > 0)][0] // S)]
            raise ModelError(f"row {bad[0]} does not contain its sub-region row {bad[1]} "
                             "(the choice's row must be the interval hull of its sub-regions)")

    # -- persistence ----------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the model to one ``.npz`` file (deterministic bytes for equal models)."""
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        if self.sub_ptr is not None:
            arrays["sub_ptr"] = self.sub_ptr
            arrays["sub_rows"] = self.sub_rows
        arrays["format_version"] = np.array(FORMAT_VERSION)
        save_npz(path, arrays)

    @classmethod
    def load(cls, path: str | Path) -> IMDP:
        with np.load(path, allow_pickle=False) as data:
            version = int(data["format_version"]) if "format_version" in data else None
            if version != FORMAT_VERSION:
                raise ModelError(f"{path}: model format version {version}, "
                                 f"this mtimdp reads version {FORMAT_VERSION}")
            kwargs = {name: data[name] for name in _ARRAYS}
            if "sub_ptr" in data:
                kwargs["sub_ptr"] = data["sub_ptr"]
                kwargs["sub_rows"] = data["sub_rows"]
        return cls(**kwargs)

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


def save_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez`` (uncompressed) with fixed zip timestamps, so equal inputs give equal bytes.

    Uncompressed by measurement (benchmarks/README.md): at 200x200 zlib took about a third of
    the build, storing is several times faster to write and to read; ``np.load`` reads both.
    """
    import zipfile

    path = Path(path)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            arr = np.asanyarray(arrays[name])
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_STORED
            # Members over 2 GiB need zip64 headers, which zipfile must know of beforehand.
            with zf.open(info, "w", force_zip64=arr.nbytes > (1 << 30)) as fh:
                np.lib.format.write_array(fh, arr, allow_pickle=False)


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
