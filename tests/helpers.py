"""Helpers shared by the test packages: waiting on a condition, a free loopback port."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from typing import Any

import pytest


def wait_for(condition: Callable[[], Any], timeout: float = 60.0, what: str = "it") -> Any:
    """Poll ``condition`` until it returns a true value (returned); fail after ``timeout``."""
    t0 = time.monotonic()
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() - t0 > timeout:
            pytest.fail(f"{what} did not happen within {timeout:g} s")
        time.sleep(0.01)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def timeless(d: Any) -> Any:
    """``d`` without its ``solver`` sections (timings: informative, never the same twice)."""
    if isinstance(d, dict):
        return {k: timeless(v) for k, v in d.items() if k != "solver"}
    if isinstance(d, list):
        return [timeless(v) for v in d]
    return d
