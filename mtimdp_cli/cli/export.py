"""``mtimdp export``: a run's interval MDP as PRISM explicit files or Storm DRN."""

from __future__ import annotations

from pathlib import Path

import click

from ..solvers import EXPORT_ROOT
from .group import cli, common_options, emit, force_option

#: Default folder of DRN exports, relative to the current directory.
DRN_ROOT = "storm_models"


@cli.command("export")
@click.argument("run_dir", metavar="DIR",
                type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["prism", "drn"]), default="prism",
              show_default=True, help="PRISM .tra/.sta/.lab/.pctl + run_prism.sh, or Storm DRN.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help=f"Folder (default: {EXPORT_ROOT}/<name>-<method>/ for prism, "
                   f"{DRN_ROOT}/<name>-<method>/ for drn). Files of the same names are "
                   "replaced only if mtimdp wrote them (or --force); other files stay.")
@click.option("--model", type=click.Choice(["imdp", "rmdp"]), default=None,
              help="rmdp: exact multiple-target model via intermediate states (default when the "
                   "model has sub-regions, as `mtimdp solve`); imdp: the interval hull.")
@click.option("--horizon", "-K", type=click.IntRange(min=0), default=None,
              help="Steps K in the property (steps of the abstraction, lumped steps when "
                   "system.lump > 1; default: the build's horizon).")
@force_option
@common_options
def export(run_dir: Path, fmt: str, out: Path | None, model: str | None, horizon: int | None,
           force: bool, quiet: bool, as_json: bool) -> None:
    """Export the interval MDP of the run folder DIR for PRISM or Storm."""
    from ..runs import load_run
    from ..solvers.prism_export import export_name, export_prism

    run = load_run(run_dir)
    base = export_name(str(run.build.get("name", run_dir.name)),
                       str(run.build.get("method", "model")))
    K = int(run.build["horizon"]) if horizon is None else horizon
    model = model or ("rmdp" if run.imdp.has_subregions else "imdp")
    if fmt == "prism":
        cells = run.build.get("cells_per_axis")
        exp = export_prism(run.imdp, out or Path(EXPORT_ROOT) / base, base, K, model=model,
                           cells=tuple(cells) if cells else None, force=force)
        result = {"format": fmt, "model": exp.model, "horizon": K, "folder": exp.folder,
                  "files": [p.name for p in exp.paths], "states": exp.states,
                  "choices": exp.choices, "transitions": exp.transitions, "eps": exp.eps,
                  "eps_value_bound": exp.value_bound, "property": exp.property}
        note = (f"zero lower bounds written as {exp.eps:g}: values move by at most "
                f"{exp.value_bound:.3g}\nrun: sh {exp.script}")
    else:
        from ..solvers.storm import export_drn
        path = export_drn(run.imdp, (out or Path(DRN_ROOT) / base) / f"{base}.drn", K,
                          model=model, force=force)
        result = {"format": fmt, "model": model, "horizon": K, "folder": path.parent,
                  "files": [path.name, path.with_suffix(".props").name]}
        note = "check with uncertainty resolution robust (lower) / cooperative (upper)"
    emit(result, as_json, f"{fmt} export of {base} ({result['model']} model, K = {K}) -> "
         f"{result['folder']}: {', '.join(result['files'])}\n{note}", quiet)
