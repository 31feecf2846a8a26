"""One question, one answer across BLAS thread counts: the service's workers run with one
thread per numerical library (app/workers.py), a library user with the machine's default.

The finite-plant engine (solver/sip.py: delay, operator damping, robust tuning) gives gains
that differ in their last digits between one and two OpenBLAS threads (measured on this
2-core machine, kc 2.4, af 6e6, ad 5e4: Kfp 197.2014193529152 against 197.20141951381993 with
plant.delay 1; 126.08492806760655 against 126.08492840196357 with operator_damping 0.5; about
1e-9 relative), so a remote result is not the local one. The nominal engine is invariant.
Marked xfail (strict) until the engine is made thread-invariant: it then passes, and the
marker must go.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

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


@pytest.mark.xfail(
    strict=True, reason="solver/sip.py's gains depend on the BLAS thread count (~1e-9)"
)
@pytest.mark.parametrize(
    "options",
    [{"plant": {"delay": 1}}, {"operator_damping": 0.5}],
    ids=["delay", "operator_damping"],
)
def test_the_finite_plant_engine_is_thread_invariant(options: dict[str, Any]) -> None:
    assert _gains(1, options) == _gains(2, options)
