"""Never lose data, never write outside the output folder, fail fast: one line and nothing left
behind.

Every test drives the CLI (CliRunner or a subprocess) and checks the exit code, the exact
one-line message and the file system afterwards.
"""

from __future__ import annotations

import json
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
    raw.pop("expect", None)  # the shipped gate is for the shipped grid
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


def refused(path: Path) -> str:
    return (f"Error: {path}: exists and was not written by mtimdp: refusing to overwrite it; "
            "choose another --out, or --force to overwrite it\n")


def test_export_and_solve_never_overwrite_files_they_did_not_write(tmp_path):
    """Files of the names export / solve FILE.tra / build --prism-dir write, in a folder of the
    user's: refused before any work, kept byte for byte; replaced when ours (marker) or --force;
    the user's other files stay."""
    cfg = small(tmp_path)
    run = tmp_path / "run"
    assert invoke("build", cfg, "--out", run, "--no-prism", "-q").exit_code == 0
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "di-mtp.tra").write_text("my own model\n")
    (mine / "di-mtp.drn").write_text("my own drn\n")
    (mine / "solution.json").write_text("{}\n")
    (mine / "notes.txt").write_text("keep\n")
    before = {p.name: p.read_bytes() for p in mine.iterdir()}
    tra = run / "prism" / "di-mtp.tra"  # not written: --no-prism; exported below
    for args, what in ((("export", run, "--out", mine), "di-mtp.tra"),
                       (("export", run, "--format", "drn", "--out", mine), "di-mtp.drn")):
        res = invoke(*args)
        assert res.exit_code == 2 and res.output == refused(mine / what)
    res = invoke("build", cfg, "--out", tmp_path / "run2", "--prism-dir", tmp_path / "pd",
                 "-q")
    assert res.exit_code == 0 and not (tmp_path / "run2" / "prism").exists()
    tra = tmp_path / "pd" / "di-mtp" / "di-mtp.tra"
    res = invoke("solve", tra, "-K", 3, "--out", mine)
    assert res.exit_code == 2 and res.output == refused(mine / "solution.json")
    assert {p.name: p.read_bytes() for p in mine.iterdir()} == before, "nothing touched"
    # The folder --prism-dir wrote is ours (its marker): rebuilt without --force, same bytes.
    text = tra.read_bytes()
    res = invoke("build", cfg, "--out", tmp_path / "run2", "--prism-dir", tmp_path / "pd",
                 "-q")
    assert res.exit_code == 0 and tra.read_bytes() == text
    (tmp_path / "pd" / "di-mtp" / ".mtimdp-reports").unlink()  # ... and not ours without it
    res = invoke("build", cfg, "--out", tmp_path / "run3", "--prism-dir", tmp_path / "pd")
    assert res.exit_code == 2 and res.output == refused(tra)
    assert not (tmp_path / "run3").exists(), "refused before the build"
    # --force replaces the files of those names; the user's other files stay.
    assert invoke("export", run, "--out", mine, "--force", "-q").exit_code == 0
    assert (mine / "di-mtp.tra").read_bytes() == text
    assert invoke("solve", tra, "-K", 3, "--out", mine, "--force", "-q").exit_code == 0
    assert json.loads((mine / "solution.json").read_text())["horizon"] == 3
    assert (mine / "notes.txt").read_text() == "keep\n"
    assert (mine / "di-mtp.drn").read_text() == "my own drn\n"
    # Results of an earlier solve are ours: solved again without --force.
    out = tmp_path / "sol"
    assert invoke("solve", tra, "-K", 3, "--out", out, "-q").exit_code == 0
    assert invoke("solve", tra, "-K", 4, "--out", out, "-q").exit_code == 0
    assert json.loads((out / "solution.json").read_text())["horizon"] == 4
    assert sorted(p.name for p in out.iterdir()) == [".mtimdp-reports", "policy.npy",
                                                      "solution.json"]


def test_solve_default_out_that_is_a_file_is_refused(tmp_path):
    """solve FILE.tra writes into <stem>-solution/ beside it: a file of that name is refused
    (click refuses an --out that is a file)."""
    cfg = small(tmp_path)
    assert invoke("build", cfg, "--out", tmp_path / "run", "-q").exit_code == 0
    f = tmp_path / "run" / "prism" / "di-mtp-solution"
    f.write_text("keep")
    res = invoke("solve", tmp_path / "run" / "prism" / "di-mtp.tra", "-K", 3)
    assert res.exit_code == 2 and res.output == f"Error: {f}: {f} is not a folder\n"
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
        ".mtimdp-reports", "di-mtp.lab", "di-mtp.pctl", "di-mtp.sta", "di-mtp.tra",
        "run_prism.sh"]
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
                                          "prism/.mtimdp-reports", "prism/run_prism.sh"])],
        "link"]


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


# --- 5. estimates before allocating ----------------------------------------------------------

def _cfg(tmp_path: Path, edit) -> Path:
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    raw.pop("expect", None)
    edit(raw)
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _identity(n):
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def _ten_d(raw):
    n = 10
    raw["system"] = {"A": _identity(n), "B": _identity(n)}
    raw["domain"] = {"lower": [-1] * n, "upper": [1] * n}
    raw["partition"] = {"cells": [10] * n}
    raw["inputs"] = {"lower": [-1] * n, "upper": [1] * n}
    raw["goal"] = [{"lower": [-0.2] * n, "upper": [0.2] * n}]
    raw["noise"] = {"generator": "gaussian", "mean": [0] * n,
                    "cov": [[0.01 * v for v in row] for row in _identity(n)], "count": 2000}
    raw["targets"] = {"shapes": [[2] + [1] * (n - 1)]}


LIMIT = "needs about {} of memory ({}), more than the limit of 4 GB (--max-memory): make the " \
        "model smaller, or raise --max-memory"
HUGE = [
    (lambda r: r["partition"].update(cells=[100000, 100000]),
     "partition: " + LIMIT.format("1.46 TB", "1e+10 cells = 100000 x 100000, 160 bytes each")),
    (lambda r: r["partition"].update(cells=[3000, 3000]),
     "target sets: " + LIMIT.format("476 TB", "about 4.1e+12 candidate (cell, target set) "
                                    "pairs, estimated from 512 sampled cells of 9e+06")),
    (_ten_d, "partition: " + LIMIT.format(
        "4.95 TB", "1e+10 cells = " + " x ".join(["10"] * 10) + ", 544 bytes each")),
    (lambda r: r["unseen"].update(window=[[-1000, 1000], [-1000, 1000]]),
     "intervals: " + LIMIT.format("121 GB", "484 reference cells x 4.004e+06 window offsets")),
    (lambda r: r["targets"].update(shapes=[[22, 22]]),
     "target sets: about 3.2e+11 elementary operations, about 26 min at 2e+08/s (347 candidate "
     "(cell, target set) pairs in chunks, up to 347 enabled), more than the limit of 1e+11 "
     "(about 8.3 min): make the model smaller, or --max-memory none to run it anyway"),
    (lambda r: r["noise"].update(count=10**8),
     "noise: " + LIMIT.format("8.94 GB", "1e+08 samples x 2 dimensions, with the offsets and "
                                         "temporaries")),
]


@pytest.mark.parametrize("edit,message", HUGE, ids=["1e5^2", "3000^2", "10-D", "window",
                                                    "shape22", "count1e8"])
def test_huge_builds_are_refused_from_the_sizes(tmp_path, edit, message, monkeypatch):
    cfg = _cfg(tmp_path, edit)
    # refused from the sizes, before the work: none of the build's big stages may start (the
    # candidate count of the estimate is one O(cells) pass; the build would take hours)
    import mtimdp_cli.abstraction as abstraction

    def stage(name):
        def fail(*args, **kwargs):
            raise AssertionError(f"the build reached {name} before refusing")
        return fail

    for name in ("step_samples", "label_cells", "enabled_actions", "reference_rows"):
        monkeypatch.setattr(abstraction, name, stage(name))
    res = invoke("build", cfg, "--out", tmp_path / "o", "--max-memory", "4g")
    assert res.exit_code == 2, res.exception
    assert res.output == f"Error: {cfg}: {message}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]


def test_default_limit_is_a_share_of_the_available_ram(tmp_path):
    cfg = _cfg(tmp_path, lambda r: r["partition"].update(cells=[100000, 100000]))
    for cmd in ("build", "run"):
        res = invoke(cmd, cfg, "--out", tmp_path / "o")
        assert res.exit_code == 2
        assert "(--max-memory; default 75% of the available RAM)" in res.output
        assert res.output.count("\n") == 1
    res = invoke("batch", cfg, "--out", tmp_path / "b", "--max-memory", "1g")
    assert res.exit_code == 1 and "needs about 1.46 TB of memory" in res.output
    assert not (tmp_path / "o").exists() and not (tmp_path / "b" / "double_integrator-mtp").exists()
    res = invoke("build", cfg, "--max-memory", "lots")
    assert res.exit_code == 2
    assert res.output == "Error: --max-memory: expected a size like 512m, 4g or none, got 'lots'\n"


def test_refusals_under_json_are_json_on_stdout_too(tmp_path):
    cfg = _cfg(tmp_path, lambda r: r["partition"].update(cells=[100000, 100000]))
    res = invoke("build", cfg, "--out", tmp_path / "o", "--max-memory", "4g", "--json")
    assert res.exit_code == 2
    message = f"{cfg}: partition: " + LIMIT.format(
        "1.46 TB", "1e+10 cells = 100000 x 100000, 160 bytes each")
    assert json.loads(res.stdout) == {"error": message, "exit_code": 2}
    assert res.stderr == f"Error: {message}\n"  # people still read it on stderr
    (tmp_path / "empty").mkdir()
    res = invoke("solve", tmp_path / "empty", "--json")
    assert res.exit_code == 2 and res.stderr == f"Error: {json.loads(res.stdout)['error']}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "empty"]
    assert not any((tmp_path / "empty").iterdir())


def test_solve_with_a_huge_horizon_is_refused(tmp_path):
    cfg = small(tmp_path)
    out = tmp_path / "run"
    assert invoke("build", cfg, "--out", out, "-q", "--no-prism").exit_code == 0
    res = invoke("solve", out, "-K", 100000, "--max-memory", "50m")
    assert res.exit_code == 2
    assert res.output == (f"Error: {out}: solve: needs about 886 MB of memory (policy of "
                          "100000 steps x 122 states, 4729 pooled entries, 723 choices, 100000 x "
                          "122 policy entries written), more than the limit of 50 MB "
                          "(--max-memory): make the model smaller, or raise --max-memory\n")
    assert sorted(p.name for p in out.iterdir()) == ["abstraction.npz", "build.json",
                                                     "config.yaml"]


# --- 6. a .tra header is not trusted before the content --------------------------------------

def _model(folder: Path, tra: str, lab: str = '0="init" 1="goal"\n0: 0\n2: 1\n') -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "m.tra").write_text(tra)
    (folder / "m.lab").write_text(lab)
    return folder / "m.tra"


def test_tra_header_with_10_to_the_12_states_is_refused(tmp_path):
    tra = _model(tmp_path / "m", "1000000000000 1 2\n0 0 1 [0.3,0.6] a\n0 0 2 [0.4,0.7] a\n")
    res = invoke("solve", tra, "-K", 2, "--avoid", "none")
    assert res.exit_code == 2
    assert res.output == (f"Error: {tra}:1: header says 1000000000000 states, more than the .tra "
                          "and .lab files can describe (82 bytes)\n")
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == ["m.lab", "m.tra"]


# --- 7. only regular files are read ----------------------------------------------------------

def test_samples_file_that_is_a_fifo_is_refused_without_blocking(tmp_path):
    raw = yaml.safe_load(small(tmp_path).read_text())
    raw["noise"] = {"samples_file": "w.npy"}
    raw["unseen"] = {"rule": "window", "window": [[-2, 2], [-2, 2]]}
    (tmp_path / "di.yaml").write_text(yaml.safe_dump(raw))
    os.mkfifo(tmp_path / "w.npy")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "mtimdp_cli", "build", str(tmp_path / "di.yaml"),
                        "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr == (f"Error: {tmp_path / 'w.npy'}: noise samples file is not a regular file "
                        "(a FIFO): only regular files are read\n")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["di.yaml", "w.npy"]


# --- 8. every OS and decoding error: one line, exit 2, nothing left ---------------------------

def _samples_config(tmp_path: Path, name: str) -> Path:
    raw = yaml.safe_load(small(tmp_path).read_text())
    raw["noise"] = {"samples_file": name}
    raw["unseen"] = {"rule": "window", "window": [[-2, 2], [-2, 2]]}
    path = tmp_path / "di.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


BAD_SAMPLES = [
    ("s.npy", lambda p: __import__("numpy").save(p, __import__("numpy").array([["a", "b"]] * 9)),
     "noise samples must be real numbers, got dtype <U1"),
    ("c.npy", lambda p: __import__("numpy").save(p, __import__("numpy").ones((9, 2)) * (1 + 1j)),
     "noise samples must be real numbers, got dtype complex128"),
    ("x.npy", lambda p: p.mkdir(), "noise samples file is a directory, not a file"),
    ("e.npy", lambda p: p.write_bytes(b""), "cannot read noise samples: No data left in file"),
]


@pytest.mark.parametrize("name,make,message", BAD_SAMPLES, ids=[b[0] for b in BAD_SAMPLES])
def test_bad_samples_files_are_one_line(tmp_path, name, make, message):
    cfg = _samples_config(tmp_path, name)
    make(tmp_path / name)
    res = invoke("build", cfg, "--out", tmp_path / "o")
    assert res.exit_code == 2
    assert res.output == f"Error: {tmp_path / name}: {message}\n"
    assert sorted(q.name for q in tmp_path.iterdir()) == sorted(["di.yaml", name])


BAD_CONFIGS = [
    (b"\x00\x01\xff", "file: expected a UTF-8 text file, got byte 0xff at offset 2"),
    (b"name: caf\xe9\n", "file: expected a UTF-8 text file, got byte 0xe9 at offset 9"),
    (b"name: a\x00b\n", "yaml: expected valid YAML (the file), got unacceptable character "
                        "#x0000: special characters are not allowed"),
]


@pytest.mark.parametrize("data,message", BAD_CONFIGS, ids=["binary", "latin-1", "NUL"])
def test_undecodable_configs_are_one_line(tmp_path, data, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_bytes(data)
    for cmd in ("build", "run"):
        res = invoke(cmd, cfg, "--out", tmp_path / "o")
        assert res.exit_code == 2
        assert res.output == f"Error: {cfg}: {message}\n"
    assert list(tmp_path.iterdir()) == [cfg]


def test_a_directory_as_the_config_is_one_line(tmp_path):
    d = tmp_path / "configs"
    d.mkdir()
    for cmd in ("build", "run"):
        res = invoke(cmd, d, "--out", tmp_path / "o")
        assert res.exit_code == 2
        assert res.output == (f"Error: {d}: file: expected a readable YAML file, got config "
                              "file is a directory, not a file\n")
    assert list(tmp_path.iterdir()) == [d]


def test_unwritable_out_and_prism_dir_are_one_line_and_leave_nothing(tmp_path):
    cfg = small(tmp_path)
    block = tmp_path / "afile"
    block.write_text("x")
    res = invoke("build", cfg, "--out", block / "run")
    assert res.exit_code == 2
    assert res.output == f"Error: {block / 'run'}: {block} is not a folder\n"
    res = invoke("build", cfg, "--out", tmp_path / "run", "--prism-dir", block / "pm")
    assert res.exit_code == 2
    assert res.output == f"Error: {block / 'pm' / 'di-mtp'}: {block} is not a folder\n"
    long = tmp_path / ("y" * 5000)
    res = invoke("build", cfg, "--out", long)
    assert res.exit_code == 2 and res.output.count("\n") == 1
    assert res.output.endswith(f" ({len(str(long))} characters): File name too long\n")
    assert len(res.output) < 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "di.yaml"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores file permissions")
def test_read_only_out_is_one_line(tmp_path):
    cfg = small(tmp_path)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        res = invoke("build", cfg, "--out", ro / "run")
        assert res.exit_code == 2 and res.output == f"Error: {ro / 'run'}: Permission denied\n"
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_tra_with_a_negative_successor_names_the_line(tmp_path):
    tra = _model(tmp_path / "m", "3 1 2\n0 0 -1 [0.3,0.6] a\n0 0 2 [0.4,0.7] a\n")
    res = invoke("solve", tra, "-K", 2, "--avoid", "none")
    assert res.exit_code == 2
    assert res.output == \
        f"Error: {tra}:2: successor state -1 out of range 0..2 (header: 3 states)\n"
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == ["m.lab", "m.tra"]


def test_plot_into_an_unwritable_folder_is_one_line(tmp_path):
    pytest.importorskip("matplotlib")
    cfg = small(tmp_path)
    out = tmp_path / "run"
    assert invoke("build", cfg, "--out", out, "-q", "--no-prism").exit_code == 0
    assert invoke("solve", out, "-q").exit_code == 0
    block = tmp_path / "afile"
    block.write_text("x")
    res = invoke("plot", out, "--out", block / "p")
    assert res.exit_code == 2
    assert res.output == f"Error: {block / 'p'}: Not a directory\n"
    assert not any(p.suffix == ".png" for p in out.iterdir())


# --- 9. recorded samples: simulate with held-out noise, or say why not -----------------------

def _recorded(tmp_path: Path, **simulate) -> Path:
    import numpy as np

    rng = np.random.default_rng(3)
    np.save(tmp_path / "train.npy", rng.normal(0, 0.387, size=(4000, 2)))
    np.save(tmp_path / "held.npy", rng.normal(0, 0.387, size=(4000, 2)))
    raw = yaml.safe_load(small(tmp_path).read_text())
    raw["noise"] = {"samples_file": "train.npy"}
    raw["unseen"] = {"rule": "window", "window": [[-2, 2], [-2, 2]]}
    raw["simulate"] = {"runs": 20, **simulate}
    path = tmp_path / "di.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_run_with_recorded_samples_and_no_held_out_noise_builds_solves_and_says_why(tmp_path):
    cfg = _recorded(tmp_path)
    out = tmp_path / "run"
    res = invoke("run", cfg, "--out", out)
    assert res.exit_code == 0, res.output
    assert ("simulation: not simulated: the config records its noise as samples "
            "(noise.samples_file) and names no held-out samples to simulate with; set "
            "simulate.noise in the config or give --noise file:PATH\n") in res.output
    assert (out / "solution.json").is_file() and not (out / "simulation.json").exists()
    res = invoke("batch", cfg, "--out", tmp_path / "b")
    assert res.exit_code == 0, res.output
    assert "warning: di: not simulated: the config records its noise as samples" in res.output


def test_held_out_noise_from_the_command_line_or_the_config(tmp_path):
    import json

    cfg = _recorded(tmp_path)
    out = tmp_path / "run"
    res = invoke("run", cfg, "--out", out, "--noise", f"file:{tmp_path / 'held.npy'}", "--json")
    assert res.exit_code == 0, res.output
    sim = json.loads((out / "simulation.json").read_text())
    assert sim["noise"] == f"samples {tmp_path / 'held.npy'} (4000, with replacement)"
    assert json.loads(res.output)["simulation"]["starts"] == sim["starts"] > 0
    cfg = _recorded(tmp_path, noise="held.npy")  # relative to the config file
    res = invoke("batch", cfg, "--out", tmp_path / "b", "--json")
    assert res.exit_code == 0, res.output
    rec = json.loads(res.output)["runs"][0]
    assert rec["violations"] == 0 and not any("not simulated" in w for w in rec["warnings"])
    sim = json.loads((tmp_path / "b" / "di-mtp" / "simulation.json").read_text())
    assert sim["noise"] == f"samples {tmp_path / 'held.npy'} (4000, with replacement)"
    res = invoke("run", _recorded(tmp_path, noise="held.bin"), "--out", out)
    assert res.exit_code == 2
    assert res.output == (f"Error: {tmp_path / 'di.yaml'}: simulate.noise: expected a samples "
                          "file (.npy or .csv) or 'config', got 'held.bin'\n")


# --- 11. quiet is quiet; the default is short ------------------------------------------------

def test_quiet_prints_nothing_and_the_default_is_a_short_summary(tmp_path):
    import json

    cfg = small(tmp_path)
    out = tmp_path / "run"
    for args in (("build", cfg, "--out", out), ("solve", out), ("simulate", out),
                 ("export", out, "--out", tmp_path / "x"), ("run", cfg, "--out", out)):
        res = invoke(*args, "-q")
        assert res.exit_code == 0 and res.output == "", (args, res.output)
        res = invoke(*args, "-q", "--json")
        assert isinstance(json.loads(res.output), dict)
    res = invoke("simulate", out)
    # one summary line, and one more where S x delta makes a false alarm likely (what to set)
    note = int("expected to be flagged by chance" in res.output)
    assert res.exit_code == 0 and res.output.count("\n") == 1 + note
    assert "starts x 20 runs" in res.output and "no violation" in res.output
    sim = json.loads((out / "simulation.json").read_text())
    res = invoke("simulate", out, "--verbose")
    # header, one row a start, summary (and the note)
    assert res.output.count("\n") == 1 + sim["starts"] + 1 + note
    assert len(sim["per_start"]) == sim["starts"]


# --- 12. shipped configs: CI-sized simulation and expect blocks that catch a regression -------

TOP_CONFIGS = sorted(CONFIGS.glob("*.yaml"))


@pytest.mark.parametrize("path", TOP_CONFIGS, ids=[p.stem for p in TOP_CONFIGS])
def test_shipped_configs_have_a_ci_sized_simulation_and_a_full_expect_block(path):
    from mtimdp_cli.config import load_config

    cfg = load_config(path)
    assert set(cfg.expect) == {"min_reach_fraction", "min_lower_bound", "at", "max_violations"}
    assert cfg.expect["max_violations"] == 0
    assert isinstance(cfg.simulate["starts"], int) and cfg.simulate["starts"] <= 50
    steps = cfg.horizon if cfg.horizon is not None else cfg.spec.steps  # horizon inf
    assert cfg.simulate["starts"] * cfg.simulate["runs"] * steps <= 10**7
    assert cfg.simulate["starts"] * cfg.simulate["delta"] <= 1e-4  # false alarms negligible


def test_the_expect_block_fails_when_the_guarantee_regresses(tmp_path, monkeypatch):
    """example1's gate passes as shipped and fails when the PAC lower bounds get looser."""
    import numpy as np

    import mtimdp_cli.intervals as intervals

    cfg = CONFIGS / "example1.yaml"
    res = invoke("batch", cfg, "--out", tmp_path / "ok", "-q")
    assert res.exit_code == 0 and res.output == ""
    exact = intervals.pac_bounds

    def looser(k_out, Z, beta):  # a "regression": every upper bound 10 % higher
        lo, hi = exact(k_out, Z, beta)
        return lo, np.minimum(hi * 1.1, 1.0)

    monkeypatch.setattr(intervals, "pac_bounds", looser)
    res = invoke("batch", cfg, "--out", tmp_path / "bad", "-q")
    assert res.exit_code == 1, res.output
    assert "example1  FAILED" in res.output and "expect min_lower_bound at [20.5, -11.5]: " \
        "want 0.839, got 0.826759" in res.output


# --- 13. the Python API ----------------------------------------------------------------------

def test_documented_python_build_and_solve_runs_and_agrees_with_the_cli(tmp_path):
    """The lower-level build-and-solve example (README.md or the user guide's page on the
    Python API, docs/controller.md) runs as written and gives the CLI's values."""
    import json
    import re

    import numpy as np

    pages = [ROOT / "README.md", ROOT / "docs" / "controller.md"]
    text = "\n".join(p.read_text() for p in pages if p.is_file())
    block = re.search(r"```python\n(from mtimdp_cli.abstraction import(?:(?!```).)*?"
                      r"\bsol = solve\(.*?)```", text, re.S)
    assert block, "no build-and-solve example in README.md or docs/controller.md"
    code = block.group(1).replace("configs/", str(CONFIGS) + "/")
    scope: dict = {}
    exec(code, scope)  # the README's own lines
    ab, sol = scope["ab"], scope["sol"]
    out = tmp_path / "di"
    assert invoke("run", CONFIGS / "double_integrator.yaml", "--out", out, "-q",
                  "--no-simulate").exit_code == 0
    data = json.loads((out / "solution.json").read_text())
    np.testing.assert_array_equal(sol.lower, data["lower"])
    assert sol.policy.shape == (ab.config.horizon, ab.imdp.n_states)


def test_controller_input_takes_one_state_and_names_statuses(tmp_path):
    import numpy as np

    from mtimdp_cli.controller import Controller, Status

    cfg = small(tmp_path)
    out = tmp_path / "run"
    assert invoke("run", cfg, "--out", out, "-q", "--no-simulate").exit_code == 0
    ctl = Controller.load(out / "controller.json")
    xs = np.array([[-8.0, 4.0], [0.0, 0.0], [50.0, 0.0]])
    many = ctl.input(xs, 0)
    assert many.status_names == ["OK", "GOAL", "OUTSIDE"]
    assert many.statuses == [Status.OK, Status.GOAL, Status.OUTSIDE]
    for i, x in enumerate(xs):
        one = ctl.input(x, 0)  # shape (n,)
        assert one.u.shape == (2,) and one.statuses is many.statuses[i]
        assert one.status_names == many.status_names[i] and int(one.status) == many.status[i]
        np.testing.assert_array_equal(one.u, many.u[i])
    with pytest.raises(ValueError, match=r"x must have shape \(P, 2\) or \(2,\), got \(3,\)"):
        ctl.input(np.zeros(3), 0)


# --- 14. re-solving an exported .tra --------------------------------------------------------

def test_resolving_an_exported_tra_takes_k_from_the_pctl_and_counts_only_cells(tmp_path):
    import json

    import numpy as np

    cfg = small(tmp_path)
    out = tmp_path / "run"
    assert invoke("build", cfg, "--out", out, "-q").exit_code == 0
    assert invoke("solve", out, "-q").exit_code == 0
    pm = out / "prism"
    sta = (pm / "di-mtp.sta").read_text().splitlines()
    assert sta[:3] == ["(cell1,cell2)", "0:(0,0)", "1:(0,1)"] and sta[121] == "120:(10,10)"
    assert sta[122] == "121:(-1,-1)" and sta[-1].endswith(":(-1,-1)")  # sink, intermediates
    lab = (pm / "di-mtp.lab").read_text().splitlines()
    ctl = json.loads((out / "controller.json").read_text())
    goal = np.array(ctl["goal"], bool)
    init = [int(line.split(":")[0]) for line in lab[1:] if line.split(":")[1].split()[:1] == ["0"]]
    assert init == [c for c in range(121) if not goal[c]]  # no goal, no sink, no intermediates
    res = invoke("solve", pm / "di-mtp.tra", "--json")  # no --horizon: U<=10 from the .pctl
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["horizon"] == 10 and data["horizon_from"] == "di-mtp.pctl"
    assert data["cells"] == 121 and data["states"] > 122
    ref = json.loads((out / "solution.json").read_text())
    np.testing.assert_allclose(json.loads((pm / "di-mtp-solution" / "solution.json")
                                          .read_text())["lower"][:122], ref["lower"], atol=1e-10)
    assert abs(data["mean_lower"] - ref["mean_lower"]) < 1e-10


# --- 15. plots -------------------------------------------------------------------------------

def test_plots_outline_goal_and_unsafe_name_the_axes_and_follow_the_format(tmp_path):
    pytest.importorskip("matplotlib")
    import json

    import numpy as np

    from mtimdp_cli.controller import Controller
    from mtimdp_cli.plot import View, plane

    raw = yaml.safe_load(small(tmp_path).read_text())
    raw["unsafe"] = [{"lower": [4, -11], "upper": [6, -5]}]
    raw["system"]["state_names"] = ["position [m]", "velocity [m/s]"]
    cfg = tmp_path / "di.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    out = tmp_path / "run"
    assert invoke("run", cfg, "--out", out, "-q").exit_code == 0
    res = invoke("plot", out, "--format", "svg", "--k", 2, "--out", tmp_path / "figs", "--json")
    assert res.exit_code == 0, res.output
    names = ["empirical.svg", "gap.svg", "heatmap.svg", "partition.svg", "trajectories.svg"]
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == names
    heat = (tmp_path / "figs" / "heatmap.svg").read_text()
    assert heat.startswith("<?xml") and "position [m]" in heat and "velocity [m/s]" in heat
    assert "#00c853" in heat and "#d50000" in heat  # goal and unsafe outlines
    assert "step k = 2" in heat and "goal cells (outline)" in heat
    traj = (tmp_path / "figs" / "trajectories.svg").read_text()
    for legend in ("start (6, 3 runs each)", "reached the goal", "failed", "unsafe cells"):
        assert legend in traj
    emp = (tmp_path / "figs" / "empirical.svg").read_text()
    assert "violation: whole interval below the bound" in emp and "rate = bound" in emp
    res = invoke("plot", out, "--format", "pdf", "--out", tmp_path / "pdf", "-q")
    assert res.exit_code == 0 and res.output == ""
    assert (tmp_path / "pdf" / "heatmap.pdf").read_bytes()[:5] == b"%PDF-"
    res = invoke("plot", out, "--k", 6)
    assert res.exit_code == 2 and res.output == "Error: --k 6: expected a step in 0..5 (the " \
        "horizon)\n"
    ctl = Controller.load(out / "controller.json")
    cells, note = plane(ctl)
    assert cells.shape == (11, 11) and note == ""
    sim = json.loads((out / "simulation.json").read_text())
    assert sim["starts"] > 0 and View(names=("a", "b")).axis(1) == "b"
    assert np.all(ctl.goal[cells].sum() > 0)


def test_slice_of_a_3d_controller_is_chosen_by_value(tmp_path):
    pytest.importorskip("matplotlib")
    import numpy as np

    from mtimdp_cli.controller import Controller
    from mtimdp_cli.plot import plane

    raw = {"name": "cube", "horizon": 3, "method": "stp",
           "system": {"A": np.eye(3).tolist(), "B": np.eye(3).tolist(),
                      "state_names": ["p", "v", "a [m/s2]"]},
           "domain": {"lower": [-3, -3, -3], "upper": [3, 3, 3]},
           "partition": {"cells": [6, 6, 5]},
           "inputs": {"lower": [-1.5, -1.5, -1.5], "upper": [1.5, 1.5, 1.5]},
           "goal": [{"lower": [-1, -1, -0.6], "upper": [1, 1, 0.6]}],
           "noise": {"generator": "gaussian", "mean": [0, 0, 0],
                     "cov": (0.05 * np.eye(3)).tolist(), "count": 5000, "seed": 2},
           "simulate": {"runs": 10}}
    cfg = tmp_path / "cube.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    out = tmp_path / "run"
    assert invoke("run", cfg, "--out", out, "-q", "--no-simulate").exit_code == 0
    ctl = Controller.load(out / "controller.json")
    cells, note = plane(ctl, np.array([-2.9]), ("p", "v", "a [m/s2]"))
    assert np.all(ctl.grid.multi_index(cells.ravel())[:, 2] == 0)
    assert note == " (slice through the cells: a [m/s2] = -2.4)"
    res = invoke("plot", out, "--slice", "-2.9", "--format", "svg")
    assert res.exit_code == 0, res.output
    assert "a [m/s2] = -2.4" in (out / "heatmap.svg").read_text()
    res = invoke("plot", out, "--slice", "7")
    assert res.exit_code == 2
    assert res.output == ("Error: --slice: expected 1 values inside the domain for a [m/s2], "
                          "got [7.0]\n")


@pytest.mark.parametrize("command", ["batch", "sweep"])
def test_reports_never_overwrite_files_this_tool_did_not_write(tmp_path, command):
    cfg = small(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.csv").write_text("my own table\n")
    args = ([command, cfg, "--out", out, "--no-simulate"] if command == "batch" else
            [command, cfg, "--set", "partition.cells=[6]", "--out", out, "--no-simulate"])
    res = invoke(*args, "-q")
    assert res.exit_code == 2, res.output
    assert res.output.strip().splitlines() == [
        f"Error: {out / 'summary.csv'}: exists and was not written by mtimdp: refusing to "
        "overwrite it; choose another --out, or --force to overwrite it"]
    assert tree(out) == ["summary.csv"]  # nothing ran, the foreign file is intact
    assert (out / "summary.csv").read_text() == "my own table\n"
    # a second run replaces the reports of the first (the marker says they are ours)
    (out / "summary.csv").unlink()
    assert invoke(*args, "-q").exit_code == 0
    first = (out / "summary.json").read_text()
    assert (out / ".mtimdp-reports").is_file()
    assert invoke(*args, "-q").exit_code == 0
    assert (out / "summary.json").read_text().splitlines()[:3] == first.splitlines()[:3]
    # --force overwrites a foreign report too
    (out / ".mtimdp-reports").unlink()
    assert invoke(*args, "-q").exit_code == 2
    assert invoke(*args, "--force", "-q").exit_code == 0


def test_arrays_become_the_same_json_as_element_by_element():
    """solution.json holds arrays of 1e5 values: they are converted by one ``tolist()``; the
    text must be what converting each element to a Python scalar gives."""
    import numpy as np

    from mtimdp_cli.output import to_jsonable

    rng = np.random.default_rng(3)
    for arr in (rng.random(1000), rng.integers(-5, 5, (7, 3)), rng.random(9) < 0.5,
                np.array([0.1, -0.0, 1e-300, np.inf]), np.arange(4, dtype=np.uint8),
                np.array([Path("a"), 1], dtype=object)):
        by_element = [[v.item() if isinstance(v, np.generic) else
                       str(v) if isinstance(v, Path) else v for v in row]
                      for row in np.atleast_2d(arr)]
        if arr.ndim == 1:
            by_element = by_element[0]
        assert json.dumps(to_jsonable({"x": arr})) == json.dumps({"x": by_element})


def test_json_text_indents_structure_and_keeps_value_lists_on_one_line():
    import numpy as np

    from mtimdp_cli.output import json_text, to_jsonable

    data = {"a": 1, "b": {"c": [1, 2.5], "d": {}, "e": [], "f": [{"x": None}, [1, [2]]],
                          "g": 'é"'}, "lower": np.array([0.0, 0.1, 1.0]), "p": Path("r/x")}
    text = json_text(data)
    assert text == (
        '{\n  "a": 1,\n  "b": {\n    "c": [1, 2.5],\n    "d": {},\n    "e": [],\n'
        '    "f": [\n      {\n        "x": null\n      },\n      [\n        1,\n        [2]\n'
        '      ]\n    ],\n    "g": "\\u00e9\\""\n  },\n  "lower": [0.0, 0.1, 1.0],\n'
        '  "p": "r/x"\n}\n')
    assert json.loads(text) == to_jsonable(data)
    # Without the one-line lists it is exactly json.dumps(indent=2).
    nested = {"k": [{"a": [{"b": 1}]}], "z": {"y": "w"}}
    assert json_text(nested) == json.dumps(nested, indent=2) + "\n"
