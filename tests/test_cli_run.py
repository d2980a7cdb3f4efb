"""`mtimdp run`: build + solve + simulate in one command; the effect checked through the library."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli
from mtimdp_cli.controller import Controller
from mtimdp_cli.imdp import IMDP
from mtimdp_cli.solvers.bundled import solve

from .conftest import CONFIGS


def small_config(tmp_path, **expect):
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    raw["partition"]["cells"] = [15, 15]
    raw["simulate"] = {"runs": 100}
    raw.pop("expect", None)  # the shipped gate is for the shipped grid
    if expect:
        raw["expect"] = expect
    path = tmp_path / "di15.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_run_leaves_a_complete_run_folder(tmp_path):
    cfg = small_config(tmp_path, min_reach_fraction=0.3, min_lower_bound=0.5, at=[0.0, 0.0],
                       max_violations=0)
    out = tmp_path / "run"
    res = CliRunner().invoke(cli, ["run", str(cfg), "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    names = {"abstraction.npz", "build.json", "config.yaml", "solution.json", "policy.npy",
             "controller.json", "simulation.json"}
    assert names <= {p.name for p in out.iterdir()}
    # the solution equals the library's on the saved model
    sol = solve(IMDP.load(out / "abstraction.npz"), 5, model="rmdp")
    saved = json.loads((out / "solution.json").read_text())
    assert np.allclose(saved["lower"], sol.lower, atol=0, rtol=0)
    assert np.array_equal(np.load(out / "policy.npy"), sol.policy)
    assert Controller.load(out / "controller.json").model == "rmdp"
    assert data["solve"]["reach_fraction"] == saved["reach_fraction"]
    assert [e["check"] for e in data["expect"]] == ["min_reach_fraction", "min_lower_bound",
                                                     "max_violations"]
    assert data["ok"] is all(e["ok"] for e in data["expect"])
    sim = json.loads((out / "simulation.json").read_text())
    assert sim["runs"] == 100 and sim["violations"] == data["simulation"]["violations"]


def test_run_reports_failed_expectations_in_text(tmp_path):
    cfg = small_config(tmp_path, min_reach_fraction=0.99)
    res = CliRunner().invoke(cli, ["run", str(cfg), "--out", str(tmp_path / "r"),
                                   "--no-simulate"])
    assert res.exit_code == 0
    assert "expect min_reach_fraction: want 0.99, got " in res.output
    assert "-> FAILED" in res.output
    assert not (tmp_path / "r" / "simulation.json").exists()


def test_run_bad_config_is_exit_2(tmp_path):
    res = CliRunner().invoke(cli, ["run", str(tmp_path / "missing.yaml")])
    assert res.exit_code == 2
    assert res.output.startswith(f"Error: {tmp_path / 'missing.yaml'}: file: expected a "
                                 "readable YAML file")


SKIP_LINE = "expect max_violations: want 0, skipped: not simulated (simulation off)"


@pytest.mark.parametrize("command", ["run", "batch"])
def test_no_simulate_skips_max_violations_in_run_and_batch(tmp_path, command):
    # --no-simulate: the check that needs a simulation is skipped with a note, the others
    # still count, and the exit status says so (run: 0; batch: 0 when nothing failed).
    cfg = small_config(tmp_path, min_reach_fraction=0.3, max_violations=0)
    out = tmp_path / "o"
    res = CliRunner().invoke(cli, [command, str(cfg), "--out", str(out), "--no-simulate"])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert "FAILED" not in res.stdout
    if command == "run":
        assert SKIP_LINE in lines
        assert not (out / "simulation.json").exists()
    else:
        assert lines[0].split()[:2] == ["double_integrator", "PASSED"]
        assert lines[0].endswith(SKIP_LINE)
        assert not (out / "double_integrator-mtp" / "simulation.json").exists()
        suite = ET.parse(out / "junit.xml").getroot().find("testsuite")
        assert (suite.get("failures"), suite.get("errors")) == ("0", "0")
        assert f"{SKIP_LINE} -> skipped" in suite.find("testcase/system-out").text
    data = json.loads(CliRunner().invoke(
        cli, [command, str(cfg), "--out", str(tmp_path / "j"), "--no-simulate", "--json"]
    ).stdout)
    expect = data["expect"] if command == "run" else data["runs"][0]["expect"]
    assert data["ok"] is True and [(e["check"], e["ok"]) for e in expect] == \
        [("min_reach_fraction", True), ("max_violations", None)]
    assert expect[1]["skipped"] == "not simulated (simulation off)"


@pytest.mark.parametrize("command", ["run", "batch"])
def test_no_simulate_still_fails_the_other_checks(tmp_path, command):
    cfg = small_config(tmp_path, min_reach_fraction=0.99, max_violations=0)
    out = tmp_path / "o"
    res = CliRunner().invoke(cli, [command, str(cfg), "--out", str(out), "--no-simulate"])
    assert res.exit_code == (0 if command == "run" else 1), res.output
    assert "expect min_reach_fraction: want 0.99, got " in res.stdout
    assert SKIP_LINE in res.stdout
