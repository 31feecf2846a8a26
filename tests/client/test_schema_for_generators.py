"""The published schema is one client generators understand.

Checked on the committed openapi.json (``tests/api/test_api_openapi.py`` keeps it equal to
the app's): plain named components, no request-level ``anyOf``, nullable only where the
description says what null means, a unit on every quantity, problem+json on every error,
and, in the package openapi-python-client generates, no nameless partial models and one
enum per set of choices.
"""

from __future__ import annotations

import json
import re
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCHEMA: dict[str, Any] = json.loads((ROOT / "openapi.json").read_text(encoding="utf-8"))
COMPONENTS: dict[str, Any] = SCHEMA["components"]["schemas"]
PROBLEM = "#/components/schemas/Problem"

#: Units a quantity's description names in parentheses.
UNITS = {
    "N",
    "N/m",
    "N·s/m",
    "m/(N·s)",
    "m²/(N·s)²",
    "m",
    "m/s",
    "s",
    "ms",
    "1/s",
    "Hz",
    "rad/s",
    "kg",
    "Pa",
    "J",
    "°",
    "count",
    "dimensionless",
    # Check is shared by every condition of Checks, each of which names its unit
    "the unit its condition in Checks names",
    "the unit of the value",
    # identification: an Estimate is in its parameter's unit, which its field names
    "the parameter's SI unit",
    "K",
    "m/V",
    "kg/m³",
    "Pa·s",
    "m²/Hz",
}
#: Numbers that are not quantities.
NOT_QUANTITIES = {("Problem", "status")}
_PAREN = re.compile(r"\(((?:[^()]|\([^()]*\))*)\)")


def _properties() -> Iterator[tuple[str, str, dict[str, Any]]]:
    for name, component in COMPONENTS.items():
        for prop, schema in (component.get("properties") or {}).items():
            yield name, prop, schema


def _alternatives(schema: dict[str, Any]) -> list[dict[str, Any]]:
    alts: list[dict[str, Any]] = schema.get("anyOf") or schema.get("oneOf") or [schema]
    return alts


def _nullable(schema: dict[str, Any]) -> bool:
    return any(a.get("type") == "null" for a in _alternatives(schema))


def _numeric(schema: dict[str, Any]) -> bool:
    for a in _alternatives(schema):
        if a.get("type") in ("number", "integer"):
            return True
        if a.get("type") == "array" and _numeric(a.get("items") or {}):
            return True
    return False


def _description(schema: dict[str, Any]) -> str:
    """A property's description, or that of the component it refers to."""
    if "description" in schema:
        return str(schema["description"])
    for a in _alternatives(schema):
        ref = a.get("$ref")
        if ref:
            return str(COMPONENTS[ref.rsplit("/", 1)[1]].get("description", ""))
    return ""


def test_components_are_plain_named_objects_or_enums() -> None:
    for name, component in COMPONENTS.items():
        assert re.fullmatch(r"[A-Z][A-Za-z]+", name), f"{name}: not a plain name"
        for key in ("anyOf", "oneOf", "allOf"):
            assert key not in component, f"{name}: a top-level {key}"
        assert component.get("type") in ("object", "string"), name
        assert component.get("description"), f"{name}: no description"
    assert "HTTPValidationError" not in COMPONENTS  # FastAPI's 422, never sent


def test_every_property_is_described_and_every_quantity_has_its_unit() -> None:
    for name, prop, schema in _properties():
        text = _description(schema)
        assert text, f"{name}.{prop}: no description"
        if not _numeric(schema) or (name, prop) in NOT_QUANTITIES:
            continue
        units = [u for u in _PAREN.findall(text) if u in UNITS]
        assert len(units) == 1, f"{name}.{prop}: unit {units or 'missing'} in {text!r}"


def test_nullable_only_where_the_description_says_what_null_means() -> None:
    for name, prop, schema in _properties():
        if _nullable(schema):
            assert "null" in _description(schema), f"{name}.{prop}: null means nothing said"


def test_optional_fields_are_absent_not_null_when_null_means_nothing() -> None:
    # an optional field without a default is one a client leaves out: not nullable
    for name, component in COMPONENTS.items():
        required = set(component.get("required", ()))
        for prop, schema in (component.get("properties") or {}).items():
            if prop not in required and "default" not in schema and _nullable(schema):
                assert "null" in _description(schema), f"{name}.{prop}"


def test_the_sweeps_kc_is_a_list_or_a_grid_told_apart_by_type() -> None:
    for request in ("SweepRequest", "PlotSweepRequest"):
        kc = COMPONENTS[request]["properties"]["kc"]
        kinds = [a.get("type") or a["$ref"].rsplit("/", 1)[1] for a in kc["oneOf"]]
        assert kinds[0] == "array" and kinds[1].startswith("KcRange"), kinds
        grid = COMPONENTS[kinds[1]]
        assert grid["type"] == "object" and set(grid["required"]) == {"min", "max", "num"}


def test_every_error_response_is_a_problem() -> None:
    count = 0
    for path, ops in SCHEMA["paths"].items():
        for method, op in ops.items():
            for code, response in op["responses"].items():
                if code[0] not in "45":
                    continue
                count += 1
                content = response.get("content", {})
                assert list(content) == ["application/problem+json"], (path, method, code)
                assert content["application/problem+json"]["schema"] == {"$ref": PROBLEM}
    assert count > 100


def test_the_generated_package_has_named_models_and_one_enum_per_choice(
    generated: types.ModuleType,
) -> None:
    import enum
    import importlib

    models = importlib.import_module(f"{generated.__name__}.models")
    files = sorted(p.stem for p in Path(models.__file__).parent.glob("*.py"))
    for stem in files:
        assert not re.search(r"_type_\d|_response_\d{3}|_item$|\d$", stem), stem
    enums: dict[tuple[str, ...], str] = {}
    for name in models.__all__:
        obj = getattr(models, name)
        if isinstance(obj, type) and issubclass(obj, enum.Enum):
            values = tuple(sorted(str(m.value) for m in obj))
            assert values not in enums, f"{name} repeats {enums.get(values)}"
            enums[values] = name
    assert {"Scheme", "Spacing", "JobStatus"} <= set(enums.values())


@pytest.mark.parametrize("request_name", ["TuneRequest", "SweepRequest", "AnalyzeRequest"])
def test_cross_field_rules_are_stated_in_the_description(request_name: str) -> None:
    text = COMPONENTS[request_name]["description"]
    assert "Rules checked by the engine" in text and "band.w_min < band.w_max" in text
