"""`mtimdp build` through click's CliRunner: exit codes, exact error text, the effect on disk."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config
from mtimdp_cli.imdp import IMDP

from .conftest import CONFIGS

REQUIRED = ["method", "states", "state_actions", "transitions", "target_sets", "alpha_paper",
            "alpha_union", "unseen", "samples", "timings"]


def run(*args):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def test_build_writes_the_model_and_summary(tmp_path):
    out = tmp_path / "di"
    res = run("build", str(CONFIGS / "double_integrator.yaml"), "--method", "stp", "--out",
              str(out), "--prism-dir", str(tmp_path / "pm"))
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "build.json").read_text())
    assert all(k in summary for k in REQUIRED)
    m = IMDP.load(out / "abstraction.npz")
    assert summary["method"] == "stp"
    assert summary["states"] == m.n_states == 22 * 22 + 1
    assert summary["state_actions"] == m.n_choices == 1664
    assert summary["transitions"] == m.n_transitions
    timings = summary["timings"]
    assert set(timings) >= {"partition", "actions", "intervals", "imdp", "export", "save", "total"}
    assert timings["total"] == pytest.approx(sum(v for k, v in timings.items() if k != "total"),
                                             abs=1e-5)
    assert json.loads(run("build", str(CONFIGS / "double_integrator.yaml"), "--method", "stp",
                          "--out", str(tmp_path / "j"), "--json").output)["timings"].keys() \
        == timings.keys(), "--json prints the summary build.json holds"
    saved = load_config(out / "config.yaml")
    assert saved.to_raw() == load_config(CONFIGS / "double_integrator.yaml").to_raw()
    assert "STP abstraction of double_integrator: 484 cells, 1664 state-actions" in res.output
    pm = tmp_path / "pm" / "double_integrator-stp"
    tra = (pm / "double_integrator-stp.tra").read_text().splitlines()
    states, choices, transitions = map(int, tra[0].split())
    assert states == 485 and len(tra) == transitions + 1
    assert f"PRISM model: {pm / 'run_prism.sh'}" in res.output


def test_build_json_output_and_determinism(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    pm = tmp_path / "pm"
    ra = run("build", str(CONFIGS / "example1.yaml"), "--out", str(a), "--json", "--prism-dir",
             str(pm / "a"))
    run("build", str(CONFIGS / "example1.yaml"), "--out", str(b), "--quiet", "--prism-dir",
        str(pm / "b"))
    for f in (pm / "a" / "example1-mtp").iterdir():  # PRISM files are deterministic too
        assert f.read_bytes() == (pm / "b" / "example1-mtp" / f.name).read_bytes()
    data = json.loads(ra.output)
    assert data["state_actions"] == 2401 and data["L_max"] == 2 and data["out"] == str(a)
    assert (a / "abstraction.npz").read_bytes() == (b / "abstraction.npz").read_bytes()
    ja, jb = (json.loads((d / "build.json").read_text()) for d in (a, b))
    ja.pop("timings"), jb.pop("timings")
    assert ja == jb


def test_bad_config_is_one_line_exit_2_and_writes_nothing(tmp_path):
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    bad = copy.deepcopy(raw)
    bad["system"]["B"] = [[1, 2], [2, 4]]
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(yaml.safe_dump(bad))
    out = tmp_path / "never"
    res = CliRunner().invoke(cli, ["build", str(cfg), "--out", str(out)])
    assert res.exit_code == 2
    assert res.output == (f"Error: {cfg}: system.B: expected an invertible matrix (Assumption 1 "
                          "of the paper; or set system.lump to lump time steps), got "
                          "[[1.0, 2.0], [2.0, 4.0]]\n")
    assert not out.exists() and list(tmp_path.iterdir()) == [cfg]


def test_missing_samples_file_is_reported_without_traceback(tmp_path):
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    raw["noise"] = {"samples_file": "nowhere.npy"}
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    res = CliRunner().invoke(cli, ["build", str(cfg), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert res.output == f"Error: {tmp_path / 'nowhere.npy'}: noise samples file not found\n"
    assert not (tmp_path / "o").exists()


def test_recorded_samples_are_used(tmp_path):
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    rng = np.random.default_rng(2)
    np.save(tmp_path / "w.npy", rng.normal(0, 0.387, size=(5000, 2)))
    raw["noise"] = {"samples_file": "w.npy"}
    raw["unseen"] = {"rule": "window", "window": [[-2, 2], [-2, 2]]}
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    res = run("build", str(cfg), "--out", str(tmp_path / "o"), "--json", "--no-prism")
    data = json.loads(res.output)
    assert data["samples"] == 5000 and data["pilot_samples"] == 0
    assert data["window"] == [[-2, 2], [-2, 2]]


def test_help_teaches():
    res = run("build", "--help")
    assert "Build the interval MDP abstraction of CONFIG" in res.output
    assert "--method [stp|mtp]" in res.output and "--json" in res.output


def test_verify_geometry_agrees_and_a_disagreement_fails(tmp_path, monkeypatch):
    cfg = str(CONFIGS / "example1.yaml")
    res = run("build", cfg, "--out", str(tmp_path / "ok"), "--no-prism", "--verify-geometry", "30")
    assert "geometry: 60 pairs re-decided by the reference, all agree" in res.output

    import mtimdp_cli.geometry_check as geometry_check  # build imports it when it runs

    monkeypatch.setattr(geometry_check, "verify_sample",
                        lambda ab, n, seed: ["cell 7, target 3: x"])
    bad = CliRunner().invoke(cli, ["build", cfg, "--out", str(tmp_path / "bad"), "--no-prism",
                                   "--verify-geometry", "5"])
    assert bad.exit_code == 2
    assert bad.output == ("Error: geometry check: 1 disagreements with the reference, first: "
                          "cell 7, target 3: x\n")
    assert not (tmp_path / "bad").exists()


def test_asking_for_prism_files_of_a_task_they_cannot_state_says_so(tmp_path):
    from pathlib import Path

    cfg = Path(__file__).resolve().parents[1] / "configs" / "double_integrator_safety.yaml"
    r = CliRunner().invoke(cli, ["build", str(cfg), "--out", str(tmp_path / "s"), "--prism"])
    assert r.exit_code == 0, r.output
    assert ("no PRISM files: the build's PRISM model states finite-horizon reach-avoid, this "
            "task is safety; `mtimdp solve DIR --backend prism` exports and solves its "
            "product") in r.output
    assert not (tmp_path / "s" / "prism").exists()
    assert (tmp_path / "s" / "build.json").is_file()
