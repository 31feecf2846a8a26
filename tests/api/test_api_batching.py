"""Concurrent tunes share a worker's turn: a free worker takes the waiting tunes of the exact
engine together (one message), answers each as it is done, and each answer is the library's
``bilatune.tune`` of its request, bit for bit (the solver's timing aside)."""

from __future__ import annotations

import asyncio
import json
import math
import os
import signal
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest

import bilatune
from bilatune.app.errors import ApiError
from bilatune.app.workers import MAX_BATCH, ClientGoneError, SolverPool
from bilatune.solver.batching import exact_engine
from tests.api.conftest import ready_pool, running

#: New cases (af fixed: every kc its own s), spread like a lab's cantilevers.
KCS = [10 ** (-2 + 3.7 * i / 23.0) for i in range(24)]


def _library(kc: float, **options: Any) -> dict[str, Any]:
    """A fresh single tune (this process's memo cleared: its ``solver`` is not "cached")."""
    bilatune.solver.clear_cache()
    d = bilatune.tune(kc, **options).to_dict()
    d["solver"].pop("time_ms")  # how long it took is never the same twice
    return json.loads(json.dumps(d))


def _served(body: bytes | dict[str, Any]) -> dict[str, Any]:
    d = json.loads(body) if isinstance(body, bytes) else body
    d["solver"].pop("time_ms")
    return d


def _messages(pool: SolverPool) -> tuple[int, int]:
    """Messages sent to the workers and the jobs they carried, over the live workers."""
    ws = [w for w in pool._slots.values() if w.alive]
    return sum(w.seq for w in ws), sum(w.jobs for w in ws)


def test_which_requests_may_share_a_turn() -> None:
    assert exact_engine({"kc": 2.4})
    assert exact_engine({"kc": 2.4, "scaling": {"af": 6e6}, "plant": {"mv": 0.5}})
    assert exact_engine({"kc": 2.4, "plant": {"delay": 0}, "operator_damping": 0.0})
    assert not exact_engine({"kc": 2.4, "plant": {"delay": 3}})
    assert not exact_engine({"kc": 2.4, "operator_damping": 0.1})
    assert not exact_engine({"kc": 2.4, "uncertainty": {"mv": [0.1, 0.2]}})
    assert not exact_engine({"kc": 2.4, "plant": "paper"})


def test_concurrent_tunes_go_together_and_each_is_the_librarys() -> None:
    async def main() -> tuple[list[Any], tuple[int, int]]:
        pool = SolverPool(1, 64)
        await ready_pool(pool)
        try:
            sent0, jobs0 = _messages(pool)
            bad = {"kc": -1.0, "scaling": {"af": 6e6}}  # the engine's verdict: a 422
            payloads = [{"kc": kc, "scaling": {"af": 6e6}} for kc in KCS]
            payloads.insert(5, bad)
            out = await asyncio.gather(
                *(pool.run("tune", p, timeout=30, batch="tune") for p in payloads),
                return_exceptions=True,
            )
            sent, jobs = _messages(pool)
            assert pool.busy == {"short": 0, "bulk": 0} and pool.pending == 0
            return out, (sent - sent0, jobs - jobs0)
        finally:
            await pool.close()

    out, (sent, jobs) = asyncio.run(main())
    bad = out.pop(5)
    assert isinstance(bad, ApiError) and bad.status == 422, bad
    assert jobs == len(KCS) + 1
    # One worker: the first tune went alone, the others waited and went in batches.
    assert sent <= 1 + math.ceil(len(KCS) / MAX_BATCH), (sent, jobs)
    for kc, body in zip(KCS, out, strict=True):
        assert isinstance(body, bytes), body
        assert _served(body) == _library(kc, scaling={"af": 6e6}), kc


def test_a_member_whose_client_left_is_dropped_the_others_answered() -> None:
    async def main() -> None:
        pool = SolverPool(1, 64)
        await ready_pool(pool)
        try:
            hooks: list[list[Any]] = [[] for _ in KCS[:8]]
            tasks = [
                asyncio.ensure_future(
                    pool.run("tune", {"kc": kc, "scaling": {"af": 6e6}}, timeout=30,
                             gone=h, batch="tune")
                )
                for kc, h in zip(KCS[:8], hooks, strict=True)
            ]  # fmt: skip
            await asyncio.sleep(0)  # all queued: the first sent alone, the rest waiting
            for _ in range(200):
                if pool.busy["short"] and hooks[3]:
                    break
                await asyncio.sleep(0.001)
            for hook in list(hooks[3]):
                hook()
            out = await asyncio.gather(*tasks, return_exceptions=True)
            assert isinstance(out[3], ClientGoneError), out[3]
            assert all(isinstance(b, bytes) for i, b in enumerate(out) if i != 3)
            for _ in range(400):  # the worker is free once the batch's last reply is in
                if pool.busy["short"] == 0:
                    break
                await asyncio.sleep(0.01)
            assert pool.busy == {"short": 0, "bulk": 0}
            again = await pool.run("tune", {"kc": 1.0}, timeout=30, batch="tune")
            assert json.loads(again)["status"] == "optimal"
        finally:
            await pool.close()

    asyncio.run(main())


def test_a_batch_whose_worker_dies_is_resubmitted_whole() -> None:
    async def main() -> list[Any]:
        pool = SolverPool(1, 64)
        await ready_pool(pool)
        try:
            payloads = [{"kc": kc, "scaling": {"af": 6e6}} for kc in KCS[:12]]
            tasks = [
                asyncio.ensure_future(pool.run("tune", p, timeout=120, batch="tune"))
                for p in payloads
            ]
            for _ in range(2000):  # a batch in flight (the first tune went alone)
                w = next(iter(pool._slots.values()))
                if w.batch is not None:
                    break
                await asyncio.sleep(0.001)
            else:
                raise AssertionError("no batch was sent")
            os.kill(w.proc.pid, signal.SIGKILL)
            return await asyncio.gather(*tasks, return_exceptions=True)
        finally:
            await pool.close()

    out = asyncio.run(main())
    for kc, body in zip(KCS[:12], out, strict=True):
        assert isinstance(body, bytes), body
        assert _served(body) == _library(kc, scaling={"af": 6e6})


@pytest.mark.parametrize("workers", [2])
def test_concurrent_http_tunes_are_the_librarys_bit_for_bit(workers: int) -> None:
    """Through the service, 16 at once: every 200 is ``bilatune.tune`` of its body."""
    bodies = [{"kc": kc, "scaling": {"af": 6e6}} for kc in KCS]
    bodies += [{"kc": kc, "scaling": {"af": 6e6}, "band": {"w_max": 40.0}} for kc in KCS[::3]]
    bodies += [{"kc": 0.05 + 0.1 * i} for i in range(4)]  # the paper's scaling: one s
    with running(workers=workers, access_log=False) as c, ThreadPoolExecutor(16) as ex:
        responses = list(ex.map(lambda b: c.post("/v1/tune", json=b), bodies))
    for body, r in zip(bodies, responses, strict=True):
        assert r.status_code == 200, r.text[:300]
        got = _served(r.json())
        want = _library(**body)
        if got["solver"]["cached"] or want["solver"]["cached"]:
            # the paper's scaling: a case solved before is answered from the memo
            got.pop("solver")
            want.pop("solver")
        assert got == want, body


def test_the_tuner_answers_as_solver_tune_with_options_built_once() -> None:
    from bilatune.solver.batching import Tuner

    tuner = Tuner()
    requests = [{"kc": kc, "scaling": {"af": 6e6}, "band": {"w_max": 40.0}} for kc in KCS[:6]]
    requests += [{"kc": kc, "margin": 0.8} for kc in KCS[:3]]
    for request in requests:
        bilatune.solver.clear_cache()
        got = tuner.tune(request).to_dict()
        bilatune.solver.clear_cache()
        want = bilatune.tune(**request).to_dict()
        got["solver"].pop("time_ms")
        want["solver"].pop("time_ms")
        assert got == want, request
    assert len(tuner._built) == 2
    bad = {"kc": 1.0, "margin": 1.5}
    for _ in range(2):  # a rejected option is rejected again, as by solver.tune
        with pytest.raises(ValueError) as ours:
            tuner.tune(bad)
        with pytest.raises(ValueError) as theirs:
            bilatune.tune(**bad)
        assert str(ours.value) == str(theirs.value)
        assert getattr(ours.value, "field", None) == getattr(theirs.value, "field", None)
    raised = []
    for _ in range(50):  # each raise its own error: a cached one would gather tracebacks
        try:
            tuner.tune(bad)
        except ValueError as e:
            raised.append(e)
    depth, tb = 0, raised[-1].__traceback__
    while tb is not None:
        depth, tb = depth + 1, tb.tb_next
    assert depth <= 3 and len({id(e) for e in raised}) == len(raised)


def test_the_server_process_does_not_import_the_engine() -> None:
    import subprocess
    import sys

    code = (
        "import sys, bilatune.app.main, bilatune.app.routes.tune;"
        "print('bilatune.solver.tune' in sys.modules, 'casadi' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/"
    )
    assert out.stdout.split() == ["False", "False"]


def test_a_batch_takes_only_riders_whose_turn_comes_well_within_their_limit() -> None:
    from bilatune.app.workers import _Waiter

    async def main() -> tuple[int, int, int]:
        pool = SolverPool(1, 64)  # not started: the batching rule alone
        loop = asyncio.get_running_loop()
        pool._short_time = 0.01  # a mean service time of 10 ms
        soon = loop.time() + 0.1  # 100 ms left
        lead = _Waiter(loop.create_future(), "tune", {}, "tune", soon)
        for _ in range(10):
            pool._short.append(_Waiter(loop.create_future(), "tune", {}, "tune", soon))
        pool._short.append(_Waiter(loop.create_future(), "analyze", {}, None, soon))
        near = len(pool._riders(lead))
        far = loop.time() + 100.0
        for x in pool._short:
            x.deadline = far
        many = len(pool._riders(lead))
        return near, many, len(pool._short)

    async def shared() -> list[int]:
        pool = SolverPool(2, 64)  # two workers: each batch takes half of those waiting
        loop = asyncio.get_running_loop()
        far = loop.time() + 100.0
        lead = _Waiter(loop.create_future(), "tune", {}, "tune", far)
        for _ in range(11):
            pool._short.append(_Waiter(loop.create_future(), "tune", {}, "tune", far))
        return [len(pool._riders(lead)), len(pool._riders(lead)), len(pool._short)]

    # 12 waiting (the lead too): the lead and 5 go; with 6 + the lead waiting, 3 ride
    assert asyncio.run(shared()) == [5, 3, 3]
    near, many, left = asyncio.run(main())
    # the riders' turns 2, 3, 4: (4 * 10 ms) * 2 < 100 ms, (5 * 10 ms) * 2 is not
    assert near == 3
    assert many == 7  # with time to spare: the 7 tunes left (fewer than MAX_BATCH)
    assert left == 1  # the analyze, not of the key, waits for its own turn


def test_a_workers_tuner_is_renewed_every_span_tunes() -> None:
    """A worker's options built once are bounded: a new ``Tuner`` every ``span`` tunes (a
    batch counts each of its tunes)."""
    from bilatune.app.workers import TUNER_SPAN, Tunes

    made: list[object] = []

    def factory() -> Any:
        made.append(object())
        return made[-1]

    tunes = Tunes(factory, span=3)
    got = [tunes.take(), tunes.take(2), tunes.take(), tunes.take(), tunes.take(5), tunes.take()]
    assert got == [made[0], made[0], made[1], made[1], made[1], made[2]]
    assert Tunes(factory).span == TUNER_SPAN >= MAX_BATCH


def test_single_tunes_through_one_worker_are_the_librarys_one_after_another() -> None:
    """Tunes sent one at a time to one worker (its Tuner keeps their options built), options
    changing and a rejected one between: each is ``bilatune.tune`` of its body."""
    bodies: list[dict[str, Any]] = []
    for i, kc in enumerate(KCS[:9]):
        bodies.append({"kc": kc, "scaling": {"af": 6e6}, "band": {"w_max": 30.0 + i % 3}})
    bad = {"kc": 1.0, "scaling": {"af": 6e6}, "band": {"w_min": 50.0, "w_max": 10.0}}
    bodies[4:4] = [bad, {"kc": 2.0, "scaling": {"af": 6e6}, "margin": 0.5}, bad]
    with running(workers=1, access_log=False) as c:
        for body in bodies:
            r = c.post("/v1/tune", json=body)
            want_error = None
            try:
                want = _library(**body)
            except ValueError as e:
                want_error = e
            if want_error is not None:  # the engine's verdict, in the worker: a 422 naming it
                assert r.status_code == 422, r.text[:300]
                assert str(want_error) in r.json()["detail"]
                continue
            assert r.status_code == 200, r.text[:300]
            assert _served(r.json()) == want, body
