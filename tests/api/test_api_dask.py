"""BILATUNE_DASK_SCHEDULER: job chunks run on a Dask cluster, not on the local workers."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from .conftest import started, wait_for

distributed = pytest.importorskip("distributed")

SWEEP = {"kc": {"min": 0.05, "max": 48, "num": 150, "spacing": "log"}, "scaling": {"af": 6e6}}


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as c:
        yield c


def test_job_chunks_run_on_the_dask_cluster(cluster: Any) -> None:
    c: TestClient = started(workers=1, dask_scheduler=cluster.scheduler_address, chunk_size=50)
    try:
        pool = c.app.state.pool  # type: ignore[attr-defined]
        jobs = c.app.state.jobs  # type: ignore[attr-defined]
        assert jobs.chunks.name == "dask" and jobs.chunks.slots == 1
        local_jobs = sum(w.jobs for w in pool._slots.values())
        r = c.post("/v1/sweeps", json=SWEEP)
        assert r.status_code == 202
        job_id = r.json()["id"]

        def done() -> dict[str, Any] | None:
            s: dict[str, Any] = c.get(f"/v1/sweeps/{job_id}").json()
            assert s["status"] in ("queued", "running", "done"), s
            return s if s["status"] == "done" else None

        status = wait_for(done, 240, "the Dask job")
        assert status["progress"]["done"] == 150
        assert jobs.chunks_run == 3  # 150 kc in chunks of 50, all on the cluster
        assert sum(w.jobs for w in pool._slots.values()) == local_jobs  # none here
        with distributed.Client(cluster.scheduler_address) as dc:
            assert dc.run(lambda: 1)  # the cluster is the one the test started
        lines = c.get(f"/v1/sweeps/{job_id}/results").text.splitlines()
        assert len(lines) == 150
    finally:
        c.__exit__(None, None, None)
    # the same job on a fresh local worker: the same chunks from the same warm state
    local = started(workers=1, chunk_size=50)
    try:
        job_id = local.post("/v1/sweeps", json=SWEEP).json()["id"]
        wait_for(lambda: local.get(f"/v1/sweeps/{job_id}").json()["status"] == "done", 240, "local")
        here = local.get(f"/v1/sweeps/{job_id}/results").text.splitlines()
    finally:
        local.__exit__(None, None, None)
    # The engine's answers are a function of the request alone: the same bits on the cluster
    # and here, whatever each process solved before.
    dask_items, local_items = [_answer(x) for x in lines], [_answer(x) for x in here]
    assert len(dask_items) == len(local_items) == 150
    for a, b in zip(dask_items, local_items, strict=True):
        assert a == b, a["kc"]


def _answer(line: str) -> dict[str, Any]:
    """A result without its ``solver`` section (how it was computed: times, iterations)."""
    item: dict[str, Any] = json.loads(line)
    item.pop("solver")
    return item
