"""What every solver backend returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from operator import index

import numpy as np

from ..errors import ModelError

#: Policy entry for "no action" (goal, avoid, or a state without enabled choice).
NO_ACTION = -1


@dataclass(frozen=True, eq=False)
class Solution:
    """Finite-horizon reach-avoid values and policy of an interval model.

    Parameters
    ----------
    backend : str
        ``"bundled"``, ``"prism"`` or ``"storm"``.
    model : str
        ``"imdp"`` (interval hull of each choice) or ``"rmdp"`` (union of sub-region sets).
    horizon : int
        K, the number of steps.
    lower : (S,) float64
        Pessimistic value at time 0: max over policies, min over the model's distributions.
        This is the certified lower bound (with the abstraction's confidence).
    upper : (S,) float64
        Optimistic value at time 0 (max over policies and distributions) of the same model.
    policy : (K, S) int64 or None
        Action label chosen at time t = 0..K-1 (K - t steps left) by the pessimistic-optimal
        policy, ``NO_ACTION`` where there is none. ``None`` when the backend gives no policy.
    policy_source : str
        How the policy was obtained ("optimal", "greedy from backend values", "unavailable").
    timings : dict
        Seconds per stage.
    """

    backend: str
    model: str
    horizon: int
    lower: np.ndarray
    upper: np.ndarray
    policy: np.ndarray | None
    policy_source: str = "optimal"
    timings: dict = field(default_factory=dict)


def check_horizon(horizon: object) -> int:
    """The horizon K as an int >= 0 (every backend checks it the same way)."""
    try:
        K = index(horizon)
    except TypeError:
        raise ModelError(f"horizon must be an integer, got {horizon!r}") from None
    if K < 0:
        raise ModelError(f"horizon must be >= 0, got {K}")
    return K
