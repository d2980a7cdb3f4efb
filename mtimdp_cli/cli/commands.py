"""Import every command module so that they register on the group."""

from . import build, compare, plot, simulate  # noqa: F401
