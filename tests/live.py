"""A live ``python -m bilatune serve`` on a free loopback port, for the tests and the benches.

Without pytest (the benches import it too): a server that does not get ready raises
``RuntimeError``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import IO, Any

import httpx

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


class LiveServer:
    """``python -m bilatune serve`` on a free loopback port, ready when constructed.

    Parameters
    ----------
    workers : int
        Solver workers (``BILATUNE_WORKERS``).
    data : Path, optional
        The job store's directory; None: a fresh temporary one.
    stderr : file, optional
        Where the server's log goes (None: this process's stderr).
    ready_timeout : float
        Time the server may take to import and warm its solvers (s).
    **env
        More ``BILATUNE_*`` settings (they override the above).
    """

    def __init__(
        self,
        workers: int = 2,
        data: Path | None = None,
        stderr: IO[Any] | None = None,
        ready_timeout: float = 120.0,
        **env: str,
    ) -> None:
        self.port = free_port()
        self.url = self.base = f"http://127.0.0.1:{self.port}"
        self.data = data or Path(tempfile.mkdtemp(prefix="bilatune-live-"))
        full = {
            **os.environ,
            "BILATUNE_WORKERS": str(workers),
            "BILATUNE_DATA_DIR": str(self.data),
            "BILATUNE_LOG_LEVEL": "warning",
            **env,
        }
        cmd = [sys.executable, "-m", "bilatune", "serve", "--port", str(self.port)]
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=full, stderr=stderr)
        t0 = time.monotonic()
        while not self._ready():
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited ({self.proc.returncode})")
            if time.monotonic() - t0 > ready_timeout:
                self.proc.kill()
                raise RuntimeError(f"the server was not ready within {ready_timeout:g} s")
            time.sleep(0.05)

    def _ready(self) -> bool:
        with contextlib.suppress(httpx.TransportError):
            return httpx.get(f"{self.url}/readyz", timeout=2).status_code == 200
        return False

    def stop(self, sig: int = signal.SIGTERM, grace: float = 30.0) -> None:
        """Send ``sig``, wait up to ``grace`` (s) for the exit, then kill."""
        if self.proc.poll() is not None:
            return
        self.proc.send_signal(sig)
        try:
            self.proc.wait(grace)
        except subprocess.TimeoutExpired:  # pragma: no cover - a hung server
            self.proc.kill()
            self.proc.wait(10)
