"""Closed-loop Monte Carlo check of the certified bounds, noise sources, `mtimdp simulate`."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.stats import binom

import mtimdp_cli.cli.commands  # noqa: F401  (registers the commands)
from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config
from mtimdp_cli.controller import CONTROLLER_FILE, Controller
from mtimdp_cli.errors import InputError, MtimdpError
from mtimdp_cli.pipeline import run_problem
from mtimdp_cli.refinement import build_controller
from mtimdp_cli.runs import load_run, save_build
from mtimdp_cli.simulation import (
    GOAL,
    NO_ACTION,
    OUTCOMES,
    OUTSIDE,
    clopper_pearson,
    default_starts,
    fresh_seed,
    noise_source,
    simulate,
)
from mtimdp_cli.spec.solve import solve

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def _run_folder(tmp_path_factory, name: str, model: str = "imdp") -> Path:
    """A build folder with controller.json, as `mtimdp solve` leaves it."""
    folder = save_build(build_abstraction(load_config(CONFIGS / f"{name}.yaml")),
                        tmp_path_factory.mktemp(name) / "run")
    run = load_run(folder)
    sol = solve(run_problem(run, run.config.horizon, model))
    build_controller(run, sol).save(folder / CONTROLLER_FILE)
    return folder


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    out = {name: _run_folder(tmp_path_factory, name)
           for name in ("double_integrator", "example1")}
    # the exact multiple-target model: its (higher) bounds must hold in closed loop too
    out.update({f"{name}-rmdp": _run_folder(tmp_path_factory, name, "rmdp")
                for name in ("double_integrator", "example1")})
    return out


def spread_starts(ctl: Controller, count: int) -> np.ndarray:
    """Centres of ``count`` cells with an action at k = 0 and a positive bound, at evenly spaced
    ranks of the bound (low bounds are tested as well as high ones)."""
    cells = ctl.enabled_cells(0)
    cells = cells[ctl.lower_bound[cells] > 1e-3]
    cells = cells[np.argsort(ctl.lower_bound[cells], kind="stable")]
    return ctl.grid.centres(cells[np.linspace(0, len(cells) - 1, count).round().astype(int)])


@pytest.mark.parametrize("name", ["double_integrator", "example1", "double_integrator-rmdp",
                                  "example1-rmdp"])
def test_rates_respect_certified_bounds(folders, name):
    folder = folders[name]
    ctl = Controller.load(folder / CONTROLLER_FILE)
    assert ctl.model == ("rmdp" if name.endswith("rmdp") else "imdp")
    cfg = load_config(folder / "config.yaml")
    starts = spread_starts(ctl, 20)
    res = simulate(ctl, noise_source(cfg), starts, runs=2000, seed=fresh_seed(cfg), delta=1e-3)
    assert res.n_starts == 20 and res.runs == 2000
    assert np.all(res.bound > 1e-3)
    # empirical rate >= certified bound - statistical margin, i.e. no violation at delta
    assert res.n_violations == 0, res.to_dict()["per_start"]
    assert np.all(res.ci_upper >= res.bound)
    assert np.all(res.outcomes.sum(axis=1) == 2000)
    assert np.array_equal(res.successes, res.outcomes[:, GOAL])
    assert np.all((res.ci_lower <= res.rate) & (res.rate <= res.ci_upper))


def test_deterministic_for_a_seed(folders):
    folder = folders["double_integrator"]
    ctl = Controller.load(folder / CONTROLLER_FILE)
    noise = noise_source(load_config(folder / "config.yaml"))
    starts = spread_starts(ctl, 5)
    a = simulate(ctl, noise, starts, runs=300, seed=4)
    b = simulate(ctl, noise, starts, runs=300, seed=4)
    c = simulate(ctl, noise, starts, runs=300, seed=5)
    assert np.array_equal(a.outcomes, b.outcomes)
    assert not np.array_equal(a.outcomes, c.outcomes)
    assert a.to_dict()["per_start"] == b.to_dict()["per_start"]


def test_terminal_starts(folders):
    """A start in a goal cell succeeds, one outside the domain fails (bound 0), one in a cell
    without action fails as `no_action` (it cannot be steered; the iMDP gives it value 0)."""
    folder = folders["example1"]
    ctl = Controller.load(folder / CONTROLLER_FILE)
    noise = noise_source(load_config(folder / "config.yaml"))
    goal = ctl.grid.centres(np.flatnonzero(ctl.goal)[:1])
    stuck = ctl.grid.centres(np.flatnonzero((ctl.policy[0] < 0) & ~ctl.goal)[:1])
    starts = np.vstack([goal, [[40.0, 0.0]], stuck])
    res = simulate(ctl, noise, starts, runs=50, seed=1)
    assert res.successes.tolist() == [50, 0, 0]
    assert res.outcomes[0, GOAL] == 50 and res.outcomes[1, OUTSIDE] == 50
    assert res.outcomes[2, NO_ACTION] == 50
    assert res.bound.tolist() == [1.0, 0.0, 0.0]
    assert res.cell[1] == ctl.n_cells
    assert not res.violation.any()


def test_default_starts(folders):
    ctl = Controller.load(folders["double_integrator"] / CONTROLLER_FILE)
    s = default_starts(ctl)
    assert np.array_equal(ctl.grid.locate(s), ctl.enabled_cells(0))
    assert len(default_starts(ctl, all_cells=True)) == ctl.n_cells


def test_clopper_pearson_matches_binomial_tails():
    n, delta = 200, 1e-3
    k = np.array([0, 1, 37, 199, 200])
    lo, hi = clopper_pearson(k, n, delta)
    assert lo[0] == 0.0 and hi[-1] == 1.0
    # P(X >= k | lo) = delta/2 and P(X <= k | hi) = delta/2 at the interval's ends
    assert np.allclose(binom.sf(k[1:] - 1, n, lo[1:]), delta / 2, rtol=1e-6)
    assert np.allclose(binom.cdf(k[:-1], n, hi[:-1]), delta / 2, rtol=1e-6)
    assert np.isclose(hi[0], 1 - (delta / 2) ** (1 / n))


def test_noise_sources(folders, tmp_path):
    cfg = load_config(folders["double_integrator"] / "config.yaml")
    src = noise_source(cfg, "config")
    w = src(np.random.default_rng(0), 100000)
    assert w.shape == (100000, 2)
    assert np.allclose(np.cov(w.T), 0.15 * np.eye(2), atol=0.01)
    assert fresh_seed(cfg) == cfg.noise.seed + 1_000_003
    with pytest.raises(MtimdpError) as e:
        noise_source(cfg, "gaussian")
    assert str(e.value) == "noise source: expected 'config' or 'file:PATH', got 'gaussian'"
    samples = np.arange(20.0).reshape(10, 2)
    np.save(tmp_path / "held_out.npy", samples)
    src = noise_source(cfg, f"file:{tmp_path / 'held_out.npy'}")
    draw = src(np.random.default_rng(1), 500)
    assert draw.shape == (500, 2)
    assert np.all(np.isin(draw[:, 0], samples[:, 0]))
    assert np.all(draw[:, 1] == draw[:, 0] + 1)  # whole rows, not mixed coordinates
    with pytest.raises(InputError) as e:
        noise_source(cfg, f"file:{tmp_path / 'missing.npy'}")
    assert str(e.value) == f"{tmp_path / 'missing.npy'}: held-out noise samples file not found"
    # a recorded-samples config has no generator: held-out samples are required
    rec = dataclasses.replace(cfg, noise=dataclasses.replace(
        cfg.noise, samples_file=tmp_path / "held_out.npy", generator=None))
    with pytest.raises(MtimdpError, match="give held-out samples as 'file:PATH'"):
        noise_source(rec, None)
    same = noise_source(rec, f"file:{tmp_path / 'held_out.npy'}")
    assert same.warnings and "not an independent check" in same.warnings[0]


# -- the command --------------------------------------------------------------------------------

def invoke(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def test_cli_simulate_table_and_file(folders):
    folder = folders["double_integrator"]
    r = invoke("simulate", str(folder), "--runs", "100", "--verbose")
    assert r.exit_code == 0, r.output
    lines = r.stdout.strip().splitlines()
    assert lines[0].split() == ["start", "cell", "bound", "rate", "CI"]
    # The shipped config simulates a seeded sample of 40 of the 347 cells with an action.
    assert len(lines) == 1 + 40 + 1
    assert "40 starts x 100 runs, K = 5, seed 1000004" in lines[-1]
    assert "no violation" in lines[-1]
    data = json.loads((folder / "simulation.json").read_text())
    assert data["starts"] == 40 and data["runs"] == 100 and data["status"] == "ok"
    ctl = Controller.load(folder / CONTROLLER_FILE)
    centres = ctl.grid.centres(ctl.enabled_cells(0)).tolist()
    assert len(centres) == 347 and all(s["start"] in centres for s in data["per_start"])
    again = invoke("simulate", str(folder), "--runs", "100", "--json")
    assert [s["start"] for s in json.loads(again.stdout)["per_start"]] == \
        [s["start"] for s in data["per_start"]]  # deterministic
    assert set(data["per_start"][0]) == {"start", "cell", "bound", "successes", "runs", "rate",
                                         "ci", "outcomes", "violation"}
    assert set(data["per_start"][0]["outcomes"]) == set(OUTCOMES)


def test_cli_simulate_json_and_x0(folders):
    folder = folders["double_integrator"]
    r = invoke("simulate", str(folder), "--x0", "0.5,3.5", "--x0", "-8, 4", "--runs", "400",
               "--seed", "9", "--delta", "0.01", "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert [s["start"] for s in data["per_start"]] == [[0.5, 3.5], [-8.0, 4.0]]
    assert data["seed"] == 9 and data["delta"] == 0.01 and data["violations"] == 0
    assert data == json.loads((folder / "simulation.json").read_text())


def test_cli_simulate_reports_violations_loudly(folders, tmp_path):
    """A controller claiming more than it achieves: exit 0, but the violations are flagged."""
    folder = folders["double_integrator"]
    ctl = Controller.load(folder / CONTROLLER_FILE)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.yaml").write_text((folder / "config.yaml").read_text())
    liar = dataclasses.replace(ctl, lower_bound=np.where(ctl.lower_bound > 0, 1.0, 0.0))
    liar.save(bad / CONTROLLER_FILE)
    x0 = ",".join(str(v) for v in spread_starts(ctl, 20)[0])  # bound in (0, 1): now 1.0
    r = invoke("simulate", str(bad), "--x0", x0, "--runs", "500")
    assert r.exit_code == 0
    assert "VIOLATION" in r.stdout.splitlines()[1]
    assert "VIOLATIONS: 1 of 1 starts have an empirical rate significantly below the " \
           "certified bound" in r.stdout
    assert f"warning: 1 simulation VIOLATIONS of the certified bound in {bad}" in r.stderr
    assert json.loads((bad / "simulation.json").read_text())["status"] == "violations"


@pytest.mark.parametrize("args, message", [
    (["simulate", "{missing}"], "Error: {missing}: no such run folder"),
    (["simulate", "{folder}", "--x0", "1,2,3"],
     "Error: --x0 '1,2,3': expected 2 comma-separated numbers (the state dimension), got 3"),
    (["simulate", "{folder}", "--x0", "1,a"], "Error: --x0 '1,a': expected 2 comma-separated "
                                              "numbers"),
    (["simulate", "{folder}", "--noise", "gaussian"],
     "Error: noise source: expected 'config' or 'file:PATH', got 'gaussian'"),
    (["simulate", "{folder}", "--noise", "file:{missing}"],
     "Error: {missing}: held-out noise samples file not found"),
    (["simulate", "{empty}"],
     "Error: {empty}/controller.json: controller file not found (run `mtimdp solve DIR` first)"),
])
def test_cli_simulate_bad_input(folders, tmp_path, args, message):
    empty = tmp_path / "empty"
    empty.mkdir()
    subst = {"folder": str(folders["double_integrator"]), "missing": str(tmp_path / "nope"),
             "empty": str(empty)}
    r = invoke(*[a.format(**subst) for a in args])
    assert r.exit_code == 2
    assert r.stderr.strip() == message.format(**subst)
    assert r.stdout == ""
