"""The v1 contract, route by route: status, content type, keys, and what the solver returned."""

from __future__ import annotations

import json
from typing import Any

import pytest
from fastapi.testclient import TestClient

from bilatune import solver
from bilatune.app.schemas import TuneRequest

PAPER = {"kc": 2.4, "scaling": {"af": 6e6, "ad": 5e4}}
GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
RESULT_KEYS = {
    "status", "scheme", "kc", "keq", "scaling", "gains", "limits", "stability",
    "transparency", "active", "diagnosis", "solver",
}  # fmt: skip


def _json(r: Any) -> Any:
    assert r.status_code == 200, r.text[:500]
    assert r.headers["content-type"] == "application/json"
    return r.json()


def _same_keys(a: Any, b: Any, path: str = "") -> None:
    """``a`` and ``b`` have the same keys at every level (values may differ: timings)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), path
        for k in a:
            _same_keys(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list) and a and isinstance(a[0], dict):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same_keys(x, y, f"{path}[{i}]")


def _without_timing(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k != "solver"}


def test_tune_is_the_solvers_result(client: TestClient) -> None:
    body = _json(client.post("/v1/tune", json={"kc": 2.4}))
    assert set(body) >= RESULT_KEYS
    assert body["status"] == "optimal" and body["scheme"] == "fp"
    assert set(body["gains"]) >= {"kfp", "bfp", "gn"}
    assert body["stability"]["certified"] is True
    direct = solver.tune(2.4).to_dict()
    _same_keys(direct, body)  # nothing the solver returns is dropped or renamed
    assert _without_timing(body) == json.loads(json.dumps(_without_timing(direct)))


def test_tune_paper_case(client: TestClient) -> None:
    body = _json(client.post("/v1/tune", json=PAPER))
    assert body["scaling"] == {"af": 6e6, "ad": 5e4}
    g = body["gains"]
    assert g["gn"] <= 0.9 * body["limits"]["gn_lim"] * (1 + 1e-9)


def test_tune_dff_keeps_the_dff_section(client: TestClient) -> None:
    body = _json(
        client.post(
            "/v1/tune", json={"kc": 2.4, "scheme": "dff", "scaling": {"af": 6e6, "ad": 5e4}}
        )
    )
    assert {"gamma", "r", "r_max", "stable"} <= set(body["dff"])
    assert body["dff"]["stable"] is False  # R = 120 > Rmax = 21.7, the paper's unstable case
    assert body["status"] == "infeasible" and body["diagnosis"]


def test_infeasible_is_a_200_with_a_diagnosis(client: TestClient) -> None:
    r = client.post(
        "/v1/tune",
        json={
            "kc": 2.4,
            "requirements": {"contact_stiffness_ratio": 0.999, "free_motion_damping": 0.1001},
        },
    )
    body = _json(r)
    assert body["status"] == "infeasible"
    assert body["diagnosis"] and body["gains"] is None


def test_analyze_fp_and_dff(client: TestClient) -> None:
    body = _json(client.post("/v1/analyze", json={**PAPER, "gains": GAINS, "points": 50}))
    assert body["limits"]["gn_lim"] == pytest.approx(53.3, rel=2e-3)  # the paper's Gn_lim
    assert body["limits"]["bfp_min"] == pytest.approx(0.15)
    assert {"c1", "c2", "c3", "w", "zop_contact", "ideal"} <= set(body["curves"])
    assert len(body["curves"]["w"]) == 50
    assert all(set(c) == {"value", "bound", "ok"} for c in body["checks"].values())
    body = _json(client.post("/v1/analyze", json={**PAPER, "scheme": "dff"}))
    assert body["scheme"] == "dff" and body["dff"]["stable"] is False


def test_sweep_list_and_grid(client: TestClient) -> None:
    kcs = [0.05, 2.4, 48.0]
    body = _json(client.post("/v1/sweep", json={"kc": kcs}))
    assert body["count"] == 3 and [r["kc"] for r in body["results"]] == kcs
    assert body["summary"] == {"optimal": 3, "infeasible": 0, "error": 0}
    for r in body["results"]:
        assert set(r) >= RESULT_KEYS
    body = _json(client.post("/v1/sweep", json={"kc": {"min": 0.01, "max": 50, "num": 5}}))
    got = [r["kc"] for r in body["results"]]
    assert got[0] == 0.01 and got[-1] == 50.0 and got == sorted(got)
    assert got[2] == pytest.approx((0.01 * 50) ** 0.5)  # log spacing
    body = _json(
        client.post("/v1/sweep", json={"kc": {"min": 1, "max": 3, "num": 3, "spacing": "linear"}})
    )
    assert [r["kc"] for r in body["results"]] == [1.0, 2.0, 3.0]


def test_sweep_large_is_chunked_in_order(client: TestClient) -> None:
    n = 600
    body = _json(client.post("/v1/sweep", json={"kc": {"min": 0.01, "max": 50, "num": n}}))
    assert body["count"] == n == len(body["results"])
    got = [r["kc"] for r in body["results"]]
    assert got == sorted(got)


def test_pareto(client: TestClient) -> None:
    body = _json(client.post("/v1/pareto", json={"kc": 2.4, "points": 4}))
    assert body["kc"] == 2.4 and len(body["points"]) == 4
    assert {"contact_error", "free_motion_error", "gains", "certified"} <= set(body["points"][0])


def test_defaults_are_the_solvers_and_the_schemas(client: TestClient) -> None:
    body = _json(client.get("/v1/defaults"))
    assert body == json.loads(json.dumps(solver.defaults()))
    # the request schema documents the same defaults
    fields = TuneRequest.model_fields
    assert body["scheme"] == fields["scheme"].default
    assert body["margin"] == fields["margin"].default
    for section in ("plant", "band", "weights", "scaling", "requirements"):
        factory = fields[section].default_factory
        assert factory is not None, section
        assert body[section] == factory().model_dump(), section
    assert fields["contact"].default is None and body["contact"] is None


def test_probes(client: TestClient) -> None:
    assert _json(client.get("/healthz")) == {"status": "ok", "workers": None, "jobs": None}
    ready = _json(client.get("/readyz"))
    assert ready["status"] == "ready" and ready["jobs"] == "ok"


@pytest.mark.parametrize("kind", ["bode", "llewellyn", "region", "sweep", "pareto"])
def test_plots_by_accept(client: TestClient, problem, kind: str) -> None:
    body: dict[str, Any] = {"kc": 2.4}
    if kind == "sweep":
        body = {"kc": [0.05, 2.4, 48.0]}
    if kind == "pareto":
        body["points"] = 3
    url = f"/v1/plots/{kind}"
    r = client.post(url, json=body, headers={"Accept": "image/png"})
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert r.content.startswith(b"\x89PNG\r\n\x1a\n")
    r = client.post(url, json=body, headers={"Accept": "image/svg+xml"})
    assert r.status_code == 200 and r.headers["content-type"] == "image/svg+xml"
    assert b"<svg" in r.content[:2000]
    data = _json(client.post(url, json=body, headers={"Accept": "application/json"}))
    assert data["kind"] == kind
    problem(client.post(url, json=body, headers={"Accept": "text/html"}), 406)


def test_plot_of_an_infeasible_tuning(client: TestClient, problem) -> None:
    r = client.post(
        "/v1/plots/bode",
        json={
            "kc": 2.4,
            "requirements": {"contact_stiffness_ratio": 0.999, "free_motion_damping": 0.1001},
        },
        headers={"Accept": "application/json"},
    )
    body = problem(r, 422)
    assert body["type"] == "urn:bilatune:infeasible-plot"
    assert body["result"]["status"] == "infeasible"


def test_accept_negotiation() -> None:
    from bilatune.app.errors import ApiError
    from bilatune.app.routes.plots import negotiate

    assert negotiate(None) == "png"
    assert negotiate("*/*") == "png"
    assert negotiate("image/*") == "png"
    assert negotiate("image/svg+xml") == "svg"
    assert negotiate("application/json") == "json"
    assert negotiate("image/png;q=0.5, application/json") == "json"
    assert negotiate("text/html, image/svg+xml;q=0.1") == "svg"
    with pytest.raises(ApiError):
        negotiate("text/html")
    with pytest.raises(ApiError):
        negotiate("image/png;q=0")
