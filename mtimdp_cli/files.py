"""Reading input files defensively: regular files only, sizes known before reading.

A FIFO or a device would block or never end, a directory named ``x.npy`` is not data; every
such case, and every OS error, is one :class:`~mtimdp_cli.errors.InputError` naming the path.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import InputError


def regular_file(path: str | Path, what: str = "file") -> int:
    """Check that ``path`` is an existing regular file (links followed); return its size.

    Raises
    ------
    InputError
        ``PATH: WHAT not found`` / ``is a directory`` / ``is not a regular file (a FIFO)`` /
        the OS error's text.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(path, f"{what} not found") from None
    except OSError as exc:
        raise InputError(path, exc.strerror or type(exc).__name__) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(path, f"{what} is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else \
            "a socket" if stat.S_ISSOCK(st.st_mode) else "a device"
        raise InputError(path, f"{what} is not a regular file ({kind}): only regular files "
                         "are read")
    return int(st.st_size)


def read_bytes(path: str | Path, what: str = "file") -> bytes:
    """The content of a regular file (see :func:`regular_file`); OS errors as InputError."""
    regular_file(path, what)
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise InputError(path, exc.strerror or type(exc).__name__) from None
