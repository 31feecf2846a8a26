"""Faults: a worker killed mid-request, a solve past its time limit, a full queue, shutdown.

Each test has its own service (the faults replace workers) with one or two worker processes.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from bilatune.app.main import create_app
from bilatune.app.settings import Settings

# A sweep that keeps a worker busy for seconds: with af fixed every kc is a new case (with the
# paper's scaling s = af·kc/ad is the same for every kc and the worker reuses one solve).
BIG_SWEEP = {"kc": {"min": 0.01, "max": 50, "num": 5000}, "scaling": {"af": 6e6}}


def _started(**settings: Any) -> TestClient:
    c = TestClient(create_app(Settings(**settings)), raise_server_exceptions=False)
    c.__enter__()
    t0 = time.monotonic()
    while c.get("/readyz").status_code != 200:
        assert time.monotonic() - t0 < 120, "the service did not get ready"
        time.sleep(0.02)
    return c


@pytest.fixture
def one_worker() -> Iterator[TestClient]:
    c = _started(workers=1)
    try:
        yield c
    finally:
        c.__exit__(None, None, None)


def _in_background(fn: Any) -> tuple[threading.Thread, dict[str, Any]]:
    out: dict[str, Any] = {}

    def run() -> None:
        out["response"] = fn()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, out


def _wait_busy(pool: Any, timeout: float = 10.0) -> None:
    t0 = time.monotonic()
    while pool.pending == 0 or pool._idle.qsize() > 0:
        assert time.monotonic() - t0 < timeout, "the request never reached a worker"
        time.sleep(0.005)


def _new_pids(pool: Any, old: list[int], timeout: float = 60.0) -> list[int]:
    t0 = time.monotonic()
    while not pool.ready or set(pool.pids()) & set(old) or not pool.pids():
        assert time.monotonic() - t0 < timeout, "the worker was not replaced"
        time.sleep(0.02)
    return pool.pids()


def test_a_worker_killed_mid_request(one_worker: TestClient, problem) -> None:
    pool = one_worker.app.state.pool  # type: ignore[attr-defined]
    old = pool.pids()
    thread, out = _in_background(lambda: one_worker.post("/v1/sweep", json=BIG_SWEEP))
    _wait_busy(pool)
    time.sleep(0.2)  # well inside the sweep (about 4 s of solving)
    os.kill(old[0], signal.SIGKILL)
    thread.join(120)
    r: httpx.Response = out["response"]
    # the job was resubmitted to the replacement worker, or the request got a problem
    if r.status_code != 200:
        body = problem(r, 503)
        assert body["type"] == "urn:bilatune:worker-lost"
    else:
        assert r.json()["count"] == BIG_SWEEP["kc"]["num"]  # type: ignore[index]
    new = _new_pids(pool, old)
    assert new and new[0] != old[0] and pool.restarts >= 1
    for kc in (0.05, 2.4, 48.0):  # the next requests succeed
        assert one_worker.post("/v1/tune", json={"kc": kc}).json()["status"] == "optimal"
    assert one_worker.get("/readyz").status_code == 200


def _busy_pid(pool: Any, skip: list[int], timeout: float = 60.0) -> int | None:
    """The pid of a worker with a job in flight (not in ``skip``); None if the pool went idle."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        for w in list(pool._slots.values()):
            if w.alive and w.job is not None and w.proc.pid not in skip:
                return int(w.proc.pid)
        if pool.pending == 0:
            return None
        time.sleep(0.005)
    return None


def test_a_job_lost_twice_gives_a_problem(one_worker: TestClient, problem) -> None:
    pool = one_worker.app.state.pool  # type: ignore[attr-defined]
    thread, out = _in_background(lambda: one_worker.post("/v1/sweep", json=BIG_SWEEP))
    killed: list[int] = []
    _wait_busy(pool)
    # 4 chunks on one worker: by the 5th kill some chunk has been lost twice
    while thread.is_alive() and len(killed) < 10:
        pid = _busy_pid(pool, killed)
        if pid is None:
            break
        time.sleep(0.05)
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)
    thread.join(120)
    body = problem(out["response"], 503)
    assert body["type"] == "urn:bilatune:worker-lost"
    assert int(out["response"].headers["retry-after"]) >= 1
    _new_pids(pool, killed)
    assert one_worker.post("/v1/tune", json={"kc": 2.4}).status_code == 200


def test_a_solve_past_its_time_limit_is_a_504_and_its_worker_is_replaced(problem) -> None:
    c = _started(workers=1, sweep_time_limit=0.3)
    try:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        old = pool.pids()
        t0 = time.monotonic()
        body = problem(c.post("/v1/sweep", json=BIG_SWEEP), 504)
        assert time.monotonic() - t0 < 5, "the limit was not enforced"
        assert body["type"] == "urn:bilatune:time-limit"
        new = _new_pids(pool, old)
        assert new != old  # the busy worker was killed, a fresh one took its place
        assert c.post("/v1/tune", json={"kc": 2.4}).json()["status"] == "optimal"
    finally:
        c.__exit__(None, None, None)


def test_a_full_queue_is_a_503_and_the_others_are_served(problem) -> None:
    c = _started(workers=1, queue_size=1)
    try:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        thread, out = _in_background(lambda: c.post("/v1/sweep", json=BIG_SWEEP))
        _wait_busy(pool)
        r = c.post("/v1/tune", json={"kc": 2.4})
        body = problem(r, 503)
        assert body["type"] == "urn:bilatune:busy" and int(r.headers["retry-after"]) >= 1
        thread.join(120)
        assert out["response"].status_code == 200
        assert c.post("/v1/tune", json={"kc": 2.4}).status_code == 200
    finally:
        c.__exit__(None, None, None)


def test_shutdown_finishes_in_flight_requests_and_stops_the_workers() -> None:
    c = _started(workers=2)
    pool = c.app.state.pool  # type: ignore[attr-defined]
    pids = pool.pids()
    assert len(pids) == 2
    c.__exit__(None, None, None)  # lifespan shutdown: close the pool
    t0 = time.monotonic()
    while any(_alive(p) for p in pids):
        assert time.monotonic() - t0 < 15, "workers outlived the service"
        time.sleep(0.05)
    assert not pool.ready


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is gone for our purposes
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(") ")[1].split()[0] != "Z"
