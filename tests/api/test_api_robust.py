"""The robust contract through the service: bad input is a 422 naming the field; the robust
certificate and the delay come back in the responses."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

_BAD: list[tuple[str, dict[str, Any], str]] = [
    ("min > max", {"uncertainty": {"mv": [0.5, 0.3]}}, "uncertainty.mv"),
    ("nominal outside", {"uncertainty": {"bv": [0.11, 0.2]}}, "uncertainty.bv"),
    ("te cuts the band", {"uncertainty": {"te": [0.004, 0.1]}}, "uncertainty.te"),
    ("delay < 0", {"plant": {"delay": -1}}, "plant.delay"),
    ("delay > 50", {"plant": {"delay": 51}}, "plant.delay"),
    ("delay not an integer", {"plant": {"delay": 1.5}}, "plant.delay"),
    ("negative damping", {"operator_damping": -0.1}, "operator_damping"),
]


def _fields(body: dict[str, Any]) -> set[str]:
    return {e["field"] for e in body["errors"]}


@pytest.mark.parametrize(("what", "extra", "field"), _BAD, ids=[b[0] for b in _BAD])
@pytest.mark.parametrize("route", ["/v1/tune", "/v1/analyze", "/v1/sweep"])
def test_bad_robust_input_is_a_422_naming_the_field(
    client: TestClient, problem: Any, what: str, extra: dict[str, Any], field: str, route: str
) -> None:
    body: dict[str, Any] = {"kc": [2.4] if route == "/v1/sweep" else 2.4, **extra}
    if route == "/v1/analyze":
        body["gains"] = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
    errs = problem(client.post(route, json=body), 422)
    assert any(f == field or f.startswith(field + "[") for f in _fields(errs)), (what, errs)


def test_nan_in_an_interval_is_a_422(client: TestClient, problem: Any) -> None:
    doc = '{"kc": 2.4, "uncertainty": {"mv": [0.3, NaN]}}'
    r = client.post("/v1/tune", content=doc, headers={"content-type": "application/json"})
    errs = problem(r, 422)
    assert any(f.startswith("uncertainty.mv") for f in _fields(errs)), errs


def test_robust_certificate_in_tune_and_analyze(client: TestClient) -> None:
    box = {"mv": [0.32, 0.48], "bv": [0.08, 0.12], "te": [0.0049, 0.0051]}
    # tune with uncertainty robust-tunes (branch robust-tune): its gains are certified on the
    # box; the nominal tuning's gains are not, with a counterexample.
    r = client.post("/v1/tune", json={"kc": 2.4, "uncertainty": box})
    assert r.status_code == 200, r.text
    robust = r.json()["stability"]["robust"]
    assert robust["certified"] is True
    assert robust["counterexample"] is None
    assert r.json()["transparency"]["robustness_cost"] > 1.0
    nominal = client.post("/v1/tune", json={"kc": 2.4}).json()["gains"]
    r = client.post("/v1/analyze", json={"kc": 2.4, "gains": nominal, "uncertainty": box})
    assert r.status_code == 200, r.text
    robust = r.json()["stability"]["robust"]
    assert robust["certified"] is False
    assert robust["counterexample"]["value"] < 0.0
    r = client.post(
        "/v1/analyze",
        json={
            "kc": 2.4,
            "gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0},
            "scaling": {"af": 6e6, "ad": 5e4},
            "band": {"w_max": 25.0},
            "uncertainty": {"mv": [0.38, 0.42], "bv": [0.095, 0.105]},
            "points": 20,
        },
    )
    assert r.status_code == 200, r.text
    robust = r.json()["stability"]["robust"]
    assert robust["certified"] is True
    assert robust["counterexample"] is None


def test_without_the_new_fields_no_robust_section(client: TestClient) -> None:
    r = client.post("/v1/tune", json={"kc": 2.4})
    assert r.status_code == 200
    assert "robust" not in r.json()["stability"]
