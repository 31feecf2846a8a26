"""The damped Newton gives up once it has frozen while a gain below its floor collapses
(``kkt.COLLAPSE_STEPS``).

On bands near Nyquist (0.01-600 rad/s at Te = 5 ms) the relaxation's active set {Gn_lim, ψ at
the top} has no root with Bfp > 0: Newton's step would take Bfp through zero, the damping
halves Bfp at every step and shrinks every other move by as much, and the run used to take
all 40 of its steps (0.55 → 5e-13 N·s/m) before failing. Once Bfp is below its floor and
Newton's step repeats, it now stops. A heuristic: above the floor a frozen run may still
converge (a reviewer's request below), and is left to run. The answers must not move: every
result here equals the one of the engine without the rule.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

import pytest

from bilatune import solver
from bilatune.solver import fp, kkt

DATA = Path(__file__).resolve().parent / "data"

SCALING = {"af": 6e6}
NEAR = {"w_min": 0.01, "w_max": 600.0}


def _strip(r: Any) -> dict[str, Any]:
    d = dict(r.to_dict())
    d.pop("solver")
    return d


def _predicted_run(kc: float, band: dict[str, float]) -> tuple[bool, int]:
    """(converged, steps) of the first damped Newton run of the predicted active set."""
    runs: list[tuple[bool, int]] = []
    newton = kkt.newton

    def spy(*a: Any, **k: Any) -> Any:
        out = newton(*a, **k)
        if k.get("damp", 0.0) > 0.0:
            runs.append((bool(out[1]), int(out[2])))
        return out

    mp = pytest.MonkeyPatch()
    mp.setattr(fp.kkt, "newton", spy)
    try:
        solver.clear_cache()
        solver.tune(kc, scaling=SCALING, band=band)
    finally:
        mp.undo()
    assert runs, "no damped Newton run"
    return runs[0]


@pytest.mark.parametrize("kc", [0.7, 2.4, 31.149])
def test_the_frozen_run_stops_early_and_fails(kc: float) -> None:
    ok, steps = _predicted_run(kc, NEAR)
    assert not ok
    assert steps <= 30  # it took all 40 before


@pytest.mark.parametrize("kc", [0.7, 2.4, 31.149])
def test_the_reduced_newton_stops_early_too(kc: float, monkeypatch: pytest.MonkeyPatch) -> None:
    # {Gn_lim, ψ_3 at the top} with g eliminated: the same frozen collapse of Bfp (0.08 N·s/m
    # halved at each of its 40 steps); it stops once Bfp is below its floor.
    solves: list[int] = []
    solve3 = fp._solve3

    def spy(a: Any) -> Any:
        solves.append(1)
        return solve3(a)

    monkeypatch.setattr(fp, "_solve3", spy)
    reduced = fp._reduced_newton
    results: list[Any] = []

    def once(*a: Any) -> Any:
        solves.clear()
        out = reduced(*a)
        results.append((out, len(solves)))
        return out

    monkeypatch.setattr(fp, "_reduced_newton", once)
    solver.clear_cache()
    solver.tune(kc, scaling=SCALING, band=NEAR)
    (out, steps), *_ = results
    assert out is None and steps < 30  # 40 before


def test_without_the_rule_the_run_takes_all_its_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(kkt, "COLLAPSE_STEPS", 10**9)
    ok, steps = _predicted_run(2.4, NEAR)
    assert (ok, steps) == (False, 40)


def _requests(seed: int, n: int) -> list[tuple[float, dict[str, Any]]]:
    """Random requests where damped Newton runs: bands up to Nyquist, plants, requirements."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        te = rng.choice([0.005, 0.002, 0.001])
        ny = math.pi / te
        w = ny * rng.choice([0.3, 0.5, 0.7, 0.9, 0.95, 0.97, 0.98, 0.99])
        req: dict[str, float] = {}
        if rng.random() < 0.3:
            req["free_motion_damping"] = 10 ** rng.uniform(-0.5, 2.0)
        if rng.random() < 0.3:
            req["contact_stiffness_ratio"] = rng.uniform(0.05, 0.95)
        kw = {
            "scaling": {"af": 10 ** rng.uniform(5, 7)},
            "band": {"w_min": rng.choice([0.01, 0.001, 0.1]), "w_max": w},
            "plant": {
                "mv": 0.4 * 10 ** rng.uniform(-0.5, 0.5),
                "bv": 0.1 * 10 ** rng.uniform(-0.5, 0.5),
                "te": te,
            },
            "requirements": req,
            "margin": rng.choice([0.9, 0.5, 0.99]),
        }
        out.append((10 ** rng.uniform(-1.5, 1.7), kw))
    return out


def test_answers_are_those_of_the_engine_without_the_rule(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    cases = _requests(19, 60)
    fired = []
    collapse = kkt._collapse
    repeats = kkt.COLLAPSE_STEPS

    def spy(raw: Any, z: Any, wi: int, floors: Any) -> bool:
        out = collapse(raw, z, wi, floors)
        fired.append(out)
        return out

    with_rule = []
    with monkeypatch.context() as m:
        m.setattr(kkt, "_collapse", spy)
        for kc, kw in cases:
            solver.clear_cache()
            with_rule.append(_strip(solver.tune(kc, **kw)))
    # the rule fired (a run of more than COLLAPSE_STEPS collapsing steps), on many requests
    runs = "".join("x" if f else "." for f in fired).split(".")
    assert sum(len(r) > repeats for r in runs) >= 10
    monkeypatch.setattr(kkt, "COLLAPSE_STEPS", 10**9)
    for (kc, kw), a in zip(cases, with_rule, strict=True):
        solver.clear_cache()
        assert _strip(solver.tune(kc, **kw)) == a, (kc, kw)


#: A reviewer's request (Te = 0.1 ms, both requirements): one of its damped runs freezes with
#: Kfp far above its floor (6e8 → 0.88 N/m, Newton's step ~ -1.55e9 for 10+ steps) and then
#: converges at step 36.
_FROZEN_ABOVE_FLOOR: tuple[float, dict[str, Any]] = (
    0.05966351406044111,
    {
        "scaling": {"af": 318878.2956399126},
        "band": {"w_min": 0.1, "w_max": 31398.253435115377},
        "plant": {"mv": 2.745169527763433, "bv": 0.030439353369859697, "te": 0.0001},
        "requirements": {
            "free_motion_damping": 17.833514655601096,
            "contact_stiffness_ratio": 0.35256917454870956,
        },
        "margin": 0.99,
        "weights": {
            "contact": 0.08603390157697774,
            "free_motion": 25.391809618166327,
            "damping": 74.56569645246539,
        },
    },
)


def test_a_frozen_run_above_the_floor_is_left_to_converge(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[Any, ...]] = []
    newton = kkt.newton

    def spy(z: Any, active: Any, c: Any, d: Any, **k: Any) -> Any:
        if k.get("damp", 0.0) > 0.0:
            calls.append((list(z), active, c, d, {n: v for n, v in k.items() if n != "seen"}))
        return newton(z, active, c, d, **k)

    kc, kw = _FROZEN_ABOVE_FLOOR
    with monkeypatch.context() as m:
        m.setattr(fp.kkt, "newton", spy)
        solver.clear_cache()
        solver.tune(kc, **kw)
    assert calls

    def outcomes() -> list[tuple[bool, Any]]:  # a run that fails gives nothing: its z is not used
        out = [newton(z, a, c, d, **k) for z, a, c, d, k in calls]
        return [(ok, z if ok else None, steps if ok else None) for z, ok, steps in out]

    with_rule = outcomes()
    monkeypatch.setattr(kkt, "COLLAPSE_STEPS", 10**9)
    without = outcomes()
    assert with_rule == without
    assert any(ok and steps > 30 for ok, _, steps in without)  # the long run converges


#: Reviewers' requests (Te 0.2-1.4 ms, bands near Nyquist, the contact requirement) whose
#: strict {Bfp_max, C3 at the top} run records the point the STALL_TOL retry accepts (or
#: converges after a frozen stretch): the rule, applied there, turned an optimal answer into
#: "infeasible" (the first) and "certification" into "nlp" after IPOPT (the others). A run
#: given ``seen`` is left to run.
_REVIEWED: list[tuple[float, dict[str, Any]]] = [
    (kc, kw) for kc, kw in json.loads((DATA / "reviewed_collapse_requests.json").read_text())
]


@pytest.mark.parametrize("case", range(len(_REVIEWED)))
def test_reviewed_requests_answer_as_without_the_rule(
    case: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    kc, kw = _REVIEWED[case]
    solver.clear_cache()
    with_rule = _strip(solver.tune(kc, **kw))
    monkeypatch.setattr(kkt, "COLLAPSE_STEPS", 10**9)
    solver.clear_cache()
    assert _strip(solver.tune(kc, **kw)) == with_rule
