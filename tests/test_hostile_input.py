"""Hostile input: whatever a file or an option holds, the CLI answers in one line,
exit status 2, and writes nothing.

Deep nesting (formulas, YAML, JSON), blow-ups refused from the sizes (automata, lumps, alias
bombs, sweep grids, PRISM headers, solve horizons), run-folder files checked against the model
they describe, a solve's files checked as one unit, OS errors with their reason. Every case goes
through the CLI; families come from tables. No test measures wall-clock time: where "refused
before the work" matters, the expensive function is patched to fail if it is called.
"""

from __future__ import annotations

import copy
import json
import zipfile
from pathlib import Path

import numpy as np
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
    # twice the limit: the same refusal as 20,000 states, whose 2.3 MB of YAML PyYAML's pure
    # Python parser took ~50 s to read
    ("chain-2000", _chain(2000),
     "spec.dfa.states: expected at most 1000 states, got 2000 states"),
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


# --- run folders: every file checked against the model it claims to describe ----------------

@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A solved reach-avoid run (11 x 11), a solved temporal run and another build's run."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for name, raw in (("reach", SMALL), ("temporal", SEQUENCE),
                      ("other", {**SMALL, "noise": {**SMALL["noise"], "seed": 7}})):
        cfg = root / f"{name}.yaml"
        cfg.write_text(yaml.safe_dump(raw))
        out[name] = root / name
        assert invoke("build", cfg, "--out", out[name], "-q", "--no-prism").exit_code == 0
        if name != "other":
            assert invoke("solve", out[name], "-q").exit_code == 0
    return out


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def copy_run(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def edit_json(name: str, change):
    def edit(folder: Path):
        path = folder / name
        data = json.loads(path.read_text())
        change(data)
        path.write_text(json.dumps(data))
    return edit


def write_text(name: str, text: str):
    return lambda folder: (folder / name).write_text(text)


def _npz(change, keep_stamp: bool = False):
    """Rewrite abstraction.npz with ``change(members)`` applied (np.savez: no checksum member);
    build.json then loses its model_checksum unless ``keep_stamp`` (a folder of an older
    version, whose model file is checked by itself)."""
    def edit(folder: Path):
        path = folder / "abstraction.npz"
        with np.load(path) as z:
            members = {k: z[k] for k in z.files if k != "checksum"}
        change(members, path)
        if not keep_stamp:
            edit_json("build.json", lambda b: b.pop("model_checksum"))(folder)
    return edit


def _object_member(members, path):
    members["cols_first"] = np.array([object()] * 3, dtype=object)
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in members.items():
            with zf.open(f"{k}.npy", "w") as fh:
                np.lib.format.write_array(fh, v, allow_pickle=True)


def _sub_rows_out_of_range(members, path):
    members["sub_rows"] = members["sub_rows"] + 10**9
    np.savez(path, **members)


def _huge_header(members, path):
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in members.items():
            with zf.open(f"{k}.npy", "w") as fh:
                if k == "avoid":
                    np.lib.format.write_array_header_1_0(fh, {
                        "descr": np.lib.format.dtype_to_descr(v.dtype), "fortran_order": False,
                        "shape": (10**12,)})
                    fh.write(v.tobytes())
                else:
                    np.lib.format.write_array(fh, v)


def _other_model(folder: Path, runs: dict):
    (folder / "abstraction.npz").write_bytes((runs["other"] / "abstraction.npz").read_bytes())


NPZ = "abstraction.npz: "
BUILD = "build.json: "
#: (id, edit of a copy of the solved reach-avoid run, the message after "Error: DIR/")
SOLVE_CASES = [
    ("npz-object-array", _npz(_object_member),
     NPZ + "cols_first is an array of Python objects (not a model file of mtimdp)"),
    ("npz-sub-rows-out-of-range", _npz(_sub_rows_out_of_range),
     NPZ + "sub_rows points outside the row pool"),
    ("npz-header-of-1e12-elements", _npz(_huge_header),
     NPZ + "avoid: header says 1000000000000 elements of 1 bytes, the member holds 122 bytes"),
    ("npz-of-another-build", _other_model,
     NPZ + "is not the model of this build (build.json's model_checksum \"{stamp}\" is "
     "another's): rebuild the folder"),
    ("build-nested-100000", write_text("build.json", "[" * 100000 + "]" * 100000),
     BUILD + "not valid JSON for mtimdp (nested deeper than the parser can follow)"),
    ("build-not-json", write_text("build.json", "{nope"),
     "build.json:1: not valid JSON (Expecting property name enclosed in double quotes)"),
    ("build-a-list", write_text("build.json", "[1]"), BUILD + "expected a JSON object, got list"),
    ("build-nan-horizon", edit_json("build.json", lambda b: b.update(horizon=float("nan"))),
     BUILD + "field 'horizon': expected an integer >= 0, <= 100000, got nan"),
    ("build-other-horizon", edit_json("build.json", lambda b: b.update(horizon=7)),
     BUILD + "field 'horizon': expected 5 (the config's, in steps of the abstraction), got 7"),
    ("build-sink-1e9", edit_json("build.json", lambda b: b.update(sink_state=10**9)),
     BUILD + "field 'sink_state': expected 121 (the model's), got 1000000000"),
    ("build-cells", edit_json("build.json", lambda b: b.update(cells=10)),
     BUILD + "field 'cells': expected 121 (the model's), got 10"),
    ("build-nan-alpha", edit_json("build.json", lambda b: b.update(alpha_union=float("nan"))),
     BUILD + "field 'alpha_union': expected a finite number >= 0, <= 1, got nan"),
    ("build-target-shapes", edit_json("build.json", lambda b: b.update(target_shapes=[[10**9]])),
     BUILD + "field 'target_shapes': expected block shapes of 2 cell counts each, at most the "
     "cells per axis, got [[1000000000]]"),
    ("build-no-alpha", edit_json("build.json", lambda b: b.pop("alpha_paper")),
     BUILD + "missing field 'alpha_paper' (not a build summary of mtimdp?)"),
]


@pytest.mark.parametrize("edit,message", [c[1:] for c in SOLVE_CASES],
                         ids=[c[0] for c in SOLVE_CASES])
def test_hostile_run_folder_files_are_refused_by_solve(runs, tmp_path, edit, message):
    d = copy_run(runs["reach"], tmp_path / "d")
    stamp = json.loads((d / "build.json").read_text())["model_checksum"]
    edit(d, runs) if edit is _other_model else edit(d)
    before = files(d)
    line = refused(invoke("solve", d), f"{d}/")
    assert line == f"Error: {d}/{message.format(stamp=stamp)}\n"
    assert files(d) == before  # nothing written, nothing replaced


def _narrow_members(c):
    c["target_members"] = [row[:1] for row in c["target_members"]]


def _other_cells(folder: Path):
    raw = yaml.safe_load((folder / "config.yaml").read_text())
    raw["partition"]["cells"] = [12, 12]
    (folder / "config.yaml").write_text(yaml.safe_dump(raw))


def _half_policy(folder: Path):
    """policy.npy of a solve with another horizon beside this solve's other files."""
    np.save(folder / "policy.npy", np.load(folder / "policy.npy")[:3])


CTL = "controller.json: "
#: (id, which run, edit, the message after "Error: DIR/")
SIMULATE_CASES = [
    ("nested-100000", "reach", write_text("controller.json", "[" * 100000 + "]" * 100000),
     CTL + "not valid JSON for mtimdp (nested deeper than the parser can follow)"),
    ("narrow-target-members", "reach", edit_json("controller.json", _narrow_members),
     CTL + "field 'target_members': expected the member cells of each target set as build.json "
     "numbers them"),
    ("lump-100000", "reach", edit_json("controller.json", lambda c: c.update(lump=100000)),
     CTL + "field 'lump': expected an integer >= 1, <= 2 n = 4, got 100000"),
    ("task-in-version-1", "reach", edit_json("controller.json", lambda c: c.update(
        task="liveness")),
     CTL + "unknown field 'task' for controller format_version 1 (a task other than "
     "reach-avoid needs version 2)"),
    ("task-liveness", "temporal", edit_json("controller.json", lambda c: c.update(
        task="liveness")),
     CTL + "field 'task': expected one of reach_avoid, reach, safety, temporal, got "
     "\"liveness\""),
    ("nan-layer-bound", "temporal", edit_json("controller.json", lambda c: c[
        "layer_bound"][0].__setitem__(0, float("nan"))),
     CTL + "field 'layer_bound': expected probabilities in [0, 1]"),
    ("another-solve", "reach", edit_json("controller.json", lambda c: c.update(
        solve_stamp="0" * 16)),
     CTL + "is not from the solve that wrote solution.json (stamps 0000000000000000 and "
     "{stamp}: a solve was interrupted?): run `mtimdp solve DIR` again"),
    ("config-of-another-build", "reach", _other_cells,
     "config.yaml: config has cells [12, 12] and lump 1, the controller [11, 11] and 1 (not the "
     "config of this run)"),
    ("policy-of-another-solve", "reach", _half_policy,
     "policy.npy: has shape [3, 122], the controller's policy [5, 122] (not from the same "
     "solve: run `mtimdp solve DIR` again)"),
]


@pytest.mark.parametrize("which,edit,message", [c[1:] for c in SIMULATE_CASES],
                         ids=[c[0] for c in SIMULATE_CASES])
def test_hostile_run_folder_files_are_refused_by_simulate(runs, tmp_path, which, edit, message):
    d = copy_run(runs[which], tmp_path / "d")
    stamp = json.loads((d / "solution.json").read_text())["solve_stamp"]
    edit(d)
    before = files(d)
    line = refused(invoke("simulate", d, "--runs", 5), f"{d}/")
    assert line == f"Error: {d}/{message.format(stamp=stamp)}\n"
    assert files(d) == before


def test_a_solve_killed_between_its_renames_leaves_a_folder_simulate_refuses(runs, tmp_path,
                                                                           monkeypatch):
    """kill -9 after controller.json (K = 10) replaced K = 3's, before policy.npy and
    solution.json did: the files of two solves are refused as a mix, in one line."""
    import os

    d = copy_run(runs["reach"], tmp_path / "d")
    assert invoke("solve", d, "-K", 3, "-q").exit_code == 0
    real, moved = os.replace, []

    def killed(src, dst):
        if Path(dst).parent == d:
            moved.append(Path(dst).name)
            if len(moved) == 2:
                raise KeyboardInterrupt  # the process dies here: no cleanup of the renames
        return real(src, dst)

    monkeypatch.setattr(os, "replace", killed)
    invoke("solve", d, "-K", 10, "-q")
    monkeypatch.setattr(os, "replace", real)
    assert moved == ["controller.json", "policy.npy"]
    assert json.loads((d / "controller.json").read_text())["horizon"] == 10
    assert json.loads((d / "solution.json").read_text())["horizon"] == 3
    before = files(d)
    refused(invoke("simulate", d, "--runs", 5), f"{d}/controller.json: is not from the solve "
            "that wrote solution.json")
    assert files(d) == before
    assert invoke("solve", d, "-K", 10, "-q").exit_code == 0  # solving again mends it
    assert invoke("simulate", d, "--runs", 5, "-q").exit_code == 0


def test_one_solve_gives_one_stamp_and_equal_files(runs, tmp_path):
    a, b = copy_run(runs["reach"], tmp_path / "a"), copy_run(runs["reach"], tmp_path / "b")
    assert invoke("solve", b, "-q").exit_code == 0
    assert files(a)["controller.json"] == files(b)["controller.json"]
    ctl = json.loads((a / "controller.json").read_text())
    assert ctl["solve_stamp"] == json.loads((a / "solution.json").read_text())["solve_stamp"]


# --- sizes: solves, PRISM headers, the disk ---------------------------------------------------

def _fail(name: str):
    def fail(*args, **kwargs):
        raise AssertionError(f"{name} was called: the refusal came after the work")
    return fail


def test_temporal_solve_of_a_huge_horizon_is_refused_before_solving(runs, tmp_path,
                                                                   monkeypatch):
    import mtimdp_cli.pipeline as pipeline

    d = copy_run(runs["temporal"], tmp_path / "d")
    before = files(d)
    monkeypatch.setattr(pipeline, "solve_problem_with", _fail("solve_problem_with"))
    line = refused(invoke("solve", d, "-K", 100000, "--max-memory", "1g"), f"{d}: solve: ")
    assert "100000 steps x 4 automaton layers x 485 states" in line
    assert "100000 x 1940 policy entries written" in line
    assert files(d) == before


def test_a_solve_that_cannot_fit_the_disk_is_refused_before_solving(runs, tmp_path,
                                                                  monkeypatch):
    import importlib

    import mtimdp_cli.pipeline as pipeline

    build_run = importlib.import_module("mtimdp_cli.build_run")  # the module, not the function
    d = copy_run(runs["reach"], tmp_path / "d")
    before = files(d)
    monkeypatch.setattr(build_run, "free_space", lambda path: 50_000)
    monkeypatch.setattr(pipeline, "solve_problem_with", _fail("solve_problem_with"))
    line = refused(invoke("solve", d, "-K", 1000), f"{d}: needs about ")
    assert line.endswith("of disk (policy.npy and controller.json: 1000 x 122 policy entries), "
                         "48.8 kB free: free some space or solve a shorter horizon\n")
    assert files(d) == before


def test_a_full_disk_while_writing_says_why(runs, tmp_path, monkeypatch):
    """numpy reports a short write without errno: the message keeps its words and the cause."""
    d = copy_run(runs["reach"], tmp_path / "d")
    before = files(d)

    def short_write(*args, **kwargs):
        raise OSError("97600 requested and 0 written")

    monkeypatch.setattr(np, "save", short_write)
    line = refused(invoke("solve", d), f"{d}: ")
    assert line == f"Error: {d}: 97600 requested and 0 written: no space left on the device?\n"
    assert files(d) == before and not [p for p in d.iterdir() if p.name.startswith(".")]


def _tra(folder: Path, header: str, size: int | None = None) -> Path:
    folder.mkdir()
    tra = folder / "m.tra"
    tra.write_text(f"{header}\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7] a\n")
    (folder / "m.lab").write_text('0="init" 1="goal"\n0: 0\n2: 1\n')
    if size is not None:
        with open(tra, "r+b") as fh:  # sparse: the blanks cost the disk nothing
            fh.truncate(size)
    return tra


TRA_CASES = [
    ("1e8-states-in-a-2GB-sparse-file", "100000000 1 2", 2 << 30,
     "{tra}: read: needs about 29.9 GB of memory (the header's 100000000 states and 2 "
     "transitions, a 2 GB file), more than the limit of 1 GB (--max-memory): make the model "
     "smaller, or raise --max-memory"),
    ("1e8-transitions-in-20MB", "1000 1 100000000", 20 << 20,
     "{tra}:1: header says 100000000 transitions, more than the .tra file can hold (20971520 "
     "bytes, at least 8 per transition)"),
    ("1e12-states", "1000000000000 1 2", None,
     "{tra}:1: header says 1000000000000 states, more than the .tra and .lab files can "
     "describe (82 bytes)"),
]


@pytest.mark.parametrize("header,size,message", [c[1:] for c in TRA_CASES],
                         ids=[c[0] for c in TRA_CASES])
def test_tra_headers_are_refused_before_the_file_is_read(tmp_path, monkeypatch, header, size,
                                                         message):
    import mtimdp_cli.solvers.prism_read as prism_read

    tra = _tra(tmp_path / "m", header, size)
    monkeypatch.setattr(prism_read, "read_bytes", _fail("read_bytes"))
    res = invoke("solve", tra, "-K", 2, "--avoid", "none", "--max-memory", "1g")
    assert refused(res, str(tra)) == f"Error: {message.format(tra=tra)}\n"
    assert tree(tmp_path) == ["m", "m/m.lab", "m/m.tra"]
