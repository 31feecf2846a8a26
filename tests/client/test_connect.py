"""``bilatune.connect`` against a live service (a real server on loopback, with an API key).

The same calls as the library, the same typed results: the engine is deterministic, so a
remote result equals the local one exactly (the ``solver`` timings aside). Bad input raises
the library's ``ValidationError`` naming the field; a wrong key, ``AuthenticationError``.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

import httpx
import pytest

import bilatune
from bilatune import solver
from tests.helpers import timeless as _timeless

from .conftest import API_KEY, LiveServer, wait_for

#: Every kc its own case: with af fixed, s = af·keq/ad differs from one kc to the next.
AF = 6e6
PAPER_GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
GRID_1000 = solver.KcRange(0.01, 50.0, 1000)


@pytest.fixture(scope="module")
def rig(server: LiveServer) -> Any:
    with bilatune.connect(server.url, api_key=API_KEY) as c:
        yield c


def _jobs(server: LiveServer, state: str) -> float:
    """The live service's count of jobs in ``state`` (its /metrics)."""
    from prometheus_client.parser import text_string_to_metric_families

    text = httpx.get(
        f"{server.url}/metrics", headers={"Authorization": f"Bearer {API_KEY}"}, timeout=10
    ).text
    for family in text_string_to_metric_families(text):
        for s in family.samples:
            if s.name == "bilatune_jobs" and s.labels.get("state") == state:
                return float(s.value)
    return 0.0


def test_tune_equals_the_local_result(rig: bilatune.Client) -> None:
    remote = rig.tune(2.4)
    local = bilatune.tune(2.4)
    assert isinstance(remote, bilatune.TuneResult)
    assert remote.gains is not None and local.gains is not None
    assert remote.gains.kfp == local.gains.kfp  # the README's example, to the bit
    assert _timeless(remote.to_dict()) == _timeless(local.to_dict())
    options = {"scheme": "dff", "scaling": solver.Scaling(af=1.2e5)}  # option objects too
    assert _timeless(rig.tune(2.4, **options).to_dict()) == _timeless(
        bilatune.tune(2.4, **options).to_dict()
    )


def test_analyze_and_pareto_equal_the_local_results(rig: bilatune.Client) -> None:
    kw: dict[str, Any] = {"gains": PAPER_GAINS, "scaling": {"af": AF, "ad": 5e4}, "points": 60}
    remote = rig.analyze(2.4, **kw)
    assert isinstance(remote, solver.AnalyzeResult)
    assert remote.to_dict() == bilatune.analyze(2.4, **kw).to_dict()
    assert remote.stability.w_c == pytest.approx(34.8, abs=0.05)  # the paper's gains fail
    front = rig.pareto(2.4, points=8, scaling={"af": AF})
    assert isinstance(front, bilatune.ParetoResult) and len(front.points) == 8
    assert front.to_dict() == bilatune.pareto(2.4, points=8, scaling={"af": AF}).to_dict()


def test_a_1000_kc_sweep_job_equals_the_local_sweep(rig: bilatune.Client) -> None:
    seen: list[tuple[int, int]] = []
    remote = rig.sweep(GRID_1000, scaling={"af": AF}, progress=lambda d, t: seen.append((d, t)))
    local = bilatune.sweep(solver.kc_values(GRID_1000), scaling={"af": AF})
    assert len(remote) == 1000 and all(isinstance(r, bilatune.TuneResult) for r in remote)
    assert len({r.gains.kfp for r in remote if r.gains}) == 1000  # 1,000 distinct cases
    assert [_timeless(r.to_dict()) for r in remote] == [_timeless(r.to_dict()) for r in local]
    # the job's progress, as it ran: never backwards, and all of it at the end
    assert seen[-1] == (1000, 1000) and all(t == 1000 for _, t in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_a_list_sweep_streams_in_input_order(rig: bilatune.Client) -> None:
    kcs = [48.0, 0.05, 2.4, 0.05, 7.0]  # out of order, and a kc twice
    remote = list(rig.iter_sweep(kcs, scaling={"af": AF}))
    assert [r.kc for r in remote] == kcs
    local = bilatune.sweep(kcs, scaling={"af": AF})
    assert [_timeless(r.to_dict()) for r in remote] == [_timeless(r.to_dict()) for r in local]


def test_leaving_a_sweep_early_cancels_its_job(server: LiveServer, rig: bilatune.Client) -> None:
    before = _jobs(server, "cancelled")
    big = {"scaling": {"af": AF}, "band": {"w_min": 0.001, "w_max": 300.0}}
    it = rig.iter_sweep({"min": 0.01, "max": 50.0, "num": 10000}, **big)
    first = next(it)
    assert first.kc == 0.01
    it.close()  # what a `break` does
    assert _jobs(server, "cancelled") == before + 1


def test_bad_input_raises_the_librarys_validation_error(rig: bilatune.Client) -> None:
    with pytest.raises(bilatune.ValidationError) as local:
        bilatune.tune(2.4, plant={"mv": -1.0})
    with pytest.raises(bilatune.ValidationError) as remote:
        rig.tune(2.4, plant={"mv": -1.0})
    assert remote.value.field == local.value.field == "plant.mv"
    assert isinstance(remote.value, bilatune.ServiceError) and remote.value.status == 422
    assert remote.value.errors[0]["location"] == "body"
    with pytest.raises(bilatune.ValidationError) as e:
        rig.sweep([2.4, -1.0])
    assert e.value.field == "kc[1]"
    with pytest.raises(bilatune.ValidationError) as e:
        rig.analyze(2.4, gains={"kfp": 100.0, "bfp": 2.0})
    assert e.value.field == "gains.gn"


def test_a_wrong_or_missing_key_raises_an_authentication_error(server: LiveServer) -> None:
    for key in ("wrong-key", None):
        with bilatune.connect(server.url, api_key=key) as c:
            with pytest.raises(bilatune.AuthenticationError) as e:
                c.tune(2.4)
            assert e.value.status == 401 and e.value.problem["type"].endswith(":unauthorized")
            with pytest.raises(bilatune.AuthenticationError):
                c.sweep([2.4])


def test_the_async_client(server: LiveServer) -> None:
    async def main() -> None:
        async with bilatune.AsyncClient(server.url, api_key=API_KEY) as c:
            tuned, analyzed = await asyncio.gather(
                c.tune(2.4, scaling={"af": AF}),
                c.analyze(2.4, gains=PAPER_GAINS, points=40),
            )
            assert _timeless(tuned.to_dict()) == _timeless(
                bilatune.tune(2.4, scaling={"af": AF}).to_dict()
            )
            assert (
                analyzed.to_dict() == bilatune.analyze(2.4, gains=PAPER_GAINS, points=40).to_dict()
            )
            grid = solver.KcRange(0.05, 48.0, 200)
            seen: list[int] = []
            remote = await c.sweep(grid, scaling={"af": AF}, progress=lambda d, t: seen.append(d))
            swept = bilatune.sweep(solver.kc_values(grid), scaling={"af": AF})
            assert [_timeless(r.to_dict()) for r in remote] == [
                _timeless(r.to_dict()) for r in swept
            ]
            assert seen[-1] == 200
            with pytest.raises(bilatune.ValidationError) as e:
                await c.tune(2.4, band={"w_max": 700.0})
            assert e.value.field == "band.w_max"
            # closed early: the job is cancelled
            before = _jobs(server, "cancelled")
            big = {"scaling": {"af": AF}, "band": {"w_min": 0.001, "w_max": 300.0}}
            async with contextlib.aclosing(
                c.iter_sweep({"min": 0.01, "max": 50.0, "num": 10000}, **big)
            ) as it:
                async for r in it:
                    assert r.kc == 0.01
                    break
            assert _jobs(server, "cancelled") == before + 1
        async with bilatune.AsyncClient(server.url, api_key="wrong") as c:
            with pytest.raises(bilatune.AuthenticationError):
                await c.pareto(2.4)

    asyncio.run(main())


def test_an_async_sweep_left_without_aclosing_is_cancelled_too(server: LiveServer) -> None:
    before = _jobs(server, "cancelled")

    async def main() -> None:
        async with bilatune.AsyncClient(server.url, api_key=API_KEY) as c:
            big = {"scaling": {"af": AF}, "band": {"w_min": 0.001, "w_max": 300.0}}
            async for _ in c.iter_sweep({"min": 0.01, "max": 50.0, "num": 10000}, **big):
                break
            # the event loop finalizes the abandoned generator, which sends the cancel
            for _ in range(1000):
                if _jobs(server, "cancelled") == before + 1:
                    return
                await asyncio.sleep(0.01)

    asyncio.run(main())
    wait_for(lambda: _jobs(server, "cancelled") == before + 1, 10, "the cancellation")
