"""The horizon of a task: a number of steps, or infinite, in one value object.

A config counts time steps (``horizon: 16``); a lumped abstraction (``system.lump`` T) takes
T time steps per step, so the iMDP, the solvers, the policy and ``--horizon`` count *lumped*
steps (``16 / 2 = 8``). :class:`Horizon` is made once from the config and knows both; every file
writes it the same way (:meth:`Horizon.fields`): ``horizon`` (the abstraction's steps, or
``"inf"``), ``horizon_steps`` (time steps), ``horizon_lumped`` and ``lump``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .errors import ModelError

#: How an infinite horizon is written in every file.
INF = "inf"


@dataclass(frozen=True)
class Horizon:
    """``lumped`` steps of the abstraction (None: infinite), each ``lump`` time steps.

    Parameters
    ----------
    lumped : int >= 0 or None
    lump : int >= 1
    """

    lumped: int | None
    lump: int = 1

    def __post_init__(self) -> None:
        if self.lumped is not None and (isinstance(self.lumped, bool) or
                                        not isinstance(self.lumped, int) or self.lumped < 0):
            raise ModelError(f"horizon must be an integer >= 0 or inf, got {self.lumped!r}")
        if isinstance(self.lump, bool) or not isinstance(self.lump, int) or self.lump < 1:
            raise ModelError(f"lump must be an integer >= 1, got {self.lump!r}")

    @classmethod
    def from_steps(cls, steps: int | float | None, lump: int = 1) -> Horizon:
        """From time steps (a multiple of ``lump``), or ``None`` / ``math.inf``."""
        if steps is None or steps == math.inf:
            return cls(None, lump)
        if steps % lump:
            raise ModelError(f"horizon {steps} is not a multiple of lump {lump}")
        return cls(int(steps) // lump, lump)

    @classmethod
    def read(cls, value: Any, lump: Any = 1, stationary: bool = False) -> Horizon:
        """The lumped horizon as files write it: an integer or ``"inf"``; older files wrote
        ``None`` (build.json) or ``0`` with ``stationary`` (controller.json) for infinity."""
        lump = 1 if lump is None else lump
        if value is None or value == INF or stationary:
            return cls(None, lump)
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        return cls(value, lump)

    @property
    def infinite(self) -> bool:
        return self.lumped is None

    @property
    def steps(self) -> int | None:
        """Time steps (``lumped * lump``), None when infinite."""
        return None if self.lumped is None else self.lumped * self.lump

    def with_lumped(self, lumped: int | None) -> Horizon:
        """The same lump with another number of abstraction steps (``--horizon``)."""
        return Horizon(lumped, self.lump)

    def json(self) -> int | str:
        """``horizon`` as every file writes it."""
        return INF if self.lumped is None else self.lumped

    def fields(self) -> dict[str, Any]:
        """The horizon keys of build.json / solution.json."""
        steps = INF if self.lumped is None else self.steps
        return {"lump": self.lump, "horizon_lumped": self.json(), "horizon_steps": steps}

    def __str__(self) -> str:
        if self.lumped is None:
            return "K = inf"
        if self.lump == 1:
            return f"K = {self.lumped}"
        return f"K = {self.lumped} lumped steps ({self.steps} time steps)"
