"""``mtimdp simulate``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import click

from ..errors import MtimdpError
from .group import cli, common_options, emit, show_progress, warn

if TYPE_CHECKING:
    import numpy as np


def parse_x0(texts: tuple[str, ...], n: int) -> np.ndarray:
    """``("x1,x2", ...)`` -> (P, n) float64; one-line MtimdpError for a malformed state."""
    import numpy as np

    out = []
    for text in texts:
        parts = [p.strip() for p in text.split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise MtimdpError(f"--x0 {text!r}: expected {n} comma-separated numbers") from None
        if len(values) != n:
            raise MtimdpError(f"--x0 {text!r}: expected {n} comma-separated numbers (the state "
                              f"dimension), got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise MtimdpError(f"--x0 {text!r}: expected finite numbers")
        out.append(values)
    return np.array(out, np.float64).reshape(len(out), n)


def _fmt_state(x: list[float]) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in x) + ")"


@cli.command("simulate")
@click.argument("folder", type=click.Path(file_okay=False, path_type=Path))
@click.option("--x0", "x0", multiple=True, metavar='"x1,x2,..."',
              help="Start state (repeatable). Default: the centre of every cell with an action "
                   "at k = 0.")
@click.option("--starts", "sample", default=None, metavar="centres|N",
              help="Cell centres to start from: all ('centres') or a seeded sample of N; "
                   "default: the config's simulate.starts.")
@click.option("--all-cells", is_flag=True,
              help="Start from the centre of every cell (goal, unsafe and no-action cells too).")
@click.option("--runs", type=click.IntRange(min=1), default=None,
              help="Trajectories per start (default: the config's simulate.runs).")
@click.option("--seed", type=int, default=None,
              help="Simulation seed (default: the config's noise seed + 1000003, a stream the "
                   "build did not use).")
@click.option("--noise", "noise", default=None, metavar="config|file:PATH",
              help="Noise: the config's generator, or held-out samples (.npy/.csv) drawn with "
                   "replacement; default: the config's simulate.noise, else its generator.")
@click.option("--model", "model", default=None, metavar="nominal|vertex:I|random",
              help="The true system the trajectories follow when the config has a model set "
                   "(system.models / q_uncertain): the nominal one, vertex model I, or a random "
                   "member of the hull; default: the config's simulate.model (nominal).")
@click.option("--verbose", "-v", is_flag=True,
              help="Also print the per-start table (always in simulation.json).")
@click.option("--delta", type=click.FloatRange(0, 1, min_open=True, max_open=True),
              default=None,
              help="Level of the Clopper-Pearson intervals (1 - delta); default: the config's "
                   "simulate.delta (1e-3).")
@common_options
def simulate_cmd(folder: Path, x0: tuple[str, ...], sample: str | None, all_cells: bool,
                 runs: int | None,
                 seed: int | None, noise: str | None, model: str | None, verbose: bool,
                 delta: float | None, quiet: bool, as_json: bool) -> None:
    """Check the certified bounds of FOLDER's controller by closed-loop Monte Carlo.

    Reads FOLDER/controller.json (from `mtimdp solve`) and FOLDER/config.yaml, writes
    FOLDER/simulation.json (with the per-start table; --verbose prints it, otherwise only the
    violating starts are listed). A start VIOLATES its bound when the upper end of its
    confidence interval lies below the certified lower bound; the exit status is 0 either way.
    """
    from ..pipeline import SIMULATION_FILE, load_controller, simulate_run
    from ..simulation import false_alarm_note

    if sample is not None and sample != "centres":
        if not sample.isdigit() or int(sample) < 1:
            raise MtimdpError(f"--starts {sample!r}: expected 'centres' or a number >= 1")
    k = None if sample is None else sample if sample == "centres" else int(sample)
    starts = parse_x0(x0, load_controller(folder).ndim) if x0 else None
    data, warnings = simulate_run(folder, starts, all_cells=all_cells, runs=runs, seed=seed,
                                  noise=noise, delta=delta, sample=k, model=model,
                                  progress=show_progress(quiet, as_json))
    warn(warnings, quiet or as_json)
    limit = data.get("expect_max_violations")
    v, n_starts = data["violations"], data["starts"]
    head = f"{'start':<24} {'cell':>7} {'bound':>8} {'rate':>8}  {'CI':<19} "
    rows = [head.rstrip()] + [
        f"{_fmt_state(s['start']):<24} {s['cell']:>7} {s['bound']:>8.4f} {s['rate']:>8.4f}  "
        f"[{s['ci'][0]:.4f}, {s['ci'][1]:.4f}] " + ("VIOLATION" if s["violation"] else "")
        for s in data["per_start"] if verbose or s["violation"]]
    verdict = (f"VIOLATIONS: {v} of {n_starts} starts have an empirical rate significantly "
               f"below the certified bound" if v else "no violation")
    steps = f"{data['steps']} steps" if data.get("steps") else f"K = {data['horizon']}"
    summary = (f"{n_starts} starts x {data['runs']} runs, {steps}, "
               f"seed {data['seed']}, noise {data['noise']}: {verdict} "
               f"(CI upper < bound at delta = {data['delta']:g}; "
               f"false-alarm bound {data['false_alarm_bound']:.2g}); "
               f"{data['seconds']:.2f} s -> {folder / SIMULATION_FILE}")
    note = false_alarm_note(n_starts, data["delta"])
    if note:
        summary += f"\n{note}"
    if "lump" in data and data["certified_event"].startswith("every step"):
        summary += (f"\nlump {data['lump']}: K = {data['horizon']} lumped steps = "
                    f"{data['horizon_steps']} time steps; the bound certifies every time step "
                    f"(spec.every_step; mean rate {data['every_step_mean_rate']:.4f})")
    elif "lump" in data:
        summary += (f"\nlump {data['lump']}: K = {data['horizon']} lumped steps = "
                    f"{data['horizon_steps']} time steps; the bound certifies the labels at "
                    f"lumped times only (mean rate {data['certified_mean_rate']:.4f}); with "
                    f"every intermediate step checked too: {data['every_step_mean_rate']:.4f} "
                    "(simulation only, not certified; spec.every_step certifies it)")
    if limit is not None and v > limit:
        summary += f"\nexpect.max_violations = {limit} EXCEEDED"
    table = "\n".join(r.rstrip() for r in rows) + "\n" if len(rows) > 1 else ""
    emit(data, as_json, table + summary, quiet)
    if v:
        # Loud on stderr too, whatever --quiet/--json say: this is the result, not chatter.
        click.echo(f"warning: {v} simulation VIOLATIONS of the certified bound in {folder}",
                   err=True)
