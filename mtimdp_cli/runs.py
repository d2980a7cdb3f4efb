"""The run folder: what ``build`` writes and later stages read.

``DIR/abstraction.npz`` (the iMDP), ``DIR/build.json`` (summary, grid, target sets, confidence,
timings), ``DIR/config.yaml`` (the effective config of the run, overrides included).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from .config import Config, load_config
from .errors import InputError
from .horizon import INF
from .imdp import CHECKSUM, IMDP
from .output import atomic_dir, read_json, write_json

if TYPE_CHECKING:  # the abstraction pulls in scipy: not needed to read a run
    from .abstraction import Abstraction

MODEL_FILE = "abstraction.npz"
BUILD_FILE = "build.json"
CONFIG_FILE = "config.yaml"


def save_build(ab: Abstraction, folder: str | Path, *, force: bool = False,
               extra: Callable[[Path], object] | None = None,
               seconds: dict[str, float] | None = None) -> Path:
    """Write a build to ``folder`` all at once, replacing an older run there.

    A folder that exists, is not empty and is not a run folder of ours is refused
    (:class:`~mtimdp_cli.output.OutputError`) unless ``force``. ``extra(tmp)`` may write more
    files into the new folder before it takes its place (the PRISM export of ``build``).
    ``build.json``'s timings add ``seconds`` (stages done elsewhere, e.g. an export to another
    folder) and the seconds of writing: ``export`` (``extra``) and ``save`` (the model file).
    """
    folder = Path(folder)
    seconds = dict(seconds or {})
    with atomic_dir(folder, force=force) as tmp:
        t0 = time.perf_counter()
        if extra is not None:
            extra(tmp)
            seconds["export"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        ab.imdp.save(tmp / MODEL_FILE)
        seconds["save"] = time.perf_counter() - t1
        write_json(tmp / BUILD_FILE, {**with_seconds(ab.summary(), seconds),
                                      MODEL_STAMP: model_stamp(tmp / MODEL_FILE)})
        (tmp / CONFIG_FILE).write_text(
            f"# effective config of this run (from {ab.config.source})\n"
            + yaml.safe_dump(ab.config.to_raw(), sort_keys=False))
    return folder


def with_seconds(summary: dict, seconds: dict[str, float]) -> dict:
    """``summary`` with more stages in its ``timings`` (``total`` their sum again)."""
    timings = {k: v for k, v in summary["timings"].items() if k != "total"}
    timings.update({k: round(v, 6) for k, v in seconds.items()})
    return {**summary, "timings": {**timings, "total": round(sum(timings.values()), 6)}}


@dataclass(frozen=True, eq=False)
class Run:
    """A build folder, loaded."""

    folder: Path
    imdp: IMDP
    build: dict
    config: Config


def load_run(folder: str | Path) -> Run:
    """A build folder, every file checked against the others: ``build.json`` must be the
    summary of this model (its ``model_checksum``, sizes and horizon) and of this config.

    Raises
    ------
    InputError
        A file is missing, malformed, or does not describe the same build as the others.
    ModelError
        ``abstraction.npz`` is damaged or not a model.
    """
    folder = Path(folder)
    for name in (MODEL_FILE, BUILD_FILE):
        if not (folder / name).is_file():
            raise InputError(folder, f"not a build folder: {name} is missing "
                             "(run `mtimdp build CONFIG --out DIR` first)")
    build = read_json(folder / BUILD_FILE)
    if not isinstance(build, dict):
        raise InputError(folder / BUILD_FILE, f"expected a JSON object, got "
                         f"{type(build).__name__}")
    config = load_config(folder / CONFIG_FILE)
    stamp = build.get(MODEL_STAMP)
    if stamp is not None and stamp != model_stamp(folder / MODEL_FILE):
        raise InputError(folder / MODEL_FILE, f"is not the model of this build (build.json's "
                         f"{MODEL_STAMP} {_short(stamp)} is another's): rebuild the folder")
    imdp = IMDP.load(folder / MODEL_FILE)
    check_build_summary(build, imdp, config, folder / BUILD_FILE)
    return Run(folder=folder, imdp=imdp, build=build, config=config)


#: The key of build.json that names its model file (see :func:`model_stamp`).
MODEL_STAMP = "model_checksum"


def model_stamp(path: str | Path) -> str | None:
    """A fingerprint of a saved model file: 16 hex digits of the SHA-256 of its checksum
    member (one 64-bit checksum per array, written by :meth:`IMDP.save`); None for a file
    without one (older versions). Reads only the zip directory and that member."""
    import hashlib
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            info = zf.getinfo(f"{CHECKSUM}.npy")
            if info.file_size > 1 << 20:
                return "oversized"
            return hashlib.sha256(zf.read(info)).hexdigest()[:16]
    except KeyError:
        return None
    except (OSError, zipfile.BadZipFile, ValueError):
        return "unreadable"


#: The lumped horizon's range in build.json (the config's horizon table: at most 100000 steps).
_MAX_HORIZON = 100000


def check_build_summary(build: dict, imdp: IMDP, config: Config, path: Path) -> None:
    """Refuse a ``build.json`` whose figures do not describe ``imdp`` built from ``config``:
    the fields later stages use (cells, sink state, states, horizon, lump, confidence figures,
    target sets) must have the right type, range and value. Older files may lack the fields
    newer versions added (``horizon``, ``lump``, ``sink_state``, ...); what is there is checked.

    Raises :class:`InputError` naming the file and the field.
    """
    N = math.prod(config.cells)

    def bad(name: str, want: str) -> InputError:
        return InputError(path, f"field '{name}': expected {want}, got {_short(build[name])}")

    def whole(name: str, want: int | None = None, lo: int = 0, hi: int | None = None) -> None:
        v = build[name]
        if isinstance(v, bool) or not isinstance(v, int) or v < lo or \
                (hi is not None and v > hi) or (want is not None and v != want):
            raise bad(name, f"{want} (the model's)" if want is not None else
                      f"an integer >= {lo}" + (f", <= {hi}" if hi is not None else ""))

    for name in ("name", "method", "cells", "alpha_union", "alpha_paper", "target_shapes",
                 "target_sets"):
        if name not in build:
            raise InputError(path, f"missing field '{name}' (not a build summary of mtimdp?)")
    if imdp.n_states != N + 1:
        raise InputError(path.parent / MODEL_FILE, f"has {imdp.n_states} states, the config's "
                         f"{' x '.join(map(str, config.cells))} cells and the sink {N + 1}")
    whole("cells", N)
    for name, want in (("sink_state", N), ("states", N + 1), ("lump", config.lump)):
        if name in build:
            whole(name, want)
    if "cells_per_axis" in build and build["cells_per_axis"] != list(config.cells):
        raise bad("cells_per_axis", f"{list(config.cells)} (the config's)")
    if "horizon" in build:  # None: infinite, as older files wrote it
        want = INF if config.spec.infinite else config.task_horizon.lumped
        if build["horizon"] not in (None, INF):
            whole("horizon", hi=_MAX_HORIZON)
        if (INF if build["horizon"] is None else build["horizon"]) != want:
            raise bad("horizon", f"{want} (the config's, in steps of the abstraction)")
    if build["method"] not in ("stp", "mtp"):
        raise bad("method", "stp or mtp")
    for name in ("alpha_union", "alpha_paper"):
        v = build[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v < 0 or (name == "alpha_union" and v > 1):
            raise bad(name, "a finite number >= 0" + (", <= 1" if name == "alpha_union" else ""))
    shapes = build["target_shapes"]
    if not isinstance(shapes, list) or not shapes or not all(
            isinstance(s, list) and len(s) == config.ndim and all(
                isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= c
                for k, c in zip(s, config.cells)) for s in shapes):
        raise bad("target_shapes", f"block shapes of {config.ndim} cell counts each, at most "
                  "the cells per axis")
    lattice = build.get("target_lattice")
    if lattice is not None and (not isinstance(lattice, list) or len(lattice) != config.ndim
                                or not all(isinstance(k, int) and not isinstance(k, bool)
                                           and 1 <= k <= c
                                           for k, c in zip(lattice, config.cells))):
        raise bad("target_lattice", f"{config.ndim} strides between 1 and the cells per axis")
    whole("target_sets")
    for name in ("name", "method", "guarantee"):
        if name in build and not isinstance(build[name], str):
            raise bad(name, "a string")


def _short(value: object, limit: int = 40) -> str:
    text = json.dumps(value) if not isinstance(value, float) else repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
