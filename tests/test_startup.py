"""Start-up stays light: the CLI imports the heavy modules inside the command that needs them.

The time itself is a benchmark (``benchmarks/``); here we check what gets imported.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli
from mtimdp_cli.simulation import clopper_pearson

HEAVY = ("scipy.stats", "scipy.special", "scipy", "numba", "numpy", "matplotlib", "tqdm")


def _imported_after(args: list[str]) -> dict:
    code = (f"import sys\nfrom mtimdp_cli.cli.main import cli\n"
            f"try:\n    cli(args={args!r}, prog_name='mtimdp')\nexcept SystemExit:\n    pass\n"
            f"import json\nprint(json.dumps({{m: m in sys.modules for m in {HEAVY!r}}}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_version_and_help_import_nothing_heavy():
    for args in (["--version"], ["--help"], ["solve", "--help"], ["build", "--help"]):
        loaded = _imported_after(args)
        assert not any(loaded.values()), (args, loaded)


def test_help_lists_every_command():
    res = CliRunner().invoke(cli, ["--help"])
    assert res.exit_code == 0
    listed = {line.split()[0] for line in res.output.split("Commands:")[1].splitlines()
              if line.strip()}
    assert listed == set(cli.commands)
    assert {"batch", "build", "compare", "export", "plot", "run", "simulate", "solve"} <= listed


def test_clopper_pearson_equals_scipy_stats_beta_quantiles():
    """betaincinv gives the quantiles scipy.stats.beta gave before (the previous code)."""
    from scipy.stats import beta

    for n in (1, 2, 7, 100, 1000, 20000):
        k = np.unique(np.linspace(0, n, 23).round().astype(np.int64))
        for delta in (1e-9, 1e-3, 0.05, 0.5):
            lo, hi = clopper_pearson(k, n, delta)
            with np.errstate(invalid="ignore"):
                want_lo = np.where(k > 0, beta.ppf(delta / 2, np.maximum(k, 1), n - k + 1), 0.0)
                want_hi = np.where(k < n, beta.ppf(1 - delta / 2, k + 1, np.maximum(n - k, 1)),
                                   1.0)
            assert np.allclose(lo, want_lo, rtol=1e-12, atol=1e-300), (n, delta)
            assert np.allclose(hi, want_hi, rtol=1e-12, atol=1e-300), (n, delta)


def test_command_turns_numpy_huge_page_advice_off_unless_set():
    """mtimdp_cli/cli/environment.py: set before numpy loads; a user's own value is kept."""
    import os

    import pytest

    if not sys.platform.startswith("linux"):
        pytest.skip("numpy advises huge pages on Linux only")

    code = ("import mtimdp_cli.cli.main, numpy\n"
            "print(int(numpy._core.multiarray._get_madvise_hugepage()))")
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    for value, want in ((None, "0"), ("1", "1")):
        run_env = env if value is None else {**env, "NUMPY_MADVISE_HUGEPAGE": value}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True, env=run_env).stdout
        assert out.strip() == want, value
