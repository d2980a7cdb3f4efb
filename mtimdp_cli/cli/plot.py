"""``mtimdp plot``."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import MtimdpError
from .group import cli, common_options, emit, warn
from .simulate import parse_x0

#: Figure formats (the files' extension); the same list as ``plot.FORMATS``, kept here so that
#: the CLI does not import the plotting stack to build its options.
FORMATS = ("png", "svg", "pdf")


@cli.command("plot")
@click.argument("folder", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for the figures (default: FOLDER).")
@click.option("--x0", "x0", multiple=True, metavar='"x1,x2"',
              help="Trajectory start (repeatable); default: a few cells spread over the bounds.")
@click.option("--seed", type=int, default=None,
              help="Seed of the trajectories' noise (default: the config's noise seed + 1000003).")
@click.option("--noise", "noise", default=None, metavar="config|file:PATH",
              help="Noise of the trajectories (default: the config's simulate.noise, else its "
                   "generator).")
@click.option("--k", "k", type=click.IntRange(min=0), default=0, show_default=True,
              help="Step of the heatmap's bound (the bound of the remaining K - k steps).")
@click.option("--axes", "axes", default=None, metavar="I,J",
              help="The two state axes the maps show, counted from 1 (default 1,2; e.g. 1,3 "
                   "for the positions x, y of a UAV); the others are sliced (--slice).")
@click.option("--slice", "slice_", default=None, metavar="V,W,...",
              help="For 3-D and more: the values of the axes not shown (x3, x4, ... by "
                   "default), in order, that the maps slice through (default: the middle cell "
                   "of each).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="png", show_default=True,
              help="File format (the files' extension).")
@common_options
def plot_cmd(folder: Path, out: Path | None, x0: tuple[str, ...], seed: int | None,
             noise: str | None, k: int, axes: str | None, slice_: str | None, fmt: str,
             quiet: bool, as_json: bool) -> None:
    """Draw FOLDER's controller: heatmap (certified lower bound per cell at step --k), gap
    (optimistic bound and gap to the certified one), partition (goal, unsafe, cells without
    action), for 2-D states trajectories (closed-loop samples over the heatmap), and, after
    `mtimdp simulate`, empirical (each start's rate against its certified bound). Goal and
    unsafe cells are outlined, a temporal task's regions drawn as named boxes; axis names come
    from the config's system.state_names; --axes chooses the two axes shown.
    Needs matplotlib: `make plot` in a clone (the same editable environment), or
    pip install 'mtimdp-cli[plot]'.
    """
    from ..output import atomic_files, read_json
    from ..pipeline import SIMULATION_FILE, load_controller, load_run_config, simulation_noise
    from ..plot import (
        View,
        parse_axes,
        plot_empirical,
        plot_gap,
        plot_heatmap,
        plot_layer_heatmaps,
        plot_partition,
        plot_trajectories,
        trajectory_starts,
    )
    from ..runs import load_run
    from ..simulation import fresh_seed, noise_source, true_system
    from ..solvers import bundled

    ctl = load_controller(folder)
    out = out or folder
    starts = parse_x0(x0, ctl.ndim) if x0 else None
    shown = parse_axes(axes, ctl.ndim) if axes is not None else None
    try:
        fixed = parse_x0((slice_,), ctl.ndim - 2)[0] if slice_ and ctl.ndim > 2 else None
    except MtimdpError as exc:  # parse_x0 speaks of --x0 and the state's dimension
        raise MtimdpError(str(exc).replace("--x0", "--slice", 1).replace(
            "(the state dimension)", "(the axes not shown)")) from None
    if k and ctl.stationary:
        raise MtimdpError(f"--k {k}: a stationary (infinite-horizon) controller has one bound")
    if k and k > ctl.horizon:
        raise MtimdpError(f"--k {k}: expected a step in 0..{ctl.horizon} (the horizon)")
    warnings: list[str] = []
    source = None
    cfg = None
    try:
        cfg = load_run_config(folder, ctl)
    except MtimdpError as exc:
        warnings.append(f"no axis names, no trajectories: {exc}")
    view = View(names=cfg.state_names if cfg is not None else None, fixed=fixed, axes=shown)
    if ctl.ndim == 2 and cfg is not None:
        try:
            source = noise_source(cfg, simulation_noise(cfg, noise) or "config")
            seed = fresh_seed(cfg) if seed is None else seed
            warnings += list(source.warnings)
        except MtimdpError as exc:
            if noise is not None or x0:  # asked for trajectories explicitly: an error
                raise
            warnings.append(f"no trajectories.{fmt}: {exc}")
    elif ctl.ndim != 2:
        warnings.append(f"no trajectories.{fmt}: the state has {ctl.ndim} dimensions (2-D only)")
    values = None
    if k:
        run = load_run(folder)
        values = bundled.solve(run.imdp, ctl.horizon - k, model=ctl.model).lower[:ctl.n_cells]
    sim_file = folder / SIMULATION_FILE
    out.mkdir(parents=True, exist_ok=True)
    with atomic_files(out) as tmp:
        written = [plot_heatmap(ctl, tmp / f"heatmap.{fmt}", values=values, k=k, view=view),
                   plot_gap(ctl, tmp / f"gap.{fmt}", view=view),
                   plot_partition(ctl, tmp / f"partition.{fmt}", view=view),
                   *plot_layer_heatmaps(ctl, tmp, fmt, view)]
        if source is not None:
            starts = trajectory_starts(ctl) if starts is None else starts
            truth = true_system(cfg, cfg.simulate.get("model", "nominal"), seed)
            written.append(plot_trajectories(ctl, source, starts, tmp / f"trajectories.{fmt}",
                                             seed=seed, view=view, system=truth))
        if sim_file.is_file():
            written.append(plot_empirical(read_json(sim_file), tmp / f"empirical.{fmt}"))
    paths = [str(out / p.name) for p in written]
    warn(warnings, quiet or as_json)
    emit({"folder": str(folder), "out": str(out), "files": paths}, as_json,
         "wrote " + ", ".join(paths), quiet)
