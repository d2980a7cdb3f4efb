"""`mtimdp solve` and `mtimdp export` through click's CliRunner: the files they write, their
consistency with the library, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli
from mtimdp_cli.runs import load_run, save_build
from mtimdp_cli.solvers.bundled import solve
from mtimdp_cli.solvers.prism import DEFAULT_EPS, explicit_model, export_prism, read_prism

from .test_prism import DYNABS_LAB, DYNABS_TRA, write_model

KEYS = {"backend", "model", "horizon", "lower", "upper", "reach_fraction", "mean_lower",
        "min_lower", "max_lower", "policy_source", "alpha_union", "alpha_paper", "guarantee",
        "timings", "states", "cells", "sink_state", "files"}


def run(*args, env=None):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False, env=env)


@pytest.fixture(scope="module")
def built(tmp_path_factory, di11) -> Path:
    """A built double integrator run folder (11 x 11 cells, MTP), never modified."""
    return save_build(di11, tmp_path_factory.mktemp("built") / "run")


@pytest.fixture
def run_dir(built, tmp_path) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(built, folder)
    return folder


def test_solve_a_run_folder(run_dir):
    res = run("solve", run_dir)
    assert res.exit_code == 0, res.output
    data = json.loads((run_dir / "solution.json").read_text())
    assert KEYS <= set(data)
    r = load_run(run_dir)
    ref = solve(r.imdp, r.build["horizon"], model="rmdp")  # sub-regions: rmdp by default
    assert data["backend"] == "bundled" and data["model"] == "rmdp" and data["horizon"] == 5
    np.testing.assert_array_equal(data["lower"], ref.lower)
    np.testing.assert_array_equal(data["upper"], ref.upper)
    cells = r.build["sink_state"]
    assert data["cells"] == cells == r.imdp.n_states - 1 and data["sink_state"] == cells
    assert data["reach_fraction"] == pytest.approx(np.mean(ref.lower[:cells] > 0))
    assert data["mean_lower"] == pytest.approx(ref.lower[:cells].mean())
    assert data["min_lower"] == ref.lower[:cells].min()
    assert data["max_lower"] == ref.lower[:cells].max()
    for key in ("alpha_union", "alpha_paper", "guarantee"):
        assert data[key] == r.build[key]
    policy = np.load(run_dir / "policy.npy")
    assert policy.dtype == np.int64 and policy.shape == (5, r.imdp.n_states)
    np.testing.assert_array_equal(policy, ref.policy)
    assert data["files"] == ["solution.json", "policy.npy", "controller.json"]
    ctl = json.loads((run_dir / "controller.json").read_text())
    assert ctl["backend"] == "bundled"
    assert f"reach fraction {data['reach_fraction']:.3f} of {cells} cells" in res.output
    assert "backend bundled" in res.output


def test_solve_options_and_json_output(run_dir):
    res = run("solve", run_dir, "--model", "imdp", "--horizon", "3", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["model"] == "imdp" and out["horizon"] == 3 and "lower" not in out
    r = load_run(run_dir)
    data = json.loads((run_dir / "solution.json").read_text())
    np.testing.assert_array_equal(data["lower"], solve(r.imdp, 3, model="imdp").lower)
    assert np.load(run_dir / "policy.npy").shape == (3, r.imdp.n_states)


def test_storm_backend_takes_the_policy_from_the_bundled_solver(run_dir):
    res = run("solve", run_dir, "--backend", "storm", "--quiet")
    assert res.exit_code == 0, res.output
    data = json.loads((run_dir / "solution.json").read_text())
    r = load_run(run_dir)
    ref = solve(r.imdp, 5, model="rmdp")
    assert data["backend"] == "storm"
    assert data["policy_source"].startswith(
        "bundled solver (storm: unavailable: Storm gives no scheduler for bounded properties)")
    assert data["policy_check_max_abs_diff"] < 1e-9
    np.testing.assert_allclose(data["lower"], ref.lower, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(np.load(run_dir / "policy.npy"), ref.policy)
    assert json.loads((run_dir / "controller.json").read_text())["backend"] == "storm"


def test_missing_prism_is_one_line_exit_2(run_dir):
    before = sorted(p.name for p in run_dir.iterdir())
    res = CliRunner().invoke(cli, ["solve", str(run_dir), "--backend", "prism"],
                             env={"MTIMDP_PRISM": "/nonexistent"})
    assert res.exit_code == 2
    assert res.output == (
        "Error: PRISM not found: '/nonexistent' (from MTIMDP_PRISM) is not an executable file; "
        "install PRISM (>= 4.8, https://www.prismmodelchecker.org) and pass --prism PATH, set "
        "MTIMDP_PRISM, or put `prism` on PATH\n")
    assert sorted(p.name for p in run_dir.iterdir()) == before, "nothing written"


def test_not_a_run_folder(tmp_path):
    res = CliRunner().invoke(cli, ["solve", str(tmp_path)])
    assert res.exit_code == 2
    assert res.output.startswith(f"Error: {tmp_path}: not a build folder")


def test_solve_an_exported_tra_file(built, tmp_path):
    r = load_run(built)
    exp = export_prism(r.imdp, tmp_path / "models", "di", 5, model="imdp")
    res = run("solve", exp.tra, "--horizon", 5, "--quiet")
    assert res.exit_code == 0, res.output
    out = tmp_path / "models" / "di-solution"
    data = json.loads((out / "solution.json").read_text())
    ref = solve(r.imdp, 5, model="imdp")
    bound = explicit_model(r.imdp, "imdp", DEFAULT_EPS).value_bound(5)
    np.testing.assert_allclose(data["lower"], ref.lower, atol=bound + 1e-12, rtol=0)
    assert data["cells"] == r.imdp.n_states and data["source"] == str(exp.tra)
    assert data["action_names"][str(int(r.imdp.choice_action[0]))] == \
        f"a{r.imdp.choice_action[0]}"
    assert np.load(out / "policy.npy").shape == (5, r.imdp.n_states)
    # --out, and the Storm backend on the same file
    res = run("solve", exp.tra, "-K", 5, "--backend", "storm", "--out", tmp_path / "o", "-q")
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "o" / "solution.json").read_text())
    np.testing.assert_allclose(data["lower"], solve(read_prism(exp.tra).imdp, 5).lower,
                               atol=1e-9, rtol=0)


def test_solve_a_dynabs_style_file(tmp_path):
    tra = write_model(tmp_path, DYNABS_TRA, DYNABS_LAB)
    res = run("solve", tra, "-K", 2, "--goal", "reached", "--avoid", "failed", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    data = json.loads((tmp_path / "m-solution" / "solution.json").read_text())
    assert data["lower"][2] == pytest.approx(0.65) and out["goal_label"] == "reached"
    assert data["action_names"] == {"0": "a_7", "1": "a_2"}
    assert np.load(tmp_path / "m-solution" / "policy.npy")[0, 2] == 0


def test_tra_errors_are_one_line_exit_2(tmp_path):
    tra = write_model(tmp_path, DYNABS_TRA, DYNABS_LAB)
    res = CliRunner().invoke(cli, ["solve", str(tra)])
    assert res.exit_code == 2 and res.output == (
        f"Error: {tra}: --horizon is required: no m.pctl beside the file to take it from\n")
    res = CliRunner().invoke(cli, ["solve", str(tra), "-K", "2"])
    assert res.exit_code == 2
    assert res.output == (f"Error: {tra.with_suffix('.lab')}: no label 'goal' for the goal "
                          "states; "
                          "labels in this file: init, deadlock, reached, failed\n")
    bad = write_model(tmp_path / "bad", "3 1 2\n0 0 1 [0.3, 0.6] a\n0 0 2 [0.4,0.7] a\n")
    res = CliRunner().invoke(cli, ["solve", str(bad), "-K", "2"])
    assert res.exit_code == 2
    assert res.output == (f"Error: {bad}:2: spaces inside brackets in '0 0 1 [0.3, 0.6] a': "
                          "write intervals as [lo,hi] without spaces\n")
    assert not (tmp_path / "bad" / "m-solution").exists()


def test_export_prism_and_drn(built, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = run("export", built, "--quiet")
    assert res.exit_code == 0, res.output
    folder = tmp_path / "prism_models" / "double_integrator-mtp"
    names = sorted(p.name for p in folder.iterdir())
    assert names == [".mtimdp-reports"] + sorted(
        f"double_integrator-mtp.{x}" for x in ("tra", "sta", "lab", "pctl")) + ["run_prism.sh"]
    assert (folder / "double_integrator-mtp.pctl").read_text() == \
        'Pmaxmin=? [ !"unsafe" U<=10 "goal" ]\n', "rmdp by default: two PRISM steps per step"
    res = run("export", built, "--model", "imdp", "--horizon", 3, "--out", tmp_path / "x",
              "--json")
    out = json.loads(res.output)
    assert out["model"] == "imdp" and out["property"] == 'Pmaxmin=? [ !"unsafe" U<=3 "goal" ]'
    assert out["eps"] == DEFAULT_EPS and 0 < out["eps_value_bound"] < 1e-9
    res = run("export", built, "--format", "drn", "--quiet")
    assert res.exit_code == 0, res.output
    drn = tmp_path / "storm_models" / "double_integrator-mtp" / "double_integrator-mtp.drn"
    assert drn.read_text().startswith("// written by mtimdp\n@type: MDP\n")
    assert drn.with_suffix(".props").read_text() == 'Pmax=? [ !"unsafe" U<=10 "goal" ]\n'


def test_solve_with_real_prism(run_dir):
    exe = os.environ.get("MTIMDP_PRISM") or shutil.which("prism")
    if not exe or not shutil.which(exe):
        pytest.skip("PRISM not found: set MTIMDP_PRISM or put prism on PATH")
    res = run("solve", run_dir, "--backend", "prism", "--prism", exe, "--javamaxmem", "512m",
              "--quiet")
    assert res.exit_code == 0, res.output
    data = json.loads((run_dir / "solution.json").read_text())
    ref = solve(load_run(run_dir).imdp, 5, model="rmdp")
    assert data["backend"] == "prism" and data["policy_source"] == "optimal (PRISM strategy)"
    assert 0 < data["prism_eps_value_bound"] < 1e-9
    np.testing.assert_allclose(data["lower"], ref.lower, atol=2 * data["prism_eps_value_bound"],
                               rtol=0)
    assert json.loads((run_dir / "controller.json").read_text())["backend"] == "prism"


# -- reach fraction of an exported model: PRISM's 1e-12 floors for 0 are not "reached" ------
@pytest.mark.parametrize("config, options", [
    ("double_integrator", []),                    # MTP: the rmdp encoding, two steps per step
    ("double_integrator", ["--method", "stp"]),   # one row per choice
    ("double_integrator_1input", []),             # lumped
    ("rotation", []),
])
def test_run_folder_and_its_exported_tra_give_the_same_reach_fraction(tmp_path, config,
                                                                      options):
    from .conftest import CONFIGS

    out = tmp_path / "run"
    assert run("build", CONFIGS / f"{config}.yaml", "--out", out, "-q", *options).exit_code == 0
    folder = json.loads(run("solve", out, "--json").stdout)
    (tra,) = (out / "prism").glob("*.tra")
    res = run("solve", tra, "--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["reach_fraction"] == folder["reach_fraction"]
    saved = json.loads((tra.parent / f"{tra.stem}-solution" / "solution.json").read_text())
    assert saved["reach_fraction"] == folder["reach_fraction"]
    assert saved["reach_floor"] == DEFAULT_EPS and saved["reach_threshold"] > 0
    assert saved["reach_fraction_as_written"] >= saved["reach_fraction"]


FLOOR_TRA = """4 4 6
0 0 0 [0.5,1] a0
0 0 1 [1e-12,0.5] a0
1 0 1 1
2 0 2 1
3 0 1 [1e-17,0.5] a0
3 0 3 [0.5,1] a0
"""
FLOOR_LAB = '0="init" 1="goal" 2="unsafe"\n0: 0\n1: 1\n2: 2\n'


@pytest.mark.parametrize("prop, threshold", [
    ('Pmaxmin=? [ F<=3 "goal" ]', 3e-12),
    ('Pmaxmin=? [ F "goal" ]', None),             # unbounded: no bound of the floors' effect
])
def test_reach_fraction_reads_the_floor_as_zero_and_keeps_tiny_bounds(tmp_path, prop,
                                                                      threshold):
    # State 0 reaches the goal only through a floor (1e-12 for a zero lower bound): not
    # reached. State 3 through a genuine tiny bound (1e-17, as PAC bounds have): reached.
    # Unbounded, both reach it almost surely as written (nature must move 1e-12 each step).
    tra = write_model(tmp_path, FLOOR_TRA, FLOOR_LAB)
    res = run("solve", tra, "--property", prop)
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert "reach fraction 0.500 of 4 cells; lower bound mean " in lines[2]
    assert lines[3] == ("reach fraction 0.750 as written: lower bounds of 1e-12 (PRISM's floor "
                        "for 0) read as 0")
    data = json.loads((tmp_path / "m-solution" / "solution.json").read_text())
    assert data["lower"][0] > 0 and data["lower"][3] > 0
    assert (data["reach_fraction"], data["reach_fraction_as_written"]) == (0.5, 0.75)
    assert data["reach_threshold"] == (None if threshold is None else pytest.approx(threshold))


def test_a_file_without_floors_counts_positive_bounds(tmp_path):
    tra = write_model(tmp_path, FLOOR_TRA.replace("1e-12", "0"), FLOOR_LAB)
    res = run("solve", tra, "--property", 'Pmaxmin=? [ F<=3 "goal" ]', "--json")
    data = json.loads(res.stdout)
    assert (data["reach_fraction"], data["reach_threshold"]) == (0.5, 0.0)
    assert "as written" not in run("solve", tra, "--property", 'Pmaxmin=? [ F<=3 "goal" ]',
                                   "--force").stdout


def test_a_model_file_solve_says_where_its_time_went(tmp_path):
    tra = write_model(tmp_path / "m", DYNABS_TRA, DYNABS_LAB)
    res = run("solve", tra, "-K", "4", "--goal", "reached", "--avoid", "failed", "--out",
              tmp_path / "s", "--json")
    assert res.exit_code == 0, res.output
    t = json.loads(res.output)["timings"]
    assert {"parse", "model", "solve", "total"} <= set(t)
    assert all(v >= 0 for v in t.values())
    assert t["parse"] + t["model"] + t["solve"] <= t["total"]
