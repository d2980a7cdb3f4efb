"""``mtimdp solve``: certified bounds and a policy for a run folder or a model file."""

from __future__ import annotations

from pathlib import Path

import click

from ..solvers import BACKENDS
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
@click.argument("target", type=click.Path(exists=True, path_type=Path))
@click.option("--backend", type=click.Choice(BACKENDS), default="bundled", show_default=True,
              help="bundled value iteration, real PRISM, or Storm (stormpy).")
@click.option("--horizon", "-K", type=click.IntRange(min=0, max=100_000_000), default=None,
              help="Steps K of the abstraction, in LUMPED steps when system.lump > 1 (a build "
                   "of 16 time steps with lump 2 has K = 8); default: the build's horizon. For "
                   "a model file: replaces the property's step bound (without --property: "
                   "the U<=K of the .pctl beside the file).")
@click.option("--property", "prop", default=None, metavar="TEXT|FILE",
              help="Model files: a property in PRISM's syntax, e.g. 'Pmaxmin=? [ F<=10 "
                   "\"goal\" ]', 'Pminmax=? [ !\"bad\" U \"done\" ]', 'Pmaxmin=? [ G<=5 "
                   "x<3 ]' (controller first, nature second; Pmax = Pmaxmin, Pmin = Pminmax), "
                   "or a .props/.pctl file of them. Default: --goal/--avoid within -K.")
@click.option("--tolerance", type=click.FloatRange(min=1e-15, max=0.5), default=None,
              help="Model files, unbounded properties: stop interval iteration when the lower "
                   "and upper sequences are this close (default 1e-6).")
@click.option("--model", type=click.Choice(["rmdp", "imdp"]), default=None,
              help="rmdp: exact multiple-target model (default when the model has "
                   "sub-regions); imdp: the interval hull (the paper's model).")
@click.option("--prism", "prism", default=None, metavar="PATH",
              help="PRISM executable (default: $MTIMDP_PRISM, then `prism` on PATH).")
@click.option("--javamaxmem", default=None, metavar="SIZE", help="PRISM's -javamaxmem, e.g. 4g.")
@click.option("--goal", default=None, help="Goal label of a model file (default goal).")
@click.option("--avoid", default=None,
              help="Label to avoid in a model file (default unsafe; 'none': nothing).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Result folder for a model file (default: <stem>-solution/ beside it). Its "
                   "solution.json and policy.npy are replaced only if mtimdp wrote them (or "
                   "--force).")
@force_option
@memory_option
@common_options
def solve(target: Path, backend: str, horizon: int | None, prop: str | None,
          tolerance: float | None, model: str | None,
          prism: str | None, javamaxmem: str | None, goal: str | None, avoid: str | None,
          out: Path | None, force: bool, max_memory: str | None, quiet: bool,
          as_json: bool) -> None:
    """Certified lower bounds (and optimistic upper values) and a policy for TARGET.

    TARGET is a run folder from `mtimdp build` (solves the config's task; writes
    solution.json, policy.npy and controller.json into it) or a model file: a PRISM explicit
    model NAME.tra with NAME.lab (and NAME.sta) beside it (MDP, IMDP, DTMC, IDTMC) or a Storm
    DRN NAME.drn, solved for --property.
    """
    from ..model_files import solve_file
    from ..pipeline import solve_run

    progress = show_progress(quiet, as_json)
    budget = budget_of(max_memory)
    if target.is_dir():  # a run folder (load_run says so if it is not one)
        if goal or avoid or out or force or prop:
            warn(["--property, --goal, --avoid, --out and --force apply to model files only: "
                  "ignored"], quiet)
        r = solve_run(target, backend=backend, horizon=horizon, model=model, prism=prism,
                      javamaxmem=javamaxmem, progress=progress, budget=budget)
        where, what = target, f"{r.get('name', target)} ({r.get('method', '?')})"
    else:
        if prop is not None and (goal or avoid):
            raise click.UsageError("--goal/--avoid are the shorthand of --property: give one")
        r = solve_file(target, prop=prop, horizon=horizon, backend=backend,
                       goal=goal or "goal", avoid=None if avoid == "none" else (avoid or "unsafe"),
                       out=out, prism=prism, javamaxmem=javamaxmem, progress=progress,
                       budget=budget, force=force, tolerance=tolerance)
        where, what = Path(r["out"]), target.name
    value = f"\n{r['property']}: {r['value_initial']:.6g} at the initial state " \
        f"{r['initial_state']}" if r.get("value_initial") is not None else ""
    written = r.get("reach_fraction_as_written", r["reach_fraction"])
    floors = f"\nreach fraction {written:.3f} as written: lower bounds of {r['reach_floor']:g} " \
        "(PRISM's floor for 0) read as 0" if written != r["reach_fraction"] else ""
    emit(r, as_json,
         f"solved {what}: {r['model']} model, K = {r['horizon']}, backend {r['backend']}{value}\n"
         f"reach fraction {r['reach_fraction']:.3f} of {r['cells']} cells; lower bound mean "
         f"{r['mean_lower']:.4f}, min {r['min_lower']:.4f}, max {r['max_lower']:.4f}{floors}\n"
         f"policy: {r['policy_source']}\n"
         f"time: {r['timings']['total']:.3f} s -> {where}/{', '.join(r['files'])}", quiet)
