"""Build, save and load ``abstraction.npz`` at 200x200 in one process: ``python -m
benchmarks.npz_io OUT.npz`` prints one JSON object. Saving and loading are timed three times
each (medians reported, all runs listed). The ``npz_200`` case runs it twice, with numpy's
huge-page advice off, as the ``mtimdp`` command sets it, and on, numpy's default."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.cases import CONFIGS, peak_mb
from mtimdp_cli.abstraction import build_abstraction
from mtimdp_cli.config import load_config
from mtimdp_cli.imdp import IMDP, read_npz
from mtimdp_cli.noise import noise_samples

REPEATS = 3


def main(out: Path) -> dict:
    base = load_config(CONFIGS / "example1.yaml")  # the `growth` case at 200x200
    goal = np.array([[[-12.5, -12.5], [12.5, -11.5]]])
    cfg = base.replace(domain_lower=np.array([-12.5, -12.5]),
                       domain_upper=np.array([12.5, 12.5]), goal=goal, singletons=True,
                       max_per_cell=8, cells=(200, 200))
    samples = noise_samples(cfg.noise, cfg.ndim)
    t0 = time.perf_counter()
    m = build_abstraction(cfg, "mtp", samples=samples).imdp
    build = time.perf_counter() - t0
    saves, reads, loads = [], [], []
    for _ in range(REPEATS):  # the machine is shared: the median of three, all three shown
        t1 = time.perf_counter()
        m.save(out)
        saves.append(time.perf_counter() - t1)
    del m
    for _ in range(REPEATS):
        t3 = time.perf_counter()
        arrays = read_npz(out)  # the file read and verified (checksum), not decoded
        reads.append(time.perf_counter() - t3)
        del arrays
        t5 = time.perf_counter()
        back = IMDP.load(out)  # read + verify + decode + every invariant, as `mtimdp solve`
        loads.append(time.perf_counter() - t5)
        del back
    save, load, read = (float(np.median(x)) for x in (saves, loads, reads))
    members = read_npz(out)
    return {"build_s": round(build, 3), "save_s": round(save, 3), "load_s": round(load, 3),
            "save_runs_s": [round(x, 3) for x in saves],
            "load_runs_s": [round(x, 3) for x in loads],
            "read_verify_s": round(read, 3), "decode_checks_s": round(load - read, 3),
            "save_percent_of_build": round(100 * save / build, 1),
            "load_percent_of_build": round(100 * load / build, 1),
            "file_mb": round(out.stat().st_size / 1e6),
            "members": {k: f"{v.dtype}[{len(v) if v.ndim else ''}]" for k, v in members.items()},
            "peak_mb": round(peak_mb(), 1)}

if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]))))
