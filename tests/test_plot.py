"""PNG figures and `mtimdp plot` (skipped, with the reason shown, without matplotlib)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import mtimdp_cli.cli.commands  # noqa: F401  (registers the commands)
from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config, parse_config
from mtimdp_cli.controller import CONTROLLER_FILE, Controller
from mtimdp_cli.errors import MtimdpError
from mtimdp_cli.pipeline import run_problem
from mtimdp_cli.plot import (
    plane,
    plot_heatmap,
    plot_partition,
    plot_trajectories,
    trajectory_starts,
)
from mtimdp_cli.refinement import build_controller
from mtimdp_cli.runs import Run, load_run, save_build
from mtimdp_cli.simulation import noise_source
from mtimdp_cli.spec.solve import solve

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
needs_matplotlib = pytest.mark.skipif(
    importlib.util.find_spec("matplotlib") is None,
    reason="matplotlib is not installed (optional extra: pip install 'mtimdp-cli[plot]')")


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    out = save_build(build_abstraction(load_config(CONFIGS / "double_integrator.yaml")),
                     tmp_path_factory.mktemp("di") / "run")
    run = load_run(out)
    ctl = build_controller(run, solve(run_problem(run, run.config.horizon, "imdp")))
    ctl.save(out / CONTROLLER_FILE)
    return out


@pytest.fixture(scope="module")
def cube() -> Controller:
    """A small 3-D controller (x+ = x + u + w, single-cell targets)."""
    raw = {"horizon": 4, "method": "stp",
           "system": {"A": np.eye(3).tolist(), "B": np.eye(3).tolist()},
           "domain": {"lower": [-3, -3, -3], "upper": [3, 3, 3]},
           "partition": {"cells": [6, 6, 5]},
           "inputs": {"lower": [-1.5, -1.5, -1.5], "upper": [1.5, 1.5, 1.5]},
           "goal": [{"lower": [-1, -1, -0.6], "upper": [1, 1, 0.6]}],
           "noise": {"generator": "gaussian", "mean": [0, 0, 0],
                     "cov": (0.05 * np.eye(3)).tolist(), "count": 5000, "seed": 2}}
    cfg = parse_config(raw, source="cube.yaml")
    ab = build_abstraction(cfg)
    run = Run(folder=Path("cube"), imdp=ab.imdp, build=ab.summary(), config=cfg)
    return build_controller(run, solve(run_problem(run, cfg.horizon, "imdp")))


def assert_png(path: Path) -> None:
    import matplotlib.image

    assert path.is_file()
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    img = matplotlib.image.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100


@needs_matplotlib
def test_figures(folder, tmp_path):
    ctl = Controller.load(folder / CONTROLLER_FILE)
    noise = noise_source(load_config(folder / "config.yaml"))
    starts = trajectory_starts(ctl)
    assert 1 <= len(starts) <= 6
    assert np.all(ctl.lower_bound[ctl.grid.locate(starts)] > 0)
    paths = [plot_heatmap(ctl, tmp_path / "h.png"), plot_partition(ctl, tmp_path / "p.png"),
             plot_trajectories(ctl, noise, starts, tmp_path / "sub" / "t.png", seed=1)]
    assert paths == [tmp_path / "h.png", tmp_path / "p.png", tmp_path / "sub" / "t.png"]
    for p in paths:
        assert_png(p)


@needs_matplotlib
def test_higher_dimension_slices(cube, tmp_path):
    cells, note = plane(cube)
    assert cells.shape == (6, 6)
    assert np.all(cube.grid.multi_index(cells.ravel())[:, 2] == 2)  # the middle of 5 cells
    assert note == " (slice through the middle cells: x3 = 0)"
    assert_png(plot_heatmap(cube, tmp_path / "h.png"))
    assert_png(plot_partition(cube, tmp_path / "p.png"))
    with pytest.raises(MtimdpError, match="trajectory plots need a 2-D state"):
        plot_trajectories(cube, lambda rng, k: np.zeros((k, 3)), np.zeros((1, 3)),
                          tmp_path / "t.png", seed=0)


def test_missing_matplotlib_is_a_clear_error(folder, tmp_path, monkeypatch):
    ctl = Controller.load(folder / CONTROLLER_FILE)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import now raises ImportError
    with pytest.raises(MtimdpError) as e:
        plot_heatmap(ctl, tmp_path / "h.png")
    assert str(e.value) == ("matplotlib is not installed: `make plot` in a clone of the repository "
                            "(into its editable .venv), or pip install 'mtimdp-cli[plot]'")
    assert not (tmp_path / "h.png").exists()


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


@pytest.mark.slow
@needs_matplotlib
def test_cli_plot(folder, tmp_path):
    r = invoke("plot", str(folder))
    assert r.exit_code == 0, r.output
    names = ("heatmap.png", "gap.png", "partition.png", "trajectories.png")
    assert r.stdout.strip() == "wrote " + ", ".join(str(folder / n) for n in names)
    for n in names:
        assert_png(folder / n)
    out = tmp_path / "figs"
    r = invoke("plot", str(folder), "--out", str(out), "--x0", "-8,4", "--seed", "3", "--json")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == sorted(names)


def test_cli_plot_bad_input(folder, tmp_path):
    missing = tmp_path / "nope"
    r = invoke("plot", str(missing))
    assert r.exit_code == 2
    assert r.stderr.strip() == f"Error: {missing}: no such run folder"
    r = invoke("plot", str(folder), "--x0", "1")
    assert r.exit_code == 2
    assert r.stderr.strip() == ("Error: --x0 '1': expected 2 comma-separated numbers (the state "
                                "dimension), got 1")
    r = invoke("plot", str(folder), "--noise", "laplace")
    assert r.exit_code == 2
    assert r.stderr.strip() == ("Error: noise source: expected 'config' or 'file:PATH', "
                                "got 'laplace'")
