"""POST /v1/identify/{master,stage,cantilever}: the rig identified from its records.

A record is a JSON object of column arrays and scalar options, or a ``text/csv`` body (a
header of column names, then rows) with the options as query parameters. A CSV is parsed
as it streams in (``identify.CsvReader``), up to ``MAX_ROWS`` rows and the route's body
limit (``identify_max_body_size``, raised for these routes only): beyond either, a 413.
``Accept: image/png`` or ``image/svg+xml`` answers the fit's plot instead of the result.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response
from pydantic import Field, create_model
from starlette.requests import ClientDisconnect

from ... import identify as idf
from ...identify.records import TooManyRowsError
from ...identify.run import KINDS, Kind
from ...models._validate import Spec, ValidationError, specs
from ..auth import AUTH
from ..errors import ApiError, engine_errors, invalid_input, problem_response
from ..schemas import Strict, _choices, _option_model, response_model
from .common import V1_ERRORS, errors, gone_hooks, parse_json

__all__ = ["PREFIX", "router"]

PREFIX = "/v1/identify/"
router = APIRouter(tags=["identification"], dependencies=AUTH)

#: Media types of the answer, by Accept; the default first.
ANSWERS = {"application/json": "json", "image/png": "png", "image/svg+xml": "svg"}

_COLUMN_HELP = {
    "t": ("s", "Sample times, uniform"),
    "force": ("N", "Force command, held over each period"),
    "position": ("m", "Measured position"),
    "velocity": ("m/s", "Measured velocity (instead of position)"),
    "reference": ("m", "Position reference sent to the stage, held over each period"),
    "deflection": ("m", "Thermal deflection (V with invols)"),
    "f": ("Hz", "Frequencies of a one-sided PSD, increasing"),
    "psd": ("m²/Hz", "One-sided PSD of the deflection (V²/Hz with invols)"),
}


def _body_model(k: Kind) -> Any:
    """The JSON body's schema: the columns (arrays) and the options (from their specs)."""
    fields: dict[str, Any] = {}
    for c in k.columns:
        unit, help_ = _COLUMN_HELP[c]
        required = c in k.required
        desc = (
            f"{help_} ({unit})."
            if required
            else (f"{help_} ({unit}); null or absent: not in this record (give the alternative).")
        )
        ann: Any = list[float] if required else list[float] | None
        fields[c] = (
            ann,
            Field(... if required else None, description=desc, max_length=idf.MAX_ROWS),
        )
    opts = _option_model(k.options)
    for name, f in opts.model_fields.items():
        fields[name] = (f.annotation, f)
    name = f"Identify{k.name.title()}Request"
    return create_model(name, __base__=Strict, __doc__=k.summary + ".", **fields)


def _query_parameters(k: Kind) -> list[dict[str, Any]]:
    out = []
    for name, spec in specs(k.options).items():
        schema: dict[str, Any] = {"type": "number" if spec.kind == "float" else "string"}
        if spec.choices:  # the body's enum component, not a second one
            enum_name = _choices(spec, k.options.__name__, name).__name__
            schema = {"$ref": f"#/components/schemas/{enum_name}"}
        out.append(
            {
                "name": name,
                "in": "query",
                "required": False,
                "description": spec.describe() + " (with a text/csv body)",
                "schema": schema,
            }
        )
    return out


def _query_options(k: Kind, request: Request) -> dict[str, Any]:
    """The options of a CSV body, from the query string (each checked by its spec)."""
    known = specs(k.options)
    out: dict[str, Any] = {}
    for name, text in request.query_params.items():
        spec: Spec | None = known.get(name)
        if spec is None:
            raise ValidationError(name, f"unknown query parameter (allowed: {', '.join(known)})")
        if spec.kind == "float":
            if text.lower() == "null":
                out[name] = None
                continue
            try:
                out[name] = float(text)
            except ValueError:
                raise ValidationError(name, f"must be a number, got {text!r}") from None
        else:
            out[name] = text
    return out


async def _read(request: Request, limit: int, csv: bool) -> Any:
    """The body, streamed: a CSV parsed chunk by chunk, JSON collected; 413 past ``limit``."""
    size = 0
    reader = idf.CsvReader() if csv else None
    parts: list[bytes] = []
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ApiError(
                413, "body-too-large", f"The request body is over the limit of {limit} bytes."
            )
        if reader is not None:
            reader.feed(chunk)
        else:
            parts.append(chunk)
    if reader is not None:
        return reader.close()
    return b"".join(parts)


def _endpoint(k: Kind) -> Any:
    async def endpoint(request: Request) -> Response:
        state = request.app.state
        ctype = (request.headers.get("content-type") or "application/json").split(";")[0]
        ctype = ctype.strip().lower()
        if ctype not in ("application/json", "text/csv"):
            raise ApiError(
                415,
                "unsupported-media-type",
                f"The body must be JSON or CSV (application/json, text/csv), not {ctype!r}.",
                headers={"Accept-Post": "application/json, text/csv"},
            )
        fmt = _answer(request.headers.get("accept"))
        limit = state.settings.identify_max_body_size
        if ctype == "text/csv":
            columns = await _read(request, limit, csv=True)
            options = _query_options(k, request)
        else:
            raw = await _read(request, limit, csv=False)
            try:
                data = parse_json(raw)
            except ValueError:
                raise ValidationError(
                    "body", "malformed JSON (an object of columns and options)"
                ) from None
            if not isinstance(data, dict):
                raise ValidationError("body", "must be a JSON object of columns and options")
            known_opts = set(specs(k.options))
            for key in data:
                if key not in known_opts and key not in k.columns:
                    raise ValidationError(
                        key,
                        f"unknown field (columns: {', '.join(k.columns)};"
                        f" options: {', '.join(sorted(known_opts))})",
                    )
            columns = {c: data[c] for c in k.columns if data.get(c) is not None}
            for c, v in columns.items():
                if not isinstance(v, list):
                    raise ValidationError(c, "must be an array of numbers")
            options = {n: data[n] for n in known_opts if n in data}
        out = await state.pool.run(
            "identify",
            {"kind": k.name, "columns": columns, "options": options, "fmt": fmt},
            timeout=state.settings.time_limit,
            gone=gone_hooks(request),
        )
        media = next(m for m, f in ANSWERS.items() if f == fmt)
        return Response(content=out, media_type=media)

    return endpoint


def _answer(accept: str | None) -> str:
    if not accept:
        return "json"
    for part in accept.split(","):
        media = part.split(";")[0].strip().lower()
        if media in ANSWERS:
            return ANSWERS[media]
        if media in ("*/*", "application/*"):
            return "json"
    raise ApiError(
        406, "not-acceptable", f"Accept must allow one of {', '.join(ANSWERS)}, got {accept!r}."
    )


class RecordRoute:
    """Wraps an endpoint so that every error is a problem+json answer (413 for rows)."""

    def __init__(self, endpoint: Any) -> None:
        self.endpoint = endpoint

    async def __call__(self, request: Request) -> Response:
        path = request.url.path
        try:
            response: Response = await self.endpoint(request)
            return response
        except ClientDisconnect:
            return Response(status_code=499)
        except ApiError as e:
            return problem_response(
                e.status,
                e.slug,
                e.detail,
                instance=path,
                headers=e.headers,
                errors=e.errors,
                extra=e.extra,
            )
        except TooManyRowsError as e:
            return problem_response(413, "body-too-large", str(e), instance=path)
        except ValueError as e:
            field = getattr(e, "field", None)
            reason = getattr(e, "reason", None) or str(e)
            return invalid_input(engine_errors(field, reason), instance=path)


def _add(k: Kind) -> None:
    body = _body_model(k)
    wrapped = RecordRoute(_endpoint(k))

    async def route(request: Request) -> Response:
        return await wrapped(request)

    route.__doc__ = (
        f"{k.summary}. A JSON object of the columns (arrays) and the options, or a text/csv "
        "body (header, then rows; up to 1e6) with the options as query parameters. Answers "
        "the estimates with 95 % intervals, the fit's quality, warnings and (master, stage) "
        "the `plant` and `uncertainty` a tuning takes as they are (cantilever: `kc`); with "
        "Accept image/png or image/svg+xml, the fit's plot."
    )
    router.add_api_route(
        f"/identify/{k.name}",
        route,
        methods=["POST"],
        operation_id=f"identify{k.name.title()}",
        summary=f"Identify the {k.name} from a record",
        response_model=response_model(k.result),
        responses={
            200: {
                "description": "The result (JSON), or the fit's plot (PNG, SVG) by Accept.",
                "content": {
                    "image/png": {"schema": {"type": "string", "format": "binary"}},
                    "image/svg+xml": {"schema": {"type": "string"}},
                },
            },
            **V1_ERRORS,
            **errors(406),
        },
        openapi_extra={
            "requestBody": {
                "required": True,
                "content": {
                    "application/json": {
                        "schema": {"$ref": f"#/components/schemas/{body.__name__}"}
                    },
                    "text/csv": {
                        "schema": {"type": "string"},
                        "example": "t,"
                        + ",".join(k.required[1:] or ("deflection",))
                        + "\n0.0,...\n",
                    },
                },
            },
            "parameters": _query_parameters(k),
        },
    )
    BODY_MODELS[k.name] = body


#: The JSON body models by kind (the schema's components).
BODY_MODELS: dict[str, Any] = {}
for _k in KINDS.values():
    _add(_k)


def component_schemas() -> dict[str, Any]:
    """The body models' JSON schemas, for the OpenAPI components."""
    out: dict[str, Any] = {}
    for model in BODY_MODELS.values():
        schema = model.model_json_schema(ref_template="#/components/schemas/{model}")
        defs = schema.pop("$defs", {})
        out.update(defs)
        out[model.__name__] = schema
    return out
