from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"


@pytest.fixture(scope="session")
def configs_dir() -> Path:
    return CONFIGS


def di_config(tmp: Path, cells: int = 11) -> Path:
    """The double integrator config with ``cells`` x ``cells`` cells (11: 122 states, MTP)."""
    raw = yaml.safe_load((CONFIGS / "double_integrator.yaml").read_text())
    raw["partition"]["cells"] = [cells, cells]
    path = tmp / f"di{cells}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.fixture(scope="session")
def di11(tmp_path_factory):
    """The double integrator's 11 x 11 MTP abstraction, built once per test run (once per
    pytest-xdist worker) for test_prism, test_storm and test_cli_solve. Its IMDP's arrays are
    read-only, so a test that changed them in place would fail instead of changing it for the
    others."""
    from mtimdp_cli.abstraction import build_abstraction
    from mtimdp_cli.config import load_config

    ab = build_abstraction(load_config(di_config(tmp_path_factory.mktemp("di11"))))
    for f in fields(ab.imdp):
        value = getattr(ab.imdp, f.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return ab
