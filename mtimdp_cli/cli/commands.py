"""Import every command module so that they register on the group."""

from . import batch, build, compare, export, plot, run, simulate, solve, sweep  # noqa: F401
