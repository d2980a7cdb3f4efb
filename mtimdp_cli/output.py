"""Writing results: all-or-nothing folders that never replace what is not ours, deterministic JSON.

A run folder is replaced whole only when it is one this tool wrote (it holds our ``build.json``),
when it is empty, or when the caller forces it. Temporary folders carry the host and process id
in their names (``.NAME.mtimdp-tmp-HOST-PID-XXXX``): one left behind by a killed process
(``kill -9``) is removed by the next write beside it, once that process is gone.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import socket
import tempfile
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, option

#: Keys that mark a ``build.json`` as written by mtimdp (see :func:`is_run_folder`).
BUILD_KEYS = frozenset({"name", "method", "cells", "state_actions", "alpha_union", "guarantee"})
_TEMP = re.compile(r"\.mtimdp-(?:tmp|old)-(?P<host>[A-Za-z0-9_]*)-(?P<pid>\d+)-")


class OutputError(InputError):
    """An output folder cannot be written (foreign folder, read-only, broken link, ...)."""


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname())[:40]


def _temp_prefix(kind: str, name: str) -> str:
    return f".{name}.mtimdp-{kind}-{_host()}-{os.getpid()}-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists, owned by someone else
        return True
    return True


def clean_stale(parent: Path, name: str | None = None) -> list[Path]:
    """Remove temporary folders in ``parent`` left by dead mtimdp processes of this host.

    ``name`` limits it to the temporaries of ``parent/name``. Returns what was removed.
    """
    removed = []
    host = _host()
    try:
        entries = list(parent.iterdir())
    except OSError:
        return removed
    for p in entries:
        if not p.name.startswith("."):
            continue
        m = _TEMP.search(p.name)
        if m is None or m.group("host") != host or _alive(int(m.group("pid"))):
            continue
        if name is not None and not p.name.startswith(f".{name}.mtimdp-"):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def is_run_folder(path: Path) -> bool:
    """``path`` holds a ``build.json`` written by mtimdp."""
    f = path / "build.json"
    try:
        if not f.is_file() or f.stat().st_size > 64 << 20:
            return False
        data = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and BUILD_KEYS <= set(data)


def resolve_out(path: str | Path) -> Path:
    """The folder a run is written to: a symbolic link is followed (the link stays, its target
    is written), a broken one is an error."""
    path = Path(path)
    if path.is_symlink():
        target = Path(os.path.realpath(path))
        if not target.exists():
            raise OutputError(path, f"is a broken symbolic link (to {os.readlink(path)}): "
                              f"remove it or give {option('out')}")
        return target
    return path


#: Left beside the files mtimdp writes into a folder that is not a run folder of its own (the
#: reports of ``batch`` and ``sweep``, the results of ``solve FILE.tra``, PRISM and DRN
#: exports), so that a later run knows those files are its own to replace.
REPORTS_MARK = ".mtimdp-reports"
_MARK_TEXT = "files of mtimdp: reports, solve results, exports\n"


def check_reports(paths: Iterable[str | Path], force: bool = False,
                  folder: str = "out") -> None:
    """Refuse early (before any work) to overwrite report files this tool did not write.

    A report file is ours when :data:`REPORTS_MARK` stands beside it (see
    :func:`write_reports_marked`); ``folder`` is the :func:`~mtimdp_cli.errors.option` the
    refusal names for choosing another place.

    Raises
    ------
    OutputError
        A file in ``paths`` exists without the marker beside it (unless ``force``), or its
        folder is a file.
    """
    for p in map(Path, paths):
        _parent_is_folder(p.parent, p.parent)
        if force or not (p.exists() or p.is_symlink()) or (p.parent / REPORTS_MARK).is_file():
            continue
        raise OutputError(p, "exists and was not written by mtimdp: refusing to overwrite it; "
                          f"choose {option(folder)}, or {option('force')} to overwrite it")


def write_reports_marked(folder: Path, files: dict[str, str]) -> None:
    """Write the report files ``{name: text}`` into ``folder`` atomically, with the marker."""
    with marked_files(folder) as tmp:
        for name, text in files.items():
            (tmp / name).write_text(text, encoding="utf-8")


@contextmanager
def marked_files(folder: str | Path) -> Iterator[Path]:
    """:func:`atomic_files` with :data:`REPORTS_MARK` among the files: a later run may replace
    them (check first with :func:`check_reports`, before the work)."""
    with atomic_files(folder) as tmp:
        yield tmp
        (tmp / REPORTS_MARK).write_text(_MARK_TEXT)


def check_replaceable(path: str | Path, force: bool = False) -> Path:
    """Refuse early (before any work) to replace a folder that is not ours.

    Returns the resolved folder (see :func:`resolve_out`).

    Raises
    ------
    OutputError
        ``path`` is a file, a broken link, or a non-empty folder without our ``build.json``
        (unless ``force``).
    """
    given = Path(path)
    path = resolve_out(given)
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise OutputError(given, "exists and is not a folder")
        try:
            empty = not any(p for p in path.iterdir())
        except OSError as exc:
            raise os_error(exc, given) from None
        if not (force or empty or is_run_folder(path)):
            raise OutputError(given, "exists and is not a run folder of mtimdp (no build.json "
                              "of ours): refusing to replace it; choose "
                              f"{option('out')}, or {option('force')} to replace it")
    return path


def short_path(path: object, limit: int = 160) -> str:
    """A path for a one-line message: a very long one is shortened in the middle."""
    text = str(path)
    if len(text) <= limit:
        return text
    return f"{text[:60]}...{text[-60:]} ({len(text)} characters)"


def os_error(exc: OSError, path: object = None) -> OutputError:
    """An OS error as one line naming the path: ``PATH: Permission denied``."""
    where = path if path is not None else (exc.filename or "?")
    text = exc.strerror or errno.errorcode.get(exc.errno or 0, "")
    if not text:  # numpy's short write: "N requested and M written", no errno
        detail = str(exc)
        text = f"{detail}: no space left on the device?" if re.fullmatch(
            r"\d+ requested and \d+ written", detail) else detail or type(exc).__name__
    return OutputError(short_path(where), text)


def _parent_is_folder(given: Path, parent: Path) -> None:
    for p in (parent, *parent.parents):
        if p.exists():
            if not p.is_dir():
                raise OutputError(short_path(given), f"{short_path(p)} is not a folder")
            return


@contextmanager
def sigterm_exits() -> Iterator[None]:
    """Inside the block SIGTERM raises ``SystemExit(143)`` (128 + SIGTERM, the status of a
    process it ends), so the cleanup of the ``with`` blocks runs as on Ctrl-C and no staging
    folder is left behind. Only in the main thread and only over the default action (a handler
    of the caller's, or SIGTERM ignored, stays); the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def _exit(signum: int, frame: object) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, _exit)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextmanager
def atomic_dir(path: str | Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success it replaces ``path`` whole.

    ``path`` must be absent, empty, one of our run folders, or ``force`` is set (see
    :func:`check_replaceable`); a symbolic link is followed and stays a link. On an exception
    (SIGTERM included, see :func:`sigterm_exits`) the temporary folder is removed and ``path``
    is left as it was; an OS error becomes an :class:`OutputError` naming the path.
    """
    given = Path(path)
    path = check_replaceable(given, force)
    _parent_is_folder(given, path.parent)
    with sigterm_exits():
        yield from _atomic_dir(given, path, force)


def _atomic_dir(given: Path, path: Path, force: bool) -> Iterator[Path]:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        clean_stale(path.parent, path.name)
        tmp = Path(tempfile.mkdtemp(prefix=_temp_prefix("tmp", path.name), dir=path.parent))
        tmp.chmod(0o755)
    except OSError as exc:
        raise os_error(exc, given) from None
    try:
        yield tmp
        check_replaceable(given, force)  # nothing foreign appeared there meanwhile
        old = None
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=_temp_prefix("old", path.name), dir=path.parent))
            os.replace(path, old / "x")
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise os_error(exc, given) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@contextmanager
def atomic_files(folder: str | Path) -> Iterator[Path]:
    """Yield a temporary folder; on success each file in it is moved into ``folder``.

    OS errors (a read-only folder, a name too long) become one :class:`OutputError` naming
    ``folder``; nothing is left behind (SIGTERM included, see :func:`sigterm_exits`).
    """
    folder = Path(folder)
    _parent_is_folder(folder, folder)
    with sigterm_exits():
        yield from _atomic_files(folder)


def _atomic_files(folder: Path) -> Iterator[Path]:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        clean_stale(folder, "partial")
        tmp = Path(tempfile.mkdtemp(prefix=_temp_prefix("tmp", "partial"), dir=folder))
    except OSError as exc:
        raise os_error(exc, folder) from None
    try:
        yield tmp
        for f in sorted(tmp.iterdir()):
            os.replace(f, folder / f.name)
    except OSError as exc:
        raise os_error(exc, folder) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def to_jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        if x.dtype.kind in "biuf":  # tolist() gives Python scalars: nothing left to convert
            return x.tolist()
        return to_jsonable(x.tolist())
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    return x


def json_text(data: Any) -> str:
    """JSON text indented like ``json.dumps(indent=2)``, except that a list of plain values
    stays on one line. Python's C encoder does not indent, so per-state lists of a large model
    (``lower``, ``upper``) would go through its pure-Python encoder otherwise: 0.2 s for two
    lists of 50,001 floats, against 0.02 s."""
    return _json(to_jsonable(data), "") + "\n"


def _json(x: Any, pad: str) -> str:
    inner = pad + "  "
    if isinstance(x, dict) and x:
        return "{\n" + ",\n".join(f"{inner}{json.dumps(k)}: {_json(v, inner)}"
                                   for k, v in x.items()) + f"\n{pad}}}"
    if isinstance(x, list) and any(isinstance(v, (dict, list)) for v in x):
        return "[\n" + ",\n".join(inner + _json(v, inner) for v in x) + f"\n{pad}]"
    return json.dumps(x)


def write_json(path: str | Path, data: Any) -> None:
    Path(path).write_text(json_text(data))


def read_json(path: str | Path) -> Any:
    """The JSON contents of a file mtimdp wrote; anything else (unreadable, not UTF-8, not
    JSON, nested beyond the parser's recursion limit) is one :class:`InputError` naming the
    file (and the line)."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(short_path(path), f"cannot read it: {exc.strerror or type(exc).__name__}"
                         ) from None
    except UnicodeDecodeError as exc:
        raise InputError(short_path(path), f"not valid JSON (byte 0x{exc.object[exc.start]:02x} "
                         f"at offset {exc.start} is not UTF-8)") from None
    except json.JSONDecodeError as exc:
        raise InputError(short_path(path), f"not valid JSON ({exc.msg})", line=exc.lineno
                         ) from None
    except RecursionError:
        raise InputError(short_path(path), "not valid JSON for mtimdp (nested deeper than the "
                         "parser can follow)") from None
