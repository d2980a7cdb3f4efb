"""`mtimdp batch` on a Dask cluster that goes away (kill -9 of the only worker, or of the
scheduler) behaves as `sweep` does: a one-line error (exit 2) within the time-out, the finished
configs' records kept, the summary and the JUnit report written.

Every server listens on 127.0.0.1 (an ephemeral port); every wait is bounded.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from .cluster_procs import free_port, spawn, stop, wait_until, worker

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "configs" / "double_integrator.yaml"
CONFIGS = 4


def write_configs(folder: Path) -> list[Path]:
    """The double integrator, ``CONFIGS`` noise seeds: the first on an 11x11 grid (fast), the
    others on 60x60 (still running when the first has finished)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in range(CONFIGS):
        raw = yaml.safe_load(BASE.read_text())
        raw.pop("expect", None)  # the shipped gate is for the shipped grid
        cells = 11 if seed == 0 else 60
        raw.update(name=f"di{seed}", partition={"cells": [cells, cells]})
        raw["noise"] = {**raw.get("noise", {}), "seed": seed}
        path = folder / f"di{seed}.yaml"
        path.write_text(yaml.safe_dump(raw, sort_keys=False))
        paths.append(path)
    return paths


def start_batch(tmp_path: Path, address: str) -> subprocess.Popen:
    cfgs = write_configs(tmp_path / "c")
    env = dict(os.environ, MTIMDP_CONNECT_TIMEOUT="1")
    return subprocess.Popen([sys.executable, "-m", "mtimdp_cli", "batch", *map(str, cfgs),
                             "--scheduler", address, "--out", str(tmp_path / "b"),
                             "--no-simulate", "-q"],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def one_collected(tmp_path: Path, batch: subprocess.Popen, scheduler) -> bool:
    """A config's run folder written and its result collected by the batch (the scheduler has
    forgotten its task: the batch let go of the future)."""
    return batch.poll() is not None or (any((tmp_path / "b").glob("*/solution.json"))
                                        and len(scheduler.tasks) < CONFIGS)


def check_lost(tmp_path: Path, batch: subprocess.Popen, reason: str) -> list[dict]:
    out, err = batch.communicate(timeout=30)
    assert batch.returncode == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {reason}"), err
    summary = tmp_path / "b" / "summary.json"
    assert lines[0].endswith(f"summary -> {summary}"), err
    records = json.loads(summary.read_text())
    assert len(records) == CONFIGS
    lost = [r for r in records if r["status"] == "error"]
    assert lost and all(r["message"].startswith(reason) for r in lost), records
    assert all(r["status"] in ("passed", "error") for r in records), records
    kept = CONFIGS - len(lost)
    assert f"; {kept} of {CONFIGS} configs finished, " in lines[0], err
    assert (tmp_path / "b" / "summary.csv").exists() and (tmp_path / "b" / "junit.xml").exists()
    return records


def test_kill_9_of_the_only_worker(tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=0, processes=False, host="127.0.0.1", protocol="tcp://",
                      dashboard_address="127.0.0.1:0") as local:
        address = local.scheduler.address
        w = worker(address)
        batch = None
        try:
            with Client(local) as client:
                client.wait_for_workers(1, timeout=20)
                batch = start_batch(tmp_path, address)
                # a first config collected: kill the worker during another
                wait_until(lambda: one_collected(tmp_path, batch, local.scheduler), 40)
            t0 = time.monotonic()
            os.kill(w.pid, signal.SIGKILL)
            records = check_lost(tmp_path, batch, f"no workers at {address} after 6 s")
            passed = [r for r in records if r["status"] == "passed"]
            assert passed and all(r["mean_lower"] is not None for r in passed), records
            assert all((Path(r["out"]) / "solution.json").exists() for r in passed)
            assert time.monotonic() - t0 < 20
        finally:
            stop(w, *([batch] if batch else []))


def test_kill_9_of_the_scheduler(tmp_path):
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    s = spawn("-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
              str(port), "--no-dashboard")
    w = batch = None
    try:
        def up() -> bool:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                    return True
            except OSError:
                return False

        wait_until(up, 20)
        w = worker(address)
        with Client(address, timeout=10) as client:
            client.wait_for_workers(1, timeout=20)
            batch = start_batch(tmp_path, address)
            wait_until(lambda: any(client.processing().values()) or batch.poll() is not None,
                       25)
        t0 = time.monotonic()
        os.kill(s.pid, signal.SIGKILL)
        check_lost(tmp_path, batch, f"lost the Dask scheduler at {address}")
        assert time.monotonic() - t0 < 20
    finally:
        stop(*[p for p in (batch, w, s) if p is not None])
