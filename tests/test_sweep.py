"""`mtimdp sweep`: --set grids, overrides equal to edited YAML, a real Dask LocalCluster equal to
a local run, --best against the per-task solutions, budgets, plots, and one-line usage errors."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mtimdp_cli import batch, sweep
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import apply_overrides, load_config, parse_config
from mtimdp_cli.errors import ConfigError

BASE = Path(__file__).resolve().parent.parent / "configs" / "double_integrator.yaml"
#: Figures that must not depend on where a task ran (seconds and memory do).
SAME = ("task", "params", "cells", "samples", "name", "method", "status", "message",
        "reach_fraction", "mean_lower", "min_lower", "max_lower", "mean_rate",
        "mean_bound_simulated", "alpha_union", "state_actions", "transitions", "violations",
        "expect", "warnings")


def small_config(folder: Path, name: str = "di", **changes) -> Path:
    """The double integrator on an 11x11 grid with 40 simulated runs per start (fast)."""
    raw = yaml.safe_load(BASE.read_text())
    raw.pop("expect", None)  # the shipped gate is for the shipped grid
    raw.update(name=name, partition={"cells": [11, 11]}, simulate={"runs": 40})
    raw.update(changes)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def same(records: list[dict]) -> list[dict]:
    return [{k: r[k] for k in SAME} for r in records]


# ---------------------------------------------------------------------------------------------
# Overrides and the grid syntax


def test_overrides_equal_an_edited_config(tmp_path):
    raw = yaml.safe_load(BASE.read_text())
    got = apply_overrides(raw, [("partition.cells", 14), ("noise.count", 3e4),
                                ("seed", 7), ("noise.seed", 2.0), ("method", "stp"),
                                ("inputs.lower", [-1, -2]),
                                ("goal", [{"lower": [-1, -1], "upper": [1, 1]}])])
    assert raw == yaml.safe_load(BASE.read_text())  # the input is not changed
    edited = copy.deepcopy(raw)
    edited["partition"]["cells"] = [14, 14]
    edited["noise"].update(count=30000, seed=2)
    edited["inputs"]["lower"] = [-1, -2]
    edited.update(seed=7, method="stp", goal=[{"lower": [-1, -1], "upper": [1, 1]}])
    assert got == edited
    assert isinstance(got["noise"]["count"], int) and isinstance(got["noise"]["seed"], int)
    path = tmp_path / "edited.yaml"
    path.write_text(yaml.safe_dump(edited))
    a = load_config(BASE, [("partition.cells", 14), ("noise.count", 3e4), ("seed", 7),
                           ("noise.seed", 2.0), ("method", "stp"), ("inputs.lower", [-1, -2]),
                           ("goal", [{"lower": [-1, -1], "upper": [1, 1]}])])
    b = load_config(path)
    assert a.to_raw() | {"name": "x"} == b.to_raw() | {"name": "x"}
    # A section the file lacks is created; a non-integral float stays a float (and is refused).
    assert apply_overrides({"system": {"A": [[1]]}}, [("targets.lattice", 2)]) == \
        {"system": {"A": [[1]]}, "targets": {"lattice": [2]}}
    with pytest.raises(ConfigError, match="noise.count: expected an integer"):
        load_config(BASE, [("noise.count", 2.5)])


@pytest.mark.parametrize(("text", "key", "values"), [
    ("partition.cells=[18,20,22]", "partition.cells", (18, 20, 22)),
    ("noise.count=[2e4, 2e5, 2.0e6]", "noise.count", (2e4, 2e5, 2e6)),
    ("noise.seed=0..9", "noise.seed", tuple(range(10))),
    ("noise.seed=-2..7:3", "noise.seed", (-2, 1, 4, 7)),
    ("seed=5", "seed", (5,)),
    ("partition.cells=[[20, 20], [40, 30]]", "partition.cells", ([20, 20], [40, 30])),
    ("method=[stp, mtp]", "method", ("stp", "mtp")),
    ("name=1e3", "name", ("1e3",)),
    (" confidence.beta = [1e-8, 1e-6] ", "confidence.beta", (1e-8, 1e-6)),
])
def test_parse_set(text, key, values):
    axis = sweep.parse_set(text)
    assert axis.key == key and axis.values == values
    assert [type(v) for v in axis.values] == [type(v) for v in values]


def test_grid_order_and_labels():
    axes = sweep.parse_sets(["partition.cells=[18,20]", "noise.seed=0..2", "seed=[1]"])
    points = sweep.grid_points(axes)
    assert [tuple(v for _, v in p) for p in points] == \
        [(c, s, 1) for c in (18, 20) for s in (0, 1, 2)]
    labels = [sweep.point_label(p, axes) for p in points]
    # `seed` is ambiguous (noise.seed and seed): both keep their full names.
    assert labels[0] == "cells=18_noise.seed=0_seed=1"
    assert len(set(labels)) == len(labels)
    ax2 = sweep.parse_sets(["partition.cells=[[20,20],[40,30]]", "confidence.beta=[1e-8]",
                            "noise.count=[2e4]"])
    assert [sweep.point_label(p, ax2) for p in sweep.grid_points(ax2)] == \
        ["cells=20x20_beta=1e-08_count=20000", "cells=40x30_beta=1e-08_count=20000"]
    ax3 = sweep.parse_sets(["noise.cov=[[[0.01, 0], [0, 0.02]]]", "inputs.lower=[[-1, -2.5]]"])
    assert [sweep.point_label(p, ax3) for p in sweep.grid_points(ax3)] == \
        ["cov=0.01,0,0,0.02_lower=-1x-2.5"]
    assert sweep.point_label((), []) == "base"


@pytest.mark.parametrize(("args", "message"), [
    (["--set", "partition.cell=[3]"],
     "Error: --set: partition.cell: expected a known key (one of partition.cells), "
     "got unknown key"),
    (["--set", "nosuch=1"], "Error: --set: nosuch: expected a config key (one of "),
    (["--set", "noise.seed=0.."], "Error: --set: noise.seed: expected a range A..B or "
     "A..B:STEP of integers, A <= B, STEP >= 1, got '0..'"),
    (["--set", "noise.seed=9..1"], "got '9..1'"),
    (["--set", "noise.seed=0..9:0"], "got '0..9:0'"),
    (["--set", "noise.seed=a..b"], "got 'a..b'"),
    (["--set", "noise.seed"], "Error: --set: noise.seed: expected KEY=VALUES"),
    (["--set", "noise.seed="], "Error: --set: noise.seed: expected one value, a list"),
    (["--set", "noise.seed=[]"], "Error: --set: noise.seed: expected at least one value"),
    (["--set", "noise.seed=[1, 2"], "Error: --set: noise.seed: expected a YAML value"),
    (["--set", "noise.seed=1", "--set", "noise.seed=2"], "got given twice"),
    (["--set", "noise.count=[20000, 0]"],
     "with --set noise.count=0: noise.count: expected a value >= 1"),
    (["--set", "partition.cells=[11, 2.5]"], "partition.cells: expected whole numbers"),
    (["--plot", "mean_lower:noise.seed"], "Error: --plot: mean_lower:noise.seed: expected "
     "METRIC:KEY with KEY one of the --set keys (none given)"),
    (["--plot", "mean_lower"], "Error: --plot: mean_lower: expected METRIC:KEY"),
    (["--set", "noise.seed=0..1", "--plot", "bogus:noise.seed"],
     "Error: --plot: bogus: expected a metric (one of mean_lower, "),
    (["--best", "bogus"], "Error: --best: bogus: expected a metric"),
    (["--max-memory", "lots"], "--max-memory: expected a size such as 500M"),
    (["--dask", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
])
def test_grid_errors_exit_2_in_one_line(tmp_path, args, message):
    cfg = small_config(tmp_path)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["sweep", str(cfg), *args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], res.output
    assert not out.exists()


# ---------------------------------------------------------------------------------------------
# Running


def test_sweep_equals_batch_of_edited_configs(tmp_path):
    """Each grid point gives what `batch` gives on the YAML edited by hand."""
    cfg = small_config(tmp_path)
    axes = sweep.parse_sets(["partition.cells=[11,13]", "noise.seed=[3]"])
    r = sweep.run_sweep(cfg, axes, tmp_path / "sw", runs=30)
    assert r.ok and r.where == "this process" and [x["task"] for x in r.records] == \
        ["cells=11_seed=3", "cells=13_seed=3"]
    raw = yaml.safe_load(cfg.read_text())
    edited = []
    for cells in (11, 13):
        e = copy.deepcopy(raw)
        e["partition"]["cells"] = [cells, cells]
        e["noise"]["seed"] = 3
        p = tmp_path / f"e{cells}" / "di.yaml"
        p.parent.mkdir()
        p.write_text(yaml.safe_dump(e))
        edited.append(p)
    ref = batch.run_batch(edited, tmp_path / "ref", runs=30)
    for a, b in zip(r.records, ref.records):
        for key in ("reach_fraction", "mean_lower", "alpha_union", "state_actions",
                    "transitions", "violations"):
            assert a[key] == b[key], key
    for task, b in zip(r.records, ref.records):
        sa = json.loads((Path(task["out"]) / "solution.json").read_text())
        sb = json.loads((Path(b["out"]) / "solution.json").read_text())
        assert sa["lower"] == sb["lower"] and sa["upper"] == sb["upper"]
        # The figures the sweep adds, from the run folder's own files.
        sim = json.loads((Path(task["out"]) / "simulation.json").read_text())["per_start"]
        assert task["mean_rate"] == pytest.approx(np.mean([p["rate"] for p in sim]), abs=1e-15)
        assert task["mean_bound_simulated"] == \
            pytest.approx(np.mean([p["bound"] for p in sim]), abs=1e-15)
        assert task["min_lower"] == min(sa["lower"][:sa["sink_state"]])
    summary = json.loads((tmp_path / "sw" / "summary.json").read_text())
    assert summary["axes"] == [{"key": "partition.cells", "values": [11, 13]},
                               {"key": "noise.seed", "values": [3]}]
    assert summary["tasks"] == r.records
    rows = (tmp_path / "sw" / "summary.csv").read_text().splitlines()
    assert rows[0].startswith("task,partition.cells,noise.seed,status,message,reach_fraction")
    assert rows[1].startswith(f"cells=11_seed=3,11,3,passed,,{r.records[0]['reach_fraction']!r},")


@pytest.fixture(scope="module")
def dask_cluster():
    """A real Dask cluster: 2 worker processes, 1 thread each."""
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


@pytest.mark.slow
def test_local_cluster_equals_local_run(tmp_path, dask_cluster):
    from distributed import get_task_stream

    cfg = small_config(tmp_path)
    axes = sweep.parse_sets(["partition.cells=[11,13]", "noise.seed=0..1"])
    local = sweep.run_sweep(cfg, axes, tmp_path / "local", runs=30)
    with get_task_stream(dask_cluster) as stream:
        remote = sweep.run_sweep(cfg, axes, tmp_path / "dask", runs=30,
                                 executor=dask_cluster.get_executor(), slots=2, where="dask")
    ran = [t for t in stream.data if "run_sweep_task" in str(t["key"])]
    assert len(ran) == 4 and {t["worker"] for t in ran} <= set(dask_cluster.nthreads())
    assert remote.where == "dask" and local.ok and remote.ok
    assert same(remote.records) == same(local.records)
    assert len({r["mean_lower"] for r in local.records}) == 4  # the seeds do change the runs
    for rec in local.records:
        a, b = tmp_path / "local" / rec["task"], tmp_path / "dask" / rec["task"]
        with np.load(a / "abstraction.npz") as x, np.load(b / "abstraction.npz") as y:
            assert sorted(x.files) == sorted(y.files)
            for k in x.files:
                np.testing.assert_array_equal(x[k], y[k])
        np.testing.assert_array_equal(np.load(a / "policy.npy"), np.load(b / "policy.npy"))
        sa, sb = (json.loads((f / "solution.json").read_text()) for f in (a, b))
        assert sa["lower"] == sb["lower"] and sa["upper"] == sb["upper"]

    # Results returned to the client (no shared file system needed): the same run folders.
    shipped = sweep.run_sweep(cfg, axes, tmp_path / "ship", runs=30, ship=True,
                              executor=dask_cluster.get_executor(), slots=2)
    assert same(shipped.records) == same(local.records)
    assert all("archive" not in r for r in shipped.records)
    for rec in shipped.records:
        a, b = tmp_path / "local" / rec["task"], Path(rec["out"])
        assert b == tmp_path / "ship" / rec["task"]
        assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
        assert (a / "controller.json").read_bytes() == (b / "controller.json").read_bytes()
        np.testing.assert_array_equal(np.load(a / "policy.npy"), np.load(b / "policy.npy"))
        ra, rb = (json.loads((f / "simulation.json").read_text()) for f in (a, b))
        assert ra["per_start"] == rb["per_start"]


def test_cli_on_a_running_scheduler(tmp_path, dask_cluster):
    cfg = small_config(tmp_path)
    address = dask_cluster.scheduler.address
    res = CliRunner().invoke(cli, ["sweep", str(cfg), "--set", "noise.seed=[4,5]", "--scheduler",
                                   address, "--out", str(tmp_path / "sw"), "--runs", "20",
                                   "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["where"] == f"Dask {address}" and data["passed"] == 2
    ref = sweep.run_sweep(cfg, sweep.parse_sets(["noise.seed=[4,5]"]), tmp_path / "ref", runs=20)
    assert same(data["runs"]) == same(ref.records)

    other = small_config(tmp_path / "b", "di13", partition={"cells": [13, 13]})
    res = CliRunner().invoke(cli, ["batch", str(cfg), str(other), "--scheduler", address,
                                   "--out", str(tmp_path / "batch"), "--no-simulate"])
    assert res.exit_code == 0, res.output
    assert f"(Dask {address})" in res.output
    ref = batch.run_batch([cfg, other], tmp_path / "bref", simulate=False)
    got = json.loads((tmp_path / "batch" / "summary.json").read_text())
    for a, b in zip(got, ref.records):
        assert (a["mean_lower"], a["transitions"]) == (b["mean_lower"], b["transitions"])


def test_unreachable_scheduler_is_one_line(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    from mtimdp_cli import cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1)
    cfg = small_config(tmp_path)
    res = CliRunner().invoke(cli, ["batch", str(cfg), "--scheduler", "tcp://127.0.0.1:9",
                                   "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "Error: --scheduler tcp://127.0.0.1:9: cannot connect"), res.output
    assert not (tmp_path / "o").exists()


def lower_means(out: Path, records: list[dict]) -> dict[str, float]:
    """Mean certified bound of each task, recomputed from its solution.json."""
    got = {}
    for r in records:
        sol = json.loads((out / r["task"] / "solution.json").read_text())
        got[r["task"]] = float(np.mean(sol["lower"][:sol["sink_state"]]))
    return got


def test_best_picks_the_largest_mean_bound(tmp_path):
    # Finer grids certify more here; the seeds move the figure a little at each size.
    cfg = small_config(tmp_path, horizon=8)
    axes = sweep.parse_sets(["partition.cells=[14,11,18]", "noise.seed=[0,1]"])
    submitted = []

    class Recording(sweep._Inline):
        def submit(self, fn, task):
            submitted.append(task.label)
            return super().submit(fn, task)

    out = tmp_path / "sw"
    r = sweep.run_sweep(cfg, axes, out, simulate=False, best="mean_lower",
                        executor=Recording(), slots=1)
    # Coarse to fine, reported in grid order.
    assert submitted == ["cells=11_seed=0", "cells=11_seed=1", "cells=14_seed=0",
                         "cells=14_seed=1", "cells=18_seed=0", "cells=18_seed=1"]
    assert [x["task"] for x in r.records][:2] == ["cells=14_seed=0", "cells=14_seed=1"]
    means = lower_means(out, r.records)
    want = max(means, key=lambda t: means[t])
    assert r.best["task"] == want and r.best["value"] == pytest.approx(means[want], abs=1e-15)
    assert len(set(means.values())) > 1 and r.best["params"]["partition.cells"] == 18
    best = out / "best"
    assert sorted(p.name for p in best.iterdir()) == sorted(p.name for p in (out / want).iterdir())
    assert (best / "solution.json").read_bytes() == (out / want / "solution.json").read_bytes()
    assert json.loads((out / "summary.json").read_text())["best"] == r.best

    # Same through the CLI, with another metric: the text names the winner.
    res = CliRunner().invoke(cli, ["sweep", str(cfg), "--set", "partition.cells=[11,14]",
                                   "--best", "reach_fraction", "--no-simulate",
                                   "--out", str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    reach = {x["task"]: x["reach_fraction"] for x in r.records if x["params"]["noise.seed"] == 0}
    top = max(("cells=11_seed=0", "cells=14_seed=0"), key=lambda t: reach[t])
    assert f"best reach_fraction: {reach[top]:.4f} at {top.split('_')[0]}" in res.output


def test_best_ties_go_to_the_smaller_setting():
    recs = [{"status": "passed", "mean_lower": 0.5, "cells": 400, "samples": 10},
            {"status": "passed", "mean_lower": 0.5, "cells": 100, "samples": 20},
            {"status": "error", "mean_lower": None, "cells": 1, "samples": 1},
            {"status": "skipped", "mean_lower": 0.9, "cells": 1, "samples": 1},
            {"status": "failed", "mean_lower": 0.5, "cells": 100, "samples": 10}]
    assert sweep.best_index(recs, "mean_lower") == 4
    assert sweep.best_index(recs[2:4], "mean_lower") is None


def test_budgets_stop_coarse_to_fine(tmp_path):
    cfg = small_config(tmp_path)
    axes = sweep.parse_sets(["partition.cells=[13,11,15]"])
    # 1 MiB: the first (coarsest) task runs; its measured peak predicts the others over budget.
    r = sweep.run_sweep(cfg, axes, tmp_path / "mem", simulate=False, best="mean_lower",
                        budget=sweep.SweepLimits(memory_mb=1.0))
    assert [x["status"] for x in r.records] == ["skipped", "passed", "skipped"]
    assert r.records[0]["message"].startswith("not started: predicted peak memory ")
    assert r.best["task"] == "cells=11" and r.ok
    assert not (tmp_path / "mem" / "cells=13").exists()
    # A spent time budget starts nothing.
    r = sweep.run_sweep(cfg, axes, tmp_path / "time", simulate=False,
                        budget=sweep.SweepLimits(seconds=1e-9))
    assert {x["status"] for x in r.records} == {"skipped"} and r.best is None
    assert "time budget of 1e-09 s was spent" in r.records[0]["message"]
    # A generous one runs everything.
    r = sweep.run_sweep(cfg, axes, tmp_path / "all", simulate=False,
                        budget=sweep.SweepLimits(seconds=600, memory_mb=1e6))
    assert [x["status"] for x in r.records] == ["passed"] * 3


def test_predict():
    def task(i, cells):
        return sweep.SweepTask(index=i, label=str(i), params=(), raw={}, source="", base_dir="",
                               default_name="", name="", method="mtp", out="", folder="",
                               cells=cells, samples=1)

    done = [task(0, 100), task(1, 100), task(2, 400)]
    recs = {0: {"status": "passed", "seconds": 1.0}, 1: {"status": "passed", "seconds": 2.0},
            2: {"status": "passed", "seconds": 5.0}}
    assert sweep.predict(task(3, 900), [], recs, "seconds") is None
    assert sweep.predict(task(3, 900), done[:2], recs, "seconds") == pytest.approx(18.0)
    # Through the two largest sizes: 2 s at 100, 5 s at 400 -> 0.01 s per cell.
    assert sweep.predict(task(3, 900), done, recs, "seconds") == pytest.approx(10.0)
    assert sweep.predict(task(3, 400), done, recs, "seconds") == 5.0
    assert sweep.predict(task(3, 200), done, recs, "seconds") == 5.0
    assert sweep.parse_memory("4G") == 4096 and sweep.parse_memory("500M") == 500
    assert sweep.parse_memory("2.5GiB") == 2560 and sweep.parse_memory("800") == 800


@pytest.mark.slow
def test_plot_and_jobs(tmp_path):
    pytest.importorskip("matplotlib")
    import matplotlib.image as mpimg

    cfg = small_config(tmp_path)
    args = ["sweep", str(cfg), "--set", "partition.cells=[11,13]", "--set", "noise.seed=0..1",
            "--plot", "mean_lower:partition.cells", "--plot", "transitions:noise.seed",
            "--no-simulate"]
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "a"), "--jobs", "2"])
    assert res.exit_code == 0, res.output
    assert "(2 worker processes)" in res.output
    png = tmp_path / "a" / "mean_lower-vs-partition.cells.png"
    img = mpimg.imread(png)
    assert img.shape[:2] == (360, 550) and img.std() > 0
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    for name in ("mean_lower-vs-partition.cells.png", "transitions-vs-noise.seed.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    a, b = (json.loads((tmp_path / d / "summary.json").read_text())["tasks"] for d in "ab")
    assert same(a) == same(b)


def test_task_errors_are_records(tmp_path):
    cfg = small_config(tmp_path, targets={"shapes": [[2, 1]]})
    # A 12x1 block does not fit the 11x11 grid: found in the build, on the worker.
    axes = sweep.parse_sets(["targets.shapes=[[[2, 1]], [[12, 1]]]"])
    r = sweep.run_sweep(cfg, axes, tmp_path / "sw", simulate=False)
    assert [x["status"] for x in r.records] == ["passed", "error"] and not r.ok
    assert r.records[1]["message"].endswith("targets.shapes: expected blocks that fit in the "
                                            "grid (11, 11), got [12, 1]")
    assert r.records[1]["mean_lower"] is None and r.records[1]["out"] == \
        str(tmp_path / "sw" / r.records[1]["task"])
    res = CliRunner().invoke(cli, ["sweep", str(cfg), "--set",
                                   "targets.shapes=[[[2, 1]], [[12, 1]]]", "--no-simulate",
                                   "-q", "--out", str(tmp_path / "cli")])
    assert res.exit_code == 1 and "1 errors" in res.output


def test_parse_config_of_a_task_is_the_plan(tmp_path):
    cfg = small_config(tmp_path)
    tasks = sweep.plan_sweep(cfg, sweep.parse_sets(["partition.cells=[[11,13]]"]), tmp_path)
    (t,) = tasks
    c = parse_config(t.raw, source=t.source)
    assert c.cells == (11, 13) and t.cells == 143 and t.samples == 20000
    assert t.folder == str((tmp_path / "cells=11x13").resolve())


def test_workers_of_another_version_are_refused():
    from mtimdp_cli import __version__, cluster
    from mtimdp_cli.errors import BackendError

    class Client:
        def __init__(self, seen):
            self.seen = seen

        def nthreads(self):
            return {"tcp://a:1": 1}

        def run(self, fn):
            if isinstance(self.seen, Exception):
                raise self.seen
            assert fn is cluster.worker_version and fn() == __version__
            return self.seen

    cluster._check_workers(Client({"tcp://a:1": __version__}), __version__)
    with pytest.raises(BackendError, match=r"worker tcp://b:2 runs mtimdp-cli 0\.0\.1, this "
                       r"process " + __version__.replace(".", r"\.")):
        cluster._check_workers(Client({"tcp://a:1": __version__, "tcp://b:2": "0.0.1"}),
                               __version__)
    with pytest.raises(BackendError, match="workers cannot run mtimdp-cli .ModuleNotFoundError: "
                       "No module named 'mtimdp_cli'.; install mtimdp-cli"):
        cluster._check_workers(Client(ModuleNotFoundError("No module named 'mtimdp_cli'")),
                               __version__)


def test_foreign_folders_are_refused_before_the_work(tmp_path):
    cfg = small_config(tmp_path)
    out = tmp_path / "sw"
    foreign = out / "seed=1"
    foreign.mkdir(parents=True)
    (foreign / "notes.txt").write_text("mine")
    args = ["sweep", str(cfg), "--set", "noise.seed=0..1", "--no-simulate", "--out", str(out)]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 2, res.output
    assert res.output.strip().splitlines() == [
        f"Error: {foreign}: exists and is not a run folder of mtimdp (no build.json of ours): "
        "refusing to replace it; choose another --out, or --force to replace it"]
    assert sorted(p.name for p in out.iterdir()) == ["seed=1"]  # nothing ran
    res = CliRunner().invoke(cli, [*args, "--force", "-q"])
    assert res.exit_code == 0, res.output
    assert not (foreign / "notes.txt").exists() and (foreign / "solution.json").is_file()
    (tmp_path / "file").write_text("x")
    from mtimdp_cli.output import OutputError

    with pytest.raises(OutputError, match="file: exists and is not a folder"):
        sweep.run_sweep(cfg, sweep.parse_sets(["seed=1"]), tmp_path / "file")


def test_cli_start_up_imports_neither_dask_nor_matplotlib():
    import subprocess
    import sys

    code = ("import sys; from mtimdp_cli.cli.main import cli; "
            "print(sorted(m for m in ('dask', 'distributed', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_max_memory_none_is_no_limit(tmp_path, monkeypatch):
    # As for every other command: 'none' is accepted, and switches the memory checks off.
    assert sweep.parse_memory("none") is None and sweep.parse_memory(" Off ") is None
    budgets = []
    real = sweep.pipeline.run_config

    def spy(*args, budget=None, **kwargs):
        budgets.append(budget)
        return real(*args, budget=budget, **kwargs)

    monkeypatch.setattr(sweep.pipeline, "run_config", spy)
    cfg = small_config(tmp_path)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["sweep", str(cfg), "--max-memory", "none", "--no-simulate",
                                   "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["tasks"] == 1 and data["passed"] == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["budget"] == {"seconds": None, "memory_mb": None}
    assert [b.memory for b in budgets] == [None]  # the run's stage checks are off too
    budgets.clear()
    res = CliRunner().invoke(cli, ["sweep", str(cfg), "--no-simulate", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert budgets == [None]  # without the option: each run's default budget, as before


def test_set_follows_the_rule_for_numbers_of_a_file(tmp_path):
    cfg = small_config(tmp_path)
    res = CliRunner().invoke(cli, ["sweep", str(cfg), "--set", "noise.count=2.5e0",
                                   "--out", str(tmp_path / "out")])
    assert res.exit_code == 2
    assert res.stderr == (f"Error: {cfg} with --set noise.count=2.5: noise.count: expected an "
                          "integer >= 1, <= 1e+08, got 2.5\n")
    assert not (tmp_path / "out").exists()
