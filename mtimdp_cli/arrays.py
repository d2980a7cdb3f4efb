"""Small vectorized array helpers shared by several stages."""

from __future__ import annotations

import numpy as np


def ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Concatenate ``arange(s, s + l)`` for every pair ``(s, l)``, without a Python loop.

    Parameters
    ----------
    starts, lengths : (k,) int.

    Returns
    -------
    (sum(lengths),) int64.
    """
    lengths = np.asarray(lengths, np.int64)
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    offsets = np.cumsum(lengths) - lengths
    idx = np.arange(total, dtype=np.int64) - np.repeat(offsets, lengths)
    return idx + np.repeat(np.asarray(starts, np.int64), lengths)


def distance_to_boxes(x: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Euclidean distance of (k, n) points to the union of (b, 2, n) boxes (0 inside)."""
    if len(boxes) == 0:
        return np.full(len(x), np.inf)
    gap = np.maximum(np.maximum(boxes[None, :, 0] - x[:, None], x[:, None] - boxes[None, :, 1]),
                     0.0)
    return np.sqrt((gap**2).sum(-1)).min(axis=1)


def prefix_sums(a: np.ndarray) -> np.ndarray:
    """Running sums along every axis: ``out[i] = sum of a[j] over j <= i`` (per axis), the
    n-D summed-area table (or, from +-1 at box corners, the boxes' indicator counts)."""
    out = np.asarray(a)
    for ax in range(out.ndim):
        out = np.cumsum(out, axis=ax)
    return out
