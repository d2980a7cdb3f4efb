"""Hostile input, Dask: a --scheduler that is not a scheduler, a scheduler without
workers, a worker or a scheduler killed during a sweep. Every case: a one-line error (exit 2)
within the time-out, the finished tasks' records kept, a summary written.

Every server listens on 127.0.0.1 (an ephemeral port); every wait is bounded.
"""

from __future__ import annotations

import http.server
import json
import os
import signal
import socket
import socketserver
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from mtimdp_cli.cli.main import cli

from .cluster_procs import free_port, spawn, stop, wait_until, worker
from .test_sweep import small_config

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parent.parent


def one_line_error(res) -> str:
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), res.output
    return lines[0]


def sweep_cli(tmp_path: Path, address: str, timeout: str = "1") -> tuple[object, float]:
    cfg = small_config(tmp_path)
    t0 = time.monotonic()
    res = CliRunner(env={"MTIMDP_CONNECT_TIMEOUT": timeout}).invoke(
        cli, ["sweep", str(cfg), "--set", "noise.seed=[1,2]", "--scheduler", address,
              "--out", str(tmp_path / "sw"), "--no-simulate"])
    return res, time.monotonic() - t0


class _Server:
    """A socketserver in a thread on 127.0.0.1:0; handlers wait at most 15 s."""

    def __init__(self, handler: type) -> None:
        self.stop = threading.Event()
        handler.stop = self.stop
        socketserver.ThreadingTCPServer.daemon_threads = True
        self.server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), handler)
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()
        self.address = f"tcp://127.0.0.1:{self.server.server_address[1]}"

    def close(self) -> None:
        self.stop.set()
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(5)


class Silent(socketserver.BaseRequestHandler):
    def handle(self) -> None:
        self.stop.wait(15)  # accepts, never answers


class Http400(socketserver.BaseRequestHandler):
    """Speaks first, as an HTTP server answering a Dask handshake does: 400."""

    def handle(self) -> None:
        self.request.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
        self.stop.wait(2)


@pytest.mark.parametrize("handler", [Silent, Http400], ids=["silent", "http400"])
def test_a_peer_that_is_not_dask_is_one_line(tmp_path, handler):
    server = _Server(handler)
    try:
        res, seconds = sweep_cli(tmp_path, server.address)
    finally:
        server.close()
    line = one_line_error(res)
    assert line.startswith(f"Error: --scheduler {server.address}: "), line
    assert "not a Dask scheduler" in line, line
    assert seconds < 10
    assert not (tmp_path / "sw").exists()


def test_a_real_http_server_is_one_line(tmp_path):
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    httpd.timeout = 5
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    address = f"tcp://127.0.0.1:{httpd.server_address[1]}"
    try:
        res, seconds = sweep_cli(tmp_path, address)
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(5)
    line = one_line_error(res)
    assert line.startswith(f"Error: --scheduler {address}: ") and "Dask" in line, line
    assert seconds < 10


def test_a_scheduler_without_workers_is_one_line(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, host="127.0.0.1", protocol="tcp://",
                      dashboard_address="127.0.0.1:0") as local:
        address = local.scheduler.address
        res, seconds = sweep_cli(tmp_path, address, timeout="0.5")
    line = one_line_error(res)
    assert line == f"Error: no workers at {address} after 3 s", line
    assert seconds < 15


def test_bad_timeout_is_one_line(tmp_path):
    res, _ = sweep_cli(tmp_path, "tcp://127.0.0.1:9", timeout="soon")
    assert "MTIMDP_CONNECT_TIMEOUT" in one_line_error(res)


# ---------------------------------------------------------------------------------------------
# kill -9 during a sweep

def start_sweep(tmp_path: Path, address: str) -> subprocess.Popen:
    cfg = small_config(tmp_path)
    env = dict(os.environ, MTIMDP_CONNECT_TIMEOUT="1")
    return subprocess.Popen([sys.executable, "-m", "mtimdp_cli", "sweep", str(cfg), "--set",
                             "noise.seed=0..3", "--scheduler", address, "--out",
                             str(tmp_path / "sw"), "--no-simulate", "-q"],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def check_lost(tmp_path: Path, sweep: subprocess.Popen, reason: str) -> list[dict]:
    out, err = sweep.communicate(timeout=30)
    assert sweep.returncode == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {reason}"), err
    summary = tmp_path / "sw" / "summary.json"
    assert lines[0].endswith(f"summary -> {summary}"), err
    records = json.loads(summary.read_text())["tasks"]
    assert len(records) == 4
    lost = [r for r in records if r["status"] == "error"]
    assert lost and all(r["message"].startswith(reason) for r in lost), records
    assert all(r["status"] in ("passed", "error") for r in records), records
    assert (tmp_path / "sw" / "summary.csv").exists()
    return records


@pytest.mark.slow
def test_kill_9_of_the_only_worker(tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=0, processes=False, host="127.0.0.1", protocol="tcp://",
                      dashboard_address="127.0.0.1:0") as local:
        address = local.scheduler.address
        w = worker(address)
        sweep = None
        try:
            with Client(local) as client:
                client.wait_for_workers(1, timeout=20)
                sweep = start_sweep(tmp_path, address)
                # the first task's run folder written and its result collected (the scheduler
                # forgot its task): kill the worker during the second
                wait_until(lambda: sweep.poll() is not None or (
                    (tmp_path / "sw" / "seed=0" / "solution.json").exists()
                    and len(local.scheduler.tasks) < 4), 25)
            t0 = time.monotonic()
            os.kill(w.pid, signal.SIGKILL)
            records = check_lost(tmp_path, sweep, f"no workers at {address} after 6 s")
            assert records[0]["status"] == "passed" and records[0]["mean_lower"] is not None
            assert time.monotonic() - t0 < 20
        finally:
            stop(w, *([sweep] if sweep else []))


def test_kill_9_of_the_scheduler(tmp_path):
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    s = spawn("-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
              str(port), "--no-dashboard")
    w = sweep = None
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
            sweep = start_sweep(tmp_path, address)
            wait_until(lambda: any(client.processing().values()) or sweep.poll() is not None, 25)
        t0 = time.monotonic()
        os.kill(s.pid, signal.SIGKILL)
        check_lost(tmp_path, sweep, f"lost the Dask scheduler at {address}")
        assert time.monotonic() - t0 < 20
    finally:
        stop(*[p for p in (sweep, w, s) if p is not None])
