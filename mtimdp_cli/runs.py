"""The run folder: what ``build`` writes and later stages read.

``DIR/abstraction.npz`` (the iMDP), ``DIR/build.json`` (summary, grid, target sets, confidence,
timings), ``DIR/config.yaml`` (the effective config of the run, overrides included).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from .config import Config, load_config
from .errors import InputError
from .imdp import IMDP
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
        write_json(tmp / BUILD_FILE, with_seconds(ab.summary(), seconds))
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
    folder = Path(folder)
    for name in (MODEL_FILE, BUILD_FILE):
        if not (folder / name).is_file():
            raise InputError(folder, f"not a build folder: {name} is missing "
                             "(run `mtimdp build CONFIG --out DIR` first)")
    build = read_json(folder / BUILD_FILE)
    config = load_config(folder / CONFIG_FILE)
    return Run(folder=folder, imdp=IMDP.load(folder / MODEL_FILE), build=build, config=config)
