"""`compare` reproduces the paper's Table I (STP column) and orders STP <= MTP <= MTP-RMDP."""

from __future__ import annotations

import csv
import io
import json

import pytest
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli
from mtimdp_cli.compare import compare, render
from mtimdp_cli.config import load_config

from .conftest import CONFIGS

PAPER_STP = {18: (6423, 54.3), 20: (13155, 62.5), 22: (22422, 61.1)}


@pytest.fixture(scope="module")
def paper_entries():
    cfg = load_config(CONFIGS / "double_integrator_paper.yaml")
    return compare(cfg, ("stp", "mtp"), (11, 15, 18, 20, 22))


def by(entries, method):
    return {e.cells_per_axis: e for e in entries if e.method == method}


def test_stp_column_matches_the_paper(paper_entries):
    stp = by(paper_entries, "stp")
    assert stp[11].state_actions == 0 and stp[15].state_actions == 0
    for cells, (transitions, reach) in PAPER_STP.items():
        assert abs(stp[cells].transitions / transitions - 1) < 0.05
        assert abs(stp[cells].reach_percent - reach) <= 1.5


def test_mtp_everywhere_and_never_below_stp(paper_entries):
    stp, mtp, rmdp = (by(paper_entries, m) for m in ("stp", "mtp", "mtp-rmdp"))
    for cells in (11, 15, 18, 20, 22):
        assert mtp[cells].state_actions > 0
        assert rmdp[cells].reach_percent >= mtp[cells].reach_percent
        assert rmdp[cells].mean_lower >= mtp[cells].mean_lower - 1e-12
        if stp[cells].state_actions:
            assert mtp[cells].reach_percent >= stp[cells].reach_percent
            assert mtp[cells].mean_lower >= stp[cells].mean_lower - 1e-12


def test_rendered_table_shows_dashes_where_stp_has_no_action(paper_entries):
    c_star = [e for e in paper_entries if not e.method.endswith("-paper")]  # the c* reading
    rows = list(csv.reader(io.StringIO(render(c_star, "csv"))))
    header, body = rows[0], rows[1:]
    assert header[:3] == ["Partition", "Transitions STP", "Transitions MTP"]
    assert [r[0] for r in body] == ["11^2", "15^2", "18^2", "20^2", "22^2"]
    col = header.index("Reach [%] STP")
    assert [r[col] for r in body[:2]] == ["--", "--"] and body[2][col] != "--"
    md = render(c_star, "markdown").splitlines()
    assert md[0].startswith("| Partition |") and md[1].startswith("|---|") and len(md) == 7
    data = json.loads(render(c_star, "json"))
    assert len(data) == 15 and {d["method"] for d in data} == {"stp", "mtp", "mtp-rmdp"}
    assert all("guarantee" not in d and "alpha_reported" not in d for d in data)


def test_cli_compare_and_bad_partitions():
    cfg = str(CONFIGS / "double_integrator.yaml")
    res = CliRunner().invoke(cli, ["compare", "stp", "mtp", cfg, "--partitions", "11,18",
                                   "--format", "csv"])
    assert res.exit_code == 0, res.output
    assert res.output.splitlines()[1].startswith("11^2,--,")
    bad = CliRunner().invoke(cli, ["compare", "stp", "mtp", cfg, "--partitions", "11,x"])
    assert bad.exit_code == 2
    assert bad.output == ("Error: --partitions: expected comma-separated whole numbers, "
                          "got '11,x'\n")
