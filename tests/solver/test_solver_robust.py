"""The engine with the new fields: what it certifies is the two-port the request describes."""

from __future__ import annotations

import numpy as np
import pytest

from bilatune import models, solver
from bilatune.models import robust

BOX = {"mv": [0.36, 0.44], "bv": [0.09, 0.11]}


@pytest.mark.parametrize(("delay", "damping"), [(1, 0.0), (2, 0.0), (0, 1.0), (3, 0.5)])
def test_tune_certifies_its_gains_on_the_requested_two_port(delay: int, damping: float) -> None:
    r = solver.tune(2.4, plant={"delay": delay}, operator_damping=damping).to_dict()
    p = models.Plant(delay=delay)
    if r["status"] == "optimal":
        g = r["gains"]
        gs = g["gn"] * r["scaling"]["ad"] / r["scaling"]["af"]
        cert = robust.general_certificate(
            g["kfp"], g["bfp"], gs, p, 0.01, 35.0, delay=delay, operator_damping=damping
        )
        assert cert.certified and r["stability"]["certified"]
        assert r["stability"]["w_c"] == cert.w_c
        w = np.geomspace(0.01, 35.0, 20_001)
        c = models.llewellyn(
            *[r["scaling"][k] for k in ("af", "ad")],
            g["kfp"],
            g["bfp"],
            g["gn"],
            w,
            p,
            operator_damping=damping,
        )
        assert min(float(np.min(x)) for x in c) >= 0.0
    else:
        assert r["diagnosis"]["reason"] == "certification"
        assert r["stability"]["certified"] is False


def test_analyze_reports_the_damped_certificate() -> None:
    gains = {"kfp": 20.0, "bfp": 1.0, "gn": 0.05 * 6e6 / 5e4}
    sc = {"af": 6e6, "ad": 5e4}
    plain = solver.analyze(2.4, gains=gains, scaling=sc, points=10).to_dict()["stability"]
    damped = solver.analyze(
        2.4, gains=gains, scaling=sc, points=10, operator_damping=0.5
    ).to_dict()["stability"]
    assert plain["llewellyn_on_band"] is False and damped["llewellyn_on_band"] is True
    assert damped["w_c"] > plain["w_c"]


def test_sweep_reports_the_robust_certificate_per_kc() -> None:
    rs = [r.to_dict() for r in solver.sweep([0.5, 2.4, 10.0], uncertainty=BOX)]
    for r in rs:
        rob = r["stability"]["robust"]
        assert rob["certified"] in (True, False, None)
        if rob["certified"] is False:
            assert rob["counterexample"]["value"] < 0.0


def test_tune_with_uncertainty_leaves_the_nominal_answer_unchanged() -> None:
    """tune with uncertainty robust-tunes (branch robust-tune): other gains, certified on the
    box, at a cost in J; the nominal answer is the same before and after it."""
    a = solver.tune(2.4).to_dict()
    b = solver.tune(2.4, uncertainty=BOX).to_dict()
    assert b["stability"]["robust"]["certified"] is True
    assert b["transparency"]["objective"] >= a["transparency"]["objective"]
    assert b["transparency"]["robustness_cost"] == pytest.approx(
        b["transparency"]["objective"] / a["transparency"]["objective"]
    )
    c = solver.tune(2.4).to_dict()
    a.pop("solver")
    c.pop("solver")
    assert a == c


def test_dff_box_with_no_proven_bound_is_an_answer_not_a_crash() -> None:
    """A box on which no positive R is proven (lower bound 0): unstable, ways out infinite.

    Found by schemathesis (ZeroDivisionError in the ways out); fails without the guard.
    """
    plant = {"tau1": 7.844, "tau2": 5.7226, "bv": 189.9, "te": 0.42125, "mv": 0.8, "delay": 48}
    r = solver.tune(
        1.5,
        scheme="dff",
        plant=plant,
        band={"w_max": 6.7},
        uncertainty={"tau2": [2.86, 11.45]},
    ).to_dict()
    assert r["status"] == "infeasible"
    assert r["dff"]["r_max_sampled_robust"] == 0.0
    assert r["dff"]["ways_out"]["lower_af"]["af"] == 0.0
    assert r["dff"]["ways_out"]["raise_ad"]["ad"] is None  # infinite: no Ad is enough


def test_dff_ways_out_without_a_proven_bound_validate_against_the_schema() -> None:
    """The ways out of a box with no proven bound are null where no Ad is enough, and the
    answer keeps its published schema (found by schemathesis: null in a number field)."""
    import json
    from pathlib import Path

    import jsonschema

    spec = json.loads((Path(__file__).parents[2] / "openapi.json").read_text())
    plant = {"tau1": 7.844, "tau2": 5.7226, "bv": 189.9, "te": 0.42125, "mv": 0.8, "delay": 48}
    r = solver.tune(
        1.5, scheme="dff", plant=plant, band={"w_max": 6.7}, uncertainty={"tau2": [2.86, 11.45]}
    ).to_dict()
    ref = {"$ref": "#/components/schemas/TuneResult", "components": spec["components"]}
    assert not list(jsonschema.Draft202012Validator(ref).iter_errors(r))
    assert "no ad is enough" in r["dff"]["ways_out"]["raise_ad"]["summary"]
