"""The real server: ``uvicorn bilatune.app.main:app`` on loopback, and its graceful shutdown."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    kids = [int(p) for p in out.stdout.split()]
    return kids + [g for k in kids for g in _children(k)]


def test_sigterm_finishes_the_request_in_flight_then_stops() -> None:
    port = _free_port()
    env = {**os.environ, "BILATUNE_WORKERS": "1"}
    cmd = [sys.executable, "-m", "uvicorn", "bilatune.app.main:app", "--host", "127.0.0.1",
           "--port", str(port), "--log-level", "warning"]  # fmt: skip
    server = subprocess.Popen(cmd, cwd=ROOT, env=env)
    base = f"http://127.0.0.1:{port}"
    try:
        t0 = time.monotonic()
        while True:
            assert server.poll() is None, "the server exited"
            try:
                if httpx.get(f"{base}/readyz", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() - t0 < 120, "the server did not get ready"
            time.sleep(0.1)
        r = httpx.post(f"{base}/v1/tune", json={"kc": 2.4}, timeout=30)
        assert r.status_code == 200 and r.json()["status"] == "optimal"
        workers = _children(server.pid)
        assert workers

        out: dict[str, Any] = {}

        def sweep() -> None:
            # af fixed: every kc a new case (with the paper's scaling one solve is reused)
            body = {"kc": {"min": 0.01, "max": 50, "num": 3000}, "scaling": {"af": 6e6}}
            out["r"] = httpx.post(f"{base}/v1/sweep", json=body, timeout=120)

        t = threading.Thread(target=sweep)
        t.start()
        time.sleep(0.5)  # the sweep is being solved (about 2 s)
        server.send_signal(signal.SIGTERM)
        t.join(120)
        assert out["r"].status_code == 200, out["r"].text[:300]
        assert out["r"].json()["count"] == 3000
        # uvicorn re-raises the signal once it has shut down gracefully
        assert server.wait(60) in (0, -signal.SIGTERM)
        for pid in workers:  # the pool went down with it
            t1 = time.monotonic()
            while Path(f"/proc/{pid}").exists() and "Z" not in _state(pid):
                assert time.monotonic() - t1 < 15, f"worker {pid} outlived the server"
                time.sleep(0.05)
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1].split()[0]
    except (FileNotFoundError, IndexError):
        return "Z"
