"""Slow, silent or disk-filling stages: a far too big build is refused from a
sample of its cells before anything visits every cell; the PRISM export is sized before it is
written (skipped over 2 GiB or past the free disk space, refused there when asked for), shows
a progress bar; a build stopped by SIGTERM leaves no staging folder."""

from __future__ import annotations

import importlib
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

import mtimdp_cli.abstraction  # noqa: F401  (binds label_cells before a test patches it)
import mtimdp_cli.enabled_actions as ea
import mtimdp_cli.partition as partition
from mtimdp_cli.budget import SAMPLE_CELLS, Budget, BudgetError, actions_estimate, check_build
from mtimdp_cli.build_run import build_run
from mtimdp_cli.cli.main import cli
from mtimdp_cli.config import load_config
from mtimdp_cli.output import OutputError, atomic_dir, atomic_files
from mtimdp_cli.runs import load_run
from mtimdp_cli.solvers.prism_export import export_build, export_size

from .conftest import CONFIGS, ROOT

DI = CONFIGS / "double_integrator.yaml"
#: the module (``mtimdp_cli.build_run`` is also the function the package exports)
build_run_module = importlib.import_module("mtimdp_cli.build_run")


def invoke(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def no_full_count(monkeypatch) -> None:
    """Counting the candidates of more than the sample, or labelling the whole partition,
    fails the test: the refusal must come before."""
    count = ea.count_candidates

    def sampled_only(grid, system, targets, active):
        if int(active.sum()) > SAMPLE_CELLS:
            raise AssertionError(f"count_candidates on {int(active.sum())} cells")
        return count(grid, system, targets, active)

    def never(*args, **kwargs):
        raise AssertionError("label_cells on the whole partition")

    monkeypatch.setattr(ea, "count_candidates", sampled_only)
    monkeypatch.setattr(partition, "label_cells", never)


@pytest.mark.parametrize("method", ["mtp", "stp"])
def test_a_3000_x_3000_build_is_refused_from_a_sample(monkeypatch, tmp_path, method):
    """Was refused after 67-236 s and 2.1 GB by the exact count (479 TB for MTP); the sample's
    estimate says the same in a fraction of a second."""
    no_full_count(monkeypatch)
    cfg = load_config(DI, [("partition.cells", [3000, 3000])])
    with pytest.raises(BudgetError) as err:
        check_build(cfg, method, Budget(16 << 30))
    text = str(err.value)
    assert "target sets: needs about" in text and " TB of memory" in text
    assert f"estimated from {SAMPLE_CELLS} sampled cells of 9e+06" in text
    with pytest.raises(BudgetError):
        build_run(cfg, tmp_path / "run", method=method, budget="16g")
    assert not (tmp_path / "run").exists() and list(tmp_path.iterdir()) == []


def test_the_cli_refuses_it_in_one_line(monkeypatch, tmp_path):
    no_full_count(monkeypatch)
    raw = yaml.safe_load(DI.read_text())
    raw["partition"]["cells"] = [3000, 3000]
    path = tmp_path / "big.yaml"
    path.write_text(yaml.safe_dump(raw))
    res = invoke("build", path, "--out", tmp_path / "run", "--max-memory", "16g")
    assert res.exit_code == 2
    lines = res.output.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {path}: target sets: needs about")
    assert "sampled cells" in lines[0] and "raise --max-memory" in lines[0]


def test_the_sample_estimates_the_exact_count():
    """On 120 x 120 cells (14,400, the goal inactive) the sampled estimate of the candidates,
    the enabled bound and the active cells are within 10 % of the exact count's."""
    cfg = load_config(DI, [("partition.cells", [120, 120])])
    exact = actions_estimate(cfg, "mtp")
    quick = actions_estimate(cfg, "mtp", sample=SAMPLE_CELLS)
    assert exact.sampled == 0 and quick.sampled == SAMPLE_CELLS
    for a, b in ((quick.pairs, exact.pairs), (quick.enabled, exact.enabled),
                 (quick.count.cells, exact.count.cells)):
        assert 0.9 * b <= a <= 1.1 * b, (a, b)
    assert 0.5 * exact.nbytes <= quick.nbytes <= 2 * exact.nbytes


def test_close_to_the_limit_the_exact_count_decides():
    """The sample refuses only four times over a limit: just above the exact estimate the
    build passes; just below, the exact count refuses (its message, not the sample's)."""
    cfg = load_config(DI, [("partition.cells", [60, 60])])
    exact = actions_estimate(cfg, "mtp")
    check_build(cfg, "mtp", Budget(int(exact.nbytes * 1.05)))
    with pytest.raises(BudgetError) as err:
        check_build(cfg, "mtp", Budget(int(exact.nbytes / 1.05)))
    assert "sampled" not in str(err.value)
    assert f"{exact.pairs:.4g} candidate (cell, target set) pairs" in str(err.value)


# -- PRISM export: size, threshold, disk, progress ----------------------------------------------

@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    """The double integrator's STP and MTP run folders, with their PRISM files."""
    root = tmp_path_factory.mktemp("built")
    return {m: Path(build_run(DI, root / m, method=m)["out"]) for m in ("stp", "mtp")}


@pytest.mark.parametrize("method", ["stp", "mtp"])
def test_export_size_is_within_two_per_cent_of_the_files(built, method):
    run = load_run(built[method])
    files = sorted((built[method] / "prism").iterdir())
    real = sum(p.stat().st_size for p in files)
    size, lines = export_size(run.imdp, cells=(22, 22))
    assert 0.98 * real <= size <= 1.02 * real, (size, real)
    tra = next(p for p in files if p.suffix == ".tra")
    assert int(tra.read_text().split("\n", 1)[0].split()[2]) == lines


def test_build_says_the_size(built, tmp_path):
    res = invoke("build", DI, "--out", tmp_path / "run", "--method", "stp")
    assert res.exit_code == 0, res.output
    real = sum(p.stat().st_size for p in (tmp_path / "run" / "prism").iterdir())
    said = re.search(r"prism/run_prism.sh \(about ([\d.]+) ([kM])B\)$", res.output, re.M)
    assert said, res.output
    bytes_said = float(said.group(1)) * {"k": 1 << 10, "M": 1 << 20}[said.group(2)]
    assert 0.98 * real <= bytes_said <= 1.02 * real, (res.output, real)
    res = invoke("build", DI, "--out", tmp_path / "run", "--method", "stp", "--json")
    s = yaml.safe_load(res.output)
    assert 0.98 * real <= s["prism_bytes"] <= 1.02 * real and s["warnings"] == []


def test_over_the_default_threshold_the_export_is_skipped_with_a_note(monkeypatch, tmp_path):
    monkeypatch.setattr(build_run_module, "PRISM_DEFAULT_MAX", 1000)
    s = build_run(DI, tmp_path / "run", method="stp")
    assert s["prism"] is None and not (tmp_path / "run" / "prism").exists()
    assert s["prism_bytes"] > 1000
    assert s["warnings"][-1].startswith("PRISM files not written: about ")
    assert s["warnings"][-1].endswith("over the 1000 B a build writes by default; prism=True "
                                      "writes them")
    res = invoke("build", DI, "--out", tmp_path / "run", "--method", "stp")
    assert res.exit_code == 0
    assert res.stderr.strip().splitlines()[-1].endswith("a build writes by default; --prism "
                                                        "writes them")
    assert "PRISM model" not in res.stdout
    res = invoke("build", DI, "--out", tmp_path / "run", "--method", "stp", "--prism")
    assert res.exit_code == 0 and (tmp_path / "run" / "prism" / "run_prism.sh").is_file()
    assert "PRISM files not written" not in res.output


def test_without_the_disk_space_it_is_skipped_or_refused(monkeypatch, tmp_path):
    monkeypatch.setattr(build_run_module, "free_space", lambda path: 5000)
    s = build_run(DI, tmp_path / "run", method="stp")
    assert s["prism"] is None and (tmp_path / "run" / "build.json").is_file()
    assert s["warnings"][-1].startswith("PRISM files not written: about ")
    assert "more than the 4.88 kB free on" in s["warnings"][-1]
    with pytest.raises(OutputError, match="the PRISM files need about .* more than the 4.88 kB "
                       "free there: free some space, write them to another `prism_dir`, or "
                       "prism=False"):
        build_run(DI, tmp_path / "other", method="stp", prism=True)
    assert not (tmp_path / "other").exists()
    res = invoke("build", DI, "--out", tmp_path / "other", "--method", "stp", "--prism")
    assert res.exit_code == 2 and len(res.output.splitlines()) == 1
    assert res.output.startswith(f"Error: {tmp_path / 'other'}: the PRISM files need about ")
    assert res.output.endswith("free there: free some space, write them to --prism-dir, or "
                               "--no-prism\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # nothing left behind


def test_the_export_has_a_progress_bar(built, monkeypatch, tmp_path):
    import tqdm

    bars = []

    class Bar:
        def __init__(self, **kw):
            self.kw, self.n = kw, 0
            bars.append(self)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def update(self, k):
            self.n += k

    monkeypatch.setattr(tqdm, "tqdm", Bar)
    run = load_run(built["mtp"])
    ex = export_build(run.imdp, "di", "mtp", 5, folder=tmp_path / "a", progress=True)
    (bar,) = bars
    assert bar.kw["file"] is sys.stderr and bar.kw["disable"] is False
    assert bar.kw["total"] == bar.n == ex.transitions
    export_build(run.imdp, "di", "mtp", 5, folder=tmp_path / "b")  # the default: no bar
    assert bars[1].kw["disable"] is True and bars[1].n == 0


# -- SIGTERM ------------------------------------------------------------------------------------

def test_sigterm_inside_atomic_dir_removes_the_staging_folder(tmp_path):
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    with pytest.raises(SystemExit) as stop, atomic_dir(tmp_path / "run") as tmp:
        (tmp / "x").write_text("partial")
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises at once
    assert stop.value.code == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored
    with pytest.raises(SystemExit), atomic_files(tmp_path / "figs") as tmp:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    assert list((tmp_path / "figs").iterdir()) == []


def test_outside_the_main_thread_no_handler_is_installed(tmp_path):
    seen = []

    def work():
        with atomic_dir(tmp_path / "run") as tmp:
            seen.append(signal.getsignal(signal.SIGTERM))
            (tmp / "f").write_text("x")

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert seen == [signal.SIG_DFL] and (tmp_path / "run" / "f").is_file()


SLOW_BUILD = """
import sys, time
import mtimdp_cli.solvers.prism_export as pe
write = pe.write_tra
def slow(*args, **kwargs):
    time.sleep(60)
    return write(*args, **kwargs)
pe.write_tra = slow
from mtimdp_cli.cli.main import main
sys.argv = ["mtimdp", "build", sys.argv[1], "--out", sys.argv[2], "-q"]
main()
"""


def test_a_build_stopped_by_sigterm_leaves_no_staging_folder(tmp_path):
    """The PRISM export is made slow (a patched writer in the subprocess); once the run
    folder's staging folder exists the build gets SIGTERM: it ends with status 143 and removes
    it (it was left behind, empty, before)."""
    out = tmp_path / "runs" / "di"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", SLOW_BUILD, str(DI), str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not list(out.parent.glob(".di.mtimdp-tmp-*")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no staging folder appeared"
            time.sleep(0.05)
        time.sleep(0.2)  # inside the slow writer
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert list(out.parent.iterdir()) == []
