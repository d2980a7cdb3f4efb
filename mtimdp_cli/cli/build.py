"""``mtimdp build``."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import ModelError
from ..solvers import EXPORT_ROOT
from .main import cli, common_options, emit, show_progress, warn


@cli.command()
@click.argument("config", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--method", type=click.Choice(["stp", "mtp"]), default=None,
              help="Single-target (every cell its own target) or multiple-target abstraction; "
                   "default: the config's `method`.")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run folder to write (default: runs/<name>-<method>).")
@click.option("--prism/--no-prism", "prism", default=True, show_default=True,
              help="Also write the PRISM explicit model (prism_models/<name>-<method>/).")
@click.option("--prism-dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path(EXPORT_ROOT), show_default=True, help="Where the PRISM folders go.")
@click.option("--verify-geometry", type=click.IntRange(min=0), default=0, metavar="N",
              help="Re-decide N enabled and N random (cell, target) pairs with the slow "
                   "reference geometry (shapely / LP) and fail on any disagreement.")
@common_options
def build(config: Path, method: str | None, out: Path | None, prism: bool, prism_dir: Path,
          verify_geometry: int, quiet: bool, as_json: bool) -> None:
    """Build the interval MDP abstraction of CONFIG.

    Writes OUT/abstraction.npz (the iMDP), OUT/build.json (sizes, confidence, timings) and
    the effective config, all at once: a failed build leaves no partial folder. Also exports
    the model for PRISM (skip with --no-prism on very large models).
    """
    from ..abstraction import build_abstraction
    from ..config import load_config
    from ..runs import save_build
    from ..solvers.prism_export import export_build

    cfg = load_config(config)
    ab = build_abstraction(cfg, method, progress=show_progress(quiet, as_json))
    out = out or Path("runs") / f"{cfg.name}-{ab.method}"
    if verify_geometry:
        from ..geometry_check import verify_sample

        problems = verify_sample(ab, verify_geometry, cfg.seed)
        if problems:
            raise ModelError(f"geometry check: {len(problems)} disagreements with the reference, "
                             f"first: {problems[0]}")
    save_build(ab, out)
    exported = export_build(ab.imdp, cfg.name, ab.method, cfg.horizon, root=prism_dir) \
        if prism else None
    warn(ab.warnings(), quiet or as_json)
    s = ab.summary()
    where = f"\nPRISM model: {exported.script}" if exported else ""
    checked = f"\ngeometry: {2 * verify_geometry} pairs re-decided by the reference, all agree" \
        if verify_geometry else ""
    emit({**s, "out": str(out), "prism": str(exported.folder) if exported else None,
          "geometry_checked_pairs": 2 * verify_geometry}, as_json,
         f"{s['method'].upper()} abstraction of {s['name']}: {s['cells']} cells, "
         f"{s['state_actions']} state-actions, {s['transitions']} transitions, "
         f"{s['target_sets']} target sets, L_max {s['L_max']}\n"
         f"confidence: alpha_union {s['alpha_union']:.3g} (union bound over {s['events']} "
         f"events), alpha_paper {s['alpha_paper']:.3g} (beta*N*M*L_max); "
         f"guarantee: {s['guarantee']}\n"
         f"time: {s['timings']['total']:.3f} s -> {out}{where}{checked}")
