"""Issue 20, "Hostile input": whatever a file or an option holds, the CLI answers in one line,
exit status 2, and writes nothing.

Deep nesting (formulas, YAML, JSON), blow-ups refused from the sizes (automata, lumps, alias
bombs, sweep grids, PRISM headers, solve horizons), run-folder files checked against the model
they describe, a solve's files checked as one unit, OS errors with their reason. Every case goes
through the CLI; families come from tables. No test measures wall-clock time: where "refused
before the work" matters, the expensive function is patched to fail if it is called.
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli

from .conftest import CONFIGS


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def refused(res, start: str, *parts: str) -> str:
    """The result is one line ``Error: START...`` naming every part, exit status 2."""
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    line = res.output
    assert line.count("\n") == 1 and line.startswith(f"Error: {start}"), line
    for p in parts:
        assert p in line, (p, line)
    return line


def _raw(name: str) -> dict:
    raw = yaml.safe_load((CONFIGS / name).read_text())
    raw.pop("expect", None)
    return raw


SEQUENCE = _raw("double_integrator_sequence.yaml")  # a temporal task (ltlf)
SMALL = _raw("double_integrator.yaml")
SMALL["partition"]["cells"] = [11, 11]
SMALL["simulate"] = {"runs": 20}


def _regions(k: int) -> dict:
    return {f"r{i}": [{"lower": [-11 + 0.5 * i, -1], "upper": [-10.5 + 0.5 * i, 1]}]
            for i in range(k)}


def _ltlf(text: str, regions: int | None = None):
    def edit(raw):
        raw["spec"]["ltlf"] = text
        if regions is not None:
            raw["spec"]["regions"] = _regions(regions)
    return edit


def _eventually_all(k: int):
    return _ltlf(" & ".join(f"F r{i}" for i in range(k)), k)


def _dfa(states: list[str], transitions: list[dict], regions: int | None = None):
    def edit(raw):
        raw["spec"].pop("ltlf")
        if regions is not None:
            raw["spec"]["regions"] = _regions(regions)
        raw["spec"]["dfa"] = {"states": states, "initial": states[0], "accepting": [states[-1]],
                              "transitions": transitions}
    return edit


def _guard_over(k: int):
    g = " & ".join(f"r{i}" for i in range(k))
    return _dfa(["s", "t"], [{"from": "s", "to": "t", "guard": g},
                             {"from": "s", "to": "s", "guard": f"!({g})"},
                             {"from": "t", "to": "t"}], k)


def _chain(n: int):
    st = [f"q{i}" for i in range(n)]
    return _dfa(st, [{"from": st[i], "to": st[min(i + 1, n - 1)], "guard": "a"} for i in range(n)]
                + [{"from": s, "to": s, "guard": "!a"} for s in st])


def _deep_guard(text: str):
    return _dfa(["s", "t"], [{"from": "s", "to": "t", "guard": text},
                             {"from": "s", "to": "s", "guard": f"!({text})"},
                             {"from": "t", "to": "t"}])


FORMULA = "spec.ltlf: expected an LTLf formula over the region names, got "
SMALL_AUTOMATON = "spec.ltlf: expected a formula with a small automaton, got "
GUARD = "spec.dfa.transitions[0].guard: expected a boolean formula over region names, got "
#: (id, edit of the temporal config, the message after "FILE: ")
SPEC_CASES = [
    ("parens-10000", _ltlf("(" * 10000 + "a" + ")" * 10000),
     FORMULA + "a 20001-character formula: longer than 10000 characters"),
    ("not-10000", _ltlf("!" * 10000 + "a"),
     FORMULA + "a 10001-character formula: longer than 10000 characters"),
    ("parens-150", _ltlf("(" * 150 + "a" + ")" * 150),
     FORMULA + "a 301-character formula: nested deeper than 100 levels at position 100"),
    ("not-150", _ltlf("!" * 150 + "a"),
     FORMULA + "a 151-character formula: nested deeper than 100 levels at position 100"),
    ("eventually-150", _ltlf("F " * 150 + "a"),
     FORMULA + "a 301-character formula: nested deeper than 100 levels at position 200"),
    ("and-chain-150", _ltlf(" & ".join(["a"] * 150)),
     FORMULA + "a 597-character formula: nested deeper than 100 levels at position 398"),
    ("until-chain-150", _ltlf(" U ".join(["a"] * 150)),
     FORMULA + "a 597-character formula: nested deeper than 100 levels at position 402"),
    ("iff-chain-30", _ltlf(" <-> ".join(["a"] * 30)),
     FORMULA + "a 175-character formula: more than 10000 nodes once expanded at position 62"),
    ("weak-until-chain-30", _ltlf(" W ".join(["a"] * 30)),
     FORMULA + "a 117-character formula: more than 10000 nodes once expanded at position 70"),
    ("F-over-8", _eventually_all(8),
     SMALL_AUTOMATON + "more than 1e+06 steps to translate (257 states so far x 256 valuations)"),
    ("F-over-12", _eventually_all(12),
     SMALL_AUTOMATON + "more than 256 automaton states over 4096 valuations"),
    ("F-over-20", _eventually_all(20),
     SMALL_AUTOMATON + "20 regions, more than 16 (an automaton reads 2^20 valuations of them)"),
    ("F-over-40", _eventually_all(40),
     SMALL_AUTOMATON + "40 regions, more than 16 (an automaton reads 2^40 valuations of them)"),
    ("guard-10000", _deep_guard("!" * 10000 + "a"),
     GUARD + "a 10001-character formula: longer than 10000 characters"),
    ("guard-150", _deep_guard("(" * 150 + "a" + ")" * 150),
     GUARD + "a 301-character formula: nested deeper than 100 levels at position 100"),
    ("guard-over-22", _guard_over(22),
     "spec.dfa.transitions: expected guards over at most 16 regions (the automaton reads every "
     "valuation of them), got 22 regions, 2^22 valuations"),
    ("guard-over-40", _guard_over(40),
     "spec.dfa.transitions: expected guards over at most 16 regions (the automaton reads every "
     "valuation of them), got 40 regions, 2^40 valuations"),
    ("chain-20000", _chain(20000),
     "spec.dfa.states: expected at most 1000 states, got 20000 states"),
]


def _lump(T: int):
    def edit(raw):
        raw["system"]["lump"] = T
        raw["horizon"] = T
    return edit


LUMP = ("system.lump: expected an integer >= 1, <= 2 n = 4 (B_T = [A^(T-1) B, ..., B] has T m "
        "columns, and the build's cover tests grow with them) or auto, got {}")
SYSTEM_CASES = [(f"lump-{T}", _lump(T), LUMP.format(T)) for T in (5, 50, 400, 1000)]


@pytest.mark.parametrize("edit,message", [c[1:] for c in SPEC_CASES + SYSTEM_CASES],
                         ids=[c[0] for c in SPEC_CASES + SYSTEM_CASES])
def test_hostile_configs_are_one_line_and_build_nothing(tmp_path, edit, message):
    raw = copy.deepcopy(SEQUENCE if message.startswith("spec.") else SMALL)
    edit(raw)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(raw, width=10**6))
    res = invoke("build", cfg, "--out", tmp_path / "o")
    assert refused(res, f"{cfg}: ") == f"Error: {cfg}: {message}\n"
    assert tree(tmp_path) == ["c.yaml"]


def test_the_limits_leave_room_for_real_automata(tmp_path):
    """16 regions in a guard, a 900-state chain and F over 7 regions still build."""
    from mtimdp_cli.config import load_config

    for i, edit in enumerate((_guard_over(16), _chain(900), _eventually_all(7))):
        raw = copy.deepcopy(SEQUENCE)
        edit(raw)
        path = tmp_path / f"{i}.yaml"
        path.write_text(yaml.safe_dump(raw, width=10**6))
        assert load_config(path).spec.dfa.n_states in (2, 900, 128)


# --- YAML: nesting and alias bombs -----------------------------------------------------------

def _bomb(levels: int = 9) -> list[str]:
    lines = ["  a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return lines


def _yaml_with(key: str, text: str, before: str = "") -> str:
    """SMALL as YAML, with system.KEY's value replaced by ``text`` (``before``: lines first)."""
    raw = copy.deepcopy(SMALL)
    raw["system"][key] = "HERE"
    return before + yaml.safe_dump(raw, width=10**6).replace(f"{key}: HERE", f"{key}: {text}")


YAML_CASES = [
    ("nested-10000", lambda: _yaml_with("q", "[" * 10000 + "]" * 10000),
     "yaml: expected at most 100 levels of nesting, got more at line "),
    ("nested-150", lambda: _yaml_with("q", "[" * 150 + "]" * 150),
     "yaml: expected at most 100 levels of nesting, got more at line "),
    ("alias-bomb", lambda: _yaml_with("A", "*a8", "\n".join(["expect:", *_bomb()]) + "\n"),
     "yaml: expected at most 1000000 values with aliases expanded, got more by line 7"),
    ("alias-in-itself", lambda: _yaml_with("A", "&s [1, *s]"),
     "yaml: expected no alias inside its own anchor, got *s at line "),
]


@pytest.mark.parametrize("make,message", [c[1:] for c in YAML_CASES],
                         ids=[c[0] for c in YAML_CASES])
def test_hostile_yaml_is_one_line(tmp_path, make, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(make())
    for command in (["build", cfg, "--out", tmp_path / "o"], ["run", cfg, "--out", tmp_path / "o"],
                    ["sweep", cfg, "--out", tmp_path / "s"]):
        refused(invoke(*command), f"{cfg}: {message}")
    assert tree(tmp_path) == ["c.yaml"]


def test_aliases_of_a_reasonable_size_still_load(tmp_path):
    from mtimdp_cli.config import load_config

    raw = copy.deepcopy(SMALL)
    raw["system"].update(A="HERE_A", B="HERE_B")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(raw).replace("A: HERE_A", "A: &m [[1, 0], [0, 1]]")
                   .replace("B: HERE_B", "B: *m"))
    assert load_config(cfg).B.tolist() == [[1.0, 0.0], [0.0, 1.0]]


# --- sweep options ---------------------------------------------------------------------------

SWEEP_CASES = [
    ("budget-nan", ["--budget", "nan"],
     "sweep: --budget: expected a finite number of seconds > 0, got nan"),
    ("budget-inf", ["--budget", "inf"],
     "sweep: --budget: expected a finite number of seconds > 0, got inf"),
    ("range-1e12", ["--set", "noise.seed=0..1000000000000"],
     "--set: noise.seed: expected a range of at most 1000 values, got 0..1000000000000 "
     "(1e+12 values)"),
    ("grid-1e6", ["--set", "noise.seed=0..999", "--set", "seed=0..999"],
     "sweep: --set: expected a grid of at most 1000 points, got 1000000 points = 1000 x 1000"),
    ("list-2000", ["--set", "noise.seed=[" + ",".join(map(str, range(2000))) + "]"],
     "sweep: --set: expected a grid of at most 1000 points, got 2000 points = 2000"),
    ("nested-10000", ["--set", "noise.seed=" + "[" * 10000 + "]" * 10000],
     "--set: noise.seed: expected a YAML value or list [a, b, ...] (at most 100 levels of "
     "nesting), got more at line 1"),
    ("alias-bomb", ["--set", "noise.seed=[&a0 [1,1,1,1,1,1,1,1,1,1], " + ", ".join(
        f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 8)) + "]"],
     "--set: noise.seed: expected a YAML value or list [a, b, ...] (at most 1000000 values with "
     "aliases expanded), got more by line 1"),
]


@pytest.mark.parametrize("args,message", [c[1:] for c in SWEEP_CASES],
                         ids=[c[0] for c in SWEEP_CASES])
def test_hostile_sweep_options_are_one_line(tmp_path, args, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(SMALL))
    res = invoke("sweep", cfg, *args, "--out", tmp_path / "s")
    assert refused(res, message) == f"Error: {message}\n"
    assert tree(tmp_path) == ["c.yaml"]
