"""The error contract: problem+json for every error, fields named, no 500, no traceback."""

from __future__ import annotations

import json

from fastapi.testclient import TestClient

from bilatune.app.errors import ApiError, field_errors
from bilatune.app.main import create_app
from bilatune.app.settings import Settings


def _fields(body: dict) -> set[str]:
    return {e["field"] for e in body["errors"]}


def test_negative_kc_is_a_422_naming_kc(client: TestClient, problem) -> None:
    body = problem(client.post("/v1/tune", json={"kc": -1}), 422)
    assert body["type"] == "urn:bilatune:invalid-input"
    assert body["errors"] == [
        {
            "field": "kc",
            "location": "body",
            "reason": "Input should be greater than or equal to 0.0001",
            "type": "greater_than_equal",
        }
    ]


def test_unknown_field_is_named(client: TestClient, problem) -> None:
    r = client.post(
        "/v1/analyze",
        json={"kc": 2.4, "gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0, "kfp_max": 1.0}},
    )
    body = problem(r, 422)
    assert _fields(body) == {"gains.kfp_max"}
    assert body["errors"][0]["type"] == "extra_forbidden"
    body = problem(client.post("/v1/tune", json={"kc": 2.4, "sheme": "fp"}), 422)
    assert _fields(body) == {"sheme"}


def test_missing_required_field(client: TestClient, problem) -> None:
    body = problem(client.post("/v1/tune", json={}), 422)
    assert _fields(body) == {"kc"}
    body = problem(client.post("/v1/analyze", json={"kc": 2.4}), 422)
    assert _fields(body) == {"gains"}


def test_numbers_are_numbers(client: TestClient, problem) -> None:
    for bad in ("2.4", True, None, [2.4]):
        body = problem(client.post("/v1/tune", json={"kc": bad}), 422)
        assert _fields(body) == {"kc"}
    body = problem(client.post("/v1/tune", json={"kc": 2.4, "band": {"points": 4.5}}), 422)
    assert _fields(body) == {"band.points"}


def test_nan_and_infinities_are_rejected(client: TestClient, problem) -> None:
    for literal in ("NaN", "Infinity", "-Infinity"):
        for doc in (f'{{"kc": {literal}}}', f'{{"kc": 2.4, "scaling": {{"af": {literal}}}}}'):
            r = client.post("/v1/tune", content=doc, headers={"content-type": "application/json"})
            body = problem(r, 422)
            assert body["errors"][0]["field"] in ("kc", "scaling.af"), body


def test_malformed_json_is_a_422(client: TestClient, problem) -> None:
    for doc in (b'{"kc": 2.4', b"kc=2.4", b"\xff\xfe", b""):
        r = client.post("/v1/tune", content=doc, headers={"content-type": "application/json"})
        body = problem(r, 422)
        assert body["errors"], body


def test_body_over_the_limit_is_a_413(client: TestClient, problem) -> None:
    big = json.dumps({"kc": [1.0] * 300_000}).encode()
    assert len(big) > 1024 * 1024
    body = problem(
        client.post("/v1/sweep", content=big, headers={"content-type": "application/json"}), 413
    )
    assert body["type"] == "urn:bilatune:body-too-large"

    def chunked():  # no Content-Length: counted as it streams
        for _ in range(40):
            yield b" " * 32768

    r = client.post("/v1/sweep", content=chunked(), headers={"content-type": "application/json"})
    problem(r, 413)


def test_sizes_are_bounded(client: TestClient, problem) -> None:
    body = problem(client.post("/v1/sweep", json={"kc": [1.0] * 10_001}), 422)
    assert _fields(body) == {"kc"}
    body = problem(client.post("/v1/sweep", json={"kc": {"min": 1, "max": 2, "num": 10_001}}), 422)
    assert _fields(body) == {"kc.num"}
    body = problem(client.post("/v1/tune", json={"kc": 2.4, "band": {"points": 5001}}), 422)
    assert _fields(body) == {"band.points"}
    body = problem(client.post("/v1/pareto", json={"kc": 2.4, "points": 201}), 422)
    assert _fields(body) == {"points"}
    problem(client.post("/v1/sweep", json={"kc": []}), 422)


def test_sweep_item_errors_name_the_index(client: TestClient, problem) -> None:
    body = problem(client.post("/v1/sweep", json={"kc": [1.0, -2.0, "x"]}), 422)
    assert _fields(body) == {"kc[1]", "kc[2]"}
    body = problem(client.post("/v1/sweep", json={"kc": 3.0}), 422)
    assert _fields(body) == {"kc"}


def test_solver_rejections_are_422s_naming_the_field(client: TestClient, problem) -> None:
    # Valid field by field, rejected by the solver: the band reaches the Nyquist frequency.
    r = client.post("/v1/tune", json={"kc": 2.4, "band": {"w_max": 1000.0}})
    body = problem(r, 422)
    assert _fields(body) == {"band.w_max"}
    assert "Nyquist" in body["errors"][0]["reason"]


def test_unknown_route_and_method(client: TestClient, problem) -> None:
    problem(client.get("/v1/nothing"), 404)
    r = client.get("/v1/tune")
    problem(r, 405)
    assert r.headers["allow"] == "POST"


def test_queue_full_is_a_503_with_retry_after(client: TestClient, problem) -> None:
    pool = client.app.state.pool  # type: ignore[attr-defined]
    saved = pool._pending
    pool._pending = pool.queue_size
    try:
        r = client.post("/v1/tune", json={"kc": 2.4})
    finally:
        pool._pending = saved
    body = problem(r, 503)
    assert body["type"] == "urn:bilatune:busy"
    assert int(r.headers["retry-after"]) >= 1


def test_an_unexpected_fault_is_a_500_problem_without_traceback(problem) -> None:
    app = create_app(Settings(workers=0))

    async def boom() -> None:
        raise RuntimeError("secret internals")

    app.add_api_route("/boom", boom)
    with TestClient(app, raise_server_exceptions=False) as c:
        body = problem(c.get("/boom"), 500)
    assert "secret internals" not in json.dumps(body)
    assert body["type"] == "urn:bilatune:internal"


def test_api_error_carries_headers_and_extensions(problem) -> None:
    app = create_app(Settings(workers=0))

    async def teapot() -> None:
        raise ApiError(503, "busy", "full", headers={"Retry-After": "7"}, extra={"queue": 3})

    app.add_api_route("/teapot", teapot)
    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.get("/teapot")
    body = problem(r, 503)
    assert r.headers["retry-after"] == "7"
    assert body["queue"] == 3


def test_field_errors_drop_union_tags_and_input() -> None:
    errs = field_errors(
        [
            {
                "type": "greater_than",
                "loc": ("body", "kc", "kc-list", 3),
                "msg": "bad",
                "input": -1,
            },
            {
                "type": "value_error",
                "loc": ("body", "weights", "contact"),
                "msg": "Value error, must be 0 (off) or at least 1e-09",
            },
        ]
    )
    assert errs == [
        {"field": "kc[3]", "location": "body", "reason": "bad", "type": "greater_than"},
        {
            "field": "weights.contact",
            "location": "body",
            "reason": "must be 0 (off) or at least 1e-09",
            "type": "value_error",
        },
    ]
