"""POST /v1/simulate (JSON or CSV by Accept), POST /v1/export, POST /v1/plots/approach."""

from __future__ import annotations

import csv
import io
from typing import Any

import pytest
from fastapi.testclient import TestClient

from bilatune import sim, solver
from tests.helpers import fig8

FIG8 = fig8(16.0)


def _json(r: Any) -> Any:
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("application/json")
    return r.json()


def test_simulate_is_the_engines_result(client: TestClient) -> None:
    body = _json(client.post("/v1/simulate", json=FIG8))
    expected = solver.simulate(**FIG8).to_dict()
    assert body == expected
    assert [e["kind"] for e in body["events"]] == ["pull_in", "contact", "pull_off"]
    assert body["verdict"]["bounded"] is True
    n = len(body["series"]["t"])
    assert n == 16.0 / 0.005 + 1 and all(len(v) == n for v in body["series"].values())


def test_simulate_csv_by_accept(client: TestClient) -> None:
    r = client.post("/v1/simulate", json=FIG8, headers={"Accept": "text/csv"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0][:4] == ["t (s)", "xm (m)", "vm (m/s)", "fm (N)"]
    js = _json(client.post("/v1/simulate", json=FIG8))
    assert len(rows) - 1 == len(js["series"]["t"])
    assert [float(x[3]) for x in rows[1:]] == js["series"]["fm"]
    r = client.post("/v1/simulate", json=FIG8, headers={"Accept": "image/png"})
    assert r.status_code == 406 and r.headers["content-type"] == "application/problem+json"


def test_simulate_errors_name_the_field(client: TestClient) -> None:
    cases = [
        ({"kc": 2.4, "experiment": {"duration": 1000.0}}, "experiment.duration"),  # > 50,000
        ({"kc": 2.4, "experiment": {"operator": {"speed": 0}}}, "experiment.operator.speed"),
        ({"kc": 2.4, "experiment": {"interaction": {"pull_off": 1e-12}}}, None),
        ({"kc": 2.4, "scheme": "dff", "gains": {"kfp": 1, "bfp": 1, "gn": 1}}, "gains"),
        ({"kc": 2.4, "experiment": {"wind": 1}}, "experiment.wind"),
    ]
    for body, field in cases:
        r = client.post("/v1/simulate", json=body)
        assert r.status_code == 422, (body, r.text)
        errs = r.json()["errors"]
        if field is None:
            assert errs[0]["field"] == "experiment.interaction.pull_off"
        else:
            assert errs[0]["field"] == field, errs


def test_simulate_infeasible_tuning(client: TestClient) -> None:
    r = client.post("/v1/simulate", json={"kc": 2.4, "requirements": {"free_motion_damping": 0.1}})
    assert r.status_code == 422
    p = r.json()
    assert p["type"] == "urn:bilatune:infeasible-tuning" and p["errors"][0]["field"] == "gains"
    assert p["result"]["status"] == "infeasible" and p["result"]["diagnosis"]["relax"]


def test_export_json_and_c(client: TestClient) -> None:
    body = {"kc": 2.4, "scaling": {"af": 6e6, "ad": 5e4}}
    d = _json(client.post("/v1/export", json=body))
    c = sim.from_json(d)
    assert isinstance(c, sim.FPController)
    tuned = solver.tune(**body).to_dict()["gains"]
    # The same tuning, to the bit: the engine's answer depends on the request alone.
    for k in ("kfp", "bfp", "gn"):
        assert getattr(c, k) == tuned[k], k
    r = client.post("/v1/export", json={**body, "prefix": "lab"}, headers={"Accept": "text/x-c"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/x-c")
    assert "static inline void lab_step(" in r.text and "LAB_FM_MAX 5.0" in r.text
    r = client.post("/v1/export", json={**body, "prefix": "9lab"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "prefix"


def test_plot_approach(client: TestClient) -> None:
    r = client.post("/v1/plots/approach", json=FIG8)
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert r.content.startswith(b"\x89PNG")
    d = _json(client.post("/v1/plots/approach", json=FIG8, headers={"Accept": "application/json"}))
    assert d["kind"] == "approach" and len(d["t"]) == len(d["fm"]) == len(d["af_fe"])
    assert [e["kind"] for e in d["events"]] == ["pull_in", "contact", "pull_off"]
    r = client.post(
        "/v1/plots/approach", json={"kc": 2.4, "requirements": {"free_motion_damping": 0.1}}
    )
    assert r.status_code == 422 and r.json()["type"] == "urn:bilatune:infeasible-plot"


def test_the_client_returns_the_librarys_result(client: TestClient) -> None:
    import bilatune

    rig = bilatune.connect("http://testserver", transport=client._transport)
    r = rig.simulate(**FIG8)
    assert isinstance(r, bilatune.SimulateResult)
    assert r.to_dict() == solver.simulate(**FIG8).to_dict()
    assert r.event("pull_off") is not None and r.verdict.bounded
    header = rig.export_controller(2.4, fmt="c", scheme="dff", scaling={"af": 1.2e5})
    assert "bilatune_step(" in header
    with pytest.raises(bilatune.ValidationError) as e:
        rig.simulate(2.4, experiment={"operator": {"speed": 0}})
    assert e.value.field == "experiment.operator.speed"


def test_simulate_duration_at_the_service_limit(client: TestClient) -> None:
    from bilatune.app.schemas import MAX_SIMULATE_SAMPLES

    te = 0.005
    limit = MAX_SIMULATE_SAMPLES * te
    body = {
        "kc": 2.4,
        "scheme": "dff",
        "scaling": {"af": 1e5, "ad": 5e4},
        "experiment": {"duration": limit, "gap": 1e-3},
    }
    r = client.post("/v1/simulate", json=body)
    assert r.status_code == 200, r.text
    assert len(r.json()["series"]["t"]) == MAX_SIMULATE_SAMPLES + 1
    body["experiment"]["duration"] = limit + te
    r = client.post("/v1/simulate", json=body)
    assert r.status_code == 422
    err = r.json()["errors"][0]
    assert err["field"] == "experiment.duration" and f"{limit:g} s" in err["reason"]


def test_simulate_runs_the_destabilizing_pair_analyze_gives(client: TestClient) -> None:
    from bilatune.sim import pair_experiment

    request = {
        "kc": 2.4,
        "gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0},
        "scaling": {"af": 6e6, "ad": 5e4},
    }
    a = _json(client.post("/v1/analyze", json=request))
    d = a["stability"]["destabilizing"]
    assert d["found"] and d["pole"]["modulus"] > 1.0
    exp = pair_experiment(d["hand"], d["environment"], duration=2.0)
    r = _json(client.post("/v1/simulate", json={**request, "experiment": exp}))
    assert r["verdict"]["bounded"] is False and r["verdict"]["diverged_at"] is not None
    assert r["experiment"]["interaction"]["sample_mass"] == d["environment"]["mass"]
    assert r["experiment"]["hand"]["stiffness"] == d["hand"]["stiffness"]
