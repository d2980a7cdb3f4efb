"""``mtimdp compare``."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import ConfigError
from .group import cli, common_options, emit, show_progress


@cli.command()
@click.argument("methods", nargs=-1, required=True, type=click.Choice(["stp", "mtp"]))
@click.argument("config", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--partitions", default="11,15,18,20,22", show_default=True,
              help="Cells per axis to compare, comma-separated.")
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json", "markdown"]),
              default="table", show_default=True)
@click.option("--no-rmdp", is_flag=True,
              help="Skip the exact multiple-target model (only the paper's interval hull).")
@click.option("--gaussian-check", is_flag=True,
              help="Compare every entry with the true probability of the config's Gaussian "
                   "noise: entries whose lower bound exceeds it, and the largest excess.")
@common_options
def compare(methods: tuple[str, ...], config: Path, partitions: str, fmt: str, no_rmdp: bool,
            gaussian_check: bool, quiet: bool, as_json: bool) -> None:
    """Compare abstraction METHODS (stp, mtp) of CONFIG over several partitions.

    Reproduces the paper's Table I: per partition the transitions, time (build + solve),
    share of cells with a positive certified bound, mean bound and confidence; "--" where a
    method enables no action. All builds share the same noise samples. MTP is solved both as
    the paper's interval hull (MTP) and as the exact multiple-target model (MTP-RMDP).

    A config with a `paper:` section (configs/double_integrator_paper.yaml) is built in that
    paper mode, NOT covered by the guarantee, and printed beside the paper's own Table I values
    and the c* reading without the section.
    """
    from ..compare import compare as run_compare
    from ..compare import render
    from ..config import load_config

    cfg = load_config(config)
    try:
        sizes = tuple(int(p) for p in partitions.split(","))
    except ValueError:
        raise ConfigError("--partitions", "comma-separated whole numbers", partitions) from None
    if any(s < 1 for s in sizes):
        raise ConfigError("--partitions", "positive numbers of cells", partitions)
    methods = tuple(dict.fromkeys(methods))
    entries = run_compare(cfg, methods, sizes, rmdp=not no_rmdp,
                          progress=show_progress(quiet, as_json), gaussian_check=gaussian_check)
    result = {"config": str(config), "name": cfg.name, "methods": list(methods),
              "partitions": list(sizes), "entries": json.loads(render(entries, "json"))}
    emit(result, as_json, render(entries, fmt), quiet)
