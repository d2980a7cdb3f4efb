"""Config validation: invalid cases generated from the constraint tables, plus the named cases.
Every error is a ConfigError naming the key, what is allowed and what was received."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from mtimdp_cli.config import LIST_SECTIONS, SCHEMA, load_config, parse_config
from mtimdp_cli.errors import ConfigError, InputError
from mtimdp_cli.noise import noise_samples

from .conftest import CONFIGS

BASE = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())


def bad_values(f):
    """Values that violate a field's table entry."""
    if f.kind == "int":
        yield from ["abc", 1.5, True]
        if f.low is not None:
            yield int(f.low) - 1
        if f.high is not None:
            yield int(f.high) + 1
    elif f.kind == "float":
        yield from ["abc", float("nan")]
        if f.low is not None:
            yield f.low if f.low_open else f.low - 1
        if f.high is not None:
            yield f.high + 1
    elif f.kind == "choice":
        yield "bogus"
    elif f.kind == "bool":
        yield "yes"
    elif f.kind == "str":
        yield from [5, ""]
    elif f.kind == "names":
        yield from ["x", ["a"], ["a", ""], ["a", 5], ["a", "b", "c"]]
    elif f.kind == "starts":
        yield from ["all", 0, 1.5, True]
    elif f.kind == "noise_source":
        yield from [5, "", "held_out.txtx", "generator"]
    elif f.kind == "token":
        yield from [5, "", "../../escape", "/abs/path", ".hidden", "a b", "x" * 101, "a/b"]
    elif f.kind in ("vector", "intvector"):
        yield from [[1, 2, 3, 4, 5], ["a", "b"], [float("nan"), 1.0], "abc", True]
        if f.shape[0] not in ("n", "m"):  # a number for a per-axis list is every axis
            yield 3
    elif f.kind == "matrix":
        yield from [[[1, 2, 3]], [[1, 2], ["x", 3]], [1, 2]]
    elif f.kind == "tensor":
        yield [[1]]
    elif f.kind == "boxes":
        yield from ["x", [{"lower": [0, 0]}], [{"lower": [1, 1], "upper": [0, 0]}]]
    elif f.kind == "shapes":
        yield from ["x", [[0, 1]], [[1.5, 1]]]
    elif f.kind == "horizon":
        yield from ["abc", 1.5, True, -1, 100001, "infinity"]
    elif f.kind == "regions":
        yield from ["x", {}, {"a": "x"}, {"a b": []}, {"a": []}]
    elif f.kind == "dfa":
        yield from ["x", [1]]
    elif f.kind == "lump":
        yield from [0, -1, "abc", 1.5, True, int(f.high) + 1]
    elif f.kind == "window":
        yield from [[[1, 0], [0, 0]], [[0.5, 1], [0, 1]], [[0, 1]]]


CASES = [(sec, key, bad) for sec, table in SCHEMA.items() for key, f in table.items()
         for bad in bad_values(f)]


def with_value(sec, key, value):
    raw = copy.deepcopy(BASE)
    if sec == "":
        raw[key] = value
    elif sec in LIST_SECTIONS:
        raw[sec] = value
    else:
        if not isinstance(raw.get(sec), dict):
            raw[sec] = {}
        raw[sec][key] = value
    return raw


def test_base_config_is_valid():
    cfg = parse_config(copy.deepcopy(BASE), source="base.yaml")
    assert cfg.cells == (22, 22) and cfg.B.shape == (2, 2)


@pytest.mark.parametrize("sec,key,bad", CASES, ids=[f"{s}.{k}={b!r}" for s, k, b in CASES])
def test_every_table_entry_rejects_bad_values(sec, key, bad):
    name = sec if sec in LIST_SECTIONS else (f"{sec}.{key}" if sec else key)
    with pytest.raises(ConfigError) as info:
        parse_config(with_value(sec, key, bad), source="c.yaml")
    msg = str(info.value)
    assert msg.startswith("c.yaml: ") and "expected " in msg
    assert name in msg  # the message names the key (or the box inside the list section)
    assert "\n" not in msg


@pytest.mark.parametrize("sec,key", [(s, k) for s, t in SCHEMA.items() for k, f in t.items()
                                     if f.required])
def test_missing_required_keys(sec, key):
    raw = copy.deepcopy(BASE)
    if sec == "":
        del raw[key]
    elif sec in LIST_SECTIONS:
        del raw[sec]
    else:
        del raw[sec][key]
    name = sec if sec in LIST_SECTIONS else (f"{sec}.{key}" if sec else key)
    with pytest.raises(ConfigError, match=f"{name}: expected a value"):
        parse_config(raw, source="c.yaml")


NAMED = [
    ("unknown top-level key", lambda r: r.update(horizn=5),
     "c.yaml: horizn: expected a known key (one of confidence, domain, expect, goal, horizon, "
     "inputs, labelling, method, name, noise, paper, partition, seed, simulate, spec, system, "
     "targets, unsafe, unseen), got unknown key"),
    ("unknown key in a section", lambda r: r["system"].update(C=[[1]]),
     "c.yaml: system.C: expected a known key (one of A, B, constants, f, lump, models, q, "
     "q_uncertain, state_names, target_size), got unknown key"),
    ("wrong shape of A", lambda r: r["system"].update(A=[[1, 1, 0], [0, 1, 0]]),
     "c.yaml: system.A: expected a 2 x 2 matrix (list of rows), got [[1, 1, 0], [0, 1, 0]]"),
    ("non-invertible B", lambda r: r["system"].update(B=[[1, 2], [2, 4]]),
     "c.yaml: system.B: expected an invertible matrix (Assumption 1 of the paper; or set "
     "system.lump to lump time steps), got [[1.0, 2.0], [2.0, 4.0]]"),
    ("input box of the wrong size", lambda r: r["system"].update(B=[[1, 0, 0], [0, 1, 0]]),
     "c.yaml: inputs.lower: expected 3 numbers: the per-step input box U, one bound per column "
     "of system.B (lumping forms U^T itself), got [-2, -3]"),
    ("empty domain", lambda r: r["domain"].update(lower=[-11, 11], upper=[11, 11]),
     "c.yaml: domain: expected lower < upper on every axis (a non-empty box), "
     "got lower [-11.0, 11.0], upper [11.0, 11.0]"),
    ("goal outside the domain", lambda r: r.update(goal=[{"lower": [20, 20],
                                                           "upper": [30, 30]}]),
     "c.yaml: goal[0]: expected a box that intersects the domain [-11.0, -11.0]..[11.0, 11.0], "
     "got {'lower': [20.0, 20.0], 'upper': [30.0, 30.0]}"),
    ("NaN in a matrix", lambda r: r["system"].update(A=[[1, float("nan")], [0, 1]]),
     "c.yaml: system.A: expected finite numbers (no NaN or inf), got [[1, nan], [0, 1]]"),
    ("both noise sources", lambda r: r["noise"].update(samples_file="w.npy"),
     "c.yaml: noise: expected exactly one of samples_file or generator"),
    ("generator parameter missing", lambda r: r["noise"].pop("cov"),
     "c.yaml: noise.cov: expected a value (required by generator gaussian), got nothing"),
    ("covariance not PSD", lambda r: r["noise"].update(cov=[[1, 2], [2, 1]]),
     "c.yaml: noise.cov: expected a symmetric positive semi-definite matrix, "
     "got [[1.0, 2.0], [2.0, 1.0]]"),
    ("shape of wrong dimension", lambda r: r["targets"].update(shapes=[[2, 1, 1]]),
     "c.yaml: targets.shapes: expected shapes with 2 entries (one per axis), got [2, 1, 1]"),
]


@pytest.mark.parametrize("what,mutate,message", NAMED, ids=[n[0] for n in NAMED])
def test_named_bad_configs(what, mutate, message):
    raw = copy.deepcopy(BASE)
    mutate(raw)
    with pytest.raises(ConfigError) as info:
        parse_config(raw, source="c.yaml")
    assert str(info.value) == message


def write_config(tmp_path, **noise):
    raw = copy.deepcopy(BASE)
    raw["noise"] = noise
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_samples_file_with_wrong_dimension(tmp_path):
    np.save(tmp_path / "w.npy", np.zeros((100, 3)))
    cfg = load_config(write_config(tmp_path, samples_file="w.npy"))
    with pytest.raises(InputError) as info:
        noise_samples(cfg.noise, cfg.ndim)
    assert str(info.value) == (f"{tmp_path / 'w.npy'}: noise samples must have 2 columns (the "
                               "state dimension), got shape (100, 3)")


def test_samples_file_with_nan(tmp_path):
    data = np.zeros((50, 2))
    data[17, 1] = np.nan
    np.savetxt(tmp_path / "w.csv", data, delimiter=",")
    cfg = load_config(write_config(tmp_path, samples_file="w.csv"))
    with pytest.raises(InputError, match="w.csv: sample 17 is not finite"):
        noise_samples(cfg.noise, cfg.ndim)


def test_samples_file_is_read_relative_to_the_config(tmp_path):
    rng = np.random.default_rng(0)
    data = rng.normal(size=(40, 2))
    np.savetxt(tmp_path / "w.csv", data, delimiter=",")
    cfg = load_config(write_config(tmp_path, samples_file="w.csv"))
    assert np.allclose(noise_samples(cfg.noise, 2), data)


def test_yaml_syntax_error_names_the_line(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("horizon: 5\nsystem: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: yaml: expected valid YAML \(line 3\)"):
        load_config(p)


@pytest.mark.parametrize("gen,params", [
    ("gaussian", {"mean": [0, 0], "cov": [[0.2, 0], [0, 0.1]]}),
    ("uniform", {"lower": [-1, -1], "upper": [1, 2]}),
    ("laplace", {"mean": [0, 1], "scale": [0.5, 0.2]}),
    ("gaussian_mixture", {"weights": [0.3, 0.7], "means": [[0, 0], [1, 1]],
                          "covs": [[[0.1, 0], [0, 0.1]], [[0.2, 0], [0, 0.2]]]}),
    ("student_t", {"df": 4, "mean": [0, 0], "cov": [[0.1, 0], [0, 0.1]]}),
])
def test_generators_are_deterministic_and_have_the_right_moments(tmp_path, gen, params):
    cfg = load_config(write_config(tmp_path, generator=gen, count=40000, seed=5, **params))
    a, b = noise_samples(cfg.noise, 2), noise_samples(cfg.noise, 2)
    assert a.shape == (40000, 2) and np.array_equal(a, b)
    mean = {"gaussian": [0, 0], "uniform": [0, 0.5], "laplace": [0, 1],
            "gaussian_mixture": [0.7, 0.7], "student_t": [0, 0]}[gen]
    assert np.allclose(a.mean(axis=0), mean, atol=0.03)


@pytest.mark.parametrize("name", ["example1.yaml", "example1_paper.yaml", "double_integrator.yaml",
                                  "double_integrator_paper.yaml"])
def test_to_raw_round_trips(name):
    cfg = load_config(CONFIGS / name).replace(cells=(7, 9), horizon=3)
    back = parse_config(yaml.safe_load(yaml.safe_dump(cfg.to_raw())), source="x")
    assert back.to_raw() == cfg.to_raw()
    assert back.cells == (7, 9) and back.horizon == 3 and back.name == cfg.name


def test_errors_survive_pickling():
    import pickle

    from mtimdp_cli.errors import InputError

    for exc in (ConfigError("system.B", "an invertible matrix", [[1, 2], [2, 4]], source="c.yaml"),
                InputError("m.tra", "bad header", line=1)):
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc)


def test_expect_at_needs_a_bound():
    raw = copy.deepcopy(BASE)
    raw["expect"] = {"at": [0, 0]}
    with pytest.raises(ConfigError, match="expect.min_lower_bound: expected a bound to check"):
        parse_config(raw, source="c.yaml")


# -- numbers and shapes: one rule for a YAML file and for --set -------------------------------
# (key, the value as written, what the config has then; None: refused in both)
NUMBER_CASES = [
    ("confidence.beta", "1e-6", lambda c: c.beta == 1e-6),
    ("confidence.beta", "1.0e-6", lambda c: c.beta == 1e-6),
    ("noise.count", "2e4", lambda c: c.noise.count == 20000 and type(c.noise.count) is int),
    ("noise.count", "3.5e4", lambda c: c.noise.count == 35000),
    ("noise.count", "20000.0", lambda c: c.noise.count == 20000),
    ("seed", "1e3", lambda c: c.seed == 1000),
    ("simulate.runs", "1e3", lambda c: c.simulate["runs"] == 1000),
    ("simulate.starts", "4e1", lambda c: c.simulate["starts"] == 40),
    ("expect.min_reach_fraction", "5e-1", lambda c: c.expect["min_reach_fraction"] == 0.5),
    ("partition.cells", "22", lambda c: c.cells == (22, 22)),
    ("partition.cells", "2e1", lambda c: c.cells == (20, 20)),
    ("partition.cells", "[2e1, 18]", lambda c: c.cells == (20, 18)),
    ("domain.lower", "-12", lambda c: c.domain_lower.tolist() == [-12, -12]),
    ("inputs.lower", "-1", lambda c: c.u_lower.tolist() == [-1, -1]),
    ("noise.mean", "0", lambda c: c.noise.params["mean"].tolist() == [0, 0]),
    ("noise.count", "2.5e0", None),
    ("noise.count", "1e400", None),
    ("confidence.beta", "2e0", None),
    ("partition.cells", "22.5", None),
    ("partition.cells", "[22, 22, 22]", None),
]


def via_file(tmp_path, key, text):
    """The base config with ``key`` written as ``text`` in the YAML file, loaded."""
    sec, _, name = key.rpartition(".")
    raw = copy.deepcopy(BASE)
    if sec:
        raw[sec][name] = "__VALUE__"
    else:
        raw[name] = "__VALUE__"
    path = tmp_path / "c.yaml"
    # The value as a person writes it (YAML 1.1 reads 1e-6 as a string).
    path.write_text(yaml.safe_dump(raw, sort_keys=False).replace("__VALUE__", text))
    return load_config(path)


def via_set(key, text):
    from mtimdp_cli.sweep import parse_set

    (value,) = parse_set(f"{key}=[{text}]" if text.startswith("[") else f"{key}={text}").values
    return load_config(CONFIGS / "double_integrator.yaml", [(key, value)])


@pytest.mark.parametrize("key, text, check", NUMBER_CASES,
                         ids=[f"{k}={t}" for k, t, _ in NUMBER_CASES])
def test_numbers_and_shapes_mean_the_same_in_a_file_and_in_set(tmp_path, key, text, check):
    if check is None:
        with pytest.raises(ConfigError) as a:
            via_file(tmp_path, key, text)
        with pytest.raises(ConfigError) as b:
            via_set(key, text)
        assert a.value.key == b.value.key == key and a.value.allowed == b.value.allowed
        return
    a, b = via_file(tmp_path, key, text), via_set(key, text)
    assert check(a) and check(b)
    assert a.to_raw() | {"name": "x"} == b.to_raw() | {"name": "x"}


def test_build_takes_scientific_numbers_and_a_scalar_per_axis(tmp_path):
    from click.testing import CliRunner

    from mtimdp_cli.cli.main import cli

    raw = copy.deepcopy(BASE)
    raw["confidence"]["beta"], raw["noise"]["count"] = "__BETA__", "__COUNT__"
    raw["partition"]["cells"] = "__CELLS__"
    text = yaml.safe_dump(raw, sort_keys=False)
    path = tmp_path / "sci.yaml"
    path.write_text(text.replace("__BETA__", "1e-6").replace("__COUNT__", "2e4")
                    .replace("__CELLS__", "11"))
    out = tmp_path / "run"
    res = CliRunner().invoke(cli, ["build", str(path), "--out", str(out), "-q"])
    assert res.exit_code == 0, res.output
    assert res.stdout == ""
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["partition"]["cells"] == [11, 11] and saved["noise"]["count"] == 20000
    assert saved["confidence"]["beta"] == 1e-6

    # A number that is no integer for an integer key: one line, exit 2, nothing written.
    path.write_text(text.replace("__BETA__", "1e-6").replace("__COUNT__", "2.5e0")
                    .replace("__CELLS__", "11"))
    res = CliRunner().invoke(cli, ["build", str(path), "--out", str(tmp_path / "bad")])
    assert res.exit_code == 2
    assert res.stderr == (f"Error: {path}: noise.count: expected an integer >= 1, <= 1e+08, "
                          "got '2.5e0'\n")
    assert not (tmp_path / "bad").exists()
