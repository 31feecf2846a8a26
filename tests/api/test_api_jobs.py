"""Sweeps as jobs: 202 + Location, status and progress, results as NDJSON or CSV, DELETE,
the store across a restart, retention, and fair scheduling beside short requests."""

from __future__ import annotations

import csv
import io
import json
import tempfile
from typing import Any
from unittest.mock import ANY

import pytest
from fastapi.testclient import TestClient

from bilatune.app.workers import FairQueue

from .conftest import running, started, wait_for

#: New cases (af fixed): the engine solves each (no memo hits), seconds of work in all.
LONG = {"kc": {"min": 0.01, "max": 50, "num": 10000}, "scaling": {"af": 6e6}}
SMALL = {"kc": {"min": 0.05, "max": 48, "num": 120, "spacing": "log"}, "scaling": {"af": 6e6}}


def _job(c: TestClient, body: dict[str, Any], **headers: str) -> dict[str, Any]:
    r = c.post("/v1/sweeps", json=body, headers=headers)
    assert r.status_code == 202, r.text
    job: dict[str, Any] = r.json()
    assert r.headers["location"] == f"/v1/sweeps/{job['id']}" == job["links"]["self"]
    return job


def _status(c: TestClient, job_id: str, **headers: str) -> dict[str, Any]:
    r = c.get(f"/v1/sweeps/{job_id}", headers=headers)
    assert r.status_code == 200, r.text
    out: dict[str, Any] = r.json()
    return out


def _until(
    c: TestClient, job_id: str, *states: str, timeout: float = 120, **headers: str
) -> dict[str, Any]:
    out: dict[str, Any] = wait_for(
        lambda: (s := _status(c, job_id, **headers))["status"] in states and s,
        timeout,
        f"job {job_id} reaching {states}",
    )
    return out


def _answer(item: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in item.items() if k != "solver"}


def _ndjson(c: TestClient, job_id: str) -> list[dict[str, Any]]:
    r = c.get(f"/v1/sweeps/{job_id}/results")
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/x-ndjson")
    return [json.loads(line) for line in r.text.splitlines()]


def test_a_job_runs_and_its_results_equal_the_synchronous_sweep(client: TestClient) -> None:
    job = _job(client, SMALL)
    assert job["status"] in ("queued", "running") and job["progress"]["total"] == 120
    done = _until(client, job["id"], "done")
    assert done["progress"] == {**done["progress"], "done": 120, "total": 120, "estimate": 0.0}
    assert done["summary"]["optimal"] + done["summary"]["infeasible"] == 120
    items = _ndjson(client, job["id"])
    sync = client.post("/v1/sweep", json=SMALL).json()
    assert sync["count"] == len(items) == 120
    # item for item, in input order; `solver` says how it was computed (here: the sweep's
    # second time, from the worker's memo), not what
    assert [_answer(it) for it in items] == [_answer(it) for it in sync["results"]]


def test_results_as_csv_and_unacceptable_types(client: TestClient, problem) -> None:
    job = _job(client, {"kc": [0.05, 2.4, 48.0]})
    _until(client, job["id"], "done")
    r = client.get(f"/v1/sweeps/{job['id']}/results", headers={"Accept": "text/csv"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert [float(row["kc"]) for row in rows] == [0.05, 2.4, 48.0]
    assert all(row["status"] == "optimal" and float(row["gains.kfp"]) > 0 for row in rows)
    r = client.get(f"/v1/sweeps/{job['id']}/results", headers={"Accept": "image/png"})
    problem(r, 406)
    r = client.get(
        f"/v1/sweeps/{job['id']}/results", headers={"Accept": "application/x-ndjson;q=0, */*"}
    )
    assert r.headers["content-type"].startswith("text/csv")


def test_unknown_jobs_and_bad_requests(client: TestClient, problem) -> None:
    body = problem(client.get("/v1/sweeps/nope"), 404)
    assert body["type"] == "urn:bilatune:not-found"
    problem(client.get("/v1/sweeps/nope/results"), 404)
    problem(client.delete("/v1/sweeps/nope"), 404)
    body = problem(client.post("/v1/sweeps", json={"kc": [2.4], "band": {"w_max": 700.0}}), 422)
    assert body["errors"][0]["field"] == "band.w_max"
    body = problem(client.post("/v1/sweeps", json={"kc": []}), 422)
    assert body["errors"][0]["field"] == "kc"


def test_cancel_stops_a_running_job_frees_the_worker_and_keeps_the_record(
    client: TestClient,
) -> None:
    pool = client.app.state.pool  # type: ignore[attr-defined]
    job = _job(client, LONG)
    assert job["links"]["cancel"] == f"/v1/sweeps/{job['id']}/cancel"
    wait_for(lambda: _status(client, job["id"])["progress"]["done"] > 0, what="progress")
    r = client.post(job["links"]["cancel"])
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    wait_for(lambda: not pool.in_flight(), what="the chunk's stop")
    assert pool.restarts == 0  # stopped between steps, not killed
    status = _status(client, job["id"])
    assert status["status"] == "cancelled" and 0 < status["progress"]["done"] < 10000
    assert len(_ndjson(client, job["id"])) == status["progress"]["done"]  # whole chunks only
    assert client.post("/v1/tune", json={"kc": 2.4}).status_code == 200
    again = client.post(job["links"]["cancel"])  # a stopped job is left as it is
    assert again.status_code == 200 and again.json() == {**status, "progress": ANY}
    assert client.delete(f"/v1/sweeps/{job['id']}").status_code == 204
    assert client.get(f"/v1/sweeps/{job['id']}").status_code == 404


def test_delete_removes_a_job_cancelling_it_first(client: TestClient, problem) -> None:
    """DELETE means remove: a running job is cancelled (its worker freed), then it and its
    results are gone (404), where it used to stay readable as "cancelled"."""
    pool = client.app.state.pool  # type: ignore[attr-defined]
    job = _job(client, LONG)
    wait_for(lambda: _status(client, job["id"])["progress"]["done"] > 0, what="progress")
    r = client.delete(f"/v1/sweeps/{job['id']}")
    assert r.status_code == 204 and r.content == b""
    wait_for(lambda: not pool.in_flight(), what="the chunk's stop")
    problem(client.get(f"/v1/sweeps/{job['id']}"), 404)
    problem(client.get(f"/v1/sweeps/{job['id']}/results"), 404)
    problem(client.post(f"/v1/sweeps/{job['id']}/cancel"), 404)
    problem(client.delete(f"/v1/sweeps/{job['id']}"), 404)
    # a finished job too
    done = _job(client, {"kc": [2.4]})
    _until(client, done["id"], "done")
    assert client.delete(f"/v1/sweeps/{done['id']}").status_code == 204
    problem(client.get(f"/v1/sweeps/{done['id']}"), 404)


@pytest.mark.parametrize("resume", [False, True])
def test_a_job_survives_a_restart(resume: bool) -> None:
    data = tempfile.mkdtemp(prefix="bilatune-restart-")
    c = started(workers=1, data_dir=data)
    try:
        job = _job(c, LONG)
        wait_for(lambda: _status(c, job["id"])["progress"]["done"] >= 100, what="progress")
        before = _ndjson(c, job["id"])  # what was finished before the restart
    finally:
        c.__exit__(None, None, None)  # shutdown while it runs
    with running(workers=1, data_dir=data, resume_jobs=resume) as c:
        if resume:
            status = _until(c, job["id"], "done", timeout=240)
            assert status["progress"]["done"] == 10000
            assert status["message"] is None  # not "it resumes at the next start" any more
        else:
            status = _status(c, job["id"])
            assert status["status"] == "interrupted" and "stopped" in status["message"]
            assert len(before) <= status["progress"]["done"] < 10000
        items = _ndjson(c, job["id"])
        assert len(items) == status["progress"]["done"]  # whole chunks, nothing half-written
        assert items[: len(before)] == before  # still readable, unchanged
        kc = [it["kc"] for it in items]
        assert kc == sorted(kc) and kc[0] == 0.01


def test_finished_jobs_expire_after_the_retention_time() -> None:
    with running(workers=1, job_retention=0.3) as c:
        job = _job(c, {"kc": [2.4]})
        wait_for(lambda: c.get(f"/v1/sweeps/{job['id']}").status_code == 404, what="expiry")


def test_short_requests_are_served_while_a_job_holds_its_share() -> None:
    with running(workers=2) as c:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        assert pool.bulk_slots == 1
        job = _job(c, LONG)
        wait_for(lambda: "bulk" in pool.in_flight().values(), what="the job's chunk")
        for i in range(40):  # new cases, one after the other, while the job runs
            r = c.post("/v1/tune", json={"kc": 0.1 + i * 0.7, "scaling": {"af": 6e6}})
            assert r.status_code == 200
            assert pool.busy["bulk"] <= pool.bulk_slots
        assert _status(c, job["id"])["status"] == "running"
        c.post(f"/v1/sweeps/{job['id']}/cancel")


def test_round_robin_among_clients() -> None:
    q = FairQueue()
    for item in ("a1", "a2", "a3"):
        q.push("a", item)
    q.push("b", "b1")
    q.push("c", "c1")
    q.push("b", "b2")
    assert [q.pop() for _ in range(len(q))] == ["a1", "b1", "c1", "a2", "b2", "a3"]
    q.push("a", "x")
    q.push("a", "y")
    q.remove("a", "x")
    assert len(q) == 1 and q.pop() == "y"


def test_two_clients_jobs_share_the_bulk_worker() -> None:
    """With one bulk worker, a second client's job runs beside the first one's (its chunks
    alternate with the other's), instead of waiting for it to finish."""
    with running(workers=1) as c:
        a, b = {"X-Client-ID": "lab-a"}, {"X-Client-ID": "lab-b"}
        first = _job(c, LONG, **a)
        wait_for(lambda: _status(c, first["id"], **a)["progress"]["done"] > 0, what="first")
        second = _job(c, SMALL, **b)
        _until(c, second["id"], "done", **b)
        assert _status(c, first["id"], **a)["status"] == "running"  # overtaken, not finished
        c.post(f"/v1/sweeps/{first['id']}/cancel", headers=a)
