"""DynAbs's AAAI23 suite (configs/dynabs_aaai23): every config builds and solves, and every
config with a model set keeps its certified bounds in closed loop on each vertex model and on
20 random members of the hull."""

from __future__ import annotations

from pathlib import Path

import pytest

from mtimdp_cli.config import load_config

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "configs" / "dynabs_aaai23"
#: Every config with parameter uncertainty.
UNCERTAIN = sorted(SUITE.glob("*_par*.yaml"))


@pytest.mark.slow
@pytest.mark.parametrize("path", UNCERTAIN, ids=[p.stem for p in UNCERTAIN])
def test_closed_loop_on_every_vertex_and_twenty_random_models(path, tmp_path):
    from mtimdp_cli.pipeline import run_config, simulate_run

    cfg = load_config(path)
    assert cfg.models is not None and cfg.models.n_vertices >= 2
    out = run_config(cfg, tmp_path / "run", simulate_starts=False)
    assert out["solve"]["mean_lower"] > 0.5  # a certificate worth checking
    models = [f"vertex:{i}" for i in range(cfg.models.n_vertices)] + ["random"] * 20
    for i, model in enumerate(models):
        data, _ = simulate_run(tmp_path / "run", model=model, seed=4000 + i, runs=100,
                               sample=20, delta=1e-4)
        assert data["violations"] == 0, (model, i)


def test_every_suite_config_loads_with_the_facts_it_cites():
    names = sorted(p.stem for p in SUITE.glob("*.yaml"))
    assert len(names) == 15
    for p in SUITE.glob("*.yaml"):
        cfg = load_config(p)
        assert cfg.lump == 1 and cfg.method == "stp" and cfg.target_size is not None
        assert cfg.B.shape[1] == 1  # every AAAI23 model is under-actuated with one input
        assert "LAVA-LAB/DynAbs" in p.read_text()  # the header says where the numbers are from
        assert (cfg.models is not None) == ("_par" in p.stem)
