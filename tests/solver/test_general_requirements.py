"""Requirements that no gains can meet, on the engine with a delay, an operator damping or a box.

The exact engine proves them infeasible before any search (``reason: "requirements"``). The
finite-plant engine used to hand their empty bounds to SLSQP, which raised ("An upper bound is
less than the corresponding lower bound"): a traceback in the library, a 422 naming no field in
the service, for a valid request.
"""

from __future__ import annotations

from typing import Any

import pytest

import bilatune

GENERAL: list[dict[str, Any]] = [
    {"plant": {"delay": 2}},
    {"operator_damping": 0.5},
    {"uncertainty": {"mv": [0.36, 0.44]}},
]
IDS = ["delay", "operator_damping", "uncertainty"]


@pytest.mark.parametrize("extra", GENERAL, ids=IDS)
def test_free_motion_damping_below_bv_is_infeasible_with_its_diagnosis(
    extra: dict[str, Any],
) -> None:
    # The felt viscosity 1/g + Bv exceeds Bv = 0.1 N·s/m for every g: 1e-6 N·s/m is out of reach.
    r = bilatune.tune(2.4, requirements={"free_motion_damping": 1e-6}, **extra)
    assert r.status == "infeasible"
    assert r.gains is None
    d = r.diagnosis
    assert d is not None and d.reason == "requirements"
    assert "free_motion_damping" in d.conflicts
    assert any("free_motion_damping" in advice for advice in d.relax)
    assert d.best["free_motion_damping"]["required"] == 1e-6
    # Whatever g is, the felt viscosity stays above the plant's Bv.
    assert d.best["free_motion_damping"]["bound"] > 0.1


@pytest.mark.parametrize("extra", GENERAL, ids=IDS)
def test_contact_ratio_beyond_kfp_max_is_infeasible_with_its_diagnosis(
    extra: dict[str, Any],
) -> None:
    # 1/(1 + s/Kfp) ≥ r needs Kfp ≥ s·r/(1 − r): beyond Kfp_max = 4·Mv/Te² for r this close to 1.
    r = bilatune.tune(2.4, requirements={"contact_stiffness_ratio": 1 - 1e-9}, **extra)
    assert r.status == "infeasible"
    d = r.diagnosis
    assert d is not None and d.reason == "requirements"
    assert "contact_stiffness_ratio" in d.conflicts
    reachable = d.best["contact_stiffness_ratio"]["bound"]
    assert 0.0 < reachable < 1 - 1e-9
    assert any("contact_stiffness_ratio" in advice for advice in d.relax)
    # The advice holds: just under the reachable bound, the requirement no longer empties them.
    relaxed = bilatune.tune(
        2.4, requirements={"contact_stiffness_ratio": reachable * (1 - 1e-6)}, **extra
    )
    assert relaxed.diagnosis is None or relaxed.diagnosis.reason != "requirements"
