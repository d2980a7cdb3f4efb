"""The ``mtimdp`` command: a thin layer over the library (the group in :mod:`.group`, every
command registered by importing :mod:`.commands`)."""

from __future__ import annotations

from . import commands  # noqa: F401  (registers the commands on the group)
from .group import UserError, cli, common_options, emit

__all__ = ["UserError", "cli", "common_options", "emit", "main"]


def main() -> None:
    cli(prog_name="mtimdp")
