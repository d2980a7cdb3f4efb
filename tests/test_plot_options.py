"""Plot options and legibility: a temporal task's regions on the maps, no
`goal (0)` for a task without a goal, the gap plot's colorbar clear of the next panel,
`mtimdp plot --axes I,J` for n > 2, trajectories that stay visible on both ends of the colour
map, and the shipped configs' axis names."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import mtimdp_cli.cli.commands  # noqa: F401  (registers the commands)
import mtimdp_cli.plot as plot
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config
from mtimdp_cli.controller import Controller
from mtimdp_cli.errors import MtimdpError
from mtimdp_cli.simulation import noise_source

from .conftest import CONFIGS

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("matplotlib") is None,
    reason="matplotlib is not installed (optional extra: pip install 'mtimdp-cli[plot]')")


def invoke(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def run_folder(tmp_path_factory, config: Path | dict, name: str) -> Path:
    root = tmp_path_factory.mktemp(name)
    if isinstance(config, dict):
        path = root / f"{name}.yaml"
        path.write_text(yaml.safe_dump(config))
        config = path
    out = root / "run"
    res = invoke("run", config, "--out", out, "--no-simulate", "-q")
    assert res.exit_code == 0, res.output
    return out


@pytest.fixture(scope="module")
def sequence(tmp_path_factory) -> Path:
    """The temporal task (visit a, then b, never c) on the double integrator, STP."""
    raw = yaml.safe_load((CONFIGS / "double_integrator_sequence.yaml").read_text())
    raw["method"] = "stp"
    return run_folder(tmp_path_factory, raw, "seq")


@pytest.fixture(scope="module")
def di(tmp_path_factory) -> Path:
    return run_folder(tmp_path_factory, CONFIGS / "double_integrator.yaml", "di")


@pytest.fixture(scope="module")
def hyper(tmp_path_factory) -> Path:
    """A small 4-D run (x+ = x + u + w, single-cell targets) with axis names."""
    raw = {"name": "hyper", "horizon": 3, "method": "stp",
           "system": {"A": np.eye(4).tolist(), "B": np.eye(4).tolist(),
                      "state_names": ["p [m]", "q [m]", "r [m]", "s [m]"]},
           "domain": {"lower": [-3, -2, -3, -2], "upper": [3, 2, 3, 2]},
           "partition": {"cells": [6, 4, 5, 4]},
           "inputs": {"lower": [-1.5] * 4, "upper": [1.5] * 4},
           "goal": [{"lower": [-1, -2, -0.6, -2], "upper": [1, 2, 0.6, 2]}],
           "noise": {"generator": "gaussian", "mean": [0] * 4,
                     "cov": (0.05 * np.eye(4)).tolist(), "count": 3000, "seed": 2}}
    return run_folder(tmp_path_factory, raw, "hyper")


def svg_texts(path: Path) -> str:
    return path.read_text()


def captured(monkeypatch, measure=None) -> list:
    """The figures the plot functions save; ``measure(fig, renderer)`` runs on each, drawn,
    before it is saved (saving at another dpi moves the texts)."""
    figures = []
    save = plot._save

    def keep(plt, fig, path):
        fig.canvas.draw()
        figures.append(measure(fig, fig.canvas.get_renderer()) if measure else fig)
        return save(plt, fig, path)

    monkeypatch.setattr(plot, "_save", keep)
    return figures


@pytest.mark.slow
def test_temporal_regions_are_drawn_with_their_names(sequence, tmp_path):
    res = invoke("plot", sequence, "--format", "svg", "--out", tmp_path)
    assert res.exit_code == 0, res.output
    for name in ("partition.svg", "heatmap.svg", "heatmap_q0.svg", "gap.svg"):
        text = svg_texts(tmp_path / name)
        for i, region in enumerate(("a", "b", "c")):
            assert f"region {region}" in text, (name, region)  # the legend
            assert plot.REGION_COLOURS[i] in text, (name, region)  # the boxes' colour
    ctl = Controller.load(sequence / "controller.json")
    assert set(ctl.automaton["regions"]) == {"a", "b", "c"}


def test_region_boxes_sit_where_the_config_puts_them(sequence, tmp_path, monkeypatch):
    from matplotlib.patches import Rectangle

    figures = captured(monkeypatch)
    ctl = Controller.load(sequence / "controller.json")
    plot.plot_partition(ctl, tmp_path / "p.png")
    boxes = sorted((r.get_x(), r.get_y(), r.get_width(), r.get_height())
                   for r in figures[0].axes[0].patches if isinstance(r, Rectangle)
                   and not r.get_fill())
    # a: [-6,-3]x[-2,2]; b: [3,6]x[-2,2]; c: [-1,1]x[-11,-3] and [-1,1]x[3,11]
    assert boxes == [(-6, -2, 3, 4), (-1, -11, 2, 8), (-1, 3, 2, 8), (3, -2, 3, 4)]
    labels = sorted(t.get_text() for t in figures[0].axes[0].texts)
    assert labels == ["a", "b", "c", "c"]


@pytest.mark.slow
def test_partition_legend_leaves_out_what_the_task_has_not(sequence, di, tmp_path):
    invoke("plot", sequence, "--format", "svg", "--out", tmp_path / "seq")
    text = svg_texts(tmp_path / "seq" / "partition.svg")
    assert "goal (" not in text and "unsafe (" not in text  # no goal, no unsafe set
    assert re.search(r"no action \(k = 0\) \(\d+\)", text)
    invoke("plot", di, "--format", "svg", "--out", tmp_path / "di")
    text = svg_texts(tmp_path / "di" / "partition.svg")
    assert "goal (16)" in text and "unsafe (" not in text  # 4 x 4 goal cells, unsafe: []
    assert "region" not in text


def test_gap_colorbar_label_clears_the_next_panel(di, tmp_path, monkeypatch):
    def measure(fig, renderer):
        left, right, bar = fig.axes[0], fig.axes[1], fig.axes[2]
        return (bar.yaxis.label.get_text(), bar.yaxis.label.get_window_extent(renderer),
                left.get_tightbbox(renderer), right.get_tightbbox(renderer))

    figures = captured(monkeypatch, measure)
    plot.plot_gap(Controller.load(di / "controller.json"), tmp_path / "gap.png",
                  view=plot.View(names=("position [m]", "velocity [m/s]")))
    ((text, label, left, right),) = figures
    assert text == "optimistic upper bound"
    assert left.x1 < label.x0 and label.x1 < right.x0  # clear of the right panel's y label


def test_trajectories_have_an_outline(di, tmp_path, monkeypatch):
    """White and orange paths get a black stroke underneath, the markers contrasting edges:
    visible on the yellow (bound 1) and on the dark purple (bound 0) cells."""
    from matplotlib import patheffects

    figures = captured(monkeypatch)
    ctl = Controller.load(di / "controller.json")
    noise = noise_source(load_config(di / "config.yaml"))
    plot.plot_trajectories(ctl, noise, plot.trajectory_starts(ctl), tmp_path / "t.png", seed=1)
    ax = figures[0].axes[0]
    paths = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
    assert {ln.get_color() for ln in paths} <= {"white", "#ff7f00"} and paths
    for ln in paths:
        effects = ln.get_path_effects()
        assert any(isinstance(e, patheffects.Stroke) for e in effects)
    for ln in ax.lines:
        if ln.get_marker() in ("o", "X"):
            assert ln.get_markeredgecolor() == "black"
        if ln.get_marker() == "s":
            assert ln.get_color() == "black" and ln.get_markeredgecolor() == "white"


def test_axes_choose_the_plane_and_slice_the_others(hyper, tmp_path):
    ctl = Controller.load(hyper / "controller.json")
    cells, note = plot.plane(ctl, axes=(0, 2), names=("p", "q", "r", "s"))
    assert cells.shape == (6, 5)
    multi = ctl.grid.multi_index(cells.ravel())
    assert np.all(multi[:, 1] == 2) and np.all(multi[:, 3] == 2)  # the middle cells
    assert np.array_equal(multi[:, 0], np.repeat(np.arange(6), 5))
    assert note == " (slice through the middle cells: q = 0.5, s = 0.5)"
    cells, note = plot.plane(ctl, np.array([-1.9, 1.9]), axes=(0, 2))
    multi = ctl.grid.multi_index(cells.ravel())
    assert np.all(multi[:, 1] == 0) and np.all(multi[:, 3] == 3)
    assert note == " (slice through the cells: x2 = -1.5, x4 = 1.5)"
    default, _ = plot.plane(ctl)
    assert default.shape == (6, 4)
    with pytest.raises(MtimdpError, match=r"^--axes: expected two distinct axes in 1..4, "
                       r"got 2,2$"):
        plot.plane(ctl, axes=(1, 1))


def test_cli_axes(hyper, tmp_path):
    res = invoke("plot", hyper, "--axes", "1,3", "--format", "svg", "--out", tmp_path)
    assert res.exit_code == 0, res.output
    heat = svg_texts(tmp_path / "heatmap.svg")
    assert "p [m]" in heat and "r [m]" in heat and "q [m]" in heat  # q only in the note
    assert "slice through the middle cells: q [m] = 0.5, s [m] = 0.5" in heat
    res = invoke("plot", hyper, "--axes", "3,1", "--slice", "-1.9,1.9", "--format", "svg",
                 "--out", tmp_path / "b")
    assert res.exit_code == 0, res.output
    assert "slice through the cells: q [m] = -1.5, s [m] = 1.5" in svg_texts(
        tmp_path / "b" / "partition.svg")


@pytest.mark.parametrize("value", ["1,1", "0,2", "1,5", "a,b", "2", "1,2,3", ""])
def test_cli_axes_are_checked_in_one_line(hyper, value):
    res = invoke("plot", hyper, "--axes", value)
    assert res.exit_code == 2
    assert res.output == (f"Error: --axes {value!r}: expected two distinct axes in 1..4 (the "
                          "state dimension), e.g. 1,3\n")


def test_cli_slice_speaks_of_the_axes_not_shown(hyper):
    res = invoke("plot", hyper, "--axes", "1,3", "--slice", "0,0,0")
    assert res.exit_code == 2
    assert res.output == ("Error: --slice '0,0,0': expected 2 comma-separated numbers (the "
                          "axes not shown), got 3\n")
    res = invoke("plot", hyper, "--axes", "1,3", "--slice", "0,9")
    assert res.output == ("Error: --slice: expected 2 values inside the domain for q [m], "
                          "s [m], got [0.0, 9.0]\n")


#: Shipped configs without a physical meaning (the paper's Example 1, a rotation).
ABSTRACT = {"example1.yaml", "example1_fine.yaml", "example1_paper.yaml", "rotation.yaml"}


@pytest.mark.parametrize("path", sorted(p for p in CONFIGS.rglob("*.yaml")
                                        if p.name not in ABSTRACT),
                         ids=lambda p: str(p.relative_to(CONFIGS)))
def test_shipped_configs_name_their_axes_with_units(path):
    cfg = load_config(path)
    assert cfg.state_names is not None and len(cfg.state_names) == cfg.ndim
    assert all(re.fullmatch(r".+ \[[^\]]+\]", name) for name in cfg.state_names)
    assert len(set(cfg.state_names)) == cfg.ndim
