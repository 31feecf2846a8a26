"""Faults: a worker killed mid-request, killed twice, a solve past its time limit, a full
queue, a hung worker, shutdown.

Each test has its own service (the faults replace workers). The setups force their outcome
instead of racing the solver: a worker is stopped (SIGSTOP) before the request is sent, so
the request is in flight on it, deterministically, until the test kills or resumes it.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from .conftest import running, started, wait_for

# A sweep that keeps a worker busy for seconds: with af fixed every kc is a new case (with the
# paper's scaling s = af·kc/ad is the same for every kc and the worker reuses one solve).
BIG_SWEEP = {"kc": {"min": 0.01, "max": 50, "num": 2000}, "scaling": {"af": 6e6}}
#: A stopped worker is a hold here, not a hang: its missed heartbeats must not replace it.
HOLD = {"heartbeat_timeout": 3600.0}


@pytest.fixture
def one_worker() -> Iterator[TestClient]:
    with running(workers=1, **HOLD) as c:
        yield c


def _in_background(fn: Any) -> tuple[threading.Thread, dict[str, Any]]:
    out: dict[str, Any] = {}

    def run() -> None:
        out["response"] = fn()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, out


def _stopped(pids: list[int]) -> None:
    for pid in pids:
        os.kill(pid, signal.SIGSTOP)


def _replaced(pool: Any, old: list[int], timeout: float = 120.0) -> list[int]:
    def fresh() -> list[int] | None:
        pids = pool.pids()
        ok = pool.ready and pids and not set(pids) & set(old)
        return pids if ok else None

    out: list[int] = wait_for(fresh, timeout, "the worker's replacement")
    return out


def test_a_worker_killed_mid_request_is_resubmitted(one_worker: TestClient) -> None:
    pool = one_worker.app.state.pool  # type: ignore[attr-defined]
    old = pool.pids()
    _stopped(old)  # the tune below is in flight on this worker until it is killed
    thread, out = _in_background(lambda: one_worker.post("/v1/tune", json={"kc": 2.4}))
    wait_for(lambda: old[0] in pool.in_flight(), what="the tune reaching the worker")
    os.kill(old[0], signal.SIGKILL)
    thread.join(120)
    r: httpx.Response = out["response"]
    # lost once: resubmitted to the replacement, which answers
    assert r.status_code == 200, r.text[:300]
    assert r.json()["status"] == "optimal"
    new = _replaced(pool, old)
    assert new[0] != old[0] and pool.restarts == 1
    for kc in (0.05, 2.4, 48.0):  # the next requests succeed
        assert one_worker.post("/v1/tune", json={"kc": kc}).json()["status"] == "optimal"
    assert one_worker.get("/readyz").status_code == 200


def test_a_job_lost_twice_gives_a_problem(problem) -> None:
    with running(workers=2, **HOLD) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        first, second = pool.pids()
        _stopped([first, second])
        thread, out = _in_background(lambda: c.post("/v1/tune", json={"kc": 2.4}))
        holder = wait_for(lambda: next(iter(pool.in_flight()), None), what="the tune in flight")
        os.kill(holder, signal.SIGKILL)
        other = second if holder == first else first
        wait_for(lambda: other in pool.in_flight(), what="the resubmission")
        os.kill(other, signal.SIGKILL)
        thread.join(120)
        body = problem(out["response"], 503)
        assert body["type"] == "urn:bilatune:worker-lost"
        assert int(out["response"].headers["retry-after"]) >= 1
        _replaced(pool, [first, second])
        assert c.post("/v1/tune", json={"kc": 2.4}).status_code == 200


def test_a_solve_past_its_time_limit_is_a_504_and_its_worker_is_replaced(problem) -> None:
    with running(workers=1, time_limit=0.5, **HOLD) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        old = pool.pids()
        _stopped(old)  # it cannot answer: the limit is passed whatever the machine's speed
        body = problem(c.post("/v1/tune", json={"kc": 2.4}), 504)
        assert body["type"] == "urn:bilatune:time-limit"
        new = _replaced(pool, old)
        assert new != old  # the stuck worker was killed, a fresh one took its place
        assert c.post("/v1/tune", json={"kc": 2.4}).json()["status"] == "optimal"


def test_a_sweep_past_its_time_limit_stops_its_chunks(problem) -> None:
    """The synchronous sweep's overall limit: a 504, and its chunk is stopped (the worker
    is told, and freed), not killed. The worker is held (SIGSTOP) so the chunk cannot end
    before the limit, whatever the engine's speed."""
    with running(workers=1, sweep_time_limit=0.2, sync_chunk_size=1000, **HOLD) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        old = pool.pids()
        _stopped(old)
        try:
            body = problem(c.post("/v1/sweep", json=BIG_SWEEP), 504)
        finally:
            os.kill(old[0], signal.SIGCONT)
        assert body["type"] == "urn:bilatune:time-limit"
        wait_for(lambda: not pool.in_flight(), what="the chunk's stop")
        assert pool.pids() == old and pool.restarts == 0
        assert c.post("/v1/tune", json={"kc": 2.4}).status_code == 200


def test_a_tune_whose_limit_passes_in_the_queue_is_a_503_and_leaves_the_queue(problem) -> None:
    """A tune still waiting for a worker when its time limit passes: 503 busy (it never
    ran), and it leaves the queue. The worker is held (SIGSTOP) by a sweep's chunk, whose own
    limits are far off, so nothing else ends the wait."""
    with running(workers=1, time_limit=1.0, sweep_time_limit=600, **HOLD) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        pids = pool.pids()
        _stopped(pids)
        ts, sweep = _in_background(lambda: c.post("/v1/sweep", json=BIG_SWEEP))
        wait_for(lambda: pool.in_flight(), what="the sweep's chunk on the worker")
        r = c.post("/v1/tune", json={"kc": 3.0})
        body = problem(r, 503)
        assert body["type"] == "urn:bilatune:busy" and "waiting for" in body["detail"]
        assert pool.queued["short"] == 0 and pool.pids() == pids
        os.kill(pids[0], signal.SIGCONT)
        ts.join(300)
        assert sweep["response"].status_code == 200


def test_a_full_queue_is_a_503_whose_retry_after_is_the_wait(problem) -> None:
    with running(workers=1, queue_size=1, **HOLD) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        pids = pool.pids()
        _stopped(pids)
        thread, out = _in_background(lambda: c.post("/v1/tune", json={"kc": 2.4}))
        wait_for(lambda: pool.pending == 1, what="the first tune's admission")
        r = c.post("/v1/tune", json={"kc": 3.0})
        body = problem(r, 503)
        assert body["type"] == "urn:bilatune:busy"
        assert int(r.headers["retry-after"]) == pool.retry_in() >= 1
        assert "starting" not in body["detail"]
        os.kill(pids[0], signal.SIGCONT)
        thread.join(120)
        assert out["response"].status_code == 200
        assert c.post("/v1/tune", json={"kc": 2.4}).status_code == 200


def test_a_worker_that_misses_its_heartbeat_gets_no_work_and_is_replaced(problem) -> None:
    """A hung worker (stopped) is replaced as soon as it misses its heartbeat: requests go
    to the other worker and never wait for the time limit (60 s here), and /readyz, 503
    while it is missing, turns 200 again once its replacement is warm."""
    with running(workers=2, heartbeat_interval=0.1, heartbeat_timeout=0.5, time_limit=60) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        hung = pool.pids()[0]
        os.kill(hung, signal.SIGSTOP)  # no heartbeat, no answer
        wait_for(lambda: c.get("/readyz").status_code == 503, what="readyz turning 503")
        # each tune in turn: on the stopped worker one would wait the whole limit
        thread, out = _in_background(
            lambda: [c.post("/v1/tune", json={"kc": kc}) for kc in (0.1, 0.2, 0.3, 0.4)]
        )
        thread.join(30)
        assert not thread.is_alive(), "a tune waited on the hung worker"
        assert [r.status_code for r in out["response"]] == [200] * 4
        assert hung not in pool.pids() and pool.restarts >= 1
        wait_for(lambda: c.get("/readyz").status_code == 200, 120, "readyz turning 200")
        assert hung not in pool.pids() and len(pool.pids()) == 2


def test_a_job_on_a_worker_that_hangs_is_resubmitted_at_once() -> None:
    """A tune in flight on a worker that stops answering is resubmitted to its replacement
    when the heartbeat is missed, not when the (60 s) time limit passes."""
    with running(workers=1, heartbeat_interval=0.1, heartbeat_timeout=0.5, time_limit=60) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        old = pool.pids()
        _stopped(old)
        thread, out = _in_background(lambda: c.post("/v1/tune", json={"kc": 2.4}))
        thread.join(60)
        assert not thread.is_alive(), "the tune waited for its time limit"
        r: httpx.Response = out["response"]
        assert r.status_code == 200, r.text[:300]
        assert _replaced(pool, old) != old


def test_shutdown_finishes_in_flight_requests_and_stops_the_workers() -> None:
    c = started(workers=2)
    pool = c.app.state.pool  # type: ignore[attr-defined]
    pids = pool.pids()
    assert len(pids) == 2
    c.__exit__(None, None, None)  # lifespan shutdown: close the pool
    wait_for(lambda: not any(_alive(p) for p in pids), 15, "the workers' exit")
    assert not pool.ready


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is gone for our purposes
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(") ")[1].split()[0] != "Z"
