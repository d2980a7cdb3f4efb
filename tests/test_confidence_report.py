"""What users are told, through the CLI: a vacuous confidence is
never printed as a certificate, a weak one is warned about, the pilot split and the simulation's
false-alarm bound are said in the summaries, and a build without any enabled action says why."""

from __future__ import annotations

import glob
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mtimdp_cli.abstraction import beta_for
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config, pilot_size
from mtimdp_cli.intervals import offset_counts
from mtimdp_cli.lumping import lumped_samples
from mtimdp_cli.noise import step_samples
from mtimdp_cli.partition import Grid

from .conftest import CONFIGS

BASE = CONFIGS / "double_integrator.yaml"

#: The double integrator at 15 x 15 (MTP): 42 union-bound events.
VACUOUS_GUARANTEE = ("vacuous: alpha_union = min(1, beta 0.05 x 42 events) = 1, confidence "
                     "1 - alpha = 0 (confidence.beta 0.0011 gives alpha_union 0.046)")
VACUOUS_WARNING = ("warning: confidence is vacuous: alpha_union = min(1, beta 0.05 x 42 events) "
                   "= 1, so the bounds hold with confidence 1 - alpha = 0 and certify nothing; "
                   "set confidence.beta to 0.0011 (alpha_union 0.046)")
WEAK_WARNING = ("warning: confidence is weak: alpha_union = beta 0.005 x 42 events = 0.21 > "
                "0.05: the bounds hold with confidence only 0.79; set confidence.beta to 0.0011 "
                "(alpha_union 0.046)")


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def write_config(folder: Path, name: str = "di", *, beta: float = 1e-8, cells: int = 15,
                 **changes) -> Path:
    """The double integrator, small: 15 x 15 MTP, 100 runs of 60 starts."""
    raw = yaml.safe_load(BASE.read_text())
    raw.pop("expect")
    raw.update(name=name, partition={"cells": [cells, cells]},
               simulate={"runs": 100, "starts": 60})
    raw["confidence"]["beta"] = beta
    for key, value in changes.items():
        sec, _, sub = key.partition("__")
        if sub:
            raw[sec][sub] = value
        else:
            raw[sec] = value
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def read(folder: Path, name: str) -> dict:
    return json.loads((folder / name).read_text())


# -- vacuous and weak confidence ------------------------------------------------------------------

def test_a_vacuous_confidence_says_vacuous_everywhere(tmp_path):
    out = tmp_path / "run"
    res = run("run", write_config(tmp_path, beta=0.05), "--out", out)
    assert res.exit_code == 0, res.output
    assert VACUOUS_WARNING in res.stderr.splitlines()
    certified = [ln for ln in res.stdout.splitlines() if ln.startswith("certified")]
    assert certified[0].startswith("certified (rmdp, K = 5, alpha_union 1): ")
    assert certified[0].endswith(f"; guarantee: {VACUOUS_GUARANTEE}")
    build = read(out, "build.json")
    assert (build["alpha_union"], build["events"], build["suggested_beta"]) == (1.0, 42, 0.0011)
    assert build["guarantee"] == VACUOUS_GUARANTEE
    assert VACUOUS_WARNING.removeprefix("warning: ") in build["warnings"]
    solution = read(out, "solution.json")
    assert (solution["guarantee"], solution["suggested_beta"]) == (VACUOUS_GUARANTEE, 0.0011)
    assert read(out, "controller.json")["guarantee"] == VACUOUS_GUARANTEE
    assert read(out, "simulation.json")["guarantee"] == VACUOUS_GUARANTEE
    # the suggested beta makes the same build meaningful: alpha_union 0.0011 x 42 = 0.046
    res = run("build", write_config(tmp_path, "fixed", beta=0.0011), "--out", tmp_path / "b",
              "--no-prism", "--json")
    fixed = json.loads(res.stdout)
    assert res.exit_code == 0 and fixed["guarantee"] == "covered"
    assert fixed["alpha_union"] == pytest.approx(0.0462) and "suggested_beta" not in fixed
    assert not [w for w in fixed["warnings"] if w.startswith("confidence")]


def test_a_weak_confidence_is_warned_about_and_still_covered(tmp_path):
    out = tmp_path / "b"
    res = run("build", write_config(tmp_path, beta=0.005), "--out", out, "--no-prism")
    assert res.exit_code == 0, res.output
    assert WEAK_WARNING in res.stderr.splitlines()
    assert ("confidence: alpha_union 0.21 (union bound over 42 events), alpha_paper 1 "
            "(beta*N*M*L_max); guarantee: covered") in res.stdout.splitlines()
    build = read(out, "build.json")
    assert (build["alpha_union"], build["suggested_beta"], build["guarantee"]) == \
        (pytest.approx(0.21), 0.0011, "covered")


def test_a_meaningful_confidence_adds_no_key_and_no_warning(tmp_path):
    out = tmp_path / "b"
    res = run("build", write_config(tmp_path), "--out", out, "--no-prism")
    assert res.exit_code == 0, res.output
    assert "warning: confidence" not in res.stderr
    build = read(out, "build.json")
    assert build["alpha_union"] == pytest.approx(4.2e-7) and build["guarantee"] == "covered"
    assert "suggested_beta" not in build


def test_batch_records_and_junit_say_vacuous(tmp_path):
    cfgs = [write_config(tmp_path / "c", "vac", beta=0.05), write_config(tmp_path / "c", "ok")]
    out = tmp_path / "batch"
    res = run("batch", *cfgs, "--out", out)
    assert res.exit_code == 0, res.output  # no expect block: both pass; the report says it
    recs = json.loads((out / "summary.json").read_text())
    assert [(r["name"], r["status"], r["guarantee"]) for r in recs] == \
        [("vac", "passed", VACUOUS_GUARANTEE), ("ok", "passed", "covered")]
    assert VACUOUS_WARNING.removeprefix("warning: ") in recs[0]["warnings"]
    cases = ET.parse(out / "junit.xml").getroot().find("testsuite").findall("testcase")
    vac, ok = (c.find("system-out").text.splitlines() for c in cases)
    assert f"guarantee: {VACUOUS_GUARANTEE}" in vac and VACUOUS_WARNING in vac
    assert not [ln for ln in ok if ln.startswith(("guarantee", "warning: confidence"))]


@pytest.mark.parametrize("alpha,events,beta", [(0.05, 130, 0.00038), (0.05, 16, 0.0031),
                                               (0.05, 42, 0.0011), (0.05, 1, 0.05),
                                               (0.05, 960, 5.2e-05), (0.01, 574, 1.7e-05),
                                               (0.05, 50, 0.001)])
def test_suggested_beta_is_the_largest_two_digit_beta_within_alpha(alpha, events, beta):
    assert beta_for(alpha, events) == beta
    assert beta * events <= alpha
    digits = 10.0 ** (np.floor(np.log10(beta)) - 1)
    assert (beta + digits) * events > alpha


def _events_bound(cfg) -> int:
    """Union-bound events of any build of ``cfg`` at most: every window offset, plus every
    clipping pattern of the window (the window of a pilot split as the build chooses it)."""
    grid = Grid(lower=cfg.domain_lower, upper=cfg.domain_upper, cells=cfg.cells)
    window = cfg.window
    if window is None:
        samples = lumped_samples(step_samples(cfg.noise, cfg.ndim, cfg.lump), cfg.A, cfg.lump)
        pilot = pilot_size(len(samples)) if cfg.pilot is None else cfg.pilot
        window = offset_counts(samples, grid, cfg.unseen, None, pilot, cfg.margin).window
    patterns = 1
    for a, n in enumerate(cfg.cells):
        j = np.arange(n)
        patterns *= len(set(zip(np.maximum(window[a, 0], -j), np.minimum(window[a, 1], n - 1 - j),
                                strict=True)))
    return int(np.prod(window[:, 1] - window[:, 0] + 1)) + patterns


@pytest.mark.parametrize("path", sorted(glob.glob(str(CONFIGS / "*.yaml")) +
                                        glob.glob(str(CONFIGS / "dynabs" / "*.yaml"))),
                         ids=lambda p: Path(p).relative_to(CONFIGS).as_posix())
def test_every_shipped_config_has_a_meaningful_confidence(path):
    cfg = load_config(path)
    assert cfg.beta * _events_bound(cfg) <= 0.05


def test_dynabs_settings_stay_available_flagged():
    from benchmarks.suite import DYNABS_BETA, effective_config

    assert DYNABS_BETA == dict.fromkeys(["building_1room", "building_2room", "shuttle",
                                         "spacecraft_2d", "uav_2d"], 0.01)
    for name in DYNABS_BETA:
        text = (CONFIGS / "dynabs" / f"{name}.yaml").read_text()
        assert "# DynAbs's value is 0.01 (alpha_union " in text
        assert load_config(CONFIGS / "dynabs" / f"{name}.yaml").beta == 1e-5
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        cfg, _ = effective_config("uav_2d:cells=7,4,7,4", Path(tmp))
    assert cfg.beta == 0.01  # the side-by-side benchmark runs DynAbs's settings


# -- the pilot split and the false-alarm bound ---------------------------------------------------

@pytest.mark.parametrize("z,pilot", [(1, 0), (2, 1), (10, 5), (150, 75), (500, 100),
                                     (1000, 100), (2500, 250), (3200, 320), (10000, 1000),
                                     (20000, 1000), (10**6, 1000)])
def test_the_default_pilot_is_a_share_of_the_samples(z, pilot):
    assert pilot_size(z) == pilot


def test_the_summary_says_how_many_samples_the_pilot_took(tmp_path):
    raw_noise = yaml.safe_load(BASE.read_text())["noise"]
    auto = write_config(tmp_path, "auto", noise={**raw_noise, "count": 2500},
                        unseen={"rule": "window", "margin": 1})
    out = tmp_path / "auto-run"
    res = run("run", auto, "--out", out)
    assert res.exit_code == 0, res.output
    line = ("samples: 250 of 2500 set aside as the pilot that chose the offset window "
            "(unseen.pilot), 2250 counted by the PAC intervals")
    assert res.stdout.splitlines()[1] == line
    build = read(out, "build.json")
    assert (build["pilot_samples"], build["samples"], build["samples_lumped"]) == \
        (250, 2250, 2500)
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert "pilot" not in saved["unseen"] and load_config(out / "config.yaml").pilot is None
    # build says it too; an explicit pilot is kept
    res = run("build", write_config(tmp_path, "given", noise={**raw_noise, "count": 2500}),
              "--out", tmp_path / "given", "--no-prism")
    assert res.exit_code == 0 and res.stdout.splitlines()[1] == (
        "samples: 1000 of 2500 set aside as the pilot that chose the offset window "
        "(unseen.pilot), 1500 counted by the PAC intervals")
    # a given window takes no pilot: no line, pilot_samples 0
    res = run("build", write_config(tmp_path, "win", unseen={"rule": "window",
                                                             "window": [[-2, 2], [-2, 2]]}),
              "--out", tmp_path / "win", "--no-prism")
    assert res.exit_code == 0 and not res.stdout.startswith("samples") and \
        "\nsamples:" not in res.stdout
    assert read(tmp_path / "win", "build.json")["pilot_samples"] == 0


def test_too_few_samples_for_the_default_pilot_is_one_line(tmp_path):
    raw_noise = yaml.safe_load(BASE.read_text())["noise"]
    cfg = write_config(tmp_path, "one", noise={**raw_noise, "count": 1},
                       unseen={"rule": "window"})
    res = run("build", cfg, "--out", tmp_path / "b")
    assert res.exit_code == 2 and not (tmp_path / "b").exists()
    assert res.stderr == (f"Error: {cfg}: noise.count: expected at least 2 samples (the default "
                          "unseen.pilot sets half of them aside to choose the window), or an "
                          "unseen.window, got 1\n")


def test_a_large_false_alarm_bound_is_explained(tmp_path):
    out = tmp_path / "run"
    res = run("run", write_config(tmp_path), "--out", out)  # 60 starts, default delta 1e-3
    assert res.exit_code == 0, res.output
    note = ("false-alarm bound 0.06 = min(1, 60 starts x delta 0.001): even if every bound "
            "holds, up to 0.06 starts are expected to be flagged by chance; simulate.delta "
            "0.00016 (about 0.01 / starts; or simulate --delta) makes it 0.0096")
    assert f"simulation: {note}" in res.stdout.splitlines()
    sim = read(out, "simulation.json")
    assert (sim["starts"], sim["delta"], sim["false_alarm_bound"]) == (60, 0.001,
                                                                      pytest.approx(0.06))
    res = run("simulate", out)
    assert res.exit_code == 0 and note in res.stdout.splitlines()
    res = run("simulate", out, "--delta", "0.00016")
    assert res.exit_code == 0 and "false-alarm bound 0.0096)" in res.stdout
    assert "expected to be flagged" not in res.stdout
    # the shipped configs' CI-sized simulations (40 starts x 1e-6) need no note
    res = run("simulate", out, "--starts", "40", "--delta", "1e-6")
    assert res.exit_code == 0 and "expected to be flagged" not in res.stdout


# -- no enabled action ---------------------------------------------------------------------------

NO_ACTION = "warning: no state-action is enabled; "


@pytest.mark.parametrize("changes,reason", [
    ({"inputs": {"lower": [-0.1, -0.1], "upper": [0.1, 0.1]}},
     "a cell's image A Q spreads wider than the inputs B U reach along position [m] (2.93 > "
     "0.1) and velocity [m/s] (1.47 > 0.2), so no input steers a whole cell onto one reference "
     "point: widen inputs.lower/upper, use smaller cells along position [m], velocity [m/s] "
     "(more partition.cells), more steps per abstraction step (system.lump)"),
    ({"method": "stp", "cells": 11},
     "a cell's image A Q spreads wider than the inputs B U reach along position [m] (4 > 3), "
     "so no input steers a whole cell onto one reference point: widen inputs.lower/upper, use "
     "smaller cells along position [m] (more partition.cells), more steps per abstraction step "
     "(system.lump) or method mtp"),
    ({"method": "stp"},
     "no cell lies wholly in the Pre set of a target set (the states the inputs steer onto its "
     "reference point): widen inputs.lower/upper, change partition.cells or method mtp, or "
     "check the domain, drift and goal and unsafe sets"),
    ({"system__q": [100, 0]},
     "no cell lies wholly in the Pre set of a target set (the states the inputs steer onto its "
     "reference point): widen inputs.lower/upper, change partition.cells, or check the domain, "
     "drift and goal and unsafe sets"),
    ({"goal": [{"lower": [-11, -11], "upper": [11, 11]}]},
     "every cell is goal or unsafe, no cell has an action to choose"),
], ids=["input-box", "stp-11-cells", "stp-15-cells", "drift", "all-goal"])
def test_no_enabled_action_warns_with_the_reason(tmp_path, changes, reason):
    cells = changes.pop("cells", 15)
    out = tmp_path / "b"
    res = run("build", write_config(tmp_path, cells=cells, **changes), "--out", out,
              "--no-prism")
    assert res.exit_code == 0, res.output
    warnings = [ln for ln in res.stderr.splitlines() if ln.startswith(NO_ACTION)]
    assert warnings == [NO_ACTION + reason]
    assert " 0 state-actions, 0 transitions" in res.stdout.splitlines()[0]
    build = read(out, "build.json")
    assert build["state_actions"] == 0 and (NO_ACTION + reason)[9:] in build["warnings"]


def test_a_build_with_actions_has_no_such_warning(tmp_path):
    res = run("build", write_config(tmp_path), "--out", tmp_path / "b", "--no-prism")
    assert res.exit_code == 0 and "no state-action" not in res.output
