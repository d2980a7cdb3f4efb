"""``mtimdp plot``."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import MtimdpError
from .main import cli, common_options, emit, warn
from .simulate import parse_x0


@cli.command("plot")
@click.argument("folder", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for the PNG files (default: FOLDER).")
@click.option("--x0", "x0", multiple=True, metavar='"x1,x2"',
              help="Trajectory start (repeatable); default: a few cells spread over the bounds.")
@click.option("--seed", type=int, default=None,
              help="Seed of the trajectories' noise (default: the config's noise seed + 1000003).")
@click.option("--noise", "noise", default=None, metavar="config|file:PATH",
              help="Noise of the trajectories (default: the config's generator).")
@common_options
def plot_cmd(folder: Path, out: Path | None, x0: tuple[str, ...], seed: int | None,
             noise: str | None, quiet: bool, as_json: bool) -> None:
    """Draw FOLDER's controller: heatmap.png (certified lower bound per cell), partition.png
    (goal, unsafe, cells without action) and, for 2-D states, trajectories.png (closed-loop
    samples over the heatmap). Needs matplotlib: pip install 'mtimdp-cli[plot]'.
    """
    from ..output import atomic_files
    from ..pipeline import load_controller, load_run_config
    from ..plot import (
        plot_heatmap,
        plot_layer_heatmaps,
        plot_partition,
        plot_trajectories,
        trajectory_starts,
    )
    from ..simulation import fresh_seed, noise_source

    ctl = load_controller(folder)
    out = out or folder
    starts = parse_x0(x0, ctl.ndim) if x0 else None
    warnings: list[str] = []
    source = None
    if ctl.ndim == 2:
        try:
            cfg = load_run_config(folder, ctl)
            source = noise_source(cfg, noise)
            seed = fresh_seed(cfg) if seed is None else seed
            warnings += list(source.warnings)
        except MtimdpError as exc:
            if noise is not None or x0:  # asked for trajectories explicitly: an error
                raise
            warnings.append(f"no trajectories.png: {exc}")
    else:
        warnings.append(f"no trajectories.png: the state has {ctl.ndim} dimensions (2-D only)")
    out.mkdir(parents=True, exist_ok=True)
    with atomic_files(out) as tmp:
        written = [plot_heatmap(ctl, tmp / "heatmap.png"),
                   plot_partition(ctl, tmp / "partition.png"), *plot_layer_heatmaps(ctl, tmp)]
        if source is not None:
            starts = trajectory_starts(ctl) if starts is None else starts
            written.append(plot_trajectories(ctl, source, starts, tmp / "trajectories.png",
                                             seed=seed))
    paths = [str(out / p.name) for p in written]
    warn(warnings, quiet or as_json)
    emit({"folder": str(folder), "out": str(out), "files": paths}, as_json,
         "wrote " + ", ".join(paths))
