"""Helpers shared by the test packages: waiting on a condition, a free loopback port."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest

from tests.live import free_port

__all__ = [
    "PAPER_BOX",
    "fig8",
    "free_port",
    "random_plant",
    "timeless",
    "wait_for",
    "while_the_ball_lock_is_held",
]

#: ±20 % on mv, bv, τ1, τ2 and ±2 % on te around the paper's plant (the robust tests' and
#: bench's box).
PAPER_BOX = {
    "mv": (0.32, 0.48),
    "bv": (0.08, 0.12),
    "tau1": (1.35e-3 * 0.8, 1.35e-3 * 1.2),
    "tau2": (0.57e-3 * 0.8, 0.57e-3 * 1.2),
    "te": (0.005 * 0.98, 0.005 * 1.02),
}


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


def timeless(d: Any) -> Any:
    """``d`` without its ``solver`` sections (timings: informative, never the same twice)."""
    if isinstance(d, dict):
        return {k: timeless(v) for k, v in d.items() if k != "solver"}
    if isinstance(d, list):
        return [timeless(v) for v in d]
    return d


def fig8(duration: float) -> dict[str, Any]:
    """The simulate request of the paper's Fig. 8 (DFF, kc 2.4 N/m), ``duration`` (s) long."""
    return {
        "kc": 2.4,
        "scheme": "dff",
        "scaling": {"af": 1.2e5, "ad": 5e4},
        "experiment": {"duration": duration, "interaction": {"pull_off": 1.08e-6}},
    }


def random_plant(rng: Any) -> Any:
    """A ``models.Plant`` of random mass (0.1-1 kg), friction (0.02-0.5 N·s/m) and sampling
    period (1-10 ms), drawn from the numpy Generator ``rng`` in that order."""
    from bilatune import models

    return models.Plant(
        mv=float(rng.uniform(0.1, 1.0)),
        bv=float(rng.uniform(0.02, 0.5)),
        te=float(rng.uniform(1e-3, 1e-2)),
    )


def while_the_ball_lock_is_held(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)`` in a thread while another thread holds the ball precision's
    lock (``models._precision``, as a long robust certificate would); its result, or a
    TimeoutError after 60 s (it waited for the lock)."""
    from bilatune.models._precision import ball_precision

    holding, release = threading.Event(), threading.Event()

    def hold() -> None:
        with ball_precision(53):
            holding.set()
            release.wait(120)

    holder = threading.Thread(target=hold)
    holder.start()
    try:
        assert holding.wait(60)
        with ThreadPoolExecutor(1) as pool:
            job = pool.submit(fn, *args, **kwargs)
            try:
                return job.result(timeout=60)
            finally:
                release.set()
    finally:
        release.set()
        holder.join()
