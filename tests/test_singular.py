"""Singular A (or A^T of a lump): a cell's image ``G Q`` in the Pre coordinates is flat. The
cover test decides it exactly: checked against the LP polytope difference of
``geometry_check`` (in x-space, where the cell is a full box) on every (cell, target set) pair
of small grids, and against brute-force point sampling; configs with a singular A^T build,
solve and simulate without a violated bound."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import mtimdp_cli.cli.commands  # noqa: F401  (registers the commands)
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config
from mtimdp_cli.enabled_actions import SHRINK, enabled_actions
from mtimdp_cli.geometry_check import verify_actions
from mtimdp_cli.partition import Grid
from mtimdp_cli.system import LinearSystem
from mtimdp_cli.target_sets import TargetSets

from .conftest import CONFIGS
from .vertex_check import check_and_drop_uncovered

I2 = np.eye(2)
CASES = {
    # name: (A, B, u_lower, u_upper, cells, extent)
    "zero row": ([[1, 1], [0, 0]], I2, [-1, -1], [1, 1], (4, 4), 2.0),
    "zero row, B diagonal": ([[1, 1], [0, 0]], [[0.5, 0], [0, 1]], [-1.5, -1], [1, 1.5],
                             (4, 4), 2.0),
    "projection": ([[1, 0], [0, 0]], I2, [-1, -1], [1, 1], (4, 4), 2.0),
    "oblique rank 1": ([[0.5, 0.5], [0.5, 0.5]], I2, [-1, -1], [1, 1], (4, 4), 2.0),
    "A = 0": ([[0, 0], [0, 0]], I2, [-1, -1], [1, 1], (4, 4), 2.0),
    # wide B (3 inputs): the facet normal (0, 1) of B U times A is a zero row of G = N A
    "wide, zero row": ([[1, 1], [0, 0]], [[1, 0, 0.6], [0, 1, -0.5]], [-0.6, -0.4, -0.5],
                       [0.4, 0.5, 0.3], (4, 4), 1.0),
    "3-D, zero row": ([[1, 1, 0], [0, 1, 1], [0, 0, 0]], np.eye(3), [-1] * 3, [1] * 3,
                      (3, 3, 2), 1.5),
}


def _case(name):
    A, B, ul, uh, cells, ext = CASES[name]
    n = len(A)
    grid = Grid(np.full(n, -ext), np.full(n, ext), cells)
    system = LinearSystem(A=np.array(A, float), B=np.array(B, float), q=np.zeros(n),
                          u_lower=np.array(ul, float), u_upper=np.array(uh, float))
    shapes = [(1,) * n] + [tuple(2 if i == a else 1 for i in range(n)) for a in range(n)]
    return grid, system, TargetSets(grid, tuple(shapes))


def _in_union(system, x, members_centres, tol=1e-9):
    """(S,) bool: x in some Pre(c), directly: u = B^-1 (c - q - A x) in U."""
    u = np.linalg.solve(system.B, (members_centres[:, None, :] - system.q - x @ system.A.T)
                        .transpose(0, 2, 1)).transpose(0, 2, 1)  # (m, S, p)
    ok = np.all((u >= system.u_lower - tol) & (u <= system.u_upper + tol), axis=-1)
    return ok.any(axis=0), ok


@pytest.mark.parametrize("name", list(CASES))
def test_flat_images_agree_with_the_lp_reference_on_every_pair(name):
    grid, system, targets = _case(name)
    assert np.linalg.matrix_rank(system.A) < grid.ndim
    actions = enabled_actions(grid, system, targets, np.ones(grid.n_cells, bool))
    multi = actions.choice_action >= targets.family_offsets[1]
    assert multi.sum() > 0
    assert np.all(actions.L >= 1)  # the bug: no solid elementary box, covered with L = 0
    cells = np.repeat(np.arange(grid.n_cells), targets.count)
    tids = np.tile(np.arange(targets.count), grid.n_cells)
    # a cell vertex plainly outside every Pre set: not enabled (checked from the matrices);
    # the LP reference re-decides every other pair
    cells, tids = check_and_drop_uncovered(grid, system, targets, actions, cells, tids)
    assert verify_actions(grid, system, targets, actions, cells, tids) == []


@pytest.mark.parametrize("name", ["zero row", "projection", "oblique rank 1", "A = 0"])
def test_flat_images_agree_with_point_sampling(name):
    """Covered pairs: every sampled point of the (shrunk) cell lies in a Pre set and the first
    Pre set of a random point is a listed sub-region; pairs refused although every vertex is
    covered: some sampled point lies in none."""
    grid, system, targets = _case(name)
    actions = enabled_actions(grid, system, targets, np.ones(grid.n_cells, bool))
    enabled = {(int(s), int(a)): actions.sub_refs[actions.sub_ptr[i]:actions.sub_ptr[i + 1]]
               for i, (s, a) in enumerate(zip(actions.choice_state, actions.choice_action))}
    rng = np.random.default_rng(0)
    t = np.linspace(SHRINK, 1 - SHRINK, 41)
    unit = np.vstack([np.array(np.meshgrid(t, t)).reshape(2, -1).T, rng.random((2000, 2))])
    for cell in range(grid.n_cells):
        lo = grid.centres(np.array([cell]))[0] - grid.width / 2
        x = lo + unit * grid.width
        for tid in range(targets.count):
            mem = targets.members(np.array([tid]))[0]
            mem = mem[mem >= 0]
            inside, ok = _in_union(system, x, grid.centres(mem))
            got = enabled.get((cell, tid))
            if got is not None:
                assert inside.all(), (cell, tid)
                # random points only: the grid's points can lie on the measure-zero sets
                # (here lines x1 + x2 = const) where a Pre set touches the image in a point
                first = mem[np.argmax(ok[:, -2000:], axis=0)]
                assert set(first.tolist()) <= set(got.tolist())
            elif _in_union(system, _corners(lo, grid.width), grid.centres(mem))[0].all():
                assert not inside.all(), (cell, tid)
    assert len(enabled) > 0


def _corners(lo, w):
    c = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], float)
    return lo + (SHRINK + c * (1 - 2 * SHRINK)) * w


def _singular_config(tmp_path, method):
    """The single-input integrator with a nilpotent A = [[0, 1], [0, 0]]: lump 2 gives A^2 = 0
    (every cell's image is one point) and B_2 = [A B, B] invertible."""
    raw = yaml.safe_load((CONFIGS / "double_integrator_1input.yaml").read_text())
    raw.pop("expect", None)
    raw["system"].update(A=[[0, 1], [0, 0]], B=[[0.5], [1]])
    raw["partition"]["cells"] = [11, 11]
    raw["noise"]["count"] = 4000
    raw["unseen"]["pilot"] = 400
    raw["method"] = method
    path = tmp_path / f"singular_{method}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize("method", ["stp", "mtp"])
def test_singular_lumped_config_builds_and_runs_without_violation(tmp_path, method):
    path = _singular_config(tmp_path, method)
    cfg = load_config(path)  # accepted: was "system.A: expected A^T invertible"
    assert cfg.lump == 2
    out = tmp_path / "run"
    runner = CliRunner()
    for args in (["build", str(path), "--out", str(out), "--no-prism", "-q",
                  "--verify-geometry", "60"],
                 ["solve", str(out), "-q"],
                 ["simulate", str(out), "--runs", "200", "-q"]):
        res = runner.invoke(cli, args, catch_exceptions=False)
        assert res.exit_code == 0, res.output
    build = json.loads((out / "build.json").read_text())
    assert build["state_actions"] > 0 and build["lump"] == 2
    sim = json.loads((out / "simulation.json").read_text())
    assert sim["violations"] == 0 and sim["starts"] > 10
