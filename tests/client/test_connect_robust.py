"""``bilatune.connect`` with issue 16's contract against a live service: ``uncertainty``,
``plant.delay`` and ``operator_damping`` reach tune, analyze, sweep and simulate, and the new
result fields come back typed (``stability.robust``, ``stability.destabilizing``,
``checks.twoport``, ``transparency.robustness_cost``), equal to the library's.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from typing import Any

import pytest

import bilatune
from bilatune import solver
from bilatune.sim.destabilize import Destabilizing, LoopPole, PlantUsed, Termination
from bilatune.solver.result import Check, RobustStability
from tests.helpers import timeless as _timeless

from .conftest import API_KEY, ROOT, LiveServer

PAPER = {"gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}, "scaling": {"af": 6e6, "ad": 5e4}}
#: ±20 % on the master's mass and friction around the paper's Mv 0.4 kg, Bv 0.1 N·s/m.
BOX = {"mv": [0.32, 0.48], "bv": [0.08, 0.12]}


#: What the service's workers run with (app/workers.py: one thread per numerical library).
WORKER_THREADS = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


def _as_a_worker(function: str, *args: Any, **kw: Any) -> Any:
    """``bilatune.<function>(*args, **kw).to_dict()`` (a list for sweep) in a fresh process
    with the workers' thread settings. The robust tuning's gains depend on the BLAS thread
    count in their last digits (2e-9 relative at kc 2.4 with the box below, 1 against 2
    threads), so the local reference of a robust result runs as a worker does.
    """
    code = (
        "import json, sys, bilatune\n"
        "a, kw = json.loads(sys.stdin.read())\n"
        f"r = bilatune.{function}(*a, **kw)\n"
        "d = [x.to_dict() for x in r] if isinstance(r, list) else r.to_dict()\n"
        "print(json.dumps(d))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        input=json.dumps([args, kw]),
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, **WORKER_THREADS},
        timeout=300,
        check=True,
    )
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def rig(server: LiveServer) -> Iterator[bilatune.Client]:
    with bilatune.connect(server.url, api_key=API_KEY) as c:
        yield c


def test_analyze_with_a_box_and_a_delay_comes_back_typed(rig: bilatune.Client) -> None:
    """The paper's gains with one sample of delay: certified at the nominal plant, not on the
    box; the pair is built on the box's failing plant and comes back as the library's."""
    kw: dict[str, Any] = {**PAPER, "plant": {"delay": 1}, "uncertainty": BOX}
    remote = rig.analyze(2.4, **kw)
    local = bilatune.analyze(2.4, **kw)
    assert remote.to_dict() == local.to_dict()
    s = remote.stability
    assert s.certified is True
    assert isinstance(s.robust, RobustStability) and s.robust.certified is False
    ce = s.robust.counterexample
    assert ce is not None and ce.value < 0 and 0.32 <= ce.mv <= 0.48
    assert isinstance(remote.checks.twoport, Check)
    assert remote.checks.twoport.ok is True and remote.checks.twoport.value < 1
    d = s.destabilizing
    assert isinstance(d, Destabilizing) and d.found
    assert isinstance(d.plant, PlantUsed) and d.plant.delay == 1
    assert (d.plant.mv, d.plant.bv) != (0.4, 0.1)  # the box's plant, not the nominal one
    assert isinstance(d.hand, Termination) and isinstance(d.environment, Termination)
    assert isinstance(d.pole, LoopPole) and d.pole.modulus > 1
    assert d.growth_rate == d.pole.growth_rate > 0


def test_the_remote_pair_runs_on_the_remote_simulator_and_grows(rig: bilatune.Client) -> None:
    kw: dict[str, Any] = {**PAPER, "plant": {"delay": 1}, "uncertainty": BOX}
    d = rig.analyze(2.4, **kw).stability.destabilizing
    assert d is not None and d.pole is not None and d.plant is not None
    te = d.plant.te
    duration = math.ceil(10.0 / d.pole.growth_rate / te) * te  # the envelope grows by e^10
    run: dict[str, Any] = {
        **PAPER,
        "plant": d.plant.to_dict(),
        "operator_damping": 0.0,
        "experiment": d.experiment(duration=duration),
    }
    remote = rig.simulate(2.4, **run)
    assert isinstance(remote, bilatune.SimulateResult)
    assert _timeless(remote.to_dict()) == _timeless(bilatune.simulate(2.4, **run).to_dict())
    v = remote.verdict
    assert v.bounded is False and v.oscillation is not None
    assert math.isclose(v.oscillation.growth_rate, d.pole.growth_rate, rel_tol=1e-3)
    assert math.isclose(v.oscillation.frequency, d.pole.frequency, rel_tol=1e-3)


def test_robust_tune_with_operator_damping_reports_its_cost(rig: bilatune.Client) -> None:
    kw: dict[str, Any] = {
        "scaling": {"af": 6e6, "ad": 5e4},
        "uncertainty": BOX,
        "plant": {"delay": 1},
        "operator_damping": 0.5,
    }
    remote = rig.tune(2.4, **kw)
    assert _timeless(remote.to_dict()) == _timeless(_as_a_worker("tune", 2.4, **kw))
    assert remote.status == "optimal"
    assert isinstance(remote.stability.robust, RobustStability)
    assert remote.stability.robust.certified is True
    cost = remote.transparency.robustness_cost
    assert isinstance(cost, float) and cost >= 1
    assert remote.transparency.robustness_driver in BOX
    # without the damping the same box costs more transparency: the field reached the engine
    undamped = rig.tune(2.4, **{**kw, "operator_damping": 0.0})
    assert undamped.transparency.objective is not None
    assert remote.transparency.objective is not None
    assert remote.transparency.objective < undamped.transparency.objective


def test_a_robust_sweep_job_equals_the_local_sweep(rig: bilatune.Client) -> None:
    kcs = [0.5, 2.4, 7.0]  # distinct scaled cases (af fixed)
    kw: dict[str, Any] = {
        "scaling": {"af": 6e6},
        "uncertainty": BOX,
        "plant": {"delay": 1},
        "operator_damping": 0.5,
    }
    remote = rig.sweep(kcs, **kw)
    local = _as_a_worker("sweep", kcs, **kw)
    assert [_timeless(r.to_dict()) for r in remote] == [_timeless(r) for r in local]
    for r in remote:
        assert isinstance(r.stability.robust, RobustStability)
        assert isinstance(r.transparency.robustness_cost, float)
    # and the fields changed the answer: the nominal sweep differs
    nominal = rig.sweep(kcs, scaling={"af": 6e6})
    assert [r.gains for r in nominal] != [r.gains for r in remote]
    assert all(
        isinstance(r, solver.TuneResult) and "robust" not in r.to_dict()["stability"]
        for r in nominal
    )


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"plant": {"delay": -1}}, "plant.delay"),
        ({"uncertainty": {"mv": [0.5, 0.3]}}, "uncertainty.mv"),
        ({"operator_damping": -1.0}, "operator_damping"),
    ],
)
def test_bad_new_fields_name_the_same_field_remotely(
    rig: bilatune.Client, options: dict[str, Any], field: str
) -> None:
    with pytest.raises(bilatune.ValidationError) as local:
        bilatune.analyze(2.4, **PAPER, **options)
    with pytest.raises(bilatune.ValidationError) as remote:
        rig.analyze(2.4, **PAPER, **options)
    assert remote.value.field == local.value.field == field
    assert isinstance(remote.value, bilatune.ServiceError) and remote.value.status == 422


def test_the_async_client_gets_the_same_typed_sections(server: LiveServer) -> None:
    kw: dict[str, Any] = {**PAPER, "plant": {"delay": 1}, "uncertainty": BOX}

    async def main() -> solver.AnalyzeResult:
        async with bilatune.AsyncClient(server.url, api_key=API_KEY) as c:
            return await c.analyze(2.4, **kw)

    remote = asyncio.run(main())
    assert remote.to_dict() == bilatune.analyze(2.4, **kw).to_dict()
    assert isinstance(remote.stability.robust, RobustStability)
    assert isinstance(remote.stability.destabilizing, Destabilizing)
    assert isinstance(remote.checks.twoport, Check)
