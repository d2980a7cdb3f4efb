"""``mtimdp build``."""

from __future__ import annotations

import time
from pathlib import Path

import click

from ..errors import ModelError
from .main import (
    budget_of,
    cli,
    common_options,
    emit,
    force_option,
    memory_option,
    show_progress,
    warn,
)

#: The PRISM files' folder inside a run folder (unless --prism-dir says otherwise).
PRISM_SUBDIR = "prism"


@cli.command()
@click.argument("config", type=click.Path(path_type=Path))
@click.option("--method", type=click.Choice(["stp", "mtp"]), default=None,
              help="Single-target (every cell its own target) or multiple-target abstraction; "
                   "default: the config's `method`.")
@click.option("--out", "out", type=click.Path(path_type=Path), default=None,
              help="Run folder to write (default: runs/<name>-<method>). An existing folder is "
                   "replaced only if it is a run folder of mtimdp (or empty, or --force).")
@click.option("--prism/--no-prism", "prism", default=True, show_default=True,
              help="Also write the PRISM explicit model (OUT/prism/).")
@click.option("--prism-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write the PRISM folder <name>-<method>/ here instead of OUT/prism/ "
                   "(e.g. prism_models for the shipped configs); files of the same names "
                   "there are replaced only if mtimdp wrote them (or --force).")
@click.option("--verify-geometry", type=click.IntRange(min=0), default=0, metavar="N",
              help="Re-decide N enabled and N random (cell, target) pairs with the slow "
                   "reference geometry (shapely / LP) and fail on any disagreement.")
@force_option
@memory_option
@common_options
def build(config: Path, method: str | None, out: Path | None, prism: bool,
          prism_dir: Path | None, verify_geometry: int, force: bool, max_memory: str | None,
          quiet: bool, as_json: bool) -> None:
    """Build the interval MDP abstraction of CONFIG.

    Writes OUT/abstraction.npz (the iMDP), OUT/build.json (sizes, confidence, timings), the
    effective config and the PRISM files (OUT/prism/), all at once: a failed build leaves no
    partial folder and nothing outside OUT.
    """
    from ..abstraction import build_abstraction
    from ..config import load_config
    from ..output import check_replaceable, read_json
    from ..runs import BUILD_FILE, save_build
    from ..solvers.prism_export import SCRIPT_NAME, check_export_build, export_build

    budget = budget_of(max_memory)
    cfg = load_config(config)
    prism = prism and cfg.spec.is_default  # other tasks: `solve --backend` exports the product
    out = out or Path("runs") / f"{cfg.name}-{method or cfg.method}"
    check_replaceable(out, force)  # before the work, not after it
    if prism and prism_dir is not None:
        check_export_build(prism_dir, cfg.name, method or cfg.method, force)
    ab = build_abstraction(cfg, method, progress=show_progress(quiet, as_json), budget=budget)
    if verify_geometry:
        from ..geometry_check import verify_sample

        problems = verify_sample(ab, verify_geometry, cfg.seed)
        if problems:
            raise ModelError(f"geometry check: {len(problems)} disagreements with the reference, "
                             f"first: {problems[0]}")
    inside = prism and prism_dir is None
    K = cfg.lumped_horizon  # the abstraction's steps (lumped steps when system.lump > 1)
    # --prism-dir first: a folder that cannot be written then leaves no run folder behind.
    cells = tuple(int(c) for c in ab.grid.cells)
    t0 = time.perf_counter()
    exported = export_build(ab.imdp, cfg.name, ab.method, K, root=prism_dir, cells=cells,
                            force=force) if prism and prism_dir is not None else None
    save_build(ab, out, force=force, extra=(lambda tmp: export_build(
        ab.imdp, cfg.name, ab.method, K, folder=tmp / PRISM_SUBDIR, cells=cells))
        if inside else None, seconds={"export": time.perf_counter() - t0} if exported else None)
    prism_folder = exported.folder if exported else out / PRISM_SUBDIR if prism else None
    warn(ab.warnings(), quiet or as_json)
    s = read_json(out / BUILD_FILE)  # the summary with the seconds of writing it
    where = f"\nPRISM model: {prism_folder / SCRIPT_NAME}" if prism_folder else ""
    p = s.get("paper")
    paper = (f"\npaper mode: {p['transitions']} transitions ({p['settings']['count']} count), "
             f"alpha {p['alpha']:.3g}") if p else ""
    checked = f"\ngeometry: {2 * verify_geometry} pairs re-decided by the reference, all agree" \
        if verify_geometry else ""
    emit({**s, "out": str(out), "prism": str(prism_folder) if prism_folder else None,
          "geometry_checked_pairs": 2 * verify_geometry}, as_json,
         f"{s['method'].upper()} abstraction of {s['name']}: {s['cells']} cells, "
         f"{s['state_actions']} state-actions, {s['transitions']} transitions, "
         f"{s['target_sets']} target sets, L_max {s['L_max']}\n"
         f"confidence: alpha_union {s['alpha_union']:.3g} (union bound over {s['events']} "
         f"events), alpha_paper {s['alpha_paper']:.3g} (beta*N*M*L_max); "
         f"guarantee: {s['guarantee']}\n"
         f"time: {s['timings']['total']:.3f} s -> {out}{where}{paper}{checked}", quiet)
