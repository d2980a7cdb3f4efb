"""Import every command module so that they register on the group."""

from . import build, compare, export, plot, simulate, solve  # noqa: F401
