"""One question, one answer across BLAS thread counts: the service's workers run with one
thread per numerical library (app/workers.py), a library user with the machine's default.

The finite-plant engine (solver/sip.py: delay, operator damping, robust tuning) gave gains
that differed in their last digits between one and two OpenBLAS threads (kc 2.4, af 6e6,
ad 5e4: Kfp 197.2014193529152 against 197.20141951381993 with plant.delay 1, about 1e-9
relative: SLSQP's BLAS kernels sum in another order with two threads), so a remote result was
not the local one. Its solves now run with one BLAS thread (``sip.one_blas_thread``); the
robust tuning goes through the same engine and is checked too.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from bilatune.solver import sip

ROOT = Path(__file__).resolve().parents[2]
THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
CASE: dict[str, Any] = {"scaling": {"af": 6e6, "ad": 5e4}}


def _gains(threads: int, options: dict[str, Any]) -> Any:
    code = (
        "import json, sys, bilatune\n"
        "kw = json.loads(sys.stdin.read())\n"
        "print(json.dumps(bilatune.tune(2.4, **kw).to_dict()['gains']))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        input=json.dumps({**CASE, **options}),
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, **dict.fromkeys(THREADS, str(threads))},
        timeout=300,
        check=True,
    )
    return json.loads(proc.stdout)


def test_the_nominal_engine_is_thread_invariant() -> None:
    assert _gains(1, {}) == _gains(2, {})


@pytest.mark.parametrize(
    "options",
    [
        {"plant": {"delay": 1}},
        {"operator_damping": 0.5},
        {"uncertainty": {"mv": [0.32, 0.48], "bv": [0.08, 0.12]}},
    ],
    ids=["delay", "operator_damping", "uncertainty"],
)
def test_the_finite_plant_engine_is_thread_invariant(options: dict[str, Any]) -> None:
    assert _gains(1, options) == _gains(2, options)


def test_one_blas_thread_restores_the_thread_count() -> None:
    from threadpoolctl import threadpool_info

    def threads() -> dict[str, int]:
        return {
            i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"
        }

    # By library: the first use may load scipy's own OpenBLAS (scipy.optimize is imported
    # late), which is then limited too and restored to the count it came with.
    before = threads()
    with sip.one_blas_thread():
        with sip.one_blas_thread():  # re-entrant: the inner exit keeps one thread
            pass
        inside = threads()
    after = threads()
    assert inside and all(n == 1 for n in inside.values())
    assert set(after) == set(inside) >= set(before)
    assert {k: after[k] for k in before} == before
