"""The benchmark tables of the documents are the stored results, rendered by the benchmark code.

* benchmarks/README.md, docs/benchmarks.md and the README's ``bench-table`` block hold exactly
  what ``benchmarks.report`` makes of the stored results (``python -m benchmarks.report``
  rewrites them; this fails when they are stale);
* the rendered numbers are the stored values (read back from the tables, not just "it ran");
* ``benchmarks.suite`` writes into its own folder only, and marks every row stored or fresh.
"""

from __future__ import annotations

import copy
import json
import os
import re
import subprocess
import sys
import time

import pytest

from benchmarks import report, run

from .conftest import ROOT

RESULTS = json.loads(report.RESULTS.read_text())
SUITE = json.loads(report.SUITE_REFERENCE.read_text())
SECTIONS = report.sections()


def rows_of(section: str) -> list[list[str]]:
    """The body rows of the (first) markdown table of a rendered section."""
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]


def row(section: str, start: str) -> list[str]:
    found = [r for r in rows_of(section) if r[0].startswith(start)]
    assert len(found) == 1, (start, found)
    return found[0]


def value(cell: str, i: int = 0) -> float:
    """The ``i``-th number of a cell (thousands commas allowed)."""
    return float(re.findall(r"-?\d[\d,]*\.?\d*(?:e[-+]?\d+)?", cell)[i].replace(",", ""))


def close(shown: float, stored: float) -> bool:
    """Equal up to the three significant digits (or whole units) the tables print."""
    return abs(shown - stored) <= max(abs(stored) * 5e-3, 0.5 if abs(stored) >= 100 else 0)


# ---------------------------------------------------------------------------------------------
# The documents are what the renderer makes of the stored results
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("doc", report.DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_generated_sections_are_up_to_date(doc):
    text = doc.read_text()
    assert report.fill(text, SECTIONS) == text, (
        f"{doc.relative_to(ROOT)} is stale: run `python -m benchmarks.report`")


def test_the_readme_block_is_up_to_date():
    text = report.FRONT.read_text()
    new = report.fill_front(text, SECTIONS)
    assert new is not None, "README.md has no <!-- bench-table:begin --> ... end block"
    assert new == text, "README.md's bench-table block is stale: run `python -m benchmarks.report`"


def test_every_table_is_in_a_document_and_every_marker_names_a_table():
    named = set()
    for doc in report.DOCS:
        text = doc.read_text()
        names = re.findall(r"<!-- generated:([a-z0-9_]+):begin -->", text)
        assert names == re.findall(r"<!-- generated:([a-z0-9_]+):end -->", text), doc
        named |= set(names)
    assert named == set(SECTIONS) - {"headline"}
    assert "<!-- generated:" not in report.FRONT.read_text()


def test_fill_replaces_only_the_text_between_the_markers():
    text = ("intro\n<!-- generated:growth:begin -->\nold table\n<!-- generated:growth:end -->\n"
            "outro <!-- bench-table:begin --> x\n")
    out = report.fill(text, {"growth": "NEW\n"})
    assert out == ("intro\n<!-- generated:growth:begin -->\n" + report.NOTE + "\nNEW\n"
                   "<!-- generated:growth:end -->\noutro <!-- bench-table:begin --> x\n")
    assert report.fill(out, {"growth": "NEW\n"}) == out
    with pytest.raises(KeyError):
        report.fill(text.replace("growth", "nosuch"), {"growth": ""})
    front = "a\n<!-- bench-table:begin -->\nold\n<!-- bench-table:end -->\nb\n"
    assert report.fill_front(front, {"headline": "H\n"}) == (
        "a\n<!-- bench-table:begin -->\n" + report.NOTE + "\nH\n<!-- bench-table:end -->\nb\n")
    assert report.fill_front("no block here\n", {"headline": "H\n"}) is None


def test_a_readme_without_the_block_is_left_alone(tmp_path, monkeypatch, capsys):
    doc, front = tmp_path / "doc.md", tmp_path / "README.md"
    doc.write_text("<!-- generated:growth:begin -->\n<!-- generated:growth:end -->\n")
    front.write_text("# front page, no block\n")
    monkeypatch.setattr(report, "DOCS", (doc,))
    monkeypatch.setattr(report, "FRONT", front)
    monkeypatch.setattr(report, "ROOT", tmp_path)
    assert report.regenerate(check=True) == ["doc.md"]
    assert report.regenerate() == ["doc.md"]
    assert report.regenerate(check=True) == []
    assert front.read_text() == "# front page, no block\n"
    assert "no <!-- bench-table:begin -->" in capsys.readouterr().err
    assert SECTIONS["growth"] in doc.read_text()


# ---------------------------------------------------------------------------------------------
# The numbers are the stored values
# ---------------------------------------------------------------------------------------------

def test_the_target_table_holds_the_stored_figures():
    t = SECTIONS["targets"]
    for start, stored in (("double integrator 22x22", RESULTS["di22_mtp"]["rmdp"]["total_s"]),
                          ("all five partitions", RESULTS["di_table"]["total_s"]),
                          ("Example 1", RESULTS["example1"]["total_s"]),
                          ("double integrator 44x44", RESULTS["di44_stp"]["total_s"]),
                          ("200x200", RESULTS["scale_2d"]["total_s"]),
                          ("3-D triple integrator", RESULTS["scale_3d"]["mtp"]["total_s"]),
                          ("44x44 STP reach-avoid", RESULTS["spec_inf"]["plain"]["solve_s"]),
                          ("bundled solver's memory",
                           RESULTS["solver_bundled"]["bytes_per_transition"])):
        assert close(value(row(t, start)[1]), stored), start
    assert value(row(t, "double integrator 22x22")[4]) == RESULTS["di22_mtp"]["paper_s"]
    assert close(value(row(t, "200x200")[4]), RESULTS["scale_2d"]["peak_mb"])


def test_the_like_for_like_table_holds_the_stored_figures():
    lf = RESULTS["like_for_like"]
    t = SECTIONS["like_for_like"]
    for start, key in (("`mtimdp solve", "mtimdp"), ("Storm", "storm"), ("PRISM", "prism")):
        r, stored = row(t, start), lf[key]
        assert close(value(r[1]), stored["whole_s"]), key
        assert close(value(r[2]), stored["parse_s"] + stored.get("model_s", 0.0)), key
        assert close(value(r[3]), stored["solver_s"]), key
        assert close(value(r[4]), stored["peak_mb"] / 1024), key
    storm = row(t, "Storm")[1]
    assert f"({lf['storm']['whole_s'] / lf['mtimdp']['whole_s']:.1f}x)" in storm
    assert f"{lf['states']:,} states, {lf['transitions']:,} transitions" in t


def test_the_dynabs_and_whole_process_tables_hold_the_stored_figures():
    dd = RESULTS["dynabs_di"]
    for key in ("22x22", "44x44"):
        r = row(SECTIONS["dynabs_di"], key)
        assert close(value(r[1]), dd[key]["dynabs"]["wall_s"])
        assert close(value(r[1], 1), dd[key]["dynabs"]["cpu_s"])
        assert close(value(r[2]), dd[key]["mtimdp"]["whole_s"])
        assert value(r[3]) == dd[key]["dynabs"]["pairs"]
        assert value(r[3], 1) == dd[key]["mtimdp"]["state_actions"]
    w = SECTIONS["whole_process"]
    assert close(value(row(w, "`mtimdp --version`")[1]),
                 RESULTS["startup"]["version"]["wall_s"])
    r = row(w, "double integrator 44x44")
    assert close(value(r[1]), RESULTS["cli"]["di44_stp"]["whole_s"])
    assert close(value(r[2]), RESULTS["cli"]["di44_stp"]["in_process_s"])


def test_the_headline_holds_the_stored_figures():
    h = SECTIONS["headline"]
    assert close(value(row(h, "double integrator 22x22")[1]),
                 RESULTS["di22_mtp"]["rmdp"]["total_s"])
    r = row(h, "one interval MDP file")
    lf = RESULTS["like_for_like"]
    assert close(value(r[1]), lf["mtimdp"]["whole_s"])
    assert close(value(r[2]), lf["storm"]["whole_s"])
    assert close(value(r[2], 1), lf["prism"]["whole_s"])
    r = row(h, "the paper's double integrator 44x44")
    assert close(value(r[1]), RESULTS["dynabs_di"]["44x44"]["mtimdp"]["whole_s"])
    assert close(value(r[2]), RESULTS["dynabs_di"]["44x44"]["dynabs"]["wall_s"])
    assert "docs/benchmarks.md" in h


def test_the_suite_table_holds_the_stored_rows_marked_stored():
    rows = rows_of(SECTIONS["suite"])
    assert len(rows) == sum(len(per) for per in SUITE.values())
    for r in rows:
        ip = SUITE[r[0]][r[1]]["in_process"]
        assert value(r[2]) == ip["cells"]
        assert value(r[3]) == ip["enabled_pairs"]
        assert value(r[4]) == ip["transitions"]
        assert float(r[6]) == ip["mean_bound"]
        assert close(value(r[7]), ip["build_s"])
        assert r[-1].startswith(f"stored {ip['measured']['utc']}, load ")


def test_every_measured_table_says_when_where_and_at_what_load():
    for name in ("targets", "growth", "like_for_like", "dynabs_di", "whole_process"):
        first = SECTIONS[name].splitlines()[0]
        assert first.startswith("_Measured") and "load average" in first, name
        assert "CPUs" in first, name
    for case in RESULTS.values():
        m = case["measured"]
        assert m["utc"] and m["cpus"] and (m.get("load_avg") or m.get("load_range"))


def test_the_renderer_reads_the_values_it_is_given():
    res = copy.deepcopy(RESULTS)
    res["di22_mtp"]["rmdp"]["total_s"] = 0.75
    res["di22_mtp"]["measured"] = {"utc": "2030-01-02 03:04", "load_avg": [2.5, 2.0, 1.0],
                                   "load_avg_after": [3.25, 2.0, 1.0], "cpus": 8,
                                   "usable_cpus": 4, "python": "3.99.0", "numpy": "9.9"}
    t = report.targets(res)
    r = row("\n".join(t), "double integrator 22x22")
    assert r[1:4] == ["0.75 s", "<= 0.5 s", "**no**"]
    assert "`di22_mtp` 2030-01-02 03:04 UTC at load average (1 min) 2.50 (3.25 after)" in t[0]
    assert "Machine: 8 CPUs (4 usable)" in t[0]
    assert "python 3.99.0, numpy 9.9" in t[0]
    del res["like_for_like"]
    assert report.like_for_like(res) == ["_Not measured yet._"]


# ---------------------------------------------------------------------------------------------
# What the benchmark commands write
# ---------------------------------------------------------------------------------------------

def test_a_run_records_the_machine_and_the_load_beside_each_case(tmp_path, monkeypatch):
    real = subprocess.run

    def fake(argv, **kw):  # the case's process; the machine record's git calls run for real
        if argv[1:3] != ["-m", "benchmarks.cases"]:
            return real(argv, **kw)
        assert argv[3:] == ["di22_mtp"]
        return subprocess.CompletedProcess(argv, 0, stdout='{"total_s": 0.5}\n', stderr="")

    monkeypatch.setattr(run.subprocess, "run", fake)
    path = tmp_path / "results.json"
    path.write_text('{"growth": {"rows": []}}')
    run.main(["di22_mtp"], results_path=path, regenerate=False)
    out = json.loads(path.read_text())
    assert out["growth"] == {"rows": []}  # the cases not run keep their figures
    m = out["di22_mtp"]["measured"]
    assert out["di22_mtp"]["total_s"] == 0.5
    assert m["cpus"] == os.cpu_count() and len(m["load_avg"]) == 3
    assert len(m["load_avg_after"]) == 3 and m["python"] and m["numpy"]
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d", m["utc"])


def _written_since(t0: float) -> list[str]:
    """Files of the repository's benchmark results and documents modified since ``t0``."""
    paths = [*report.DOCS, report.FRONT, *(ROOT / "benchmarks").glob("*.json"),
             *(ROOT / "benchmarks").glob("*.md")]
    return [str(p) for p in paths if p.exists() and p.stat().st_mtime >= t0]


def test_the_suite_writes_only_into_its_own_folder_and_marks_rows(tmp_path):
    out = tmp_path / "suite-out"
    t0 = time.time()
    env = {**os.environ, "MTIMDP_SUITE_OUT": str(out), "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "benchmarks.suite", "spacecraft_1d@stp",
                           "--only", "in_process"], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert _written_since(t0) == []
    assert sorted(p.name for p in out.iterdir()) == ["suite.md", "suite_results.json"]
    fresh = json.loads((out / "suite_results.json").read_text())
    assert list(fresh) == ["spacecraft_1d"] and list(fresh["spacecraft_1d"]) == ["stp"]
    ip = fresh["spacecraft_1d"]["stp"]["in_process"]
    assert ip["cells"] == SUITE["spacecraft_1d"]["stp"]["in_process"]["cells"]
    assert ip["measured"]["cpus"] == os.cpu_count()
    rows = {(r[0], r[1]): r for r in rows_of(proc.stdout.split("\n\n", 1)[1])}
    assert rows[("spacecraft_1d", "stp")][-1].startswith(f"fresh {ip['measured']['utc']}")
    assert rows[("spacecraft_1d", "mtp")][-1].startswith("stored ")
    assert rows[("robot", "stp")][-1].startswith("stored ")
    assert (out / "suite.md").read_text().strip() == proc.stdout.strip()


def test_adopting_fresh_rows_keeps_the_closed_loop_of_the_same_model(tmp_path, monkeypatch):
    reference = tmp_path / "suite_results.json"
    reference.write_text(json.dumps({"robot": SUITE["robot"]}))
    fresh_row = copy.deepcopy(SUITE["robot"]["stp"])
    sim_measured = fresh_row["in_process"].pop("simulation_measured")
    fresh_row["in_process"].pop("simulation")
    fresh_row["in_process"]["measured"] = {"utc": "2030-01-01 00:00", "load_1min": 0.5}
    fresh = tmp_path / "fresh.json"
    fresh.write_text(json.dumps({"robot": {"stp": fresh_row}, "uav_2d": SUITE["uav_2d"]}))
    monkeypatch.setattr(report, "SUITE_REFERENCE", reference)
    assert report.adopt_suite(fresh) == 3
    stored = json.loads(reference.read_text())
    ip = stored["robot"]["stp"]["in_process"]
    assert ip["measured"]["utc"] == "2030-01-01 00:00"
    assert ip["simulation"] == SUITE["robot"]["stp"]["in_process"]["simulation"]
    assert ip["simulation_measured"] == sim_measured  # the date of the run that simulated
    assert stored["robot"]["mtp"] == SUITE["robot"]["mtp"]
    assert stored["uav_2d"] == SUITE["uav_2d"]


def test_a_case_skipped_for_a_missing_peer_keeps_its_stored_figures(tmp_path, monkeypatch):
    real = subprocess.run

    def fake(argv, **kw):
        if argv[1:3] != ["-m", "benchmarks.cases"]:
            return real(argv, **kw)
        return subprocess.CompletedProcess(argv, 0, stderr="",
                                           stdout='{"skipped": "set MTIMDP_DYNABS"}\n')

    monkeypatch.setattr(run.subprocess, "run", fake)
    path = tmp_path / "results.json"
    stored = {"dynabs_di": RESULTS["dynabs_di"]}
    path.write_text(json.dumps(stored))
    run.main(["dynabs_di", "solver_prism"], results_path=path, regenerate=False)
    out = json.loads(path.read_text())
    assert out["dynabs_di"] == RESULTS["dynabs_di"]
    assert out["solver_prism"]["skipped"] == "set MTIMDP_DYNABS"  # nothing stored: recorded
