"""Target sets: families of axis-aligned blocks of cells; one action per target set.

A family is a block shape ``s`` (cells per axis); its target sets are all blocks of that shape that
fit in the grid, numbered by their anchor (lowest corner) in C order. Singletons are the family
``(1, ..., 1)``: STP uses only them. Ids of all families are concatenated in order.

On fine grids the number of target sets per cell grows fast; ``lattice`` keeps only the blocks
whose anchor lies on a coarser lattice (every ``lattice[a]``-th cell along axis a), as peers do
with grids of target points. Fewer actions can only lower the certified bound, never void it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .partition import Grid


@dataclass(frozen=True, eq=False)
class TargetSets:
    """The cover of the partition by target sets.

    Parameters
    ----------
    grid : Grid
    shapes : tuple of (n,) int tuples, one per family.
    """

    grid: Grid
    shapes: tuple[tuple[int, ...], ...]
    lattice: tuple[int, ...] | None = None

    @property
    def stride(self) -> np.ndarray:
        """(n,) anchor spacing (1 = every cell)."""
        return np.asarray(self.lattice or (1,) * self.grid.ndim, np.int64)

    @classmethod
    def for_method(cls, grid: Grid, method: str, shapes, singletons: bool,
                   lattice: tuple[int, ...] | None = None) -> TargetSets:
        one = (1,) * grid.ndim
        if method == "stp":
            fams = [one]
        else:
            fams = ([one] if singletons else []) + [tuple(s) for s in shapes]
        unique = list(dict.fromkeys(fams))  # keep order, drop repeats
        for s in unique:
            if any(si > ci for si, ci in zip(s, grid.cells)):
                from .errors import ConfigError

                raise ConfigError("targets.shapes", f"blocks that fit in the grid {grid.cells}",
                                  list(s))
        return cls(grid=grid, shapes=tuple(unique),
                   lattice=tuple(lattice) if lattice is not None and any(v > 1 for v in lattice)
                   else None)

    def anchor_shape(self, f: int) -> tuple[int, ...]:
        """Number of anchors per axis of family ``f`` (on the lattice)."""
        return tuple(-(-(c - s + 1) // t) for c, s, t in zip(self.grid.cells, self.shapes[f],
                                                             self.stride))

    @property
    def family_offsets(self) -> np.ndarray:
        """(F+1,) first target id of each family (and the total count last)."""
        sizes = [int(np.prod(self.anchor_shape(f))) for f in range(len(self.shapes))]
        return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)

    @property
    def count(self) -> int:
        """M, the number of target sets."""
        return int(self.family_offsets[-1])

    def block_offsets(self, f: int) -> np.ndarray:
        """(m, n) cell offsets of a block of family ``f``, in increasing flat-index order."""
        return np.array(list(itertools.product(*[range(s) for s in self.shapes[f]])), np.int64)

    def ids(self, f: int, anchors: np.ndarray) -> np.ndarray:
        """(k, n) anchors of family ``f`` (on the lattice) -> (k,) target ids."""
        a = np.asarray(anchors, np.int64) // self.stride
        local = np.ravel_multi_index(tuple(a[:, i] for i in range(a.shape[1])),
                                     self.anchor_shape(f))
        return self.family_offsets[f] + local

    def members(self, ids: np.ndarray) -> np.ndarray:
        """(k,) target ids -> (k, m_max) member cells, lowest flat index first (the c* order),
        padded with -1 where a family's blocks are smaller than the largest."""
        ids = np.asarray(ids, np.int64)
        offs = self.family_offsets
        fam = np.searchsorted(offs, ids, side="right") - 1
        m_max = max(int(np.prod(s)) for s in self.shapes)
        out = np.full((len(ids), m_max), -1, np.int64)
        for f in np.unique(fam):  # few families; vectorized within each
            sel = np.flatnonzero(fam == f)
            anchors = np.stack(np.unravel_index(ids[sel] - offs[f], self.anchor_shape(f)),
                               -1) * self.stride
            cells = anchors[:, None, :] + self.block_offsets(f)[None]
            out[sel, : cells.shape[1]] = self.grid.flat_index(cells)
        return out
