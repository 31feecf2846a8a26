"""POST /v1/identify/{master,stage,cantilever}: the rig identified from its records.

A record is a JSON object of column arrays and scalar options, or a ``text/csv`` body (a
header of column names, then rows) with the options as query parameters. A CSV is parsed
as it streams in (``identify.CsvReader``), up to ``MAX_ROWS`` rows and the route's body
limit (``identify_max_body_size``, raised for these routes only): beyond either, a 413.
``Accept: image/png`` or ``image/svg+xml`` answers the fit's plot instead of the result.

POST /v1/plots/identify is the ``identify`` plot kind: the same record with its ``record``
(master, stage, cantilever), answered like every plot (PNG, SVG or its data as JSON).
"""

from __future__ import annotations

from typing import Any, Literal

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
from .plots import MEDIA, negotiate

__all__ = ["PLOT_PATH", "PREFIX", "read_record", "router", "run_record"]

PREFIX = "/v1/identify/"
#: The identify plot's path: a record too, streamed under the same body limit.
PLOT_PATH = "/v1/plots/identify"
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


def _query_options(k: Kind, query: dict[str, str]) -> dict[str, Any]:
    """The options of a CSV body, from the query string (each checked by its spec)."""
    known = specs(k.options)
    out: dict[str, Any] = {}
    for name, text in query.items():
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


async def read_record(request: Request, k: Kind | None) -> tuple[Kind, Any, dict[str, Any]]:
    """A POSTed record: (its kind, columns, options), from a JSON object or a CSV stream.

    ``k`` None: the kind is the body's ``record`` (JSON) or the ``record`` query parameter
    (CSV), as the ``identify`` plot takes it.
    """
    ctype = (request.headers.get("content-type") or "application/json").split(";")[0]
    ctype = ctype.strip().lower()
    if ctype not in ("application/json", "text/csv"):
        raise ApiError(
            415,
            "unsupported-media-type",
            f"The body must be JSON or CSV (application/json, text/csv), not {ctype!r}.",
            headers={"Accept-Post": "application/json, text/csv"},
        )
    limit = request.app.state.settings.identify_max_body_size
    if ctype == "text/csv":
        query = dict(request.query_params)
        if k is None:
            k = _record_kind(query.pop("record", None), "record")
        columns = await _read(request, limit, csv=True)
        return k, columns, _query_options(k, query)
    raw = await _read(request, limit, csv=False)
    try:
        data = parse_json(raw)
    except ValueError:
        raise ValidationError("body", "malformed JSON (an object of columns and options)") from None
    if not isinstance(data, dict):
        raise ValidationError("body", "must be a JSON object of columns and options")
    if k is None:
        data = dict(data)
        k = _record_kind(data.pop("record", None), "record")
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
    return k, columns, {n: data[n] for n in known_opts if n in data}


def _record_kind(name: Any, field: str) -> Kind:
    found = KINDS.get(name) if isinstance(name, str) else None
    if found is None:
        got = "missing" if name is None else f"got {name!r}"
        raise ValidationError(field, f"must be one of {', '.join(KINDS)} ({got})")
    return found


async def run_record(
    request: Request, k: Kind, columns: Any, options: dict[str, Any], fmt: str
) -> bytes:
    """The identification (``fmt`` "json"), its plot's data ("plot-json") or its plot
    ("png", "svg") on the solver pool, cancelled if the client leaves."""
    state = request.app.state
    out: bytes = await state.pool.run(
        "identify",
        {"kind": k.name, "columns": columns, "options": options, "fmt": fmt},
        timeout=state.settings.time_limit,
        gone=gone_hooks(request),
    )
    return out


def _endpoint(k: Kind) -> Any:
    async def endpoint(request: Request) -> Response:
        fmt = _answer(request.headers.get("accept"))
        _, columns, options = await read_record(request, k)
        out = await run_record(request, k, columns, options, fmt)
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


def _responses(description: str, more: dict[str, Any]) -> dict[int | str, Any]:
    """A record route's answers: 200 (the images by Accept, and ``more`` content), errors."""
    images = {
        "image/png": {"schema": {"type": "string", "format": "binary"}},
        "image/svg+xml": {"schema": {"type": "string"}},
    }
    ok = {"description": description, "content": {**images, **more}}
    return {200: ok, **V1_ERRORS, **errors(406)}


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
        responses=_responses("The result (JSON), or the fit's plot (PNG, SVG) by Accept.", {}),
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


def _plot_body(k: Kind) -> Any:
    """The identify plot's JSON body for ``k``: its record's body and ``record``."""
    record: Any = (Literal[k.name], Field(description=f"The record's kind: {k.name}"))
    name = f"PlotIdentify{k.name.title()}Request"
    doc = f"The identify plot of a {k.name} record: {k.summary}."
    return create_model(name, __base__=BODY_MODELS[k.name], __doc__=doc, record=record)


async def _plot_endpoint(request: Request) -> Response:
    fmt = negotiate(request.headers.get("accept"))
    k, columns, options = await read_record(request, None)
    out = await run_record(request, k, columns, options, "plot-json" if fmt == "json" else fmt)
    return Response(content=out, media_type=next(m for m, f in MEDIA.items() if f == fmt))


def _add_plot() -> None:
    bodies = [_plot_body(k) for k in KINDS.values()]
    wrapped = RecordRoute(_plot_endpoint)

    async def route(request: Request) -> Response:
        return await wrapped(request)

    route.__doc__ = (
        "A record against its identified model and the residuals in time (master, stage), "
        "or the PSD (m²/Hz) against frequency (Hz) with the SHO + white fit (cantilever), "
        "the estimates with their 95 % intervals in the title. The body is "
        "/v1/identify/{record}'s with `record`: a JSON object, or a text/csv record with "
        "`record` and the record's options as query parameters. PNG, SVG or the plot's "
        "data (JSON: the result, the series decimated to at most 4000 points) by Accept."
    )
    router.add_api_route(
        "/plots/identify",
        route,
        methods=["POST"],
        operation_id="plotIdentify",
        summary="A record against its identified model, and the residuals",
        tags=["plots"],
        response_class=Response,
        responses=_responses(
            "The plot (PNG or SVG) or its data (JSON), by the Accept header.",
            {"application/json": {"schema": {"$ref": "#/components/schemas/PlotData"}}},
        ),
        openapi_extra={
            "requestBody": {
                "required": True,
                "content": {
                    "application/json": {
                        "schema": {
                            "oneOf": [
                                {"$ref": f"#/components/schemas/{b.__name__}"} for b in bodies
                            ],
                            "discriminator": {
                                "propertyName": "record",
                                "mapping": {
                                    k: f"#/components/schemas/{b.__name__}"
                                    for k, b in zip(KINDS, bodies, strict=True)
                                },
                            },
                        }
                    },
                    "text/csv": {"schema": {"type": "string"}},
                },
            },
            "parameters": [
                {
                    "name": "record",
                    "in": "query",
                    "required": False,
                    "description": "The record's kind (with a text/csv body; its options "
                    "are query parameters too, as /v1/identify/{record} takes them)",
                    "schema": {"type": "string", "enum": list(KINDS)},
                }
            ],
        },
    )
    for b in bodies:
        PLOT_BODY_MODELS[b.__name__] = b


#: The identify plot's JSON body models (the schema's components).
PLOT_BODY_MODELS: dict[str, Any] = {}
_add_plot()


def component_schemas() -> dict[str, Any]:
    """The body models' JSON schemas, for the OpenAPI components."""
    out: dict[str, Any] = {}
    for model in (*BODY_MODELS.values(), *PLOT_BODY_MODELS.values()):
        schema = model.model_json_schema(ref_template="#/components/schemas/{model}")
        defs = schema.pop("$defs", {})
        out.update(defs)
        out[model.__name__] = schema
    return out
