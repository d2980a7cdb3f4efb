"""`mtimdp batch`: many configs into run folders, summary.json/csv and a JUnit report; expect
checks as failures, broken configs as errors, exit statuses, and --jobs 2 equal to --jobs 1."""

from __future__ import annotations

import csv
import json
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mtimdp_cli import batch, pipeline
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config
from mtimdp_cli.errors import ConfigError

BASE = Path(__file__).resolve().parent.parent / "configs" / "double_integrator.yaml"
RECORD_VALUES = ("reach_fraction", "mean_lower", "alpha_union", "state_actions", "transitions",
                 "violations")


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def write_config(folder: Path, name: str, cells: int = 11, **changes) -> Path:
    """The double integrator on a small grid (fast), with top-level sections replaced."""
    raw = yaml.safe_load(BASE.read_text())
    raw.pop("expect", None)  # the shipped gate is for the shipped grid
    raw.update(name=name, partition={"cells": [cells, cells]}, simulate={"runs": 50})
    raw.update(changes)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def junit(path: Path) -> tuple[ET.Element, list[ET.Element]]:
    suites = ET.parse(path).getroot()
    assert suites.tag == "testsuites"
    (suite,) = suites.findall("testsuite")
    return suite, suite.findall("testcase")


def records(out: Path) -> list[dict]:
    return json.loads((out / "summary.json").read_text())


def test_all_pass_summary_equals_run_config(tmp_path):
    cfgs = [write_config(tmp_path / "c", "di"),
            write_config(tmp_path / "c", "di_stp", method="stp"),
            write_config(tmp_path / "c", "di15", cells=15,
                         expect={"min_reach_fraction": 0.5, "max_violations": 0})]
    out = tmp_path / "batch"
    res = run("batch", *cfgs, "--out", out)
    assert res.exit_code == 0, res.output
    assert "3 configs: 3 passed, 0 failed, 0 errors" in res.output
    table = [ln for ln in res.output.splitlines() if not ln.startswith("warning:")]
    assert [ln.split()[:2] for ln in table[:3]] == \
        [["di", "PASSED"], ["di_stp", "PASSED"], ["di15", "PASSED"]]
    recs = records(out)
    assert [r["name"] for r in recs] == ["di", "di_stp", "di15"]
    assert [r["out"] for r in recs] == [str(out / "di-mtp"), str(out / "di_stp-stp"),
                                        str(out / "di15-mtp")]
    for cfg, rec in zip(cfgs, recs):
        ref = pipeline.run_config(cfg, tmp_path / "ref" / cfg.stem)
        assert rec["config"] == str(cfg) and rec["status"] == "passed" and rec["message"] == ""
        assert rec["method"] == ref["build"]["method"]
        assert rec["reach_fraction"] == ref["solve"]["reach_fraction"]
        assert rec["mean_lower"] == ref["solve"]["mean_lower"]
        assert rec["alpha_union"] == ref["build"]["alpha_union"]
        assert rec["state_actions"] == ref["build"]["state_actions"]
        assert rec["transitions"] == ref["build"]["transitions"]
        assert rec["violations"] == ref["simulation"]["violations"]
        assert rec["expect"] == json.loads(json.dumps(ref["expect"]))
        assert {"solution.json", "controller.json", "simulation.json"} <= \
            {p.name for p in Path(rec["out"]).iterdir()}
    assert [e["check"] for e in recs[2]["expect"]] == ["min_reach_fraction", "max_violations"]

    with (out / "summary.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == batch.CSV_COLUMNS and len(rows) == 3
    for row, rec in zip(rows, recs):
        assert row["name"] == rec["name"] and row["status"] == "passed"
        for key in RECORD_VALUES:
            assert float(row[key]) == rec[key]
    assert rows[2]["checks"] == "min_reach_fraction ok; max_violations ok"

    suite, cases = junit(out / "junit.xml")
    assert list(suite.attrib)[:4] == ["name", "tests", "failures", "errors"]
    assert (suite.get("name"), suite.get("tests"), suite.get("failures"),
            suite.get("errors")) == ("mtimdp batch", "3", "0", "0")
    assert [(c.get("classname"), c.get("name")) for c in cases] == \
        [("mtimdp.batch", "di"), ("mtimdp.batch", "di_stp"), ("mtimdp.batch", "di15")]
    assert all(float(c.get("time")) >= 0 and c.find("failure") is None
               and c.find("error") is None for c in cases)

    # --json: the same records; --junit elsewhere.
    res = run("batch", cfgs[0], "--out", tmp_path / "b2", "--junit", tmp_path / "r" / "j.xml",
              "--json", "--no-simulate")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["ok"] and data["passed"] == 1 and data["runs"] == records(tmp_path / "b2")
    assert data["runs"][0]["violations"] is None
    assert junit(tmp_path / "r" / "j.xml")[0].get("tests") == "1"
    assert not (tmp_path / "b2" / "junit.xml").exists()


def test_missed_expect_is_one_failure(tmp_path):
    cfgs = [write_config(tmp_path, "good"),
            write_config(tmp_path, "greedy", expect={"min_reach_fraction": 0.99})]
    out = tmp_path / "batch"
    res = run("batch", *cfgs, "--out", out, "--no-simulate", "-q")
    assert res.exit_code == 1, res.output
    recs = records(out)
    assert [r["status"] for r in recs] == ["passed", "failed"]
    got = recs[1]["reach_fraction"]
    want = f"expect min_reach_fraction: want 0.99, got {got:.6g}"
    assert recs[1]["message"] == want and want in res.output
    assert "2 configs: 1 passed, 1 failed, 0 errors" in res.output
    suite, cases = junit(out / "junit.xml")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("2", "1", "0")
    failures = suite.findall("./testcase/failure")
    assert len(failures) == 1 and failures[0].get("message") == want
    assert cases[1].find("failure") is failures[0]


def test_broken_configs_are_errors_and_the_others_run(tmp_path, monkeypatch):
    bad_b = write_config(tmp_path, "singular", system={"A": [[1, 1], [0, 1]],
                                                       "B": [[1, 0], [0, 0]]})
    too_big = write_config(tmp_path, "big_block", targets={"shapes": [[12, 1]]})  # fails in build
    not_yaml = tmp_path / "broken.yaml"
    not_yaml.write_text("horizon: [1,\n")
    good = write_config(tmp_path, "good")
    out = tmp_path / "batch"
    res = run("batch", bad_b, too_big, not_yaml, good, "--out", out, "--no-simulate", "-q")
    assert res.exit_code == 1, res.output
    recs = records(out)
    assert [r["status"] for r in recs] == ["error", "error", "error", "passed"]
    with pytest.raises(ConfigError) as exc:
        load_config(bad_b)
    assert recs[0]["message"] == str(exc.value) and "\n" not in recs[0]["message"]
    assert "system.B" in recs[0]["message"] and recs[0]["out"] is None
    assert recs[1]["message"].endswith("targets.shapes: expected blocks that fit in the grid "
                                       "(11, 11), got [12, 1]")
    assert recs[2]["name"] == "broken" and "valid YAML" in recs[2]["message"]
    assert all(r["error_type"] == "mtimdp_cli.errors.ConfigError" and r["traceback"] is None
               for r in recs[:3])
    assert (out / "good-mtp" / "solution.json").is_file()
    suite, cases = junit(out / "junit.xml")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("4", "0", "3")
    errors = [c.find("error") for c in cases]
    assert errors[0].get("message") == str(exc.value)
    assert errors[0].get("type") == "mtimdp_cli.errors.ConfigError" and errors[3] is None
    assert [c.get("name") for c in cases] == ["singular", "big_block", "broken", "good"]

    # Not a library error (a bug): the type joins the message, the traceback is kept.
    def boom(path, *args, **kwargs):
        if Path(path).stem == "good":
            raise RuntimeError("boom\nsecond line")
        return real(path, *args, **kwargs)

    real = pipeline.run_config
    monkeypatch.setattr(pipeline, "run_config", boom)
    r = batch.run_batch([good, write_config(tmp_path, "fine")], tmp_path / "b2", simulate=False)
    assert not r.ok and r.counts == {"passed": 1, "failed": 0, "error": 1}
    rec = r.records[0]
    assert rec["message"] == "RuntimeError: boom | second line"
    assert rec["error_type"] == "RuntimeError" and "Traceback" in rec["traceback"]
    err = junit(r.junit)[1][0].find("error")
    assert err.get("type") == "RuntimeError" and "raise RuntimeError" in err.text


def test_jobs_2_equals_jobs_1(tmp_path):
    cfgs = [write_config(tmp_path / "a", "di"),
            write_config(tmp_path / "b", "di", method="stp"),  # same name, other method
            write_config(tmp_path / "c", "di"),  # same name and method: folder di-mtp-2
            write_config(tmp_path, "di15", cells=15, expect={"min_reach_fraction": 0.99}),
            write_config(tmp_path, "singular", system={"A": [[1, 0], [0, 1]],
                                                       "B": [[0, 0], [0, 0]]})]
    one, two = tmp_path / "one", tmp_path / "two"
    r1 = batch.run_batch(cfgs, one, 1)
    res = run("batch", *cfgs, "--out", two, "--jobs", 2, "-q")
    assert res.exit_code == 1, res.output
    assert "(jobs 2)" in res.output and r1.jobs == 1

    def normal(out: Path) -> list[dict]:
        text = (out / "summary.json").read_text().replace(str(out), "OUT")
        return [{k: v for k, v in r.items() if k != "seconds"} for r in json.loads(text)]

    assert json.dumps(normal(one)) == json.dumps(normal(two))
    folders = [r["out"] for r in records(two)]
    assert folders == [str(two / f) for f in ("di-mtp", "di-stp", "di-mtp-2", "di15-mtp")] \
        + [None]
    assert [c.get("name") for c in junit(two / "junit.xml")[1]] == \
        ["di", "di-2", "di-3", "di15", "singular"]
    for name in ("di-mtp", "di-stp", "di-mtp-2", "di15-mtp"):
        with np.load(one / name / "abstraction.npz") as a, \
                np.load(two / name / "abstraction.npz") as b:
            assert sorted(a.files) == sorted(b.files)
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"{name}: {key}")
        s1, s2 = (json.loads((o / name / "solution.json").read_text()) for o in (one, two))
        assert s1["lower"] == s2["lower"] and s1["upper"] == s2["upper"]

    def no_times(path: Path) -> str:
        return re.sub(r'time="[0-9.]+"', "", path.read_text().replace(str(path.parent), "OUT"))

    assert no_times(one / "junit.xml") == no_times(two / "junit.xml")


class InlineExecutor:
    """A stand-in for a cluster executor: ``submit`` returns a non-``concurrent.futures``
    future (as a Ray adapter might), run here."""

    def __init__(self):
        self.submitted = 0

    def submit(self, fn, *args):
        self.submitted += 1
        value = fn(*args)
        return type("Done", (), {"result": lambda self, timeout=None: value})()


def test_any_executor(tmp_path):
    cfgs = [write_config(tmp_path, "di"), write_config(tmp_path, "di15", cells=15)]
    ex = InlineExecutor()
    r = batch.run_batch(cfgs, tmp_path / "ex", 4, simulate=False, executor=ex)
    ref = batch.run_batch(cfgs, tmp_path / "ref", simulate=False)
    assert ex.submitted == 2 and r.ok and r.jobs == 0
    for a, b in zip(r.records, ref.records):
        assert {k: a[k] for k in RECORD_VALUES} == {k: b[k] for k in RECORD_VALUES}


def test_workers_run_single_threaded():
    numba = pytest.importorskip("numba")
    before = os.environ.get("OPENBLAS_NUM_THREADS")
    with batch.process_pool(1) as pool:
        with batch.single_threaded_children():
            futures = [pool.submit(numba.get_num_threads),
                       pool.submit(os.getenv, "OPENBLAS_NUM_THREADS")]
        assert [f.result() for f in futures] == [1, "1"]
    assert os.environ.get("OPENBLAS_NUM_THREADS") == before  # this process's is restored


def test_expect_lower_bound_and_violations(tmp_path):
    passing = write_config(tmp_path, "pass", expect={"min_lower_bound": 0.99, "at": [0, 0],
                                                     "max_violations": 0})
    failing = write_config(tmp_path, "fail", expect={"min_lower_bound": 0.5, "at": [9, 9],
                                                     "max_violations": 0})
    r = batch.run_batch([passing, failing], tmp_path / "sim", runs=20)
    p, f = r.records
    assert p["status"] == "passed" and f["status"] == "failed" and not r.ok
    assert [(e["check"], e["ok"]) for e in p["expect"]] == \
        [("min_lower_bound", True), ("max_violations", True)]
    assert p["expect"][0]["got"] == 1.0 and p["expect"][1]["got"] == p["violations"] == 0
    assert [(e["check"], e["ok"]) for e in f["expect"]] == \
        [("min_lower_bound", False), ("max_violations", True)]
    assert f["message"] == "expect min_lower_bound at [9.0, 9.0]: want 0.5, got 0"

    # With the simulation off max_violations is skipped, with a note: not a failure.
    r = batch.run_batch([passing, failing], tmp_path / "nosim", simulate=False)
    p, f = r.records
    skip = "expect max_violations: want 0, skipped: not simulated (simulation off)"
    assert p["status"] == "passed" and p["message"] == skip
    assert f["status"] == "failed"
    assert f["message"] == f"expect min_lower_bound at [9.0, 9.0]: want 0.5, got 0; {skip}"
    assert p["expect"][1] == {"check": "max_violations", "want": 0, "got": None, "ok": None,
                              "skipped": "not simulated (simulation off)"}
    suite = junit(r.junit)[0]
    assert (suite.get("failures"), suite.get("skipped")) == ("1", "0")
    cases = suite.findall("./testcase")
    assert cases[0].find("failure") is None and f"{skip} -> skipped" in \
        cases[0].find("system-out").text
    failure = cases[1].find("failure")
    assert failure.get("message") == "expect min_lower_bound at [9.0, 9.0]: want 0.5, got 0"
    assert failure.text.count("\n") == 0
    rows = list(csv.DictReader((tmp_path / "nosim" / "summary.csv").open(newline="")))
    assert [x["checks"] for x in rows] == ["min_lower_bound ok; max_violations skipped",
                                           "min_lower_bound FAILED; max_violations skipped"]
    assert rows[0]["violations"] == ""

    # A run meant to be simulated but without noise to simulate with still fails the check.
    cfg = load_config(passing).replace(expect={"max_violations": 0})
    assert pipeline.check_expectations(cfg, tmp_path, {}, None) == \
        [{"check": "max_violations", "want": 0, "got": None, "ok": False}]


@pytest.mark.parametrize("args", [
    ["--jobs", "0"],
    [],
    ["does-not-exist.yaml"],
    ["--method", "xyz"],
])
def test_bad_usage_exits_2(tmp_path, args):
    cfg = write_config(tmp_path, "di")
    if args and args[0] in ("--jobs", "--method"):
        args = [*args, cfg]
    res = CliRunner().invoke(cli, ["batch", *map(str, args), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert not (tmp_path / "o").exists()


def test_junit_escapes_and_plain_reports():
    task = batch.Task(config="c.yaml", name='a<b>&"c"', method="mtp", out="o", path="c.yaml",
                      folder="/o")
    rec = batch.error_record(task, ValueError('bad <value> & "quote"\x00\x1b\nnext'), 0.5)
    text = batch.junit_xml([rec])
    case = ET.fromstring(text.split("?>", 1)[1]).find("./testsuite/testcase")
    assert case.get("name") == 'a<b>&"c"'
    assert case.find("error").get("message") == \
        'ValueError: bad <value> & "quote"\ufffd\ufffd | next'
    assert batch.junit_xml([rec]) == text  # deterministic
    empty = batch.junit_xml([])
    assert 'tests="0" failures="0" errors="0"' in empty
    assert batch.summary_csv([]).strip() == ",".join(batch.CSV_COLUMNS)
    with pytest.raises(ValueError):
        batch.run_batch([], Path("unused"), jobs=0)
