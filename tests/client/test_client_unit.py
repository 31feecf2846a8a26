"""The client's logic on a scripted service (``httpx.MockTransport``): sweep jobs whose chunks
finish out of order, progress, cancellation, and each error answer as its exception."""

from __future__ import annotations

import asyncio
import json
import pickle
from collections.abc import Callable
from typing import Any

import httpx
import pytest

import bilatune
from bilatune.app.client import RemoteValidationError


def _item(kc: float) -> dict[str, Any]:
    """A sweep item whose content depends on its kc only (as the engine's does)."""
    return {"status": "optimal", "scheme": "fp", "kc": kc, "keq": kc, "active": [f"k{kc}"]}


class ScriptedJob:
    """A job service: each status poll moves to the next step of ``script`` (status, the
    indexes done); results list the done items in input order, without their indexes."""

    def __init__(self, kcs: list[float], script: list[tuple[str, set[int]]]) -> None:
        self.kcs = kcs
        self.script = script
        self.step = 0
        self.calls: list[tuple[str, str]] = []

    def body(self) -> dict[str, Any]:
        status, done = self.script[self.step]
        return {
            "id": "j1",
            "status": status,
            "progress": {"done": len(done), "total": len(self.kcs)},
            "message": "worker lost" if status == "failed" else None,
        }

    def __call__(self, request: httpx.Request) -> httpx.Response:
        path = request.url.path
        self.calls.append((request.method, path))
        if request.method == "POST" and path == "/v1/sweeps":
            assert json.loads(request.content)["kc"] == self.kcs
            return httpx.Response(202, json=self.body())
        if request.method == "GET" and path == "/v1/sweeps/j1":
            self.step = min(self.step + 1, len(self.script) - 1)
            return httpx.Response(200, json=self.body())
        if request.method == "GET" and path == "/v1/sweeps/j1/results":
            done = sorted(self.script[self.step][1])
            text = "".join(json.dumps(_item(self.kcs[i])) + "\n" for i in done)
            return httpx.Response(200, text=text, headers={"content-type": "application/x-ndjson"})
        if request.method == "POST" and path == "/v1/sweeps/j1/cancel":
            return httpx.Response(200, json={**self.body(), "status": "cancelled"})
        raise AssertionError(f"unexpected {request.method} {path}")


KCS = [1.0, 2.0, 1.0, 3.0, 4.0, 5.0]
SCRIPT = [
    ("queued", set()),
    ("running", {0, 2}),  # the third item is done before the second: a gap
    ("running", {0, 1, 2}),
    ("running", {0, 1, 2, 4}),
    ("done", {0, 1, 2, 3, 4, 5}),
]


def _client(handler: Callable[[httpx.Request], httpx.Response]) -> bilatune.Client:
    return bilatune.connect("http://rig", transport=httpx.MockTransport(handler))


def test_results_come_in_input_order_as_they_are_done() -> None:
    job = ScriptedJob(KCS, SCRIPT)
    seen: list[tuple[int, int]] = []
    got: list[tuple[int, float]] = []
    with _client(job) as c:
        for r in c.iter_sweep(KCS, progress=lambda d, t: seen.append((d, t))):
            got.append((job.step, r.kc))
    # each item as soon as it and those before it are done, never past a gap
    assert got == [(1, 1.0), (2, 2.0), (2, 1.0), (4, 3.0), (4, 4.0), (4, 5.0)]
    assert seen == [(0, 6), (2, 6), (3, 6), (4, 6), (6, 6)]
    assert ("POST", "/v1/sweeps/j1/cancel") not in job.calls  # finished: nothing to cancel


def test_a_later_item_with_the_same_kc_stands_for_the_missing_one() -> None:
    # items 0 and 2 done, 1 not: item 2 (kc 1) is read as item 1 (kc 1), the same result
    kcs = [1.0, 1.0, 1.0, 2.0]
    job = ScriptedJob(kcs, [("running", {0, 2}), ("running", {0, 2}), ("done", {0, 1, 2, 3})])
    with _client(job) as c:
        out = [r.to_dict() for r in c.sweep(kcs)]
    assert out == [bilatune.TuneResult.from_dict(_item(k)).to_dict() for k in kcs]


def test_stopping_early_cancels_the_job() -> None:
    job = ScriptedJob(KCS, SCRIPT)
    with _client(job) as c:
        for r in c.iter_sweep(KCS):
            assert r.kc == 1.0
            break
    assert job.calls[-1] == ("POST", "/v1/sweeps/j1/cancel")


def test_a_job_that_fails_raises_a_job_error_after_its_results() -> None:
    job = ScriptedJob(KCS, [("running", {0}), ("failed", {0, 1})])
    got: list[float] = []
    with _client(job) as c, pytest.raises(bilatune.JobError) as e:
        for r in c.iter_sweep(KCS):
            got.append(r.kc)
    assert got == [1.0, 2.0]
    assert e.value.job["status"] == "failed" and "worker lost" in str(e.value)
    assert isinstance(e.value, bilatune.ServiceError)


def test_a_done_job_missing_results_is_an_error_not_a_short_list() -> None:
    job = ScriptedJob(KCS, [("running", {0}), ("done", {0, 1, 2})])  # a faulty service
    with _client(job) as c, pytest.raises(bilatune.ServiceError, match="3 of its 6"):
        c.sweep(KCS)


def test_progress_true_draws_a_bar(capsys: pytest.CaptureFixture[str]) -> None:
    with _client(ScriptedJob(KCS, SCRIPT)) as c:
        assert len(c.sweep(KCS, progress=True)) == 6
    assert "6/6" in capsys.readouterr().err


def test_the_async_client_streams_and_cancels_alike() -> None:
    async def main() -> None:
        job = ScriptedJob(KCS, SCRIPT)
        transport = httpx.MockTransport(job)
        async with bilatune.AsyncClient("http://rig", transport=transport) as c:
            assert [r.kc for r in await c.sweep(KCS)] == KCS
            job2 = ScriptedJob(KCS, SCRIPT)
            c2 = bilatune.AsyncClient("http://rig", transport=httpx.MockTransport(job2))
            it = c2.iter_sweep(KCS)
            assert (await anext(it)).kc == 1.0
            await it.aclose()
            assert job2.calls[-1] == ("POST", "/v1/sweeps/j1/cancel")
            await c2.aclose()

    asyncio.run(main())


def _answer(status: int, body: Any = None, **headers: str) -> bilatune.Client:
    def handler(request: httpx.Request) -> httpx.Response:
        if isinstance(body, str):
            return httpx.Response(status, text=body, headers=headers)
        return httpx.Response(status, json=body, headers=headers)

    return _client(handler)


PROBLEM_422 = {
    "type": "urn:bilatune:invalid-input",
    "title": "Invalid input",
    "status": 422,
    "detail": "Invalid input: band.w_max, plant.te.",
    "errors": [
        {"field": "band.w_max", "location": "body", "reason": "must be < 628", "type": "x"},
        {"field": "plant.te", "location": "body", "reason": "must be > 0", "type": "y"},
    ],
}


def test_each_error_answer_is_its_exception() -> None:
    with pytest.raises(bilatune.ValidationError) as v:
        _answer(422, PROBLEM_422).tune(2.4)
    assert (v.value.field, v.value.reason) == ("band.w_max", "must be < 628")
    assert [e["field"] for e in v.value.errors] == ["band.w_max", "plant.te"]  # type: ignore[attr-defined]
    assert str(v.value) == "band.w_max: must be < 628"
    again = pickle.loads(pickle.dumps(v.value))
    assert isinstance(again, RemoteValidationError) and again.field == "band.w_max"
    # a 422 that is not about one field (no gains to plot) names none
    infeasible = {"type": "urn:bilatune:infeasible-plot", "status": 422, "detail": "No gains."}
    with pytest.raises(bilatune.ValidationError) as v:
        _answer(422, infeasible).plot("bode")
    assert (v.value.field, v.value.reason) == ("", "No gains.")
    with pytest.raises(bilatune.AuthenticationError):
        _answer(401, {"title": "Missing or wrong API key", "status": 401}).analyze(2.4)
    with pytest.raises(bilatune.BusyError) as b:
        _answer(503, {"title": "Service busy", "status": 503}, **{"Retry-After": "7"}).tune(2.4)
    assert b.value.retry_after == 7.0 and b.value.status == 503
    with pytest.raises(bilatune.ServiceError) as s:
        _answer(504, {"title": "Time limit exceeded", "status": 504}).pareto(2.4)
    assert type(s.value) is bilatune.ServiceError and s.value.status == 504
    with pytest.raises(bilatune.ServiceError) as s:
        _answer(502, "<html>bad gateway</html>").tune(2.4)  # a proxy's page, not a problem
    assert s.value.status == 502 and "bad gateway" in s.value.problem["detail"]
