"""A valid request whose requirements no gains can meet, with a delay: a 200 "infeasible".

It was a 422 naming no field ("An upper bound is less than the corresponding lower bound",
SLSQP's on the finite-plant engine's empty bounds; found by schemathesis); the engine's side is
in tests/solver/test_general_requirements.py.
"""

from __future__ import annotations

from fastapi.testclient import TestClient


def test_the_service_answers_such_a_request_with_200_infeasible(client: TestClient) -> None:
    body = {"kc": 2.4, "plant": {"delay": 1}, "requirements": {"free_motion_damping": 1e-6}}
    resp = client.post("/v1/tune", json=body)
    assert resp.status_code == 200, resp.text
    out = resp.json()
    assert out["status"] == "infeasible"
    assert out["diagnosis"]["reason"] == "requirements"
    assert "free_motion_damping" in out["diagnosis"]["conflicts"]
