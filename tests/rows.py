"""Helpers shared by the solver tests."""

from __future__ import annotations


def hull_row(rows: list[dict[int, tuple[float, float]]]) -> dict[int, tuple[float, float]]:
    """Interval hull: a successor missing from a sub-region row gets lower bound 0 from it."""
    succ = sorted(set().union(*rows))
    return {j: (min(r[j][0] if j in r else 0.0 for r in rows),
                max(r[j][1] for r in rows if j in r)) for j in succ}
