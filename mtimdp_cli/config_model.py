"""The grid and the (lumped) linear system a config describes: what the abstraction is built on,
and what :mod:`budget` estimates before building it."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .lumping import lumped_system
from .partition import Grid
from .system import LinearSystem

if TYPE_CHECKING:
    from .config import Config


def system_of(config: Config) -> LinearSystem:
    """The model the abstraction is built on: the T-step (lumped) system, T = ``config.lump``
    (the config's own system when T = 1)."""
    if config.lump == 1:
        return LinearSystem(A=config.A, B=config.B, q=config.q, u_lower=config.u_lower,
                            u_upper=config.u_upper)
    return lumped_system(config.A, config.B, config.q, config.u_lower, config.u_upper,
                         config.lump)


def grid_of(config: Config) -> Grid:
    return Grid(lower=config.domain_lower, upper=config.domain_upper, cells=config.cells)
