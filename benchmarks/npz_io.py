"""Build, save and load ``abstraction.npz`` at 200x200 in one process: ``python -m
benchmarks.npz_io OUT.npz`` prints one JSON object (the ``npz_200`` case runs it twice, with
numpy's huge-page advice off, as the ``mtimdp`` command sets it, and on, numpy's default)."""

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


def main(out: Path) -> dict:
    base = load_config(CONFIGS / "example1.yaml")  # the `growth` case at 200x200
    goal = np.array([[[-12.5, -12.5], [12.5, -11.5]]])
    cfg = base.replace(domain_lower=np.array([-12.5, -12.5]),
                       domain_upper=np.array([12.5, 12.5]), goal=goal, singletons=True,
                       max_per_cell=8, cells=(200, 200))
    samples = noise_samples(cfg.noise, cfg.ndim)
    t0 = time.perf_counter()
    m = build_abstraction(cfg, "mtp", samples=samples).imdp
    t1 = time.perf_counter()
    m.save(out)
    t2 = time.perf_counter()
    del m
    t3 = time.perf_counter()
    arrays = read_npz(out)  # the file read and verified (checksum), no model checks
    t4 = time.perf_counter()
    del arrays
    t5 = time.perf_counter()
    back = IMDP.load(out)  # read + verify + every invariant, as `mtimdp solve RUN` does
    t6 = time.perf_counter()
    build, save, load = t1 - t0, t2 - t1, t6 - t5
    return {"build_s": round(build, 3), "save_s": round(save, 3), "load_s": round(load, 3),
            "read_verify_s": round(t4 - t3, 3), "checks_s": round(load - (t4 - t3), 3),
            "save_percent_of_build": round(100 * save / build, 1),
            "load_percent_of_build": round(100 * load / build, 1),
            "file_mb": round(out.stat().st_size / 1e6), "pooled_entries": len(back.cols),
            "sub_rows": len(back.sub_rows), "peak_mb": round(peak_mb(), 1)}


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]))))
