"""The OpenAPI schema: problem+json error bodies; ``python -m app.openapi openapi.json``.

The schema publishes the security the deployment enforces: with keys (``BILATUNE_API_KEY``
or ``BILATUNE_API_KEYS``) the bearer key is required on every route behind it; without, it
is optional (``security: [{}, {"HTTPBearer": []}]``: no key, or one that is ignored). The
committed ``openapi.json`` is the default deployment's (no key); a test keeps it equal to
``create_app().openapi()`` and checks the keyed variant (``make openapi`` rewrites it).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from .errors import PROBLEM_JSON

__all__ = ["install", "main", "render"]


#: FastAPI's own 422 body, which this service never sends (its handler answers a Problem).
_FASTAPI_422 = "#/components/schemas/HTTPValidationError"
_PROBLEM = "#/components/schemas/Problem"


def _problem_media(schema: dict[str, Any]) -> None:
    """Error responses are ``application/problem+json`` Problems, not ``application/json``.

    FastAPI documents a 422 of its own (``HTTPValidationError``) on routes with parameters
    (the job routes' path); the service's handler answers those as a Problem, so the schema
    says so, and FastAPI's two unused components are dropped.
    """
    for path in schema.get("paths", {}).values():
        for op in path.values():
            for code, response in op.get("responses", {}).items():
                content = response.get("content")
                if code[:1] in "45" and content and "application/json" in content:
                    content[PROBLEM_JSON] = content.pop("application/json")
                body = (content or {}).get(PROBLEM_JSON, {})
                if body.get("schema", {}).get("$ref") == _FASTAPI_422:
                    body["schema"] = {"$ref": _PROBLEM}
                    response["description"] = (
                        "Invalid input: a parameter is malformed; `errors` names it."
                    )
    components = schema.get("components", {}).get("schemas", {})
    for name in ("HTTPValidationError", "ValidationError"):
        components.pop(name, None)


def _record_bodies(schema: dict[str, Any]) -> None:
    """The JSON bodies of /v1/identify/* (their routes read JSON or CSV themselves)."""
    from .routes.identify import component_schemas

    comps = schema.setdefault("components", {}).setdefault("schemas", {})
    for name, body in component_schemas().items():
        comps.setdefault(name, body)


def _security(schema: dict[str, Any], secured: bool) -> None:
    """Without keys, the bearer scheme is optional on the routes that declare it."""
    if secured:
        return
    for path in schema.get("paths", {}).values():
        for op in path.values():
            security = op.get("security")
            if security and {} not in security:
                op["security"] = [{}, *security]


def install(app: FastAPI, *, secured: bool = False) -> None:
    """Make ``app.openapi()`` return the service's schema (built once); ``secured``: the
    deployment requires a key."""

    def schema() -> dict[str, Any]:
        if app.openapi_schema is None:
            s = get_openapi(
                title=app.title,
                version=app.version,
                summary=app.summary,
                description=app.description,
                routes=app.routes,
                tags=app.openapi_tags,
            )
            _problem_media(s)
            _security(s, secured)
            _record_bodies(s)
            app.openapi_schema = s
        return app.openapi_schema

    app.openapi = schema  # type: ignore[method-assign]


def render(app: FastAPI) -> str:
    """The schema as text: sorted keys, indent 2, trailing newline."""
    return json.dumps(app.openapi(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the schema to the file named in ``argv`` (stdout without one)."""
    from .main import create_app
    from .settings import Settings

    args = sys.argv[1:] if argv is None else argv
    # the default deployment's schema, whatever keys the environment has
    text = render(create_app(Settings(workers=0, api_key=None, api_keys=None)))
    if args:
        Path(args[0]).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
