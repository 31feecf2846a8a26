"""The engine on the C jets against the Python jets, interleaved in this process.

usage: python bench/bench_jets.py [--rounds N] [--cases N]

The Llewellyn jets (ψ and its derivatives, ~14 % of a single tune's time in the Python jets,
py-spy) are compiled from the same code (tools/gen_jets_c.py, ``solver/_jets_c.c``) where the
package is built with its C extension. This swaps the engine's jets (the names ``solver.fp``
and ``solver.kkt`` bound at import) between the two sets round by round and prints, per
workload, the median time of a new-case single tune (af = 6e6, a new kc each: no memo), of a
hard band's (0.01-600 rad/s: Bfp at its bound, C3 binding at the top) and of the jets alone,
with the ratio C / Python; every answer is compared bit for bit between the two (its JSON,
solver timings aside).
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import time
from typing import Any

from bilatune import solver
from bilatune.solver import _llewellyn_jets_lean, fp, kkt

_NAMES_FP = ("JETS_1", "JETS_G", "JETS_X")
_NAMES_KKT = ("JETS", "JETS_1", "JETS_X")


def _python_jets() -> dict[str, Any]:
    full, x, grad, g = _llewellyn_jets_lean.PYTHON
    return {"JETS": full, "JETS_X": x, "JETS_1": grad, "JETS_G": g}


def _use(jets: dict[str, Any]) -> None:
    for name in _NAMES_FP:
        setattr(fp, name, jets[name])
    for name in _NAMES_KKT:
        setattr(kkt, name, jets[name])


def _answer(r: Any) -> Any:
    d = r.to_dict()
    d.pop("solver", None)
    return d


def _round(kcs: list[float], **kw: Any) -> tuple[float, list[Any]]:
    times, answers = [], []
    for kc in kcs:
        t0 = time.perf_counter()
        r = solver.tune(kc, **kw)
        times.append(time.perf_counter() - t0)
        answers.append(_answer(r))
    return statistics.median(times), answers


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--cases", type=int, default=200)
    args = ap.parse_args()
    if not _llewellyn_jets_lean.COMPILED:
        print("the C jets are not built here (no compiler at install?): nothing to compare")
        return 0
    sets = {
        "c": {n: getattr(_llewellyn_jets_lean, n) for n in ("JETS", "JETS_X", "JETS_1", "JETS_G")}
    }
    sets["python"] = _python_jets()
    rng = random.Random(7)
    workloads = {
        "new case, default band": {"scaling": {"af": 6e6}},
        "0.01-600 rad/s (hard band)": {
            "scaling": {"af": 6e6},
            "band": {"w_min": 0.01, "w_max": 600.0},
        },
    }
    for title, kw in workloads.items():
        for mode in ("c", "python"):  # warm both
            _use(sets[mode])
            _round([rng.uniform(0.01, 50.0) for _ in range(20)], **kw)
        med: dict[str, list[float]] = {"c": [], "python": []}
        differ = 0
        for i in range(args.rounds):
            kcs = [rng.uniform(0.01, 50.0) for _ in range(args.cases)]
            order = ("c", "python") if i % 2 == 0 else ("python", "c")
            got: dict[str, list[Any]] = {}
            for mode in order:
                _use(sets[mode])
                m, got[mode] = _round(kcs, **kw)
                med[mode].append(m)
            differ += sum(a != b for a, b in zip(got["c"], got["python"], strict=True))
        c, py = statistics.median(med["c"]), statistics.median(med["python"])
        print(
            f"{title:30s} C jets {c * 1e6:7.1f} µs, Python jets {py * 1e6:7.1f} µs a tune "
            f"(x{c / py:.2f}; {args.rounds} rounds of {args.cases}); answers differing: {differ}"
        )
    _use(sets["c"])
    a = (0.9, 1.3, 0.5, 0.02, 0.7, 0.3, 1e-9)
    for name, i in (("jet_3_x", 2), ("jet_3_grad", 2)):
        table = "JETS_X" if name.endswith("_x") else "JETS_1"
        row = []
        for mode in ("c", "python"):
            f = sets[mode][table][i]
            n = 20000
            t0 = time.perf_counter()
            for _ in range(n):
                f(*a)
            row.append((time.perf_counter() - t0) / n)
        print(
            f"{name:30s} C {row[0] * 1e6:.3f} µs, Python {row[1] * 1e6:.2f} µs a call "
            f"(x{row[0] / row[1]:.3f})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
