"""Issue 11: never lose data, never write outside, fail fast, one line and nothing left behind.

Every test drives the CLI (CliRunner or a subprocess) and checks the exit code, the exact
one-line message and the file system afterwards.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli

from .conftest import CONFIGS, ROOT


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def small(tmp_path: Path, name: str = "di", **changes) -> Path:
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    raw["name"] = name
    raw["partition"]["cells"] = [11, 11]
    raw["simulate"] = {"runs": 20}
    for key, value in changes.items():
        raw[key] = value
    path = tmp_path / f"{name if '/' not in name else 'c'}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def tree(root: Path) -> list[str]:
    """Every path below root (hidden ones too), relative, sorted."""
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


# --- 1. a folder that is not ours is never replaced -------------------------------------------

def test_build_refuses_a_foreign_folder_and_keeps_its_files(tmp_path):
    cfg = small(tmp_path)
    u = tmp_path / "U"
    u.mkdir()
    (u / "thesis.txt").write_text("x")
    res = invoke("build", cfg, "--out", u)
    assert res.exit_code == 2
    assert res.output == (f"Error: {u}: exists and is not a run folder of mtimdp (no build.json "
                          "of ours): refusing to replace it; choose another --out, or --force to "
                          "replace it\n")
    assert tree(tmp_path) == ["U", "U/thesis.txt", "di.yaml"]
    res = invoke("run", cfg, "--out", u)  # run (and batch, below) refuse it the same way
    assert res.exit_code == 2 and "refusing to replace it" in res.output
    assert tree(tmp_path) == ["U", "U/thesis.txt", "di.yaml"]
    res = invoke("batch", cfg, "--out", tmp_path / "b", "--no-simulate")
    assert res.exit_code == 0
    (tmp_path / "b" / "di-mtp" / "mine.txt").write_text("y")  # a run folder of ours: replaced
    (tmp_path / "b" / "di-mtp" / "build.json").unlink()       # ... unless it is not ours
    res = invoke("batch", cfg, "--out", tmp_path / "b", "--no-simulate")
    assert res.exit_code == 1 and "refusing to replace it" in res.output
    assert (tmp_path / "b" / "di-mtp" / "mine.txt").read_text() == "y"


def test_build_replaces_its_own_run_folder_an_empty_one_or_with_force(tmp_path):
    cfg = small(tmp_path)
    out = tmp_path / "run"
    out.mkdir()  # empty: nothing to lose
    assert invoke("build", cfg, "--out", out, "-q").exit_code == 0
    (out / "solution.json").write_text("{}")
    assert invoke("build", cfg, "--out", out, "-q").exit_code == 0  # ours: replaced whole
    assert not (out / "solution.json").exists() and (out / "build.json").is_file()
    u = tmp_path / "U"
    u.mkdir()
    (u / "thesis.txt").write_text("x")
    res = invoke("build", cfg, "--out", u, "--force", "-q")
    assert res.exit_code == 0 and res.output == ""
    assert sorted(p.name for p in u.iterdir()) == ["abstraction.npz", "build.json",
                                                   "config.yaml", "prism"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["U", "di.yaml", "run"]


def test_out_that_is_a_file_is_refused(tmp_path):
    cfg = small(tmp_path)
    f = tmp_path / "notes.txt"
    f.write_text("keep")
    res = invoke("build", cfg, "--out", f)
    assert res.exit_code == 2 and res.output == f"Error: {f}: exists and is not a folder\n"
    assert f.read_text() == "keep"


# --- 2. the name is a plain file-name token ---------------------------------------------------

@pytest.mark.parametrize("name", ["../../escape", "/abs/path", ".hidden", "x" * 5000])
def test_name_cannot_leave_the_runs_folder(tmp_path, monkeypatch, name):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    cfg = small(work, name=name) if "/" not in name and len(name) < 200 else \
        small(work, name="di")
    if "/" in name or len(name) >= 200:
        raw = yaml.safe_load(cfg.read_text())
        raw["name"] = name
        cfg.write_text(yaml.safe_dump(raw, width=10000))
    res = invoke("build", cfg)
    assert res.exit_code == 2
    shown = repr(name) if len(repr(name)) <= 80 else repr(name)[:77] + "..."
    assert res.output == (f"Error: {cfg}: name: expected a name of letters, digits, '.', '_', "
                          f"'-' (at most 100 characters, not starting with a dot), "
                          f"got {shown}\n")
    assert tree(tmp_path) == ["a", "a/b", f"a/b/{cfg.name}"]


def test_default_name_from_an_odd_file_name_is_a_token(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    raw = yaml.safe_load(small(tmp_path).read_text())
    del raw["name"]
    cfg = tmp_path / ".my config.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    res = invoke("build", cfg, "-q", "--no-prism")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "runs" / "my_config-mtp" / "build.json").is_file()


# --- 3. a build writes only inside --out ------------------------------------------------------

def test_build_writes_prism_files_inside_out_only(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    cfg = small(tmp_path)
    out = tmp_path / "elsewhere" / "run"
    res = invoke("build", cfg, "--out", out)
    assert res.exit_code == 0, res.output
    assert list(work.iterdir()) == []  # nothing in the current directory (no prism_models/)
    assert sorted(p.name for p in (out / "prism").iterdir()) == [
        "di-mtp.lab", "di-mtp.pctl", "di-mtp.sta", "di-mtp.tra", "run_prism.sh"]
    assert f"PRISM model: {out / 'prism' / 'run_prism.sh'}" in res.output
    res = invoke("build", cfg, "--out", out, "--prism-dir", tmp_path / "pm", "-q")
    assert res.exit_code == 0
    assert (tmp_path / "pm" / "di-mtp" / "di-mtp.tra").is_file() and not (out / "prism").exists()
    assert list(work.iterdir()) == []


# --- 4. links and temporary folders -----------------------------------------------------------

def test_symlinked_out_stays_a_link_and_its_target_is_written(tmp_path):
    cfg = small(tmp_path)
    target = tmp_path / "disk" / "run"
    target.mkdir(parents=True)
    link = tmp_path / "link"
    link.symlink_to(target)
    for _ in range(2):  # the second build replaces the first through the link
        res = invoke("build", cfg, "--out", link, "-q")
        assert res.exit_code == 0, res.output
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert (target / "build.json").is_file()
    assert tree(tmp_path) == ["di.yaml", "disk", "disk/run", *[
        f"disk/run/{p}" for p in sorted(["abstraction.npz", "build.json", "config.yaml", "prism",
                                          *[f"prism/di-mtp.{x}" for x in ("lab", "pctl", "sta",
                                                                          "tra")],
                                          "prism/run_prism.sh"])], "link"]


def test_broken_symlink_out_is_one_line(tmp_path):
    cfg = small(tmp_path)
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "gone")
    res = invoke("build", cfg, "--out", link)
    assert res.exit_code == 2
    assert res.output == (f"Error: {link}: is a broken symbolic link (to {tmp_path / 'gone'}): "
                          "remove it or give another --out\n")
    assert link.is_symlink() and not (tmp_path / "gone").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["di.yaml", "link"]


def test_temp_folder_of_a_killed_build_is_removed_by_the_next(tmp_path):
    cfg = small(tmp_path)
    out = tmp_path / "run"
    code = ("import sys, time; from mtimdp_cli.output import atomic_dir\n"
            "with atomic_dir(sys.argv[1]) as tmp:\n"
            "    (tmp / 'half').write_text('x'); print('ready', flush=True); time.sleep(60)\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, env=env)
    assert p.stdout.readline().strip() == b"ready"
    p.send_signal(signal.SIGKILL)
    p.wait()
    stale = [q.name for q in tmp_path.iterdir() if q.name.startswith(".run.")]
    assert len(stale) == 1 and f"-{p.pid}-" in stale[0]
    time.sleep(0.05)
    res = invoke("build", cfg, "--out", out, "-q")
    assert res.exit_code == 0, res.output
    assert sorted(q.name for q in tmp_path.iterdir()) == ["di.yaml", "run"]


# --- 10. the CLI on PATH ----------------------------------------------------------------------

def test_make_run_and_readme_say_how_to_get_mtimdp_on_path():
    out = subprocess.run(["make", "-n", "run"], cwd=ROOT, capture_output=True, text=True).stdout
    assert "source .venv/bin/activate" in out
    readme = (ROOT / "README.md").read_text()
    first_use = readme.index("mtimdp build ")
    assert readme.index("source .venv/bin/activate") < first_use
