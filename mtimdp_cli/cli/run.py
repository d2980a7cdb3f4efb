"""``mtimdp run``."""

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
    noise_option,
    pipeline_options,
    show_progress,
    warn,
)


@cli.command()
@click.argument("config", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), default=None,
              help="Run folder (default: runs/<name>-<method>); an existing folder is replaced "
                   "only if it is a run folder of mtimdp (or empty, or --force).")
@pipeline_options
@noise_option
@force_option
@memory_option
@common_options
def run(config: Path, method: str | None, out: Path | None, backend: str, runs: int | None,
        no_simulate: bool, noise: str | None, force: bool, max_memory: str | None, quiet: bool,
        as_json: bool) -> None:
    """Build, solve and simulate CONFIG: the whole job in one command.

    Leaves a run folder with abstraction.npz, build.json, solution.json, policy.npy,
    controller.json and simulation.json, and prints a short summary.
    """
    from ..abstraction import pilot_text
    from ..pipeline import run_config
    from ..simulation import false_alarm_note

    r = run_config(config, out, method=method, backend=backend, runs=runs,
                   simulate_starts=not no_simulate, progress=show_progress(quiet, as_json),
                   force=force, budget=budget_of(max_memory), noise=noise)
    warn(r["warnings"], quiet or as_json)
    b, s = r["build"], r["solve"]
    lines = [f"{r['name']}: {b['method'].upper()} abstraction, {b['cells']} cells, "
             f"{b['state_actions']} state-actions, {b['transitions']} transitions",
             f"certified ({s['model']}, K = {s['horizon']}, alpha_union {b['alpha_union']:.2g}): "
             f"reach fraction {s['reach_fraction']:.3f}, mean lower bound "
             f"{s['mean_lower']:.4f}, max {s['max_lower']:.4f}; guarantee: {b['guarantee']}"]
    if pilot_text(b):
        lines.insert(1, pilot_text(b))
    if "simulation_skipped" in r:
        lines.append(f"simulation: {r['simulation_skipped']}")
    if "simulation" in r:
        sim = r["simulation"]
        lines.append(f"simulation: {sim['starts']} starts x {sim['runs']} runs, "
                     f"{sim['violations']} violations of the bound")
        if "lump" in sim:  # both events: the one the bound certifies, and the other
            if b.get("every_step"):
                lines.append(f"simulation: every time step certified (spec.every_step): mean "
                             f"rate {sim['every_step_mean_rate']:.4f}")
            else:
                lines.append(f"simulation: certified at the lumped times: mean rate "
                             f"{sim['certified_mean_rate']:.4f}; every time step (not "
                             f"certified; spec.every_step): {sim['every_step_mean_rate']:.4f}")
        if false_alarm_note(sim["starts"], sim["delta"]):
            lines.append(f"simulation: {false_alarm_note(sim['starts'], sim['delta'])}")
    lines += [f"expect {e['check']}: want {e['want']}, "
              + (f"skipped: {e['skipped']}" if e.get("skipped") else
                 f"got {e['got']} -> {'ok' if e['ok'] else 'FAILED'}") for e in r["expect"]]
    lines.append(f"time: build {b['timings']['total']:.3f} s, solve "
                 f"{s['timings']['total']:.3f} s, total {r['seconds']:.3f} s -> {r['out']}")
    emit(r, as_json, "\n".join(lines), quiet)
