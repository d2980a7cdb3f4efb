"""The paper mode reproduces Table I's MTP column, and the closed-form check shows it unsound.

Targets (configs/double_integrator_paper.yaml, noise seed 33): MTP transitions 26511 /
52580 at 18 / 20 cells (the paper's exact figures), reach 62.2 / 66.05 / 68.50 / 66.94 % at
15 / 18 / 20 / 22 cells, alpha 0.0020 / 0.014 / 0.033 / 0.050.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.cli.main import cli
from mtimdp_cli.compare import compare, render
from mtimdp_cli.config import load_config
from mtimdp_cli.errors import MtimdpError
from mtimdp_cli.imdp import IMDP
from mtimdp_cli.noise import noise_samples
from mtimdp_cli.paper_mode import TABLE_I, PaperMode
from mtimdp_cli.soundness import box_probability, check_against_gaussian

from .conftest import CONFIGS

PAPER = CONFIGS / "double_integrator_paper.yaml"
MEASURED_REACH = {15: 62.22, 18: 66.05, 20: 68.50, 22: 66.94}
MEASURED_ALPHA = {15: 0.0020, 18: 0.014, 20: 0.033, 22: 0.050}


@pytest.fixture(scope="module")
def entries():
    return compare(load_config(PAPER), ("stp", "mtp"), (11, 15, 18, 20, 22))


def by(entries, method):
    return {e.cells_per_axis: e for e in entries if e.method == method}


@pytest.fixture(scope="module")
def samples():
    cfg = load_config(PAPER)
    return noise_samples(cfg.noise, cfg.ndim)


def paper_build(cells, samples, method="mtp", paper=True):
    cfg = load_config(PAPER).replace(cells=(cells, cells))
    if not paper:
        cfg = cfg.replace(paper=PaperMode())
    return build_abstraction(cfg, method, samples=samples)


def test_paper_mode_hits_table_i(entries):
    mtp = by(entries, "mtp-paper")
    for cells in (15, 18, 20, 22):
        transitions, reach, _ = TABLE_I["mtp"][cells]
        assert abs(mtp[cells].transitions / transitions - 1) < 0.04
        assert abs(mtp[cells].reach_percent - reach) <= 0.5
        assert mtp[cells].reach_percent == pytest.approx(MEASURED_REACH[cells], abs=0.006)
        assert float(f"{mtp[cells].alpha_reported:.2g}") == MEASURED_ALPHA[cells]
    assert mtp[18].transitions == 26511 and mtp[20].transitions == 52580  # the paper's figures
    assert mtp[11].reach_percent == pytest.approx(65.29, abs=0.01)  # stays off (paper 61.9)
    stp = by(entries, "stp-paper")
    assert stp[18].transitions == 6423 and stp[20].transitions == 13155  # also exact
    assert stp[11].state_actions == 0 and stp[15].state_actions == 0


def test_c_star_reading_gains_only_where_stp_has_no_action(entries):
    stp, mtp = by(entries, "stp"), by(entries, "mtp")
    for cells in (18, 20, 22):
        assert mtp[cells].reach_percent == stp[cells].reach_percent
    for cells in (11, 15):
        assert stp[cells].state_actions == 0 and mtp[cells].reach_percent > 50


def test_table_prints_the_paper_values_and_the_flag(entries):
    lines = render(entries, "table").splitlines()
    header = lines[0].split("  ")
    assert "Trans MTP [paper]" in lines[0] and "Reach % MTP c*" in lines[0]
    row18 = lines[3].split()
    assert row18[0] == "18^2" and "26511" in row18 and "66.05" in row18 and "66" in row18
    assert any("paper mode" in x and "NOT covered" in x for x in lines[6:])
    assert header[0].strip() == "Partition"
    data = json.loads(render(entries, "json"))
    paper = [d for d in data if d["method"].endswith("-paper")]
    assert paper and all("NOT covered" in d["guarantee"] for d in paper)


def test_paper_hull_by_brute_force(samples):
    """(a) both cells are sub-regions, (b) lo = least max(1e-4, lo_l) over the rows listing the
    successor, hi = max hi_l; checked with dicts against the reference rows."""
    ab = paper_build(11, samples)
    ref = paper_build(11, samples, paper=False)  # same reference points, no floor
    m, acts, rows = ab.imdp, ab.actions, ref.rows
    assert m.sub_ptr is None  # a floored hull does not contain its sub-regions: not kept
    index = {int(r): i for i, r in enumerate(rows.refs)}
    checked = 0
    for c in range(0, acts.n_choices, 3):
        cells = ab.targets.members(acts.choice_action[c:c + 1])[0]
        per = []
        for cell in cells:
            r = index[int(cell)]
            seg = slice(rows.row_ptr[r], rows.row_ptr[r + 1])
            per.append({int(k): (max(1e-4, lo), hi) for k, lo, hi in
                        zip(rows.cols[seg], rows.lo[seg], rows.hi[seg])})
        succ = sorted(set().union(*per))
        r = m.choice_row[c]
        seg = slice(m.row_ptr[r], m.row_ptr[r + 1])
        assert m.cols[seg].tolist() == succ
        assert m.lo[seg].tolist() == [min(p[k][0] for p in per if k in p) for k in succ]
        assert m.hi[seg].tolist() == [max(p[k][1] for p in per if k in p) for k in succ]
        checked += 1
    assert checked > 50


def test_dynabs_count_and_alpha_by_hand(samples):
    ab = paper_build(18, samples)
    with_action = set(ab.actions.choice_state.tolist())
    idle = [i for i in range(324) if not ab.labels.goal[i] and i not in with_action]
    assert ab.transitions_reported == ab.imdp.n_transitions + len(idle) + 3
    assert ab.alpha_reported == pytest.approx(1e-8 * 324 * ab.actions.n_choices * 2, rel=1e-12)
    assert ab.alpha_paper == pytest.approx(1e-8 * 324 * ab.targets.count * ab.L_max)  # unchanged


def test_closed_form_check_finds_the_paper_modes_excess(samples):
    rep = check_against_gaussian(paper_build(22, samples))
    assert not rep.ok
    assert rep.lower_violations > 1000 and rep.upper_violations == 0
    assert rep.max_lower_excess == pytest.approx(0.063, abs=0.001)
    w = rep.worst[0]
    assert w["lo"] - w["true"] == pytest.approx(rep.max_lower_excess)


@pytest.mark.parametrize("cells", [15, 18, 22])
def test_closed_form_check_finds_nothing_in_the_sound_modes(samples, cells):
    for method in ("stp", "mtp") if cells > 15 else ("mtp",):  # no STP action below 18
        rep = check_against_gaussian(paper_build(cells, samples, method, paper=False))
        assert rep.ok and rep.entries > 0 and rep.max_lower_excess == 0.0, rep
        cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(cells, cells))
        rep = check_against_gaussian(build_abstraction(cfg, method))
        assert rep.ok and rep.entries > 0, rep


def test_closed_form_check_flags_a_planted_violation():
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(18, 18))
    ab = build_abstraction(cfg, "stp")
    m = ab.imdp
    r = int(m.choice_row[0])
    e = int(m.row_ptr[r])  # first listed successor of the first choice's row
    d = ab.grid.multi_index(m.cols[e:e + 1]) - ab.grid.multi_index(ab.actions.sub_refs[:1])
    w = ab.grid.width
    true = math.prod(0.5 * (math.erf((d[0, a] + 0.5) * w[a] / math.sqrt(0.3))
                            - math.erf((d[0, a] - 0.5) * w[a] / math.sqrt(0.3)))
                     for a in range(2))
    lo = m.lo.copy()
    lo[e] = min(true + 0.01, m.hi[e])
    planted = IMDP(state_ptr=m.state_ptr, choice_action=m.choice_action,
                   choice_row=m.choice_row, row_ptr=m.row_ptr, cols=m.cols, lo=lo, hi=m.hi,
                   goal=m.goal, avoid=m.avoid)
    from dataclasses import replace

    rep = check_against_gaussian(replace(ab, imdp=planted))
    assert rep.rows_violations == 1
    assert rep.lower_violations == int(np.sum(m.choice_row == r))
    assert rep.max_lower_excess == pytest.approx(lo[e] - true, abs=1e-12)


def test_box_probability_diagonal_and_correlated():
    lo = np.array([[-0.5, -0.5], [0.3, -2.0], [2.0, 2.5]])
    hi = np.array([[0.5, 0.5], [1.1, 0.1], [3.0, 4.0]])
    s2 = math.sqrt(2 * 0.15)

    def axis(a, b):  # erfc in the upper tail, where erf(b) - erf(a) would cancel
        return 0.5 * (math.erfc(a / s2) - math.erfc(b / s2)) if a > 0 else \
            0.5 * (math.erf(b / s2) - math.erf(a / s2))

    want = [math.prod(axis(x, y) for x, y in zip(a, b)) for a, b in zip(lo, hi)]
    got = box_probability(lo, hi, np.zeros(2), 0.15 * np.eye(2))
    assert np.allclose(got, want, rtol=1e-12, atol=1e-300)
    cov = np.array([[0.2, 0.08], [0.08, 0.1]])
    w = np.random.default_rng(1).multivariate_normal([0.1, 0], cov, size=2_000_000)
    mc = [np.mean(np.all((w >= a) & (w <= b), axis=1)) for a, b in zip(lo, hi)]
    got = box_probability(lo, hi, np.array([0.1, 0.0]), cov)
    assert np.allclose(got, mc, atol=1e-3)


def test_closed_form_check_needs_gaussian_noise():
    cfg = load_config(CONFIGS / "example1.yaml")
    raw = cfg.to_raw()
    raw["noise"] = {"generator": "uniform", "lower": [-0.1, -0.1], "upper": [0.1, 0.1],
                    "count": 3000, "seed": 1}
    from mtimdp_cli.config import parse_config

    ab = build_abstraction(parse_config(raw, source="u.yaml").replace(cells=(10, 10)))
    with pytest.raises(MtimdpError, match="u.yaml: the closed-form check needs noise.generator"):
        check_against_gaussian(ab)


def test_build_and_solve_files_say_not_covered(tmp_path):
    out = tmp_path / "p"
    res = CliRunner().invoke(cli, ["run", str(PAPER), "--out", str(out), "--no-simulate",
                                   "--json", "--quiet"])
    assert res.exit_code == 0, res.output
    build = json.loads((out / "build.json").read_text())
    assert build["paper"]["transitions"] == 93897
    assert build["paper"]["settings"]["mtp_rows"] == "both"
    assert "paper mode" in build["guarantee"] and "NOT covered" in build["guarantee"]
    sol = json.loads((out / "solution.json").read_text())
    assert sol["guarantee"] == build["guarantee"] and sol["model"] == "imdp"
    assert sol["paper"] == build["paper"]
    assert "paper:" in (out / "config.yaml").read_text()
    plain = tmp_path / "d"
    res = CliRunner().invoke(cli, ["build", str(CONFIGS / "double_integrator.yaml"), "--out",
                                   str(plain), "--no-prism", "--quiet"])
    assert res.exit_code == 0, res.output
    assert "paper" not in json.loads((plain / "build.json").read_text())
    assert "\npaper:" not in (plain / "config.yaml").read_text()


def test_cli_compare_gaussian_check_columns():
    res = CliRunner().invoke(cli, ["compare", "stp", "mtp", str(PAPER), "--partitions", "22",
                                   "--format", "csv", "--gaussian-check"])
    assert res.exit_code == 0, res.output
    header, row = (line.split(",") for line in res.output.splitlines()[:2])
    got = dict(zip(header, row))
    assert int(got["lo>true MTP"]) > 1000 and abs(float(got["max excess MTP"]) - 0.063) < 0.001
    assert 0 < float(got["max excess STP"]) <= 1e-4  # STP only through the floor itself
    assert got["lo>true MTP c*"] == "0" and got["lo>true STP c*"] == "0"
    sound = str(CONFIGS / "double_integrator.yaml")
    plain = CliRunner().invoke(cli, ["compare", "stp", "mtp", sound, "--partitions", "18",
                                     "--format", "json", "--gaussian-check"])
    data = json.loads(plain.output)
    assert {d["method"]: d.get("lower_violations") for d in data} == \
        {"stp": 0, "mtp": 0, "mtp-rmdp": None}


def test_lumped_gaussian_and_a_sound_lumped_build():
    from mtimdp_cli.lumping import lumped_samples
    from mtimdp_cli.soundness import lumped_gaussian

    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    mean, cov = np.array([0.1, -0.2]), np.array([[0.15, 0.02], [0.02, 0.1]])
    w = np.random.default_rng(3).multivariate_normal(mean, cov, size=600_000)
    lw = lumped_samples(w, A, 3)
    m3, c3 = lumped_gaussian(mean, cov, A, 3)
    assert np.allclose(lw.mean(axis=0), m3, atol=0.01)
    assert np.allclose(np.cov(lw.T), c3, rtol=0.02, atol=0.005)
    cfg = load_config(CONFIGS / "double_integrator.yaml").replace(cells=(18, 18), lump=2,
                                                                  horizon=4)
    ab = build_abstraction(cfg, "mtp")
    assert ab.actions.n_choices > 0
    rep = check_against_gaussian(ab)
    assert rep.ok and rep.entries > 0, rep


def test_cli_build_prints_the_paper_mode_line(tmp_path):
    res = CliRunner().invoke(cli, ["build", str(PAPER), "--out", str(tmp_path / "b"),
                                   "--no-prism"])
    assert res.exit_code == 0, res.output
    build = json.loads((tmp_path / "b" / "build.json").read_text())
    want = (f"paper mode: {build['paper']['transitions']} transitions (dynabs count), "
            f"alpha {build['paper']['alpha']:.3g}")
    assert want in res.output
