"""Worker affinity (``Settings.worker_affinity``): worker i pinned to the i-th CPU, and a job
that finds several workers idle given to the one on the server's current CPU."""

from __future__ import annotations

import asyncio
import os
import signal
import types
from typing import Any

import pytest

from bilatune.app import workers
from bilatune.app.settings import Settings
from bilatune.app.workers import SolverPool, _Waiter, _Worker
from tests.api.conftest import ready_pool

CPUS = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
needs_two = pytest.mark.skipif(
    len(CPUS) < 2 or workers._here() < 0, reason="needs two CPUs and sched_getcpu"
)


def test_the_setting_is_on_by_default_and_can_be_turned_off(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert Settings().worker_affinity is True
    monkeypatch.setenv("BILATUNE_WORKER_AFFINITY", "false")
    assert Settings().worker_affinity is False


@needs_two
def test_workers_are_pinned_one_per_cpu_and_a_replacement_too() -> None:
    async def main() -> tuple[list[set[int]], set[int], list[set[int]]]:
        pool = SolverPool(2, 64, affinity=True)
        await ready_pool(pool)
        try:
            masks = [os.sched_getaffinity(pool._slots[i].proc.pid) for i in (0, 1)]
            old = pool._slots[0].proc.pid
            os.kill(old, signal.SIGKILL)
            for _ in range(2400):  # replaced, and warm again
                w = pool._slots.get(0)
                if w is not None and w.proc.pid != old and pool.ready:
                    break
                await asyncio.sleep(0.05)
            again = os.sched_getaffinity(pool._slots[0].proc.pid)
            assert await pool.run("ping", {}, timeout=10) is not None
        finally:
            await pool.close()
        plain = SolverPool(2, 64)
        await ready_pool(plain)
        try:
            free = [os.sched_getaffinity(plain._slots[i].proc.pid) for i in (0, 1)]
        finally:
            await plain.close()
        return masks, again, free

    masks, again, free = asyncio.run(main())
    assert masks == [{CPUS[0]}, {CPUS[1]}]
    assert again == {CPUS[0]}
    assert free == [set(CPUS), set(CPUS)]  # affinity off: the kernel places them


def _idle_pool(cpus: list[int]) -> tuple[SolverPool, list[_Worker]]:
    pool = SolverPool(2, 64)
    pool._cpus = cpus
    ws = [_Worker(slot, None, cpu) for slot, cpu in enumerate(cpus)]
    for w in ws:
        w.warm = True
        pool._slots[w.slot] = w
        pool._idle.append(w)
    return pool, ws


@pytest.mark.parametrize("here", [0, 1])
def test_a_lone_job_goes_to_the_idle_worker_on_the_servers_cpu(
    here: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(workers, "_here", lambda: here)

    async def main() -> Any:
        pool, _ = _idle_pool([0, 1])
        loop = asyncio.get_running_loop()
        waiter = _Waiter(loop.create_future(), "ping", {}, None, loop.time() + 10.0)
        pool._short.append(waiter)
        pool._dispatch()  # the fake workers have no transport: nothing is written
        w, _ = waiter.fut.result()
        return w.cpu, [x.cpu for x in pool._idle]

    cpu, left = asyncio.run(main())
    assert cpu == here and left == [1 - here]


def test_without_a_worker_on_the_servers_cpu_the_order_stands(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(workers, "_here", lambda: 7)
    pool, ws = _idle_pool([0, 1])
    pool._near_first()
    assert list(pool._idle) == ws
    pool._cpus = []  # affinity off: never reordered
    monkeypatch.setattr(workers, "_here", lambda: 1)
    pool._dispatch()  # nothing waits: no worker taken
    assert list(pool._idle) == ws


def test_no_pinning_with_more_workers_than_cpus_or_one_worker() -> None:
    n = len(CPUS)
    assert SolverPool(n + 1, 64, affinity=True)._cpus == []
    assert SolverPool(1, 64, affinity=True)._cpus == []
    assert SolverPool(2, 64, affinity=False)._cpus == []
    if n >= 2 and workers._here() >= 0:
        assert SolverPool(2, 64, affinity=True)._cpus == CPUS


def test_a_worker_that_could_not_be_pinned_is_not_preferred(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(workers, "_here", lambda: 1)

    async def main() -> list[int | None]:
        pool, ws = _idle_pool([0, 1])
        pool._idle.clear()
        for w in ws:
            w.warm, w.proc = False, types.SimpleNamespace(pid=100 + w.slot)
        pool._on_message(ws[0], ("ready", 100, 0))
        pool._on_message(ws[1], ("ready", 101, None))  # its CPU was taken away
        pool._near_first()
        return [w.cpu for w in pool._idle]

    assert asyncio.run(main()) == [0, None]
