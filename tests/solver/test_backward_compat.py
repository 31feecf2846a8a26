"""Without the new fields (uncertainty, plant.delay, operator_damping) answers are unchanged.

``DIGESTS`` were generated from main before these fields existed (commit f3c39bc), by this
module's ``digest`` run against that tree; the digest is SHA-256 of the canonical JSON of the
answer (``solver`` statistics aside: timings), so any changed bit of any float shows.

The three DFF digests (analyze_dff, tune_auto, tune_dff) were generated again at the commit
that computes the sampled loop's poles near z = 1 in x = z − 1: their ``poles_z`` and
``max_pole_modulus`` moved by 1–2 ulps to the 60-digit reference's values
(tests/models/test_dff_sampled.py), every other field of those answers compared equal to
f3c39bc's first.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import pytest

from bilatune import solver
from bilatune.solver.fp import clear_cache

_PAPER = {"af": 6e6, "ad": 5e4}
_GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "tune_2.4": ("tune", {"kc": 2.4}),
    "tune_0.05": ("tune", {"kc": 0.05}),
    "tune_48": ("tune", {"kc": 48.0}),
    "tune_paper_scaling": ("tune", {"kc": 2.4, "scaling": _PAPER}),
    "tune_band_20": ("tune", {"kc": 1.3, "band": {"w_min": 0.1, "w_max": 20.0}}),
    "tune_plant": ("tune", {"kc": 0.7, "plant": {"mv": 0.3, "bv": 0.2, "te": 0.002}}),
    "tune_requirements": (
        "tune",
        {"kc": 2.4, "requirements": {"contact_stiffness_ratio": 0.3}},
    ),
    "tune_infeasible": ("tune", {"kc": 2.4, "requirements": {"contact_stiffness_ratio": 0.99}}),
    "tune_dff": ("tune", {"kc": 2.4, "scheme": "dff"}),
    "tune_auto": ("tune", {"kc": 0.05, "scheme": "auto"}),
    "analyze_paper": ("analyze", {"kc": 2.4, "gains": _GAINS, "scaling": _PAPER, "points": 50}),
    "analyze_dff": ("analyze", {"kc": 2.4, "scheme": "dff", "scaling": _PAPER, "points": 20}),
    "sweep": ("sweep", {"kcs": [0.01, 0.2, 2.4, 11.0, 50.0]}),
    "sweep_band": ("sweep", {"kcs": [0.5, 5.0], "band": {"w_max": 25.0}}),
}


#: Left out of the digest: timings, and the section a failing certificate now carries
#: (stability.destabilizing, tested in tests/sim/test_sim_destabilize.py); the rest is main's.
_NOT_DIGESTED = ("solver", "destabilizing")


def _strip(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _strip(v) for k, v in d.items() if k not in _NOT_DIGESTED}
    if isinstance(d, list):
        return [_strip(x) for x in d]
    return d


def digest(name: str) -> str:
    """SHA-256 of the canonical JSON of case ``name``'s answer."""
    kind, kw = CASES[name]
    if kind == "sweep":
        kw = dict(kw)
        body: Any = [r.to_dict() for r in solver.sweep(kw.pop("kcs"), **kw)]
    else:
        body = getattr(solver, kind)(**kw).to_dict()
    text = json.dumps(_strip(body), sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


DIGESTS: dict[str, str] = {
    "analyze_dff": "0f077eeec7b8ae34331af7b4b4cf4bff80cb3a0fe041d541399572bedda840a9",
    "analyze_paper": "889f07a44817068dad64bec97063684c2ac4504531c36ee294bf40013b5cbf82",
    "sweep": "613b8d9d1d285247b9a6dd27d270d98ce9f35c3bf577989696ff060c9e1c5915",
    "sweep_band": "a98f839a8bc2e2ceba1d3a967eb890a1022b0cb0982e5dd16fddfcfb3b2e3bbb",
    "tune_0.05": "6ee4940e1312d440dddb696aae860692a521b70f31e7b521f69803108d0d7020",
    "tune_2.4": "e488f7f9519824ee750a3e365b8fdf429329f22fcde5fde291ed1d7ab29b5adb",
    "tune_48": "c58730265c1d3690a7ddd29e0805ae949b37f4a461e2a53c3b9c00b3c80d5b4c",
    "tune_auto": "d01ba44b2a4e1eab2e5e2adfa5d6f3d18e4973914c4ec93ac03ecff99f351879",
    "tune_band_20": "faa8459f62721c420b8358dda34d99c03bfebd6949b38b96afaeee1a2d7bab73",
    "tune_dff": "e14feb31b729a4d53ac771ff71c685f2ba2c8d34ae36c21e789547cd8526bc64",
    "tune_infeasible": "976b1e4dd73ed87b7da767111afa0e8da7f2d457fe5f20e854f9e2e7c2a9838b",
    "tune_paper_scaling": "06cd29d068cb5b456c500747246b682a6efedc1a2b11e9cc342ceb905d9dff8f",
    "tune_plant": "84910e64092c49a4e72333dfa59c0652427deabf6868402e2a740b3449e47ea4",
    "tune_requirements": "d85b8df640864d5ab00f400cf7ccb69dacf52bca2325c7427e4a30b5fdf3067b",
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_answer_is_bit_identical_to_main(name: str) -> None:
    clear_cache()
    assert digest(name) == DIGESTS[name]


if __name__ == "__main__":
    for n in sorted(CASES):
        clear_cache()
        print(f"    {n!r}: {digest(n)!r},")
