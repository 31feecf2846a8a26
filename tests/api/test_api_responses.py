"""Real responses validate against the schemas that the committed openapi.json publishes.

Every route is called with valid and edge-case bodies; each response body is validated with
jsonschema against the schema openapi.json publishes for that operation and status. The
response schemas forbid undeclared keys, so anything the engine adds, drops or renames
without its definition fails here (the drift this test exists for).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from fastapi.testclient import TestClient

ROOT = Path(__file__).resolve().parents[2]
SPEC: dict[str, Any] = json.loads((ROOT / "openapi.json").read_text(encoding="utf-8"))
PAPER = {"kc": 2.4, "scaling": {"af": 6e6, "ad": 5e4}}
GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}


def _validate(method: str, path: str, status: int, body: Any, media: str) -> None:
    op = SPEC["paths"][path][method]
    response = op["responses"][str(status)]
    schema = response["content"][media]["schema"]
    root = {**schema, "components": SPEC["components"]}
    jsonschema.validate(body, root, cls=jsonschema.Draft202012Validator)


def _call(client: TestClient, method: str, path: str, body: Any = None) -> Any:
    r = client.request(method.upper(), path, json=body)
    media = r.headers["content-type"].split(";")[0]
    data = r.json()
    _validate(method, path, r.status_code, data, media)
    return r.status_code, data


TUNE_BODIES = [
    {"kc": 2.4},
    PAPER,
    {"kc": 0.05},
    {"kc": 48.0, "scaling": {"af": 6e6}},
    {"kc": 2.4, "contact": {}},
    {"kc": 2.4, "scheme": "dff", "scaling": {"af": 1.2e5, "ad": 5e4}},
    {"kc": 2.4, "scheme": "dff", "scaling": {"af": 6e6, "ad": 5e4}},
    {"kc": 2.4, "scheme": "auto", "scaling": {"af": 1.2e5, "ad": 5e4}},
    {"kc": 2.4, "scheme": "auto", "scaling": {"af": 6e6, "ad": 5e4}},
    {"kc": 2.4, "requirements": {"free_motion_damping": 0.1}},
    {"kc": 2.4, "requirements": {"contact_stiffness_ratio": 0.999, "free_motion_damping": 0.1001}},
    {
        "kc": 2.4,
        "weights": {"contact": 0, "free_motion": 1},
        "requirements": {"contact_stiffness_ratio": 0.3},
    },
    {"kc": 2.4, "band": {"w_max": 600.0}},
    {"kc": 1e-4, "scaling": {"af": 1e13, "ad": 1.0}},
]


@pytest.mark.parametrize("body", TUNE_BODIES, ids=[json.dumps(b)[:60] for b in TUNE_BODIES])
def test_tune(client: TestClient, body: dict[str, Any]) -> None:
    status, data = _call(client, "post", "/v1/tune", body)
    assert status == 200, data
    assert data["status"] in ("optimal", "infeasible")


ANALYZE_BODIES = [
    {**PAPER, "gains": GAINS},
    {**PAPER, "gains": GAINS, "band": {"w_max": 30.0}, "points": 2},
    {"kc": 2.4, "scheme": "dff", "scaling": {"af": 6e6, "ad": 5e4}},
    {"kc": 2.4, "scheme": "dff", "scaling": {"af": 1.2e5, "ad": 5e4}, "contact": {}},
]


@pytest.mark.parametrize("body", ANALYZE_BODIES, ids=[json.dumps(b)[:60] for b in ANALYZE_BODIES])
def test_analyze(client: TestClient, body: dict[str, Any]) -> None:
    status, data = _call(client, "post", "/v1/analyze", body)
    assert status == 200, data


@pytest.mark.parametrize(
    "body",
    [
        {"kc": [0.05, 2.4, 48.0]},
        {"kc": {"min": 0.01, "max": 50.0, "num": 7, "spacing": "log"}, "scaling": {"af": 6e6}},
        {"kc": [2.4], "scheme": "auto", "scaling": {"af": 6e6, "ad": 5e4}},
        {"kc": [2.4, 3.0], "requirements": {"free_motion_damping": 0.1}},
    ],
)
def test_sweep(client: TestClient, body: dict[str, Any]) -> None:
    status, data = _call(client, "post", "/v1/sweep", body)
    assert status == 200, data
    assert data["count"] == len(data["results"])


@pytest.mark.parametrize(
    "body",
    [{"kc": 2.4, "points": 3}, {"kc": 2.4, "points": 2, "scaling": {"af": 6e6}}],
)
def test_pareto(client: TestClient, body: dict[str, Any]) -> None:
    status, data = _call(client, "post", "/v1/pareto", body)
    assert status == 200, data
    assert data["status"] == "optimal" and len(data["points"]) == body["points"]


def test_pareto_infeasible(client: TestClient) -> None:
    # Llewellyn up to the Nyquist frequency (628.3 rad/s at Te = 5 ms) is out of reach.
    status, data = _call(
        client, "post", "/v1/pareto", {"kc": 2.4, "points": 2, "band": {"w_max": 628.3}}
    )
    assert status == 200 and data["status"] == "infeasible" and data["message"]


SIMULATE_BODIES = [
    {"kc": 2.4, "experiment": {"duration": 4.0}},
    {
        "kc": 2.4,
        "scheme": "dff",
        "scaling": {"af": 6e6, "ad": 5e4},
        "experiment": {"duration": 6.0},
    },
    {**PAPER, "gains": GAINS, "experiment": {"duration": 3.0, "hand": {"held": False}}},
    {
        "kc": 2.4,
        "scheme": "auto",
        "experiment": {"duration": 2.0, "interaction": {"law": "linear"}, "gap": 0.0},
    },
]


@pytest.mark.parametrize("body", SIMULATE_BODIES, ids=[json.dumps(b)[:60] for b in SIMULATE_BODIES])
def test_simulate(client: TestClient, body: dict[str, Any]) -> None:
    status, data = _call(client, "post", "/v1/simulate", body)
    assert status == 200, data
    assert data["verdict"]["bounded"] in (True, False)


def test_meta(client: TestClient) -> None:
    assert _call(client, "get", "/v1/defaults")[0] == 200
    assert _call(client, "get", "/healthz")[0] == 200
    assert _call(client, "get", "/readyz")[0] == 200


@pytest.mark.parametrize(
    ("path", "body"),
    [
        ("/v1/tune", {"kc": -1}),
        ("/v1/tune", {"kc": 2.4, "gains": {}}),
        ("/v1/tune", {"kc": 2.4, "band": {"w_max": 700.0}}),
        ("/v1/analyze", {"kc": 2.4}),
        ("/v1/sweep", {"kc": []}),
        ("/v1/pareto", {"kc": 2.4, "points": 1}),
        ("/v1/simulate", {"kc": 2.4, "experiment": {"duration": 1e3}}),
        ("/v1/simulate", {"kc": 2.4, "requirements": {"free_motion_damping": 0.1}}),
    ],
)
def test_errors(client: TestClient, path: str, body: dict[str, Any]) -> None:
    status, data = _call(client, "post", path, body)
    assert status == 422 and data["errors"][0]["field"] != "body", data


def test_the_published_schemas_catch_drift(client: TestClient) -> None:
    """A key the definitions do not declare, or a declared key left out, fails validation."""
    r = client.post("/v1/tune", json={"kc": 2.4})
    body = r.json()
    _validate("post", "/v1/tune", 200, body, "application/json")
    for broken in (
        {**body, "weight_contact": 1.0},
        {**body, "gains": {**body["gains"], "objective": 1.0}},
        {k: v for k, v in body.items() if k != "stability"},
    ):
        with pytest.raises(jsonschema.ValidationError):
            _validate("post", "/v1/tune", 200, broken, "application/json")
    front = client.post("/v1/pareto", json={"kc": 2.4, "points": 2}).json()
    point = {**front["points"][0], "weight_free_motion": 1.0}
    with pytest.raises(jsonschema.ValidationError):
        _validate("post", "/v1/pareto", 200, {**front, "points": [point]}, "application/json")


def test_jobs(client: TestClient) -> None:
    """The job routes' bodies (202, status, cancel, errors) against the published schemas."""
    r = client.post("/v1/sweeps", json={"kc": [0.05, 2.4, 48.0]})
    _validate("post", "/v1/sweeps", 202, r.json(), "application/json")
    job_id = r.json()["id"]
    path = "/v1/sweeps/{job_id}"
    t0 = time.monotonic()
    while (status := client.get(f"/v1/sweeps/{job_id}").json())["status"] != "done":
        _validate("get", path, 200, status, "application/json")
        assert time.monotonic() - t0 < 60, "the job did not finish"
        time.sleep(0.01)
    _validate("get", path, 200, status, "application/json")
    items = client.get(f"/v1/sweeps/{job_id}/results").text.splitlines()
    for line in items:  # each NDJSON line is a /v1/tune result
        _validate("post", "/v1/tune", 200, json.loads(line), "application/json")
    long = {"kc": {"min": 0.01, "max": 50, "num": 10000}, "scaling": {"af": 6e6}}
    running = client.post("/v1/sweeps", json=long).json()
    r = client.post(f"/v1/sweeps/{running['id']}/cancel")
    assert r.status_code == 200
    _validate("post", path + "/cancel", 200, r.json(), "application/json")
    assert client.delete(f"/v1/sweeps/{running['id']}").status_code == 204
    for method, url in (
        ("get", path),
        ("delete", path),
        ("get", path + "/results"),
        ("post", path + "/cancel"),
    ):
        r = client.request(method.upper(), url.replace("{job_id}", "nope"))
        assert r.status_code == 404
        _validate(method, url, 404, r.json(), "application/problem+json")
    r = client.post("/v1/sweeps", json={"kc": [2.4], "sheme": "fp"})
    _validate("post", "/v1/sweeps", 422, r.json(), "application/problem+json")


def test_point5_problems(client: TestClient) -> None:
    for content, ctype, status in (
        (b'{"kc": 1, "kc": 2}', "application/json", 422),
        (b"kc=2.4", "application/x-www-form-urlencoded", 415),
        (b'{"kc": 1' + b"0" * 5000 + b"}", "application/json", 422),
    ):
        r = client.post("/v1/tune", content=content, headers={"content-type": ctype})
        assert r.status_code == status
        _validate("post", "/v1/tune", status, r.json(), "application/problem+json")
