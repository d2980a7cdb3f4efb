"""The run folder: what ``build`` writes and later stages read.

``DIR/abstraction.npz`` (the iMDP), ``DIR/build.json`` (summary, grid, target sets, confidence,
timings), ``DIR/config.yaml`` (the effective config of the run, overrides included).
"""

from __future__ import annotations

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
               extra: Callable[[Path], object] | None = None) -> Path:
    """Write a build to ``folder`` all at once, replacing an older run there.

    A folder that exists, is not empty and is not a run folder of ours is refused
    (:class:`~mtimdp_cli.output.OutputError`) unless ``force``. ``extra(tmp)`` may write more
    files into the new folder before it takes its place (the PRISM export of ``build``).
    """
    folder = Path(folder)
    with atomic_dir(folder, force=force) as tmp:
        if extra is not None:
            extra(tmp)
        ab.imdp.save(tmp / MODEL_FILE)
        write_json(tmp / BUILD_FILE, ab.summary())
        (tmp / CONFIG_FILE).write_text(
            f"# effective config of this run (from {ab.config.source})\n"
            + yaml.safe_dump(ab.config.to_raw(), sort_keys=False))
    return folder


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
