"""The Python front door: what ``import mtimdp_cli`` exports, and :func:`build_run` (the library
side of ``mtimdp build``): its summary, its files, and refusals that name no CLI option."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

import mtimdp_cli as mt
from mtimdp_cli.cli.main import cli

from .conftest import CONFIGS

#: What the brief of the front door asks for (more may be exported).
WANTED = {
    "load_config", "parse_config", "Config", "build_abstraction", "Abstraction", "save_build",
    "load_run", "build_run", "run_config", "solve_run", "simulate_run", "Problem",
    "config_problem", "solve", "Horizon", "reach_avoid_product", "safety_product", "Controller",
    "build_controller", "simulate", "noise_source", "IMDP", "from_entries", "read_prism",
    "export_prism", "export_drn", "MtimdpError", "ConfigError", "InputError", "ModelError",
    "BackendError", "OutputError", "BudgetError",
}
#: Where the brief says they live.
HOMES = {"solve": "spec.solve", "Problem": "spec.solve", "config_problem": "spec.solve",
         "run_config": "pipeline", "solve_run": "pipeline", "simulate_run": "pipeline",
         "Horizon": "horizon", "reach_avoid_product": "spec.product",
         "safety_product": "spec.product", "Controller": "controller",
         "build_controller": "refinement", "simulate": "simulation",
         "noise_source": "simulation", "IMDP": "imdp", "from_entries": "imdp",
         "read_prism": "solvers.prism_read", "export_prism": "solvers.prism_export",
         "export_drn": "solvers.storm", "build_run": "build_run"}

DI = CONFIGS / "double_integrator.yaml"
HEAVY = ("numpy", "scipy", "numba", "matplotlib", "tqdm", "shapely", "yaml")


def run_cli(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


# --- the exports ------------------------------------------------------------------------------

def test_every_exported_name_resolves_to_the_object_of_its_module():
    assert WANTED <= set(mt.__all__)
    assert len(mt.__all__) == len(set(mt.__all__))
    assert set(mt.__all__) == set(mt.MODULES)
    for name in mt.__all__:
        module = importlib.import_module(f"mtimdp_cli.{mt.MODULES[name]}")
        assert getattr(mt, name) is getattr(module, name), name
    for name, home in HOMES.items():
        assert mt.MODULES[name] == home, name
    assert set(mt.__all__) <= set(dir(mt))


def test_star_import_gives_every_name_and_unknown_names_are_attribute_errors():
    scope: dict = {}
    exec("from mtimdp_cli import *", scope)
    assert set(mt.__all__) <= set(scope)
    assert scope["solve"] is importlib.import_module("mtimdp_cli.spec.solve").solve
    with pytest.raises(AttributeError, match="module 'mtimdp_cli' has no attribute 'nothing'"):
        mt.nothing  # noqa: B018
    assert issubclass(mt.OutputError, mt.InputError) and issubclass(mt.BudgetError,
                                                                     mt.MtimdpError)


def test_build_run_is_the_function_though_its_module_has_the_same_name():
    import mtimdp_cli.build_run  # noqa: F401  (the submodule, already imported by the package)

    assert callable(mt.build_run)
    assert mt.build_run is sys.modules["mtimdp_cli.build_run"].build_run
    from mtimdp_cli import build_run

    assert build_run is mt.build_run


def _fresh(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_a_bare_import_is_light_and_a_name_brings_its_module():
    probe = f"import json, sys\nprint(json.dumps({{m: m in sys.modules for m in {HEAVY!r}}}))"
    loaded = _fresh(f"import mtimdp_cli\nmtimdp_cli.__version__, mtimdp_cli.build_run, "
                    f"mtimdp_cli.MtimdpError\n{probe}")
    assert not any(loaded.values()), loaded
    loaded = _fresh(f"import mtimdp_cli\nmtimdp_cli.Horizon\n{probe}")
    assert not any(loaded.values()), loaded  # a light module stays light
    loaded = _fresh(f"import mtimdp_cli\nmtimdp_cli.Controller\n{probe}")
    assert loaded["numpy"]


# --- build_run end to end ---------------------------------------------------------------------

def test_build_run_summary_is_build_json_with_the_folders(tmp_path):
    out = tmp_path / "di"
    s = mt.build_run(mt.load_config(DI), out)
    build = json.loads((out / "build.json").read_text())
    assert {k: v for k, v in s.items()
            if k not in ("out", "prism", "geometry_checked_pairs", "prism_bytes")} \
        == build
    assert s["out"] == str(out) and s["prism"] == str(out / "prism")
    assert s["geometry_checked_pairs"] == 0
    assert s["cells"] == 484 and s["state_actions"] == build["state_actions"]
    assert sorted(p.name for p in out.iterdir()) == ["abstraction.npz", "build.json",
                                                     "config.yaml", "prism"]
    assert sorted(p.name for p in (out / "prism").iterdir()) == [
        ".mtimdp-reports", *[f"double_integrator-mtp.{x}" for x in ("lab", "pctl", "sta", "tra")],
        "run_prism.sh"]
    tra = (out / "prism" / "double_integrator-mtp.tra").read_text().splitlines()
    assert len(tra) == int(tra[0].split()[2]) + 1
    run = mt.load_run(out)
    assert run.imdp.n_states == s["states"] and run.config.to_raw() == \
        mt.load_config(DI).to_raw()


def test_build_run_options(tmp_path, monkeypatch):
    pm = tmp_path / "pm"
    s = mt.build_run(str(DI), tmp_path / "a", method="stp", prism_dir=pm, verify_geometry=3)
    assert s["method"] == "stp" and s["geometry_checked_pairs"] == 6
    assert s["prism"] == str(pm / "double_integrator-stp")
    assert (pm / "double_integrator-stp" / "double_integrator-stp.tra").is_file()
    assert not (tmp_path / "a" / "prism").exists()
    assert "export" in s["timings"]
    s = mt.build_run(DI, tmp_path / "b", prism=False)
    assert s["prism"] is None and not (tmp_path / "b" / "prism").exists()
    # other tasks have no build PRISM files (solve --backend prism exports their product)
    s = mt.build_run(CONFIGS / "double_integrator_safety.yaml", tmp_path / "c")
    assert s["prism"] is None and not (tmp_path / "c" / "prism").exists()
    monkeypatch.chdir(tmp_path)  # default folder: runs/<name>-<method>
    s = mt.build_run(mt.load_config(DI).replace(cells=(11, 11)), prism=False)
    assert s["out"] == "runs/double_integrator-mtp" and s["cells"] == 121
    assert (tmp_path / "runs" / "double_integrator-mtp" / "build.json").is_file()


def test_cli_build_prints_what_build_run_returns(tmp_path):
    out = tmp_path / "di"
    res = CliRunner().invoke(cli, ["build", str(DI), "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    printed = json.loads(res.output)
    s = mt.build_run(DI, out)  # replaces the CLI's run folder (ours)
    assert list(printed) == list(s)
    assert {k: v for k, v in printed.items() if k != "timings"} == \
        {k: v for k, v in s.items() if k != "timings"}
    assert printed["timings"].keys() == s["timings"].keys()


# --- refusals: library words, before the work -------------------------------------------------

@pytest.fixture
def no_work(monkeypatch):
    """A build that must not start."""
    import mtimdp_cli.abstraction as abstraction

    def refuse(*args, **kwargs):
        raise AssertionError("the work started")

    monkeypatch.setattr(abstraction, "build_abstraction", refuse)


def test_a_foreign_folder_is_refused_before_the_work_in_library_words(tmp_path, no_work):
    u = tmp_path / "U"
    u.mkdir()
    (u / "thesis.txt").write_text("x")
    with pytest.raises(mt.OutputError) as exc:
        mt.build_run(DI, u)
    assert str(exc.value) == (f"{u}: exists and is not a run folder of mtimdp (no build.json of "
                              "ours): refusing to replace it; choose another `out`, or "
                              "force=True to replace it")
    assert "--" not in str(exc.value) and exc.value.path == u
    assert [p.name for p in u.iterdir()] == ["thesis.txt"]
    res = run_cli("build", DI, "--out", u)  # the command names its options
    assert res.exit_code == 2 and res.output.endswith(
        "choose another --out, or --force to replace it\n")


def test_foreign_prism_files_and_a_broken_link_are_refused_in_library_words(tmp_path, no_work):
    pm = tmp_path / "pm" / "double_integrator-mtp"
    pm.mkdir(parents=True)
    (pm / "double_integrator-mtp.tra").write_text("mine\n")
    with pytest.raises(mt.OutputError) as exc:
        mt.build_run(DI, tmp_path / "o", prism_dir=tmp_path / "pm")
    assert str(exc.value) == (f"{pm / 'double_integrator-mtp.tra'}: exists and was not written "
                              "by mtimdp: refusing to overwrite it; choose another `prism_dir`, "
                              "or force=True to overwrite it")
    res = run_cli("build", DI, "--out", tmp_path / "o", "--prism-dir", tmp_path / "pm")
    assert res.exit_code == 2 and res.output.endswith(
        "choose another --out, or --force to overwrite it\n")
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "gone")
    with pytest.raises(mt.OutputError, match=r"broken symbolic link .*: remove it or give "
                                             r"another `out`$"):
        mt.build_run(DI, link)
    assert not (tmp_path / "o").exists() and (pm / "double_integrator-mtp.tra").read_text() == \
        "mine\n"


def test_budget_refusals_name_the_budget_argument(tmp_path):
    huge = mt.load_config(DI).replace(cells=(100000, 100000))
    with pytest.raises(mt.BudgetError) as exc:
        mt.build_run(huge, tmp_path / "o", budget="4g")
    assert str(exc.value) == (
        f"{DI}: partition: needs about 1.46 TB of memory (1e+10 cells = 100000 x 100000, 160 "
        "bytes each), more than the limit of 4 GB (`budget`): make the model smaller, or raise "
        "`budget`")
    with pytest.raises(mt.BudgetError, match=r"\(`budget`; default 75% of the available RAM\)"):
        mt.build_run(huge, tmp_path / "o")
    slow = mt.load_config(DI, [("targets.shapes", [[22, 22]])])
    with pytest.raises(mt.BudgetError, match=r"or budget='none' to run it anyway$"):
        mt.build_run(slow, tmp_path / "o")
    with pytest.raises(mt.MtimdpError, match="^budget: expected a size like 512m, 4g or none, "
                                             "got 'lots'$"):
        mt.build_run(DI, tmp_path / "o", budget="lots")
    assert not (tmp_path / "o").exists()


def test_errors_name_remedies_in_python_words_and_the_cli_in_its_flags():
    from mtimdp_cli.budget import BudgetError
    from mtimdp_cli.errors import OPTIONS, option, rendered
    from mtimdp_cli.output import OutputError

    exc = OutputError("U", f"refusing; choose {option('out')}, or {option('force')} to replace it")
    assert str(exc) == "U: refusing; choose another `out`, or force=True to replace it"
    assert exc.cli_message() == "U: refusing; choose another --out, or --force to replace it"
    budget = BudgetError(f"x: limit ({option('budget')}): or {option('no_budget')} to run it")
    assert str(budget) == "x: limit (`budget`): or budget='none' to run it"
    assert budget.cli_message() == "x: limit (--max-memory): or --max-memory none to run it"
    assert rendered("no mark") == "no mark"
    assert all("--" not in py and "--" in cli for py, cli in OPTIONS.values())
    with pytest.raises(KeyError):
        option("no such option")


def test_force_replaces_a_foreign_folder_and_a_failed_check_leaves_nothing(tmp_path,
                                                                           monkeypatch):
    u = tmp_path / "U"
    u.mkdir()
    (u / "thesis.txt").write_text("x")
    small = mt.load_config(DI).replace(cells=(11, 11))
    mt.build_run(small, u, force=True, prism=False)
    assert sorted(p.name for p in u.iterdir()) == ["abstraction.npz", "build.json",
                                                   "config.yaml"]
    import mtimdp_cli.geometry_check as geometry_check

    monkeypatch.setattr(geometry_check, "verify_sample", lambda ab, n, seed: ["cell 7: x"])
    with pytest.raises(mt.ModelError, match="^geometry check: 1 disagreements with the "
                                            "reference, first: cell 7: x$"):
        mt.build_run(small, tmp_path / "bad", verify_geometry=2)
    assert not (tmp_path / "bad").exists()
