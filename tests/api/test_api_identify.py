"""POST /v1/identify/*: JSON arrays or a streamed CSV, the contract's answers, the errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from fastapi.testclient import TestClient

from bilatune import identify
from bilatune.models import Plant
from bilatune.sim.records import Sensor, master_records, stage_records, thermal_records

from .conftest import make_client

ROOT = Path(__file__).resolve().parents[2]
SPEC: dict[str, Any] = json.loads((ROOT / "openapi.json").read_text(encoding="utf-8"))


def _valid(path: str, body: Any) -> None:
    schema = SPEC["paths"][path]["post"]["responses"]["200"]["content"]["application/json"]
    root = {**schema["schema"], "components": SPEC["components"]}
    jsonschema.validate(body, root, cls=jsonschema.Draft202012Validator)


def _csv(columns: dict[str, np.ndarray]) -> bytes:
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    lines = [",".join(names)] + [",".join(f"{v:.10g}" for v in row) for row in rows]
    return ("\n".join(lines) + "\n").encode()


@pytest.fixture(scope="module")
def master_record() -> dict[str, np.ndarray]:
    t, f, y = master_records(
        Plant(), 1500, 1, np.random.default_rng(7), sensor=Sensor(white=2e-6, quantum=1e-6)
    )
    return {"t": t, "force": f[0], "position": y[0]}


def test_json_and_csv_give_the_library_answer(client: TestClient, master_record) -> None:
    lib = identify.master(**master_record).to_dict()
    body = {k: v.tolist() for k, v in master_record.items()}
    r = client.post("/v1/identify/master", json=body)
    assert r.status_code == 200, r.text
    _valid("/v1/identify/master", r.json())
    # The same numbers to rounding: the worker's BLAS runs single-threaded (OMP_NUM_THREADS=1),
    # this process's may not, and a threaded dot product sums in another order.
    for name, e in lib["estimates"].items():
        for key, v in e.items():
            assert r.json()["estimates"][name][key] == pytest.approx(v, rel=1e-9), (name, key)
    csv = client.post(
        "/v1/identify/master", content=_csv(master_record), headers={"content-type": "text/csv"}
    )
    assert csv.status_code == 200, csv.text
    got = csv.json()["estimates"]["mv"]["value"]
    assert got == pytest.approx(lib["estimates"]["mv"]["value"], rel=1e-6)  # CSV: 10 digits


def test_stage_and_cantilever(client: TestClient) -> None:
    t, ref, y = stage_records(
        Plant(te=1e-4), 1500, 1, np.random.default_rng(8), sensor=Sensor(white=2e-9)
    )
    r = client.post(
        "/v1/identify/stage",
        content=_csv({"t": t, "reference": ref[0], "position": y[0]}),
        headers={"content-type": "text/csv; charset=utf-8"},
    )
    assert r.status_code == 200, r.text
    _valid("/v1/identify/stage", r.json())
    assert set(r.json()["plant"]) == {"tau1", "tau2"}
    t, z = thermal_records(
        2.4, 70e3, 60.0, 280e3, 2**14, 1, np.random.default_rng(9), background=1e-28
    )
    r = client.post(
        "/v1/identify/cantilever?temperature=300&detection=none",
        content=_csv({"t": t, "deflection": z[0]}),
        headers={"content-type": "text/csv"},
    )
    assert r.status_code == 200, r.text
    _valid("/v1/identify/cantilever", r.json())
    assert r.json()["kc"]["low"] < r.json()["kc"]["value"] < r.json()["kc"]["high"]


def test_the_plot_by_accept(client: TestClient, master_record) -> None:
    r = client.post(
        "/v1/identify/master",
        content=_csv(master_record),
        headers={"content-type": "text/csv", "accept": "image/svg+xml"},
    )
    assert r.status_code == 200 and r.headers["content-type"].startswith("image/svg+xml")
    assert b"<svg" in r.content


def test_the_identify_plot_kind(client: TestClient, master_record) -> None:
    # /v1/plots/identify: the record with its kind, answered like every plot kind.
    body = {"record": "master", **{k: v.tolist() for k, v in master_record.items()}}
    png = client.post("/v1/plots/identify", json=body)
    assert png.status_code == 200 and png.headers["content-type"] == "image/png", png.text
    assert png.content.startswith(b"\x89PNG")
    svg = client.post("/v1/plots/identify", json=body, headers={"accept": "image/svg+xml"})
    assert svg.status_code == 200 and b"<svg" in svg.content
    data = client.post("/v1/plots/identify", json=body, headers={"accept": "application/json"})
    assert data.status_code == 200, data.text
    d = data.json()
    assert d["kind"] == "identify" and d["record"] == "master"
    lib = identify.master(**master_record).estimates.mv.value
    assert d["result"]["estimates"]["mv"]["value"] == pytest.approx(lib, rel=1e-9)
    n = len(d["x"]["values"])
    assert n == len(d["measured"]["values"]) == len(d["predicted"]["values"]) > 100
    csv = client.post(
        "/v1/plots/identify?record=master",
        content=_csv(master_record),
        headers={"content-type": "text/csv", "accept": "application/json"},
    )
    assert csv.status_code == 200 and csv.json()["record"] == "master", csv.text
    for bad, url in (({**body, "record": "arm"}, "/v1/plots/identify"),):
        r = client.post(url, json=bad)
        assert r.status_code == 422 and r.json()["errors"][0]["field"] == "record", r.text
    r = client.post(
        "/v1/plots/identify", content=_csv(master_record), headers={"content-type": "text/csv"}
    )
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "record", r.text
    r = client.post("/v1/plots/identify", json={**body, "position": None})
    assert r.status_code == 422, r.text


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        (b"t,force,position\n", "body", "no data rows"),
        (b"t,force\n0,1\n0.005,2\n", "position", "missing"),
        (b"t,force,position\n0,1,2,5\n", "body", "fields"),
        (b"t,force,position\n0,1,x\n", "position", "not a number"),
        (b"t,force,position\n" + b"0,1,0\n" * 100, "t", "strictly increasing"),
    ],
    ids=["header-only", "missing-column", "comma-decimal", "text", "t-repeats"],
)
def test_bad_csv_is_a_422_naming_the_column(
    client: TestClient, body: bytes, field: str, words: str
) -> None:
    r = client.post("/v1/identify/master", content=body, headers={"content-type": "text/csv"})
    assert r.status_code == 422, r.text
    err = r.json()["errors"][0]
    assert err["field"] == field and words in err["reason"], err


def test_bad_json_and_options(client: TestClient, master_record) -> None:
    body = {k: v.tolist() for k, v in master_record.items()}
    r = client.post("/v1/identify/master", json={**body, "bogus": 1})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "bogus"
    r = client.post(
        "/v1/identify/master", json={**body, "position": [1e6 * v for v in body["position"]]}
    )
    assert r.status_code == 422 and "µm" in r.json()["errors"][0]["reason"]
    r = client.post(
        "/v1/identify/cantilever?temperature=hot",
        content=b"t,deflection\n0,0\n",
        headers={"content-type": "text/csv"},
    )
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "temperature"
    r = client.post("/v1/identify/master", content=b"<x/>", headers={"content-type": "text/xml"})
    assert r.status_code == 415


def test_rows_and_bytes_over_the_limits_are_413() -> None:
    with make_client(workers=0, identify_max_body_size=4096) as c:
        r = c.post(
            "/v1/identify/master",
            content=b"t,force,position\n" + b"0,0,0\n" * 2000,
            headers={"content-type": "text/csv"},
        )
        assert r.status_code == 413, r.text
    rows = b"t,force,position\n" + b"0,0,0\n" * (identify.MAX_ROWS + 1)
    with make_client(workers=0) as c:
        r = c.post("/v1/identify/master", content=rows, headers={"content-type": "text/csv"})
        assert r.status_code == 413, r.text
        assert "rows" in r.json()["detail"]
