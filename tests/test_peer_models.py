"""Acceptance: every documented value of the public PRISM and Storm interval test models
(../shared/peer_models, SOURCES.txt) reproduced from the command line with ``--property``,
within the source's own tolerance."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli

from .peer_values import PEER_MODELS, PEER_VALUES

pytestmark = pytest.mark.skipif(not PEER_MODELS.is_dir(),
                                reason=f"{PEER_MODELS} is absent (a user's clone)")


@pytest.mark.parametrize("row", PEER_VALUES, ids=[f"{r.model}:{r.prop}" for r in PEER_VALUES])
def test_documented_value_from_the_command_line(row, tmp_path):
    # unbounded values are limits: iterate until the bracket is well inside the tolerance
    res = CliRunner().invoke(cli, ["solve", str(PEER_MODELS / row.model), "--property",
                                   row.prop, "--out", str(tmp_path / "out"), "--json",
                                   "--tolerance", str(min(row.tol / 10, 1e-6))])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["value_initial"] == pytest.approx(row.value, abs=row.tol)
    written = json.loads((tmp_path / "out" / "solution.json").read_text())
    assert written["property"] == row.prop
    assert written["values"][written["initial_state"]] == out["value_initial"]


def test_a_properties_file_solves_every_property(tmp_path):
    rows = [r for r in PEER_VALUES if r.model == "storm/tiny-03.drn"]
    props = tmp_path / "tiny.props"
    props.write_text("// Storm's four directions\n" + "\n".join(r.prop for r in rows) + "\n")
    res = CliRunner().invoke(cli, ["solve", str(PEER_MODELS / "storm/tiny-03.drn"),
                                   "--property", str(props), "--out", str(tmp_path / "o"),
                                   "--json"])
    assert res.exit_code == 0, res.output
    got = json.loads(res.output)["properties"]
    assert [g["property"] for g in got] == [r.prop for r in rows]
    for g, r in zip(got, rows, strict=True):
        assert g["value_initial"] == pytest.approx(r.value, abs=r.tol)


def test_zero_lower_bounds_unbounded_is_answered_where_storm_and_prism_refuse(tmp_path):
    # None of the peer models has a zero lower bound; this one does (s0's self-loop, an end
    # component nature may keep). s1 goal, s2 a trap. Nature min: p = (1/4, 1/4, 1/2) gives
    # V = 1/4 + V/4 = 1/3 (the other vertex, (1/2, 1/4, 1/4), gives 1/2); nature max: p(s1) =
    # 1/2 and the rest split so that V = 1/2 + V/4 = 2/3.
    tra = tmp_path / "m.tra"
    tra.write_text("3 1 3\n0 0 0 [0,0.5]\n0 0 1 [0.25,0.5]\n0 0 2 [0.25,0.5]\n")
    tra.with_suffix(".lab").write_text('0="init" 1="goal"\n0: 0\n1: 1\n')
    for prop, want in (('Pmaxmin=? [ F "goal" ]', 1 / 3), ('Pmaxmax=? [ F "goal" ]', 2 / 3)):
        res = CliRunner().invoke(cli, ["solve", str(tra), "--property", prop, "--out",
                                       str(tmp_path / "o"), "--force", "--json",
                                       "--tolerance", "1e-12"])
        assert res.exit_code == 0, res.output
        out = json.loads(res.output)
        assert out["value_initial"] == pytest.approx(want, abs=1e-11)
        assert out["interval_iteration"]["converged"]
    pytest.importorskip("stormpy")
    res = CliRunner().invoke(cli, ["solve", str(tra), "--property", 'Pmaxmin=? [ F "goal" ]',
                                   "--backend", "storm", "--out", str(tmp_path / "s")])
    assert res.exit_code == 2 and "graph preservation" in res.output, res.output
    assert not (tmp_path / "s").exists()


def test_a_bad_property_is_one_line_exit_2(tmp_path):
    res = CliRunner().invoke(cli, ["solve", str(PEER_MODELS / "storm/tiny-01.drn"),
                                   "--property", 'Pmaxmin=? [ F "nolabel" ]',
                                   "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert len(res.output.strip().splitlines()) == 1 and "nolabel" in res.output
    assert not (tmp_path / "o").exists()
