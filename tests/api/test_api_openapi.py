"""The OpenAPI schema: committed, typed, with units, ids, tags, examples and problem+json."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from bilatune.app.main import create_app
from bilatune.app.openapi import render

ROOT = Path(__file__).resolve().parents[2]
ROUTES = {
    ("post", "/v1/tune"): "tune",
    ("post", "/v1/analyze"): "analyze",
    ("post", "/v1/sweep"): "sweep",
    ("post", "/v1/pareto"): "pareto",
    ("get", "/v1/defaults"): "getDefaults",
    ("get", "/healthz"): "healthz",
    ("get", "/readyz"): "readyz",
    ("post", "/v1/plots/bode"): "plotBode",
    ("post", "/v1/plots/llewellyn"): "plotLlewellyn",
    ("post", "/v1/plots/region"): "plotRegion",
    ("post", "/v1/plots/sweep"): "plotSweep",
    ("post", "/v1/plots/pareto"): "plotPareto",
    ("post", "/v1/sweeps"): "createSweepJob",
    ("get", "/v1/sweeps/{job_id}"): "getSweepJob",
    ("get", "/v1/sweeps/{job_id}/results"): "getSweepJobResults",
    ("delete", "/v1/sweeps/{job_id}"): "deleteSweepJob",
    ("post", "/v1/sweeps/{job_id}/cancel"): "cancelSweepJob",
    ("get", "/metrics"): "metrics",
    ("post", "/v1/plots/approach"): "plotApproach",
    ("post", "/v1/simulate"): "simulate",
    ("post", "/v1/export"): "exportController",
    ("post", "/v1/identify/master"): "identifyMaster",
    ("post", "/v1/identify/stage"): "identifyStage",
    ("post", "/v1/identify/cantilever"): "identifyCantilever",
    ("post", "/v1/plots/identify"): "plotIdentify",
}
#: A unit in parentheses, or "(count)"/"(dimensionless)"; e.g. "(N/m)", "(m/(N·s))".
UNIT = re.compile(r"\((?:[^()]|\([^()]*\))+\)")


@pytest.fixture(scope="module")
def schema() -> dict[str, Any]:
    return create_app().openapi()


def test_committed_schema_is_current(schema: dict[str, Any]) -> None:
    committed = json.loads((ROOT / "openapi.json").read_text())
    assert committed == json.loads(json.dumps(schema)), "run `make openapi` and commit it"
    assert (ROOT / "openapi.json").read_text() == render(create_app())


def test_routes_ids_and_tags(schema: dict[str, Any]) -> None:
    found = {
        (m, p): op["operationId"] for p, ops in schema["paths"].items() for m, op in ops.items()
    }
    assert found == ROUTES
    for ops in schema["paths"].values():
        for op in ops.values():
            assert op.get("tags") and op.get("summary")


def test_errors_are_problem_json(schema: dict[str, Any]) -> None:
    for path, ops in schema["paths"].items():
        for op in ops.values():
            for code, resp in op["responses"].items():
                if code.startswith(("4", "5")):
                    assert list(resp["content"]) == ["application/problem+json"], (path, code)
            if path.startswith("/v1/sweeps"):  # jobs: queued, never solved in the request
                assert "401" in op["responses"], path
            elif path.startswith("/v1/"):
                assert {"401", "503", "504"} <= set(op["responses"]), path
            if "requestBody" in op:
                assert {"413", "422"} <= set(op["responses"]), path


BEHIND_THE_KEY = {(m, p) for (m, p) in ROUTES if p.startswith("/v1/") or p == "/metrics"}


def _security(schema: dict[str, Any]) -> dict[tuple[str, str], Any]:
    return {
        (m, p): op.get("security") for p, ops in schema["paths"].items() for m, op in ops.items()
    }


def test_the_default_deployment_publishes_the_key_as_optional(schema: dict[str, Any]) -> None:
    """Without a key the service accepts every request: the schema says the key is optional
    (the committed openapi.json is this deployment's)."""
    for route, security in _security(schema).items():
        if route in BEHIND_THE_KEY:
            assert security == [{}, {"HTTPBearer": []}], route
        else:
            assert security is None, route


@pytest.mark.parametrize("keys", ["api_key", "api_keys"])
def test_a_keyed_deployment_publishes_the_key_as_required(keys: str, tmp_path: Any) -> None:
    from bilatune.app.settings import Settings

    if keys == "api_key":
        settings = Settings(workers=0, api_key="k" * 20)
    else:
        (tmp_path / "keys").write_text("ada:" + "a" * 20 + "\n")
        settings = Settings(workers=0, api_keys=tmp_path / "keys")
    keyed = create_app(settings).openapi()
    for route, security in _security(keyed).items():
        if route in BEHIND_THE_KEY:
            assert security == [{"HTTPBearer": []}], route
        else:
            assert security is None, route
    assert keyed["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"


def _leaves(schema: dict[str, Any], name: str) -> list[tuple[str, dict[str, Any]]]:
    out = []
    for field, prop in schema["components"]["schemas"][name].get("properties", {}).items():
        kinds = {prop.get("type")} | {a.get("type") for a in prop.get("anyOf", [])}
        if kinds & {"number", "integer"}:
            out.append((f"{name}.{field}", prop))
    return out


def test_every_numeric_request_field_has_a_unit_and_an_example(schema: dict[str, Any]) -> None:
    names = [n for n in schema["components"]["schemas"] if n.endswith(("Request", "Range"))]
    names += ["Plant", "Contact", "Scaling", "Band", "Weights", "Requirements", "Gains"]
    names += ["KcRangePlot"]
    checked = 0
    for name in names:
        for path, prop in _leaves(schema, name):
            desc = prop.get("description", "")
            assert UNIT.search(desc), f"{path}: no unit in {desc!r}"
            assert prop.get("examples"), f"{path}: no example"
            checked += 1
    assert checked > 40


def test_request_examples_are_in_the_schema(schema: dict[str, Any]) -> None:
    for path in ("/v1/tune", "/v1/analyze"):
        body = schema["paths"][path]["post"]["requestBody"]["content"]["application/json"]
        assert body.get("examples"), path
    for name in ("TuneRequest", "SweepRequest", "ParetoRequest", "AnalyzeRequest"):
        assert schema["components"]["schemas"][name].get("examples"), name


def test_request_models_forbid_unknown_fields(schema: dict[str, Any]) -> None:
    for name, s in schema["components"]["schemas"].items():
        if name.endswith("Request") or name in ("Gains", "KcRange", "Plant", "Band"):
            assert s.get("additionalProperties") is False, name


def test_bounds_are_the_engines_tightened_by_the_services(schema: dict[str, Any]) -> None:
    """Each request field's schema is generated from the engine's spec: never looser."""
    from bilatune.solver.requests import REQUESTS

    comps = schema["components"]["schemas"]
    checked = 0
    for req in REQUESTS.values():
        props = comps[req.name]["properties"]
        for name, spec in req.fields.items():
            prop = props[name]
            if spec.kind in ("float", "int"):
                lo = prop.get("minimum", prop.get("exclusiveMinimum"))
                for a in prop.get("anyOf", []):
                    lo = a.get("minimum", a.get("exclusiveMinimum", lo))
                if spec.gt is not None or spec.ge is not None:
                    bound = spec.gt if spec.gt is not None else spec.ge
                    assert lo is not None and lo >= bound, (req.name, name)
                    checked += 1
            if spec.kind == "int" and spec.le is not None:
                assert prop["maximum"] <= spec.le, (req.name, name)
    assert checked >= 12


def test_no_description_states_its_unit_twice(schema: dict[str, Any]) -> None:
    twice = re.compile(r"\(([^()]+)\)\.?\s*\(\1\)")
    text = json.dumps(schema, ensure_ascii=False)
    assert not twice.search(text), twice.search(text)
