"""Pure zonotope geometry: facet normals (and volume) of the zonotope a generator matrix spans.

No grid, system or target set here: :mod:`system` (the Pre coordinates of a wide B) and
:mod:`enabled_actions` (the cover test) both build on it.
"""

from __future__ import annotations

import itertools
from math import comb

import numpy as np


def zonotope_normals(gens: np.ndarray) -> np.ndarray:
    """Unit normals of the hyperplanes spanned by every n-1 of the columns of ``gens`` (n, g).

    These include every facet normal of the zonotope the columns generate.
    """
    n = gens.shape[0]
    if n == 1:
        return np.ones((1, 1))
    out = []
    for sub in itertools.combinations(range(gens.shape[1]), n - 1):
        M = gens[:, sub]
        nu = np.array([(-1) ** i * np.linalg.det(np.delete(M, i, axis=0)) for i in range(n)])
        norm = np.linalg.norm(nu)
        if norm > 1e-12 * max(1.0, np.abs(M).max()) ** (n - 1):
            nu = nu / norm
            k = np.flatnonzero(np.abs(nu) > 1e-15)[0]
            out.append(nu * np.sign(nu[k]))
    arr = np.unique(np.round(np.array(out), 15), axis=0)
    return arr


#: Generator subsets beyond which :func:`zonotope_volume` gives up (returns inf).
MAX_VOLUME_TERMS = 200_000


def zonotope_volume(gens: np.ndarray) -> float:
    """Volume of the zonotope ``{gens @ t : |t| <= 1}`` (gens (n, p)): ``2^n`` times the sum of
    ``|det|`` over every n columns; inf when there are more than ``MAX_VOLUME_TERMS``."""
    n, p = gens.shape
    if comb(p, n) > MAX_VOLUME_TERMS:
        return float("inf")
    subsets = np.array(list(itertools.combinations(range(p), n)), np.int64)
    dets = np.linalg.det(np.moveaxis(gens[:, subsets], 1, 0))  # (S, n, n)
    return float(2.0 ** n * np.abs(dets).sum())
