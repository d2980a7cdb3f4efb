"""--quiet and --json of every command, through click's CliRunner: -q prints nothing (only
errors), --json prints exactly one JSON object on stdout, usage errors included
(``{"error": ..., "exit_code": 2}``), and a refused command writes nothing."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli

from .conftest import CONFIGS


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> tuple[Path, Path]:
    """A small config (11 x 11 cells, 20 runs) and a solved, simulated run folder of it."""
    tmp = tmp_path_factory.mktemp("out")
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    raw["partition"]["cells"] = [11, 11]
    raw["simulate"] = {"runs": 20, "starts": 4}
    raw.pop("expect", None)  # the shipped gate is for the shipped grid
    cfg = tmp / "di.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    folder = tmp / "run"
    res = CliRunner().invoke(cli, ["run", str(cfg), "--out", str(folder), "-q"])
    assert res.exit_code == 0, res.output
    return cfg, folder


def invoke(args):
    return CliRunner().invoke(cli, [str(a) for a in args])


# command -> arguments of a run that succeeds (CFG: the config, RUN: a copy of the run folder,
# OUT: a fresh folder)
COMMANDS = {
    "build": ["build", "CFG", "--out", "OUT"],
    "solve": ["solve", "RUN"],
    "simulate": ["simulate", "RUN", "--runs", "20"],
    "export": ["export", "RUN", "--out", "OUT"],
    "plot": ["plot", "RUN", "--out", "OUT"],
    "run": ["run", "CFG", "--out", "OUT"],
    "batch": ["batch", "CFG", "--out", "OUT"],
    "sweep": ["sweep", "CFG", "--out", "OUT", "--no-simulate"],
    "compare": ["compare", "stp", "mtp", "CFG", "--partitions", "5,6", "--no-rmdp"],
}


def concrete(args, base, tmp_path):
    cfg, folder = base
    run = tmp_path / "run"
    if "RUN" in args:
        shutil.copytree(folder, run)
    where = {"CFG": cfg, "RUN": run, "OUT": tmp_path / "out"}
    return [where.get(a, a) for a in args]


@pytest.mark.parametrize("command", list(COMMANDS))
def test_quiet_prints_nothing_and_json_one_object(base, tmp_path, command):
    if command == "plot":
        pytest.importorskip("matplotlib")
    args = concrete(COMMANDS[command], base, tmp_path)
    res = invoke([*args, "-q"])
    assert res.exit_code == 0, res.output
    assert (res.stdout, res.stderr) == ("", "")
    if (tmp_path / "out").exists():
        shutil.rmtree(tmp_path / "out")
    res = invoke([*args, "--json", "--force"] if command in ("build", "export", "run", "batch",
                                                              "sweep") else [*args, "--json"])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert len(lines) == 1 and isinstance(json.loads(lines[0]), dict)


def test_compare_json_is_one_object(base, tmp_path):
    cfg, _ = base
    args = ["compare", "stp", "mtp", cfg, "--partitions", "5,6", "--no-rmdp"]
    data = json.loads(invoke([*args, "--json"]).stdout)
    assert (data["name"], data["methods"], data["partitions"]) == \
        ("double_integrator", ["stp", "mtp"], [5, 6])
    assert sorted((e["method"], e["cells_per_axis"]) for e in data["entries"]) == \
        [("mtp", 5), ("mtp", 6), ("stp", 5), ("stp", 6)]
    # --format json (a file format, not --json) stays the array of entries
    array = json.loads(invoke([*args, "--format", "json"]).stdout)
    assert [{**e, "seconds": 0} for e in array] == \
        [{**e, "seconds": 0} for e in data["entries"]]


# command -> a usage error (click refuses it before the command runs)
USAGE_ERRORS = [
    (["build"], "Missing argument 'CONFIG'."),
    (["build", "CFG", "--method", "xyz", "--out", "OUT"],
     "Invalid value for '--method': 'xyz' is not one of 'stp', 'mtp'."),
    (["solve"], "Missing argument 'TARGET'."),
    (["solve", "RUN", "--zzz"], "No such option '--zzz'."),
    (["simulate", "RUN", "--runs", "0"],
     "Invalid value for '--runs': 0 is not in the range x>=1."),
    (["export", "RUN", "--format", "xml", "--out", "OUT"],
     "Invalid value for '--format': 'xml' is not one of 'prism', 'drn'."),
    (["plot", "RUN", "--k", "-1", "--out", "OUT"],
     "Invalid value for '--k': -1 is not in the range x>=0."),
    (["run", "CFG", "--runs", "0", "--out", "OUT"],
     "Invalid value for '--runs': 0 is not in the range x>=1."),
    (["batch", "CFG", "--jobs", "0", "--out", "OUT"],
     "Invalid value for '--jobs' / '-j': 0 is not in the range x>=1."),
    (["sweep", "CFG", "--jobs", "0", "--out", "OUT"],
     "Invalid value for '--jobs' / '-j': 0 is not in the range x>=1."),
    (["sweep", "CFG", "--dask", "--scheduler", "tcp://127.0.0.1:1", "--out", "OUT"],
     "give --scheduler ADDRESS or --dask, not both"),
    (["compare", "xyz", "CFG"], "Invalid value for '{stp|mtp}...': 'xyz' is not one of "
     "'stp', 'mtp'."),
    (["nosuch"], "No such command 'nosuch'."),
    (["--bogus", "build"], "No such option '--bogus'."),
]


@pytest.mark.parametrize("args, message", USAGE_ERRORS,
                         ids=[" ".join(a) for a, _ in USAGE_ERRORS])
@pytest.mark.parametrize("flags", [["--json"], ["--json", "-q"]], ids=["json", "json-quiet"])
def test_usage_errors_are_one_json_object_under_json(base, tmp_path, args, message, flags):
    args = concrete(args, base, tmp_path)
    res = invoke([*args, *flags])
    assert res.exit_code == 2, res.output
    assert res.stdout == json.dumps({"error": message, "exit_code": 2}) + "\n"
    assert res.stderr.rstrip("\n").endswith(f"Error: {message}")
    assert not (tmp_path / "out").exists()
    # without --json: the same line for people, nothing on stdout
    res = invoke(args)
    assert (res.exit_code, res.stdout) == (2, "")
    assert res.stderr.rstrip("\n").endswith(f"Error: {message}")


def test_library_errors_under_json_are_printed_once(tmp_path):
    missing = tmp_path / "missing.yaml"
    res = invoke(["run", missing, "--json", "--out", tmp_path / "out"])
    assert res.exit_code == 2
    (line,) = res.stdout.splitlines()
    data = json.loads(line)
    assert data["exit_code"] == 2 and data["error"].startswith(f"{missing}: file: expected")
    assert res.stderr == f"Error: {data['error']}\n"
    assert not (tmp_path / "out").exists()
