"""Bad input never gets a 5xx: malformed, deeply nested, huge and wrongly typed bodies, and
bad path parameters, on every route of the schema; each answer is a problem+json 4xx."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from bilatune.app.routes.common import TooDeepError, json_depth, parse_json

ROOT = Path(__file__).resolve().parents[2]

DEEP_ARRAY = b"[" * 10_000 + b"]" * 10_000
DEEP_OBJECT = b'{"a":' * 10_000 + b"1" + b"}" * 10_000

#: Bodies no route accepts (name: bytes).
BODIES: dict[str, bytes] = {
    "empty": b"",
    "malformed": b'{"kc": 2.4',
    "garbage": b"\x00\xff\xfe not json",
    "not utf-8": b'{"kc": "\xff"}',
    "deep array": DEEP_ARRAY,
    "deep object": DEEP_OBJECT,
    "deep unclosed": b"[" * 100_000,
    "deep in a field": b'{"kc": ' + b"[" * 5_000 + b"]" * 5_000 + b"}",
    "array": b"[]",
    "string": b'"kc"',
    "null": b"null",
    "number": b"2.4",
    "wrong type": b'{"kc": "soft"}',
    "object for a number": b'{"kc": {"a": {"b": {}}}}',
    "nan": b'{"kc": NaN}',
    "huge integer": b'{"kc": ' + b"9" * 5_000 + b"}",
    "duplicate": b'{"kc": 2.4, "kc": 3}',
    "unknown field": b'{"kc": 2.4, "gains": {"kfp_max": 1}}',
    "huge string": b'{"kc": 2.4, "scheme": "' + b"f" * 900_000 + b'"}',
    "over the limit": b'{"kc": [' + b"2.4," * 300_000 + b"2.4]}",
    "long list": b'{"kc": [' + b"1e-300," * 20_000 + b"1]}",
    "wide object": b"{" + b",".join(b'"k%d": 1' % i for i in range(20_000)) + b"}",
}

#: Path parameters no route has.
JOB_IDS = ["nosuch", "x" * 10_000, "..%2F..%2Fetc", "%00", "a b", "é" * 50]


def _operations(client: TestClient) -> list[tuple[str, str, dict[str, Any]]]:
    schema = client.get("/openapi.json").json()
    return [(m, p, op) for p, ops in schema["paths"].items() for m, op in ops.items()]


def _check(r: Any, where: str) -> None:
    assert r.status_code < 500, (where, r.status_code, r.text[:300])
    if r.status_code >= 400:
        assert r.headers["content-type"].startswith("application/problem+json"), where
        assert "Traceback" not in r.text, where
        assert len(r.content) < 20_000, (where, "echoes the input")


def test_no_bad_body_gets_a_5xx_on_any_route(client: TestClient) -> None:
    checked = 0
    for method, path, op in _operations(client):
        if "requestBody" not in op:
            continue
        url = path.replace("{kind}", "bode")
        for name, body in BODIES.items():
            for ctype in ("application/json", "text/plain"):
                r = client.request(method, url, content=body, headers={"Content-Type": ctype})
                _check(r, f"{method} {url} {name} {ctype}")
                assert 400 <= r.status_code < 500, (url, name, r.status_code)
                checked += 1
    assert checked >= 13 * len(BODIES) * 2


def test_no_bad_path_or_header_gets_a_5xx(client: TestClient) -> None:
    for method, path, _ in _operations(client):
        if "{job_id}" not in path:
            continue
        for job_id in JOB_IDS:
            _check(client.request(method, path.replace("{job_id}", job_id)), f"{path} {job_id}")
    for accept in ("", "*/*;q=x", "image/png;q=2", ",,,", "a/b/c" * 1000):
        _check(client.get("/v1/sweeps/nosuch/results", headers={"Accept": accept}), accept)
        r = client.post("/v1/plots/bode", json={"kc": 2.4}, headers={"Accept": accept})
        _check(r, accept)


def test_no_odd_method_query_or_header_gets_a_5xx(client: TestClient) -> None:
    odd = {"X-Client-ID": "x" * 5000, "Accept": "*/*", "Content-Type": "application/json"}
    for method, path, _ in _operations(client):
        url = path.replace("{job_id}", "nosuch").replace("{kind}", "bode")
        for other in ("PUT", "PATCH", "DELETE", "POST", "GET"):
            if other.lower() != method:
                _check(client.request(other, url, content=b"{}"), f"{other} {url}")
        r = client.request(method, url + "?a=%ff&b=" + "c" * 5000, content=b"{}", headers=odd)
        _check(r, f"{method} {url} with a query and odd headers")


@pytest.mark.parametrize("body", [DEEP_ARRAY, DEEP_OBJECT], ids=["array", "object"])
def test_deep_json_is_a_422_naming_the_limit(client: TestClient, problem, body: bytes) -> None:
    r = client.post("/v1/tune", content=body, headers={"Content-Type": "application/json"})
    out = problem(r, 422)
    assert out["errors"][0]["type"] == "json_too_deep"
    assert "deeper than 32 levels" in out["errors"][0]["reason"]


def test_depth_is_counted_outside_strings_and_at_the_limit() -> None:
    assert json_depth(b'{"a": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[["}', 4) == 1
    assert json_depth(b'{"a": "\\"[[[[[[[[[[", "b": [[1]]}', 4) == 3
    at = b"[" * 32 + b"]" * 32
    assert parse_json(at, 32) is not None
    with pytest.raises(TooDeepError):
        parse_json(b"[" + at + b"]", 32)
    # escapes: an even run of backslashes ends before a real quote
    assert json_depth(b'["\\\\", [[[[[[1]]]]]]]', 4) == 7
    assert json_depth(b'["\\\\\\"[[[[[[", 1]', 4) == 1
    # a string that never closes, full of escaped quotes: linear, not a regex backtracking
    opened = b"[" * 40 + b'"' + b'\\"' * 200_000
    assert json_depth(opened, 32) == 40
    # brackets in strings do not count, however many
    text = json.dumps({"kc": 2.4, "note": "[" * 1000}).encode()
    assert parse_json(text, 32)["kc"] == 2.4


def test_importing_the_app_reads_no_environment() -> None:
    env = {**os.environ, "BILATUNE_PORT": "not a port", "BILATUNE_WORKERS": "-1"}
    code = "import bilatune.app.main as m; assert callable(m.create_app)"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT.parent, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]
    # `uvicorn bilatune.app.main:app` still finds an app: built on first use
    code = "import bilatune.app.main as m, fastapi; assert isinstance(m.app, fastapi.FastAPI)"
    env = {**os.environ, "BILATUNE_WORKERS": "0"}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT.parent, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]


@pytest.mark.parametrize(
    ("prefix", "ok"),
    [
        ("bilatune", True),
        ("_x9", True),
        ("a" * 64, True),
        ("a" * 65, False),
        ("x" * 10_000, False),
        ("9lives", False),
        ("two words", False),
        ("", False),
    ],
)
def test_the_export_prefix_rule_is_one(client: TestClient, prefix: str, ok: bool) -> None:
    """A C identifier of at most 64 characters, for the library and the service alike."""
    from bilatune import solver
    from bilatune.models._validate import ValidationError

    body = {"kc": 2.4, "scaling": {"af": 6e6, "ad": 5e4}, "prefix": prefix}
    r = client.post("/v1/export", json=body, headers={"Accept": "text/x-c"})
    try:
        solver.export_controller(fmt="c", **body)  # type: ignore[arg-type]
        library = True
    except ValidationError as e:
        assert e.field == "prefix" and len(str(e)) < 300
        library = False
    assert library == ok == (r.status_code == 200), (r.status_code, r.text[:300])
    if not ok:
        assert r.json()["errors"][0]["field"] == "prefix" and len(r.content) < 2000


@pytest.mark.parametrize("weight", [0.0, 1e-12, 5e-10, 1e-9, 1.0])
def test_the_weight_rule_is_one(client: TestClient, weight: float) -> None:
    """A weight is 0 (off) or at least 1e-9, for the library and the service alike."""
    from bilatune import solver
    from bilatune.models._validate import ValidationError

    body = {"kc": 2.4, "weights": {"damping": weight}}
    r = client.post("/v1/tune", json=body)
    try:
        solver.tune(**body)  # type: ignore[arg-type]
        library = True
    except ValidationError as e:
        assert e.field == "weights.damping", e.field
        library = False
    assert library == (r.status_code == 200) == (weight == 0 or weight >= 1e-9), r.text[:300]
