"""Requirements are honoured, or the result is "infeasible" with a diagnosis that helps."""

from __future__ import annotations

from bilatune import solver


def test_feasible_requirements_are_honoured() -> None:
    d = solver.tune(
        2.4, requirements={"contact_stiffness_ratio": 0.6, "free_motion_damping": 4.0}
    ).to_dict()
    assert d["status"] == "optimal"
    t = d["transparency"]
    assert t["contact_stiffness_ratio"] >= 0.6 * (1 - 1e-9)
    assert t["free_motion_damping"] <= 4.0 * (1 + 1e-9)
    assert "requirements" in d["active"]
    # Without them the optimum is better (or equal), and violates at least one.
    free = solver.tune(2.4).to_dict()
    assert free["transparency"]["objective"] <= t["objective"]
    assert free["transparency"]["contact_stiffness_ratio"] < 0.6


def test_requirements_in_conflict_are_infeasible_with_a_diagnosis() -> None:
    d = solver.tune(
        2.4, requirements={"contact_stiffness_ratio": 0.9, "free_motion_damping": 1.0}
    ).to_dict()
    assert d["status"] == "infeasible"
    assert d["gains"] is None
    diag = d["diagnosis"]
    assert "free_motion_damping" in diag["conflicts"]
    best = diag["best"]["free_motion_damping"]["best_alone"]
    assert best > 1.0
    assert diag["relax"] and any("free_motion_damping" in r for r in diag["relax"])
    # The advice is right: at the damping it names, a tune succeeds.
    ok = solver.tune(2.4, requirements={"free_motion_damping": best * 1.001}).to_dict()
    assert ok["status"] == "optimal"


def test_each_reachable_alone_but_not_together() -> None:
    kc = 2.4
    stiff = solver.tune(kc, weights={"contact": 1.0, "free_motion": 0.0}).to_dict()
    light = solver.tune(kc, weights={"contact": 1e-6, "free_motion": 1.0}).to_dict()
    r = 0.98 * stiff["transparency"]["contact_stiffness_ratio"]
    dmp = 1.02 * light["transparency"]["free_motion_damping"]
    assert solver.tune(kc, requirements={"contact_stiffness_ratio": r}).ok
    assert solver.tune(kc, requirements={"free_motion_damping": dmp}).ok
    d = solver.tune(
        kc, requirements={"contact_stiffness_ratio": r, "free_motion_damping": dmp}
    ).to_dict()
    assert d["status"] == "infeasible"
    diag = d["diagnosis"]
    assert {"contact_stiffness_ratio", "free_motion_damping"} <= set(diag["conflicts"])
    with_other = diag["best"]["contact_stiffness_ratio"]["best_with_other_requirements"]
    assert with_other is not None and with_other < r
    # Following the advice gives a feasible tuning.
    fixed = solver.tune(
        kc,
        requirements={"contact_stiffness_ratio": with_other * 0.999, "free_motion_damping": dmp},
    )
    assert fixed.ok


def test_damping_at_or_below_bv_is_infeasible_not_an_error() -> None:
    d = solver.tune(2.4, requirements={"free_motion_damping": 0.05}).to_dict()
    assert d["status"] == "infeasible"
    assert d["diagnosis"]["relax"]
