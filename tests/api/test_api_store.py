"""The job store under faults: another process holding its lock, a corrupt file, a data
directory that cannot be made, a size cap; space handed back on DELETE; results read a
page at a time off the event loop; a job's items equal to the synchronous sweep's.

Faults are forced, not raced: a second process takes the store's write lock
(``BEGIN EXCLUSIVE``) and holds it until the test lets go.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import os
import tempfile
import threading
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from bilatune.app.jobs import plan
from bilatune.app.routes.sweeps import stream_results
from bilatune.app.store import FILE_NAME, STATES, JobStore, StoreBusyError
from bilatune.solver.options import kc_values

from ._locks import locked
from .conftest import running, started, wait_for

#: A job of new cases (af fixed), a second or so of solving.
JOB = {"kc": {"min": 0.02, "max": 45, "num": 2000}, "scaling": {"af": 6e6}}


def _job(c: TestClient, body: dict[str, Any]) -> dict[str, Any]:
    r = c.post("/v1/sweeps", json=body)
    assert r.status_code == 202, r.text
    out: dict[str, Any] = r.json()
    return out


def _done(c: TestClient, job_id: str, timeout: float = 120) -> dict[str, Any]:
    out: dict[str, Any] = wait_for(
        lambda: (s := c.get(f"/v1/sweeps/{job_id}").json())["status"] == "done" and s,
        timeout,
        f"job {job_id}",
    )
    return out


def _files(data: Path) -> int:
    """Bytes of the store on disk (the database and its write-ahead log)."""
    return sum(
        (data / (FILE_NAME + suffix)).stat().st_size
        for suffix in ("", "-wal")
        if (data / (FILE_NAME + suffix)).exists()
    )


def test_a_locked_store_gives_503_and_never_holds_up_a_tune(problem) -> None:
    data = Path(tempfile.mkdtemp(prefix="bilatune-lock-"))
    with running(workers=1, data_dir=str(data), store_busy_timeout=3.0) as c:
        before = _job(c, {"kc": [2.4]})
        _done(c, before["id"])
        with locked(data / FILE_NAME):
            out: dict[str, Any] = {}
            post = threading.Thread(
                target=lambda: out.update(r=c.post("/v1/sweeps", json={"kc": [2.4]}))
            )
            post.start()
            jobs = c.app.state.jobs  # type: ignore[attr-defined]
            # the POST is waiting on the lock (in the store's thread, not on the event loop)
            wait_for(lambda: jobs.store.writes_pending == 1, what="the POST's wait on the lock")
            for kc in (0.3, 1.7, 9.1):
                r = c.post("/v1/tune", json={"kc": kc, "scaling": {"af": 6e6}})
                assert r.status_code == 200 and r.json()["status"] == "optimal"
            # a read is served while the write lock is held (WAL)
            assert c.get(f"/v1/sweeps/{before['id']}").json()["status"] == "done"
            assert post.is_alive(), "the tunes waited on the store"
            post.join(60)
            body = problem(out["r"], 503)
            assert body["type"] == "urn:bilatune:store-busy"
            assert int(out["r"].headers["retry-after"]) >= 1
            assert "locked" in body["detail"]
        # the lock gone, the store serves again
        _done(c, _job(c, {"kc": [2.4]})["id"])


def test_a_running_job_waits_out_a_lock_and_finishes() -> None:
    data = Path(tempfile.mkdtemp(prefix="bilatune-lockjob-"))
    with running(workers=1, data_dir=str(data), store_busy_timeout=0.2) as c:
        job = _job(c, {**JOB, "kc": {**JOB["kc"], "num": 4000}})
        wait_for(lambda: c.get(f"/v1/sweeps/{job['id']}").json()["progress"]["done"] > 0)
        jobs = c.app.state.jobs  # type: ignore[attr-defined]
        with locked(data / FILE_NAME):
            stuck = c.get(f"/v1/sweeps/{job['id']}").json()["progress"]["done"]
            # its solved chunk waits to be stored (busy timeouts pass, the write is retried)
            wait_for(lambda: jobs.store_waits >= 2, what="a chunk waiting for the lock")
            assert c.get(f"/v1/sweeps/{job['id']}").json()["progress"]["done"] == stuck
        status = _done(c, job["id"])
        assert status["progress"]["done"] == 4000 and status["message"] is None
        items = c.get(f"/v1/sweeps/{job['id']}/results").text.splitlines()
        assert len(items) == 4000


def test_a_corrupt_store_is_moved_aside_and_a_fresh_one_started() -> None:
    data = Path(tempfile.mkdtemp(prefix="bilatune-corrupt-"))
    garbage = b"this is not an SQLite header" + os.urandom(4000)
    (data / FILE_NAME).write_bytes(garbage)
    with running(workers=1, data_dir=str(data)) as c:
        ready = c.get("/readyz").json()
        assert ready["jobs"] == "ok"
        aside = list(data.glob(FILE_NAME + ".corrupt-*"))
        assert len(aside) == 1 and aside[0].read_bytes() == garbage  # kept for forensics
        job = _job(c, {"kc": [0.5, 2.4]})
        assert _done(c, job["id"])["summary"]["optimal"] == 2
        assert c.post("/v1/tune", json={"kc": 2.4}).status_code == 200


def test_without_a_store_only_the_jobs_routes_are_down(problem) -> None:
    blocker = Path(tempfile.mkdtemp(prefix="bilatune-nostore-")) / "a-file"
    blocker.write_text("a file where the data directory's parent should be")
    with running(workers=1, data_dir=str(blocker / "data")) as c:
        assert c.post("/v1/tune", json={"kc": 2.4}).json()["status"] == "optimal"
        assert (
            c.post(
                "/v1/analyze", json={"kc": 2.4, "gains": {"kfp": 100, "bfp": 2, "gn": 30}}
            ).status_code
            == 200
        )
        ready = c.get("/readyz")
        assert (
            ready.status_code == 200 and "cannot create the data directory" in ready.json()["jobs"]
        )
        for r in (
            c.post("/v1/sweeps", json={"kc": [2.4]}),
            c.get("/v1/sweeps/abc"),
            c.get("/v1/sweeps/abc/results"),
            c.post("/v1/sweeps/abc/cancel"),
            c.delete("/v1/sweeps/abc"),
        ):
            body = problem(r, 503)
            assert body["type"] == "urn:bilatune:store-unavailable"
            assert "cannot create the data directory" in body["detail"]
            assert int(r.headers["retry-after"]) >= 1
        assert "bilatune_job_store_up 0.0" in c.get("/metrics").text


def test_delete_hands_the_space_back() -> None:
    data = Path(tempfile.mkdtemp(prefix="bilatune-space-"))
    with running(workers=1, data_dir=str(data)) as c:
        ids = []
        for lo in (0.02, 0.03, 0.04):  # distinct cases: each job is solved
            job = _job(c, {**JOB, "kc": {**JOB["kc"], "min": lo}})
            ids.append(job["id"])
        for job_id in ids:
            _done(c, job_id)
        full = _files(data)
        assert full > 6_000_000  # 6,000 items
        for job_id in ids:
            assert c.delete(f"/v1/sweeps/{job_id}").status_code == 204
        assert _files(data) < full / 4, (full, _files(data))


def test_a_job_beyond_the_size_cap_is_a_507(problem) -> None:
    with running(workers=1, max_store_mb=1.0) as c:
        body = problem(c.post("/v1/sweeps", json=JOB), 507)  # 2,000 items: ~9 MB
        assert body["type"] == "urn:bilatune:store-full" and "MAX_STORE_MB" in body["detail"]
        assert _done(c, _job(c, {"kc": [2.4, 4.8]})["id"])  # a small one fits


def test_results_are_read_a_page_at_a_time_off_the_event_loop(tmp_path: Path) -> None:
    """The download of an unread result must not be built whole in one turn of the loop:
    each piece is one page, and the loop runs between two pieces."""

    async def main() -> None:
        store = JobStore(tmp_path)
        assert await store.open()
        row = await store.create("j", "c", "{}", 1000, json.dumps(["kc", "status"]))
        item = b'{"kc":1.0,"status":"optimal","pad":"' + b"x" * 900 + b'"}'
        for lo in range(0, 1000, 100):
            idx = list(range(lo, lo + 100))
            await store.add_items("j", idx, [item] * 100, ["1.0,optimal\r\n"] * 100, {}, 0.0)
        ticks = 0

        async def ticker() -> None:
            nonlocal ticks
            while True:
                ticks += 1
                await asyncio.sleep(0)

        t = asyncio.get_running_loop().create_task(ticker())
        seen: list[int] = []
        sizes: list[int] = []
        async for piece in stream_results(store, row, "ndjson", page=64):
            seen.append(ticks)
            sizes.append(len(piece))
        t.cancel()
        assert sum(sizes) == 1000 * (len(item) + 1)
        assert max(sizes) <= 64 * (len(item) + 1)
        assert all(b > a for a, b in itertools.pairwise(seen))  # the loop ran
        csv = [p async for p in stream_results(store, row, "csv", page=64)]
        assert csv[0] == b"kc,status\r\n" and b"".join(csv).count(b"\r\n") == 1001
        await store.close()

    asyncio.run(main())


def test_store_basics_states_and_a_busy_error(tmp_path: Path) -> None:
    async def main() -> None:
        store = JobStore(tmp_path, busy_timeout=0.1)
        assert await store.open()
        assert set(await store.counts()) == set(STATES)
        await store.create("a", "c", "{}", 3, "[]", owner="lab-a")
        row = await store.get("a")
        assert row is not None and row.owner == "lab-a" and row.status == "queued"
        with locked(tmp_path / FILE_NAME):
            with pytest.raises(StoreBusyError):
                await store.set_status("a", "running")
            assert (await store.get("a")) == row  # reads go on
        await store.set_status("a", "interrupted", message="stopped")
        await store.set_status("a", "done")  # a message belongs to its status
        row = await store.get("a")
        assert row is not None and row.message is None and row.finished is not None
        assert await store.delete("a") and not await store.delete("a")
        await store.close()

    asyncio.run(main())


def test_a_plan_is_whole_batches_of_the_sweeps_grid() -> None:
    assert plan(list(range(10)), 4, 2) == [[0, 1, 2, 3, 4, 5, 6, 7], [8, 9]]
    # resumed: what is missing, still on the grid from the first kc
    assert plan([4, 5, 6, 7, 12, 13], 4, 1) == [[4, 5, 6, 7], [12, 13]]
    assert plan([], 4, 3) == []


#: New cases where chunks of 192 and of 64 gave different `solver` fields (path or Newton)
#: on 16 of the first 384 items: the job's items differed from the synchronous sweep's.
BIT_KC = kc_values({"min": 0.01, "max": 50, "num": 2000})[:384]


def _items(lines: list[str]) -> list[dict[str, Any]]:
    out = []
    for line in lines:
        d = json.loads(line)
        d["solver"].pop("time_ms")
        out.append(d)
    return out


def test_a_jobs_items_are_the_synchronous_sweeps_bit_for_bit(client: TestClient) -> None:
    """Two causes, both reproduced: the job's chunks (192) were batched otherwise than the
    synchronous sweep's (64), and cases the worker had solved before (single tunes here)
    were taken out of its batches, which moved the path's anchors."""
    body = {"kc": BIT_KC, "scaling": {"af": 6e6}}
    for i in (1, 48, 49, 200):  # the job's worker has these in its memo
        assert client.post("/v1/tune", json={"kc": BIT_KC[i], "scaling": {"af": 6e6}}).is_success
    job = _job(client, body)
    _done(client, job["id"])
    items = _items(client.get(f"/v1/sweeps/{job['id']}/results").text.splitlines())
    other = started(workers=1)  # a fresh worker: nothing of the job's in its memo
    try:
        sync = other.post("/v1/sweep", json=body).json()["results"]
    finally:
        other.__exit__(None, None, None)
    reference = _items([json.dumps(r) for r in sync])
    assert len(items) == len(reference) == 384
    differ = [i for i, (a, b) in enumerate(zip(items, reference, strict=True)) if a != b]
    assert differ == []


def test_a_store_of_an_earlier_version_is_converted_in_place(tmp_path: Path) -> None:
    """A file without auto_vacuum and without the owner column keeps its jobs, and gives
    deleted space back afterwards."""
    import sqlite3

    old = sqlite3.connect(tmp_path / FILE_NAME, isolation_level=None)
    old.execute("PRAGMA journal_mode=WAL")
    old.executescript(
        "CREATE TABLE jobs (id TEXT PRIMARY KEY, client TEXT NOT NULL, status TEXT NOT NULL, "
        "request TEXT NOT NULL, total INTEGER NOT NULL, done INTEGER NOT NULL DEFAULT 0, "
        "optimal INTEGER NOT NULL DEFAULT 0, infeasible INTEGER NOT NULL DEFAULT 0, "
        "error INTEGER NOT NULL DEFAULT 0, created REAL NOT NULL, started REAL, finished REAL, "
        "elapsed REAL NOT NULL DEFAULT 0, message TEXT, columns TEXT NOT NULL);"
        "INSERT INTO jobs (id, client, status, request, total, created, columns) "
        "VALUES ('old', 'c', 'done', '{}', 1, 0, '[]');"
    )
    old.close()

    async def main() -> None:
        store = JobStore(tmp_path)
        assert await store.open() and store.moved_aside is None
        row = await store.get("old")
        assert row is not None and row.status == "done" and row.owner is None
        await store.close()

    asyncio.run(main())
    check = sqlite3.connect(tmp_path / FILE_NAME)
    assert check.execute("PRAGMA auto_vacuum").fetchone()[0] == 2  # incremental
    check.close()


def test_a_cancel_under_a_lock_is_a_503_and_holds_once_the_lock_is_gone(problem) -> None:
    data = Path(tempfile.mkdtemp(prefix="bilatune-lockcancel-"))
    with running(workers=1, data_dir=str(data), store_busy_timeout=0.2) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        job = _job(c, {**JOB, "kc": {**JOB["kc"], "num": 10000}})
        wait_for(lambda: c.get(f"/v1/sweeps/{job['id']}").json()["progress"]["done"] > 0)
        with locked(data / FILE_NAME):
            body = problem(c.post(f"/v1/sweeps/{job['id']}/cancel"), 503)
            assert body["type"] == "urn:bilatune:store-busy"
            wait_for(lambda: not pool.in_flight(), what="the chunks' stop")  # stopped anyway
        r = c.post(f"/v1/sweeps/{job['id']}/cancel")
        assert r.status_code == 200 and r.json()["status"] == "cancelled"
        assert c.get(f"/v1/sweeps/{job['id']}").json()["status"] == "cancelled"


def test_retention_hands_the_space_back(tmp_path: Path) -> None:
    async def main() -> None:
        store = JobStore(tmp_path)
        assert await store.open()
        for j in ("a", "b"):
            await store.create(j, "c", "{}", 2000, "[]")
            for lo in range(0, 2000, 200):
                idx = list(range(lo, lo + 200))
                await store.add_items(j, idx, [b"x" * 2000] * 200, ["y" * 500] * 200, {}, 0.0)
            await store.set_status(j, "done")
        full = _files(tmp_path)
        assert full > 8_000_000
        assert await store.expire(before=0.0) == 0  # finished after the epoch: kept
        assert await store.expire(before=float("inf")) == 2
        assert await store.get("a") is None and await store.size() < 100_000
        assert _files(tmp_path) < full / 10
        await store.close()

    asyncio.run(main())
