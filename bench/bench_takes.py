"""The cost of ``solver.requests.takes``, the binding that gives the engine functions their
request's keyword parameters: ``tune`` on a memoized case (the cheapest call there is, where
the binding weighs most) against its undecorated body with the same keywords, in the same
process, interleaved. Printed: both medians (µs) and their ratio (target ≤ 1.10), with kc
positional and by keyword.
"""

from __future__ import annotations

import importlib

from bench._timing import median_s, verdict
from bilatune.solver.requests import TUNE

tune_module = importlib.import_module("bilatune.solver.tune")
DEFAULTS = {
    n: None if s.kind == "group" else s.default for n, s in TUNE.fields.items() if n != "kc"
}


def main() -> None:
    tune, body = tune_module.tune, tune_module.tune.__wrapped__
    tune(2.4)  # the case is solved once; every call below is a memo hit
    for label, call in (
        ("kc positional", lambda: tune(2.4, margin=0.9)),
        ("kc by keyword", lambda: tune(kc=2.4, margin=0.9)),
    ):
        runs = []
        for _ in range(5):  # interleaved: the load of the machine drifts
            runs.append((median_s(call, repeat=400), median_s(lambda: body(2.4, **DEFAULTS))))
        wrapped = sorted(r[0] for r in runs)[2] * 1e6
        bare = sorted(r[1] for r in runs)[2] * 1e6
        print(
            f"tune(...) {label}: {wrapped:.1f} µs, undecorated {bare:.1f} µs, ratio "
            + verdict(wrapped / bare, 1.10, "")
        )


if __name__ == "__main__":
    main()
