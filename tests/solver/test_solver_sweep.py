"""Sweeps: equal to single tunes (bit for bit), in input order, per-item errors, any executor."""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

import numpy as np
from numpy.testing import assert_allclose

from bilatune import solver


def _gains(d: dict) -> list[float]:
    return [d["gains"]["kfp"], d["gains"]["bfp"], d["gains"]["gn"]]


KCS = [5.0, 0.05, 48.0, 2.4, 0.3, 12.0, 0.01, 50.0]


def _answer(d: dict) -> dict:
    """Everything of a result that is the answer (not how long it took)."""
    return {k: v for k, v in d.items() if k != "solver"}


def test_sweep_equals_single_tunes_in_input_order() -> None:
    from bilatune.solver import fp

    res = solver.sweep(KCS, scaling={"af": 6e6})
    assert [r.kc for r in res] == KCS
    for kc, r in zip(KCS, res, strict=True):
        fp.clear_cache()  # a fresh thread: no memo
        one = solver.tune(kc, scaling={"af": 6e6}).to_dict()
        d = r.to_dict()
        assert d["status"] == one["status"] == "optimal"
        assert _answer(d) == _answer(one)


def test_every_item_of_a_long_sweep_equals_its_single_tune() -> None:
    # 400 distinct cases (af fixed): the batched path (anchors, interpolation, one Newton
    # solve) against the single-case engine, item by item, bit for bit.
    from bilatune.solver import fp

    kcs = list(np.geomspace(0.01, 50.0, 400))
    plant = {"mv": 0.3, "bv": 0.2, "tau1": 1e-3, "tau2": 4e-4, "te": 0.004}
    res = solver.sweep(kcs, scaling={"af": 2e7, "ad": 1e5}, plant=plant, chunksize=400)
    assert all(r.ok for r in res)
    assert {r.solver.nlp for r in res} >= {"path"}  # the batch did the work
    fp.clear_cache()
    for kc, r in zip(kcs[::7], res[::7], strict=True):
        one = solver.tune(kc, scaling={"af": 2e7, "ad": 1e5}, plant=plant)
        assert _answer(r.to_dict()) == _answer(one.to_dict())


def test_a_bad_item_is_an_error_item_and_the_rest_go_on() -> None:
    items = [2.4, -1.0, "abc", math.nan, 0.05]
    res = solver.sweep(items)
    assert [r.status for r in res] == ["optimal", "error", "error", "error", "optimal"]
    assert "kc" in res[1].to_dict()["message"]
    assert res[1].kc == -1.0


def test_bad_shared_options_raise_for_the_whole_sweep() -> None:
    try:
        solver.sweep([1.0, 2.0], margin=1.5)
    except ValueError as e:
        assert str(e).startswith("margin")
    else:  # pragma: no cover - the test fails here
        raise AssertionError("a bad shared option must raise")


def test_process_pool_equals_serial_and_progress_reaches_total() -> None:
    kcs = list(np.geomspace(0.01, 50.0, 40))
    serial = solver.sweep(kcs, scaling={"af": 6e6})
    seen: list[tuple[int, int]] = []
    with ProcessPoolExecutor(max_workers=2) as ex:
        par = solver.sweep(
            kcs,
            executor=ex,
            chunksize=7,
            scaling={"af": 6e6},
            progress=lambda d, t: seen.append((d, t)),
        )
    assert [r.kc for r in par] == kcs
    for a, b in zip(serial, par, strict=True):
        assert _answer(a.to_dict()) == _answer(b.to_dict())
    assert seen[-1] == (40, 40)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_thread_pool_works_too_solvers_are_per_thread() -> None:
    kcs = [0.1, 1.0, 10.0, 20.0]
    with ThreadPoolExecutor(max_workers=2) as ex:
        par = solver.sweep(kcs, executor=ex, chunksize=1, scaling={"af": 6e6})
    serial = solver.sweep(kcs, scaling={"af": 6e6})
    for a, b in zip(serial, par, strict=True):
        assert b.ok
        assert _answer(a.to_dict()) == _answer(b.to_dict())


def test_iter_sweep_streams_in_order() -> None:
    it = solver.iter_sweep([1.0, 2.0, 3.0], chunksize=1)
    assert [r.kc for r in it] == [1.0, 2.0, 3.0]


def test_a_solver_crash_on_one_item_is_an_error_item(monkeypatch: Any) -> None:
    import importlib

    sw = importlib.import_module("bilatune.solver.sweep")  # the module, not the function

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("batch broke")

    real = sw.tune_with

    def flaky(kc: Any, opts: Any, ctx: Any = None) -> Any:
        if kc == 2.0:
            raise RuntimeError("boom")
        return real(kc, opts, ctx)

    # A crash of the batch falls back to the cases one by one; a crash there is one item's.
    monkeypatch.setattr(sw, "solve_batch", broken)
    monkeypatch.setattr(sw, "tune_with", flaky)
    res = solver.sweep([1.0, 2.0, 3.0], scaling={"af": 6e6})
    assert [r.status for r in res] == ["optimal", "error", "optimal"]
    assert "RuntimeError" in res[1].to_dict()["message"]


def test_dff_sweep() -> None:
    res = solver.sweep([0.05, 2.4], scheme="dff", scaling={"af": 6e6, "ad": 5e4})
    assert [r.scheme for r in res] == ["dff", "dff"]
    assert [r.to_dict()["dff"]["stable"] for r in res] == [True, False]


def _cold(kc: float) -> dict:
    from bilatune.solver import fp

    fp.clear_cache()  # forget this thread's solved cases
    return _answer(solver.tune(kc, scaling={"af": 6e6}).to_dict())


def test_results_do_not_depend_on_earlier_calls() -> None:
    solver.tune(2.4)
    solver.tune(0.01, scaling={"af": 6e6})
    warm = _answer(solver.tune(0.015656, scaling={"af": 6e6}).to_dict())
    assert warm == _cold(0.015656)
    rng = np.random.default_rng(11)
    kcs = np.exp(rng.uniform(np.log(0.01), np.log(50.0), 40))
    warm_all = [_answer(solver.tune(kc, scaling={"af": 6e6}).to_dict()) for kc in kcs]
    assert warm_all == [_cold(kc) for kc in kcs]


def test_a_repeated_case_is_reused_and_equal() -> None:
    a = solver.tune(3.3, scaling={"af": 6e6})
    b = solver.tune(3.3, scaling={"af": 6e6})
    assert b.solver["cached"] is True and b.solver["iterations"] == 0
    assert a.gains == b.gains
    # With the scaling derived from the needs, s = F/(d*Ad) does not depend on kc at all.
    c, d = solver.tune(0.7).to_dict(), solver.tune(7.0).to_dict()
    assert d["solver"]["cached"] is True
    assert_allclose(c["gains"]["kfp"], d["gains"]["kfp"], rtol=1e-12)
    assert_allclose(c["gains"]["gn"] * 0.7, d["gains"]["gn"] * 7.0, rtol=1e-12)  # gn ~ af ~ 1/kc


def test_the_exact_engine_does_not_import_the_finite_plant_optimizer() -> None:
    """scipy.optimize (~0.4 s to import, tens of thousands of objects for the collector) is
    loaded by the finite-plant engine when it first runs, or by ``warmup``."""
    import subprocess
    import sys

    code = (
        "import sys, bilatune; "
        "bilatune.tune(2.4, scaling={'af': 6e6}); "
        "bilatune.sweep([0.1, 1.0, 10.0], scaling={'af': 6e6}); "
        "assert 'scipy.optimize' not in sys.modules, 'scipy.optimize imported'; "
        "bilatune.tune(2.4, plant={'delay': 1}); "
        "assert 'scipy.optimize' in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
