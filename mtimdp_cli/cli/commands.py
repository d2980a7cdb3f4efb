"""Import every command module so that they register on the group."""

from . import (
    build,  # noqa: F401
    plot,  # noqa: F401
    simulate,  # noqa: F401
)
