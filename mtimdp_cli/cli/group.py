"""The ``mtimdp`` command group and the options and output helpers its commands share (the
commands register themselves on :func:`cli` from their own modules: :mod:`.commands`)."""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable

import click

from ..errors import MtimdpError
from . import environment  # noqa: F401  (process settings, read when numpy loads)


class UserError(click.ClickException):
    """A library error shown as one line, exit status 2 (bad input, missing tool)."""

    exit_code = 2

    def show(self, file=None) -> None:
        click.echo(f"Error: {self.format_message()}", err=True)


def common_options(f: Callable) -> Callable:
    """--quiet and --json, shared by every command; library errors become one-line errors."""

    @click.option("--quiet", "-q", is_flag=True,
                  help="Print only errors (and the --json result): no summary, progress or "
                       "warnings.")
    @click.option("--json", "as_json", is_flag=True,
                  help="Print the result as one JSON object on stdout (for machines).")
    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        try:
            return f(*args, **kwargs)
        except MtimdpError as exc:
            message = exc.cli_message()  # remedies named by this command's flags
        except OSError as exc:  # one line naming the path, whatever the library missed
            from ..output import short_path

            where = short_path(exc.filename if exc.filename is not None else "?")
            message = f"{where}: {exc.strerror or exc}"
        error = UserError(message)
        if kwargs.get("as_json"):  # machines read the refusal too, not only people
            json_error(error)
        raise error

    return wrapper


def json_error(exc: click.ClickException) -> None:
    """``{"error": ..., "exit_code": ...}`` on stdout, once per error (the one JSON object of a
    refused command under --json; the line for people still goes to stderr)."""
    if getattr(exc, "json_shown", False):
        return
    exc.json_shown = True
    click.echo(json.dumps({"error": exc.format_message(), "exit_code": exc.exit_code}))


class JsonGroup(click.Group):
    """The command group: under --json a usage error (a bad option value, a missing argument,
    an unknown command) is one JSON object on stdout too, as a library error is."""

    def make_context(self, info_name, args, parent=None, **extra):
        as_json = "--json" in args
        try:
            ctx = super().make_context(info_name, args, parent=parent, **extra)
        except click.ClickException as exc:
            if as_json:
                json_error(exc)
            raise
        ctx.meta["mtimdp_json"] = as_json
        return ctx

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except click.ClickException as exc:
            if ctx.meta.get("mtimdp_json"):
                json_error(exc)
            raise


def pipeline_options(f: Callable) -> Callable:
    """--method, --backend, --runs, --no-simulate: shared by `run` and `batch`."""
    from ..solvers import BACKENDS

    for option in reversed([
        click.option("--method", type=click.Choice(["stp", "mtp"]), default=None,
                     help="Abstraction method (default: each config's `method`)."),
        click.option("--backend", type=click.Choice(BACKENDS), default="bundled",
                     show_default=True, help="Solver: bundled, real PRISM, or Storm."),
        click.option("--runs", type=click.IntRange(min=1), default=None,
                     help="Simulated trajectories per start (default: the config's "
                          "simulate.runs)."),
        click.option("--no-simulate", is_flag=True, help="Build and solve only."),
    ]):
        f = option(f)
    return f


def force_option(f: Callable) -> Callable:
    """--force: replace what mtimdp did not write: an --out folder that is not a run folder,
    or files of the names it writes."""
    return click.option("--force", is_flag=True,
                        help="Replace what is in the way even if mtimdp did not write it: "
                             "the --out folder, or files of the names this command writes "
                             "(they are lost).")(f)


def noise_option(f: Callable) -> Callable:
    """--noise of run and batch: the simulation's noise (held-out samples or the generator)."""
    return click.option("--noise", "noise", default=None, metavar="config|file:PATH",
                        callback=_absolute_noise,
                        help="Noise of the simulation: held-out samples (.npy/.csv) or the "
                             "config's generator; default: the config's simulate.noise, else "
                             "its generator (a config with recorded samples and neither is "
                             "built and solved, not simulated).")(f)


def _absolute_noise(ctx, param, value: str | None) -> str | None:
    # Workers may run elsewhere (batch --jobs, a cluster): send them an absolute path.
    if value is None or value == "config":
        return value
    from pathlib import Path

    path = value[len("file:"):] if value.startswith("file:") else value
    return f"file:{Path(path).resolve()}"


def memory_option(f: Callable) -> Callable:
    """--max-memory: refuse, from the sizes and before allocating, work that would not fit."""
    return click.option("--max-memory", "max_memory", default=None, metavar="SIZE",
                        help="Refuse (before allocating) a stage whose estimated memory "
                             "exceeds SIZE, e.g. 4g; default 75% of the available RAM; "
                             "'none': no check.")(f)


def budget_of(max_memory: str | None):
    """The Budget of a --max-memory value; a malformed one is a one-line error."""
    from ..budget import Budget

    try:
        return Budget.of(max_memory)
    except ValueError as exc:
        raise MtimdpError(f"--max-memory: {exc}") from None


def emit(result: dict, as_json: bool, text: str, quiet: bool = False) -> None:
    """Print the command's result: JSON for machines, ``text`` for people (none when quiet)."""
    if as_json:
        from ..output import to_jsonable

        click.echo(json.dumps(to_jsonable(result)))
    elif not quiet:
        click.echo(text)


def show_progress(quiet: bool, as_json: bool) -> bool:
    """Progress bars only for people watching a terminal."""
    return not (quiet or as_json) and sys.stderr.isatty()


def warn(messages: list[str], quiet: bool) -> None:
    if not quiet:
        for m in messages:
            click.echo(f"warning: {m}", err=True)


@click.group(cls=JsonGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mtimdp-cli")
def cli() -> None:
    """Data-driven interval MDP abstractions and certified reach-avoid controllers.

    A typical session:

    \b
      mtimdp build configs/double_integrator.yaml --out runs/di   # abstraction (+ PRISM files)
      mtimdp solve runs/di                                         # certified bounds, controller
      mtimdp simulate runs/di                                      # closed-loop check
      mtimdp run configs/example1.yaml                             # all three at once
      mtimdp compare stp mtp configs/double_integrator_paper.yaml  # the paper's Table I
      mtimdp batch configs/*.yaml --junit report.xml               # CI gate on guarantees

    Every command has --help, --json (machine-readable result) and --quiet.
    """
