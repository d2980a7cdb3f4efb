"""Shipping a run folder with a task's record, for a cluster without a shared file system: the
worker packs the folder it ran in as a gzipped tar archive, the caller unpacks it where the run
folder belongs (atomically, with the archive's own names only)."""

from __future__ import annotations

import io
import tarfile
from pathlib import Path

from .output import atomic_dir


def _pack(folder: Path) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for path in sorted(folder.iterdir()):
            tar.add(path, arcname=path.name)
    return buf.getvalue()


def _unpack(data: bytes, folder: Path, force: bool = False) -> None:
    with atomic_dir(folder, force) as tmp, \
            tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        if hasattr(tarfile, "data_filter"):
            tar.extractall(tmp, filter="data")
        else:  # pragma: no cover - Python without extraction filters
            tar.extractall(tmp)  # noqa: S202 - archives we made ourselves
