"""The contract holes found by a hostile user, closed: each request gets its stated status as
problem+json naming the field; and the operations side: metrics, access log, request ids,
quiet solver logs."""

from __future__ import annotations

import json
import logging
import math

import pytest
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families

from bilatune import solver

from .conftest import make_client, wait_ready

JSON = {"content-type": "application/json"}


def _fields(body: dict) -> list[str]:
    return [e["field"] for e in body["errors"]]


def test_duplicate_keys_are_a_422_naming_the_key(client: TestClient, problem) -> None:
    r = client.post("/v1/tune", content=b'{"kc": -1, "kc": 2.4}', headers=JSON)
    body = problem(r, 422)
    assert _fields(body) == ["kc"] and body["errors"][0]["type"] == "json_duplicate_key"
    doc = b'{"kc": 2.4, "scaling": {"af": 6e6, "af": 1e6}}'
    body = problem(client.post("/v1/tune", content=doc, headers=JSON), 422)
    assert _fields(body) == ["scaling.af"]


@pytest.mark.parametrize(
    "ctype", ["application/x-www-form-urlencoded", "text/plain", "multipart/form-data"]
)
def test_a_body_that_is_not_json_is_a_415(client: TestClient, problem, ctype: str) -> None:
    r = client.post("/v1/tune", content=b'{"kc": 2.4}', headers={"content-type": ctype})
    body = problem(r, 415)
    assert body["type"] == "urn:bilatune:unsupported-media-type"
    # JSON with parameters or a +json suffix is JSON
    for ok in ("application/json; charset=utf-8", "application/merge-patch+json"):
        r = client.post("/v1/tune", content=b'{"kc": 2.4}', headers={"content-type": ok})
        assert r.status_code == 200, ok


def test_a_huge_integer_is_a_422_naming_the_field(client: TestClient, problem) -> None:
    doc = b'{"kc": 2.4, "band": {"points": 1' + b"0" * 5000 + b"}}"
    body = problem(client.post("/v1/tune", content=doc, headers=JSON), 422)
    assert _fields(body) == ["band.points"]
    assert body["errors"][0]["type"] == "int_too_large"
    body = problem(
        client.post("/v1/tune", content=b'{"kc": 9' + b"9" * 40 + b"}", headers=JSON), 422
    )
    assert _fields(body) == ["kc"]


def test_the_key_is_checked_before_the_body_is_read(problem) -> None:
    with make_client(workers=0, api_key="s3cret") as c:
        for doc in (b'{"kc": ', b"\xff", b'{"kc": -1, "kc": 2}'):
            body = problem(c.post("/v1/tune", content=doc, headers=JSON), 401)
            assert body["type"] == "urn:bilatune:unauthorized"
        bad = ["Bearer  s3cret", "Bearer s3cret ", "Bearers3cret", "bearer:s3cret", "s3cret"]
        for header in bad:
            r = c.post("/v1/tune", json={"kc": 2.4}, headers={"Authorization": header})
            problem(r, 401)
        problem(c.get("/metrics"), 401)
        wait_ready(c)
        ok = c.post("/v1/tune", json={"kc": 2.4}, headers={"Authorization": "Bearer s3cret"})
        assert ok.status_code == 200
        lower = c.post("/v1/tune", json={"kc": 2.4}, headers={"Authorization": "bearer s3cret"})
        problem(lower, 401)  # exactly "Bearer", as the README says


def test_the_llewellyn_plot_keeps_w_range_below_nyquist(client: TestClient, problem) -> None:
    nyquist = math.pi / 0.005
    with pytest.raises(ValueError) as info:
        solver.plot_data("llewellyn", kc=2.4, w_range=[0.01, nyquist * 1.01])
    assert getattr(info.value, "field", None) == "w_range"
    r = client.post(
        "/v1/plots/llewellyn",
        json={"kc": 2.4, "w_range": [0.01, nyquist * 1.01]},
        headers={"Accept": "application/json"},
    )
    body = problem(r, 422)
    assert _fields(body) == ["w_range"]


def test_accept_q0_is_honoured(client: TestClient) -> None:
    r = client.post(
        "/v1/plots/region",
        json={"kc": 2.4, "points": 10},
        headers={"Accept": "image/png;q=0, */*;q=0.1"},
    )
    assert r.status_code == 200
    assert r.headers["content-type"] != "image/png"
    assert r.headers["content-type"].startswith("image/svg+xml")


def test_request_ids_are_echoed(client: TestClient) -> None:
    r = client.get("/healthz", headers={"X-Request-ID": "lab-42.a"})
    assert r.headers["x-request-id"] == "lab-42.a"
    generated = client.get("/healthz", headers={"X-Request-ID": "not ok!"}).headers["x-request-id"]
    assert generated != "not ok!" and generated
    assert client.get("/healthz").headers["x-request-id"] != generated


def test_one_json_access_line_per_request(caplog: pytest.LogCaptureFixture) -> None:
    with make_client(workers=0) as c, caplog.at_level(logging.INFO, "bilatune.access"):
        r = c.get("/healthz", headers={"X-Request-ID": "probe-1"})
        c.post("/v1/tune", content=b"{", headers=JSON)
    lines = [
        json.loads(rec.getMessage()) for rec in caplog.records if rec.name == "bilatune.access"
    ]
    assert len(lines) == 2
    assert lines[0]["id"] == r.headers["x-request-id"] == "probe-1"
    assert (lines[0]["route"], lines[0]["status"]) == ("/healthz", 200)
    assert (lines[1]["path"], lines[1]["status"]) == ("/v1/tune", 422)
    assert all(line["ms"] >= 0 and line["method"] for line in lines)


def _samples(text: str) -> dict[tuple[str, tuple[tuple[str, str], ...]], float]:
    out = {}
    for family in text_string_to_metric_families(text):
        for s in family.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


def test_metrics_parse_and_count_the_requests_just_made(client: TestClient) -> None:
    def count(samples: dict, route: str, status: str) -> float:
        key = (
            "bilatune_http_requests_total",
            (("method", "POST"), ("route", route), ("status", status)),
        )
        return samples.get(key, 0.0)

    before = _samples(client.get("/metrics").text)
    for kc in (0.5, 1.5, 2.5):
        assert client.post("/v1/tune", json={"kc": kc}).status_code == 200
    client.post("/v1/tune", json={"kc": -1})
    r = client.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    after = _samples(r.text)
    assert count(after, "/v1/tune", "200") - count(before, "/v1/tune", "200") == 3
    assert count(after, "/v1/tune", "422") - count(before, "/v1/tune", "422") == 1
    names = {name for name, _ in after}
    for name in (
        "bilatune_http_request_duration_seconds_bucket",
        "bilatune_queue_depth",
        "bilatune_workers",
        "bilatune_workers_restarted_total",
        "bilatune_jobs",
    ):
        assert name in names, name
    assert after[("bilatune_workers_ready", ())] == 1.0


def test_a_sweep_writes_no_casadi_lines(capfd: pytest.CaptureFixture[str]) -> None:
    """Cases whose line searches meet NaN/Inf (af = 2, a wide band: without
    ``show_eval_warnings: False`` CasADi writes 18 warnings here), solved in this process;
    CasADi prints to the C stdout/stderr, which capfd captures."""
    solver.clear_cache()
    capfd.readouterr()
    kcs = [0.1 * (10 ** (i / 19)) for i in range(20)]  # 0.1..1 N/m, log-spaced
    band = {"w_min": 0.001, "w_max": 600.0, "points": 400}
    results = solver.sweep(kcs, scaling={"af": 2.0}, band=band)
    out, err = capfd.readouterr()
    assert len(results) == 20
    assert "CasADi" not in out + err and "NaN" not in out + err
