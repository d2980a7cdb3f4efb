"""Tasks end to end: LTLf translation against the direct semantics, config validation of the
spec section (one-line errors, exit 2), labelling, the format-2 controller and closed-loop checks
of the shipped safety and sequential configs."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from mtimdp_cli.abstraction import build_abstraction, grid_of
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import parse_config
from mtimdp_cli.controller import Controller
from mtimdp_cli.errors import ConfigError
from mtimdp_cli.horizon import Horizon
from mtimdp_cli.pipeline import run_config
from mtimdp_cli.solvers import bundled
from mtimdp_cli.spec.ltlf import holds, parse, to_dfa
from mtimdp_cli.spec.solve import config_problem, solve

from .conftest import CONFIGS

ATOMS = ["a", "b", "c"]


def solve_task(imdp, grid, spec, K, model="imdp"):
    """A config's task on its abstraction, K lumped steps (None: infinite)."""
    return solve(config_problem(imdp, grid, spec, Horizon(K), model=model))


def formulas():
    leaf = st.sampled_from(ATOMS + ["true", "false"])
    return st.recursive(leaf, lambda f: st.one_of(
        st.builds(lambda x: f"!({x})", f),
        st.builds(lambda x, op: f"{op} ({x})", f, st.sampled_from(["X", "N", "F", "G"])),
        st.builds(lambda x, y, op: f"({x}) {op} ({y})", f, f,
                  st.sampled_from(["&", "|", "->", "U", "R", "W", "<->"]))), max_leaves=6)


@settings(max_examples=150, deadline=None)
@given(formulas(), st.lists(st.lists(st.lists(st.sampled_from(ATOMS), max_size=3),
                                     min_size=1, max_size=6), min_size=1, max_size=8))
def test_dfa_accepts_exactly_the_traces_that_satisfy_the_formula(text, traces):
    f = parse(text)
    dfa = to_dfa(f, ATOMS)
    for tr in traces:
        word = [frozenset(letter) for letter in tr]
        assert dfa.accepts(word) == holds(f, word), (text, tr)


def test_dfa_is_minimal_for_known_formulas():
    assert to_dfa(parse("F (a & F b)")).n_states == 3
    assert to_dfa(parse("F (a & F b) & G !c")).n_states == 4  # + the rejecting trap
    assert to_dfa(parse("a U b")).n_states == 3


BASE = yaml.safe_load((CONFIGS / "double_integrator_sequence.yaml").read_text())


def cfg_with(**spec):
    raw = copy.deepcopy(BASE)
    raw["spec"].update(spec)
    for k, v in list(raw["spec"].items()):
        if v is None:
            del raw["spec"][k]
    return raw


BAD = [
    ("unknown region", dict(ltlf="F (a & F d)"),
     "spec.ltlf: expected region names from spec.regions (a, b, c), got unknown region 'd'"),
    ("malformed formula", dict(ltlf="F (a & F b"),
     "spec.ltlf: expected an LTLf formula over the region names, got 'F (a & F b': expected ')' "
     "at position 10"),
    ("missing transition", dict(ltlf=None, dfa={
        "states": ["s", "t"], "initial": "s", "accepting": ["t"],
        "transitions": [{"from": "s", "to": "t", "guard": "a"},
                        {"from": "t", "to": "t", "guard": "true"}]}),
     "spec.dfa.transitions: expected a complete automaton (a transition for every state and "
     "valuation), got state s has no transition for {!a}"),
    ("non-deterministic", dict(ltlf=None, dfa={
        "states": ["s", "t"], "initial": "s", "accepting": ["t"],
        "transitions": [{"from": "s", "to": "t", "guard": "a"},
                        {"from": "s", "to": "s", "guard": "true"},
                        {"from": "t", "to": "t", "guard": "true"}]}),
     "spec.dfa.transitions: expected a deterministic automaton"),
    ("guard over unknown region", dict(ltlf=None, dfa={
        "states": ["s"], "initial": "s", "accepting": [],
        "transitions": [{"from": "s", "to": "s", "guard": "zz | !zz"}]}),
     "spec.dfa.transitions[0].guard: expected region names from spec.regions (a, b, c), got "
     "unknown region 'zz'"),
    ("tolerance zero", dict(tolerance=0.0), "spec.tolerance: expected a value > 0, <= 1, got 0.0"),
    ("tolerance negative", dict(tolerance=-1e-6),
     "spec.tolerance: expected a value > 0, <= 1, got -1e-06"),
    ("both ltlf and dfa", dict(dfa={"states": ["s"]}),
     "spec: expected exactly one of ltlf or dfa for a temporal task, got both"),
]


@pytest.mark.parametrize("what,spec,message", BAD, ids=[b[0] for b in BAD])
def test_bad_spec_is_one_line(what, spec, message):
    raw = cfg_with(**spec)
    raw["horizon"] = "inf"
    with pytest.raises(ConfigError) as info:
        parse_config(raw, source="c.yaml")
    msg = str(info.value)
    assert msg.startswith("c.yaml: " + message.split(",")[0]), msg
    assert message in msg and "\n" not in msg


@pytest.mark.parametrize("what,spec,message", BAD[:4] + BAD[5:6], ids=[b[0] for b in BAD[:4]
                                                                      + BAD[5:6]])
def test_bad_spec_on_the_command_line_exits_2(tmp_path, what, spec, message):
    raw = cfg_with(**spec)
    raw["horizon"] = "inf"
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(raw))
    res = CliRunner().invoke(cli, ["build", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


def test_other_spec_errors():
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    safety = copy.deepcopy(raw)
    safety["spec"] = {"type": "safety"}
    with pytest.raises(ConfigError, match="goal: expected no goal boxes for spec.type safety"):
        parse_config(safety, source="c.yaml")
    missing = copy.deepcopy(raw)
    del missing["goal"]
    with pytest.raises(ConfigError, match=r"goal: expected a value \(list of \{lower, upper\} "
                                          "boxes\\), got nothing"):
        parse_config(missing, source="c.yaml")
    reach = copy.deepcopy(raw)
    reach["spec"] = {"type": "reach"}
    reach["unsafe"] = [{"lower": [0, 0], "upper": [1, 1]}]
    with pytest.raises(ConfigError, match="unsafe: expected no unsafe boxes for spec.type reach"):
        parse_config(reach, source="c.yaml")
    inf = copy.deepcopy(raw)
    inf["horizon"] = "infinite"
    with pytest.raises(ConfigError, match="horizon: expected an integer >= 0, <= 100000, or inf"):
        parse_config(inf, source="c.yaml")
    for text in ("inf", ".inf", float("inf")):
        inf["horizon"] = text
        cfg = parse_config(inf, source="c.yaml")
        assert cfg.horizon is None and cfg.spec.infinite
        assert parse_config(cfg.to_raw()).spec.infinite  # the run folder's copy round-trips


def test_explicit_dfa_gives_the_same_values_as_the_formula():
    # "visit a then b, never c" written out by hand: s0 -a-> s1 -b-> acc, c -> dead
    dfa = {"states": ["s0", "s1", "acc", "dead"], "initial": "s0", "accepting": ["acc"],
           "transitions": [
               {"from": "s0", "to": "dead", "guard": "c"},
               {"from": "s0", "to": "acc", "guard": "!c & a & b"},
               {"from": "s0", "to": "s1", "guard": "!c & a & !b"},
               {"from": "s0", "to": "s0", "guard": "!c & !a"},
               {"from": "s1", "to": "dead", "guard": "c"},
               {"from": "s1", "to": "acc", "guard": "!c & b"},
               {"from": "s1", "to": "s1", "guard": "!c & !b"},
               {"from": "acc", "to": "acc", "guard": "true"},
               {"from": "dead", "to": "dead", "guard": "true"}]}
    c1 = parse_config(cfg_with(), source="c.yaml")
    raw = cfg_with(ltlf=None, dfa=dfa)
    c2 = parse_config(raw, source="c.yaml")
    ab = build_abstraction(c1, "stp")
    s1 = solve_task(ab.imdp, ab.grid, c1.spec, 8)
    s2 = solve_task(ab.imdp, ab.grid, c2.spec, 8)
    assert np.array_equal(s1.lower, s2.lower) and s1.lower.max() > 0.5


def test_aligned_regions_change_nothing_and_partial_ones_only_lower():
    # "F g" with g the goal box and the config's unsafe set avoided is reach-avoid: the same
    # numbers as today's solver when g is aligned with the grid; a region that only partly
    # covers cells gives nature the label there, so the values can only go down.
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    cfg = parse_config(raw, source="c.yaml").replace(cells=(11, 11))
    ab = build_abstraction(cfg, "stp")
    ref = bundled.solve(ab.imdp, 6)
    for box, equal in (([[-2, -2], [2, 2]], True), ([[-2.5, -2.5], [2.5, 2.5]], False)):
        t = copy.deepcopy(raw)
        del t["goal"]
        t["spec"] = {"type": "temporal", "regions": {"g": [{"lower": box[0],
                                                            "upper": box[1]}]},
                     "ltlf": "F g"}
        tc = parse_config(t, source="t.yaml").replace(cells=(11, 11))
        sol = solve_task(ab.imdp, ab.grid, tc.spec, 6)
        if equal:
            assert np.array_equal(sol.lower, ref.lower)
        else:
            assert sol.product.uncertain.any()
            outer = copy.deepcopy(t)
            outer["spec"]["regions"]["g"] = [{"lower": [-3, -3], "upper": [3, 3]}]
            oc = parse_config(outer, source="t.yaml").replace(cells=(11, 11))
            wide = solve_task(ab.imdp, ab.grid, oc.spec, 6)  # aligned, covers the partial cells
            assert np.all(sol.lower <= wide.lower + 1e-15)
            assert np.all(sol.lower >= ref.lower - 1e-15)


@pytest.mark.parametrize("name", ["double_integrator_sequence", "double_integrator_safety",
                                  "double_integrator_inf"])
def test_shipped_task_configs_hold_their_bounds_in_closed_loop(tmp_path, name):
    raw = yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())
    raw["simulate"]["starts"] = "centres"  # every cell with an action, not the CI sample
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    res = run_config(cfg, tmp_path / name, runs=300)
    sim = json.loads((tmp_path / name / "simulation.json").read_text())
    assert res["ok"], res["expect"]
    assert sim["violations"] == 0 and sim["starts"] > 100
    bounds = np.array([s["bound"] for s in sim["per_start"]])
    rates = np.array([s["rate"] for s in sim["per_start"]])
    assert bounds.max() > 0.9 and np.mean(rates) >= np.mean(bounds) - 0.01
    ctl = Controller.load(tmp_path / name / "controller.json")
    assert ctl.format_version == 2 and ctl.task == json.loads(
        (tmp_path / name / "solution.json").read_text())["task"]
    again = tmp_path / "again.json"
    ctl.save(again)
    assert again.read_bytes() == (tmp_path / name / "controller.json").read_bytes()


def test_controller_tracks_the_automaton(tmp_path):
    run_config(CONFIGS / "double_integrator_sequence.yaml", tmp_path / "s",
               simulate_starts=False)
    ctl = Controller.load(tmp_path / "s" / "controller.json")
    aut = ctl.automaton
    x_a, x_b, x_c, x_0 = [[-4.5, 0.5]], [[4.5, 0.5]], [[0.5, 5.5]], [[-9.5, 0.5]]
    q0 = ctl.initial_state(np.array(x_0))
    assert q0.tolist() == [aut["initial"]]
    qa = ctl.advance(q0, np.array(x_a))
    assert qa != q0 and not aut["accepting"][qa[0]]
    assert aut["accepting"][ctl.advance(qa, np.array(x_b))[0]]
    dead = ctl.advance(qa, np.array(x_c))
    assert not aut["accepting"][dead[0]] and ctl.layer_bound[dead[0]].max() == 0.0
    res = ctl.input(np.array(x_b), 0, q=ctl.advance(qa, np.array(x_b)))
    assert res.status.tolist() == [3]  # GOAL: the task is done
    grid = grid_of(parse_config(cfg_with(), source="c.yaml"))
    assert ctl.lower_bound.shape == (grid.n_cells,)


def test_solve_with_storm_checks_the_product(tmp_path):
    pytest.importorskip("stormpy")
    raw = yaml.safe_load((CONFIGS / "double_integrator_safety.yaml").read_text())
    raw["partition"]["cells"] = [18, 18]  # STP has actions from 18 cells per axis on
    raw["method"] = "stp"
    cfg = tmp_path / "s.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    run = CliRunner().invoke(cli, ["build", str(cfg), "--out", str(tmp_path / "r"), "-q"])
    assert run.exit_code == 0, run.output
    res = CliRunner().invoke(cli, ["solve", str(tmp_path / "r"), "--backend", "storm", "--json"])
    assert res.exit_code == 0, res.output
    check = json.loads(res.output)["storm_check"]
    assert check["property"] == 'Pmin=? [ F<=10 "unsafe" ]'
    assert check["max_abs_diff"] <= 1e-9 and check["model_states"] > 100
    # unbounded on a model with zero lower bounds: Storm cannot, one line, exit 2
    raw["horizon"] = "inf"
    cfg.write_text(yaml.safe_dump(raw))
    CliRunner().invoke(cli, ["build", str(cfg), "--out", str(tmp_path / "i"), "-q"])
    res = CliRunner().invoke(cli, ["solve", str(tmp_path / "i"), "--backend", "storm"])
    assert res.exit_code == 2 and "graph-preserving" in res.output


def test_solve_with_prism_checks_the_product(tmp_path):
    from .test_spec_engine import _prism
    exe = _prism()
    raw = yaml.safe_load((CONFIGS / "double_integrator_safety.yaml").read_text())
    raw["partition"]["cells"] = [18, 18]
    raw["method"] = "stp"
    cfg = tmp_path / "s.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    run = CliRunner().invoke(cli, ["build", str(cfg), "--out", str(tmp_path / "r"), "-q"])
    assert run.exit_code == 0, run.output
    res = CliRunner().invoke(cli, ["solve", str(tmp_path / "r"), "--backend", "prism",
                                   "--prism", exe, "--json"])
    assert res.exit_code == 0, res.output
    check = json.loads(res.output)["prism_check"]
    assert check["property"] == 'Pminmax=? [ F<=10 "unsafe" ]'
    assert check["max_abs_diff"] <= 1e-9 and check["model_states"] > 100


@pytest.mark.slow
def test_plot_draws_one_heatmap_per_automaton_state(tmp_path):
    pytest.importorskip("matplotlib")
    run_config(CONFIGS / "double_integrator_sequence.yaml", tmp_path / "s",
               simulate_starts=False)
    res = CliRunner().invoke(cli, ["plot", str(tmp_path / "s"), "--json"])
    assert res.exit_code == 0, res.output
    names = sorted(p.rsplit("/", 1)[-1] for p in json.loads(res.output)["files"])
    ctl = Controller.load(tmp_path / "s" / "controller.json")
    assert [n for n in names if n.startswith("heatmap_q")] == \
        [f"heatmap_q{i}.png" for i in range(ctl.n_layers)]
    assert ctl.n_layers == 4 and (tmp_path / "s" / "trajectories.png").is_file()
