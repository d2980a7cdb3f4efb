"""``mtimdp build``: a thin layer over :func:`mtimdp_cli.build_run.build_run`."""

from __future__ import annotations

from pathlib import Path

import click

from .group import (
    budget_of,
    cli,
    common_options,
    emit,
    force_option,
    memory_option,
    show_progress,
    warn,
)


@cli.command()
@click.argument("config", type=click.Path(path_type=Path))
@click.option("--method", type=click.Choice(["stp", "mtp"]), default=None,
              help="Single-target (every cell its own target) or multiple-target abstraction; "
                   "default: the config's `method`.")
@click.option("--out", "out", type=click.Path(path_type=Path), default=None,
              help="Run folder to write (default: runs/<name>-<method>). An existing folder is "
                   "replaced only if it is a run folder of mtimdp (or empty, or --force).")
@click.option("--prism/--no-prism", "prism", default=None,
              help="Write the PRISM explicit model (OUT/prism/), or not. Default: written when "
                   "its estimated size is at most 2 GiB and fits the free disk space, else "
                   "skipped with a note; --prism writes it whatever its size (refused when it "
                   "does not fit the free disk space).")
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
def build(config: Path, method: str | None, out: Path | None, prism: bool | None,
          prism_dir: Path | None, verify_geometry: int, force: bool, max_memory: str | None,
          quiet: bool, as_json: bool) -> None:
    """Build the interval MDP abstraction of CONFIG.

    Writes OUT/abstraction.npz (the iMDP), OUT/build.json (sizes, confidence, timings), the
    effective config and the PRISM files (OUT/prism/), all at once: a failed build leaves no
    partial folder and nothing outside OUT.
    """
    from ..abstraction import pilot_text
    from ..budget import human
    from ..build_run import build_run
    from ..solvers.prism_export import SCRIPT_NAME

    budget = budget_of(max_memory)
    s = build_run(config, out, method=method, prism=prism, prism_dir=prism_dir,
                  verify_geometry=verify_geometry, force=force,
                  progress=show_progress(quiet, as_json), budget=budget)
    s["warnings"] = [getattr(w, "cli", w) for w in s["warnings"]]  # remedies as flags
    warn(s["warnings"], quiet or as_json)
    where = (f"\nPRISM model: {Path(s['prism']) / SCRIPT_NAME} (about {human(s['prism_bytes'])})"
             if s["prism"] else "")
    p = s.get("paper")
    paper = (f"\npaper mode: {p['transitions']} transitions ({p['settings']['count']} count), "
             f"alpha {p['alpha']:.3g}") if p else ""
    n = s["geometry_checked_pairs"]
    checked = f"\ngeometry: {n} pairs re-decided by the reference, all agree" if n else ""
    pilot = f"\n{pilot_text(s)}" if pilot_text(s) else ""
    emit(s, as_json,
         f"{s['method'].upper()} abstraction of {s['name']}: {s['cells']} cells, "
         f"{s['state_actions']} state-actions, {s['transitions']} transitions, "
         f"{s['target_sets']} target sets, L_max {s['L_max']}{pilot}\n"
         f"confidence: alpha_union {s['alpha_union']:.3g} (union bound over {s['events']} "
         f"events), alpha_paper {s['alpha_paper']:.3g} (beta*N*M*L_max); "
         f"guarantee: {s['guarantee']}\n"
         f"time: {s['timings']['total']:.3f} s -> {s['out']}{where}{paper}{checked}", quiet)
