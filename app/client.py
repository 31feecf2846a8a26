"""A client of a bilatune service that returns the library's own types: local and remote alike.

>>> import bilatune
>>> rig = bilatune.connect("http://rig:8000")             # doctest: +SKIP
>>> rig.tune(2.4).gains.kfp == bilatune.tune(2.4).gains.kfp  # doctest: +SKIP
True

``Client`` (sync) and ``AsyncClient`` (async, ``await``) mirror the library's functions
(``tune``, ``analyze``, ``pareto``, ``sweep``/``iter_sweep``, ``simulate``,
``export_controller``, ``defaults``, ``plot``) with the same keyword arguments, and return
``TuneResult``, ``AnalyzeResult``, ``ParetoResult``, ``SimulateResult``. A 422
raises the library's ``ValidationError`` naming the field; other errors raise the exceptions
below. ``progress=True`` draws a tqdm bar over a sweep's results, a callable gets
``(done, total)``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import AsyncIterator, Callable, Iterable, Iterator, Mapping
from typing import Any

import httpx

from ..models._validate import ValidationError
from ..solver._section import Section
from ..solver.options import KcRange
from ..solver.result import AnalyzeResult, ParetoResult, SimulateResult, TuneResult

__all__ = [
    "AsyncClient",
    "AuthenticationError",
    "BusyError",
    "Client",
    "ServiceError",
    "connect",
]

Progress = bool | Callable[[int, int], None] | None


class ServiceError(Exception):
    """The service answered with an error (problem details in ``problem``).

    Attributes
    ----------
    status : int
        HTTP status code.
    problem : dict
        The RFC 9457 body (type, title, status, detail, ...).
    """

    def __init__(self, status: int, problem: Mapping[str, Any]) -> None:
        self.status = status
        self.problem = dict(problem)
        super().__init__(f"{status} {problem.get('title', '')}: {problem.get('detail', '')}")


class AuthenticationError(ServiceError):
    """The service needs an API key, or this one is wrong (401)."""


class BusyError(ServiceError):
    """The service is busy (503); retry after ``retry_after`` seconds."""

    def __init__(self, status: int, problem: Mapping[str, Any], retry_after: float) -> None:
        super().__init__(status, problem)
        self.retry_after = retry_after


def _json_ready(value: Any) -> Any:
    """Options as JSON: option objects (dataclasses, sections) become their dicts."""
    if isinstance(value, Section):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _json_ready(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return value.tolist()
    return value


def _body(options: Mapping[str, Any]) -> dict[str, Any]:
    """The request body: the options given (None: left out, the service's default)."""
    return {k: _json_ready(v) for k, v in options.items() if v is not None}


def _kcs(kcs: Any) -> Any:
    if isinstance(kcs, KcRange):
        return {"min": kcs.min, "max": kcs.max, "num": kcs.num, "spacing": kcs.spacing}
    if isinstance(kcs, Mapping):
        return dict(kcs)
    return [float(k) for k in kcs]


def _raise_for(r: httpx.Response) -> None:
    if r.status_code < 400:
        return
    try:
        problem: dict[str, Any] = r.json()
    except ValueError:
        problem = {"title": r.reason_phrase, "detail": r.text[:200]}
    if r.status_code == 422:
        errors = problem.get("errors") or [{}]
        first = errors[0]
        err = ValidationError(str(first.get("field", "")), str(first.get("reason", problem)))
        err.problem = problem  # type: ignore[attr-defined]
        raise err
    if r.status_code == 401:
        raise AuthenticationError(r.status_code, problem)
    if r.status_code == 503:
        raise BusyError(r.status_code, problem, float(r.headers.get("retry-after", "1")))
    raise ServiceError(r.status_code, problem)


def _bar(progress: Progress, total: int) -> Callable[[int, int], None] | None:
    if progress is None or progress is False:
        return None
    if callable(progress):
        return progress
    from tqdm import tqdm

    bar = tqdm(total=total, unit="kc")

    def step(done: int, total: int) -> None:
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return step


class Client:
    """A synchronous client of a bilatune service.

    Parameters
    ----------
    url : str
        The service's base URL ("http://rig:8000").
    api_key : str, optional
        Sent as ``Authorization: Bearer <key>`` when the service has one.
    timeout : float
        Seconds to wait for a response (s).
    transport : httpx.BaseTransport, optional
        For tests (e.g. ``httpx.ASGITransport``-like transports).
    """

    def __init__(
        self,
        url: str,
        api_key: str | None = None,
        *,
        timeout: float = 120.0,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self._http = httpx.Client(
            base_url=url.rstrip("/"), headers=headers, timeout=timeout, transport=transport
        )

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connections."""
        self._http.close()

    def _post(self, path: str, body: Mapping[str, Any]) -> Any:
        r = self._http.post(path, json=body)
        _raise_for(r)
        return r.json()

    # -- the library's functions -----------------------------------------------------------------
    def tune(self, kc: float, **options: Any) -> TuneResult:
        """``bilatune.tune`` on the service: the same arguments, the same ``TuneResult``."""
        return TuneResult.from_dict(
            self._post("/v1/tune", _body({"kc": kc, **options})), strict=False
        )

    def analyze(self, kc: float, **options: Any) -> AnalyzeResult:
        """``bilatune.analyze`` on the service."""
        data = self._post("/v1/analyze", _body({"kc": kc, **options}))
        return AnalyzeResult.from_dict(data, strict=False)

    def pareto(self, kc: float, **options: Any) -> ParetoResult:
        """``bilatune.pareto`` on the service."""
        data = self._post("/v1/pareto", _body({"kc": kc, **options}))
        return ParetoResult.from_dict(data, strict=False)

    def simulate(self, kc: float, **options: Any) -> SimulateResult:
        """``bilatune.simulate`` on the service (POST /v1/simulate)."""
        data = self._post("/v1/simulate", _body({"kc": kc, **options}))
        return SimulateResult.from_dict(data, strict=False)

    def export_controller(self, kc: float, fmt: str = "json", **options: Any) -> Any:
        """``solver.export_controller`` on the service: the JSON dict, or the C header text."""
        accept = {"json": "application/json", "c": "text/x-c"}[fmt]
        body = _body({"kc": kc, **options})
        r = self._http.post("/v1/export", json=body, headers={"Accept": accept})
        _raise_for(r)
        return r.json() if fmt == "json" else r.text

    def defaults(self) -> dict[str, Any]:
        """The default request (GET /v1/defaults)."""
        r = self._http.get("/v1/defaults")
        _raise_for(r)
        out: dict[str, Any] = r.json()
        return out

    def plot(self, kind: str, fmt: str = "svg", **options: Any) -> Any:
        """A plot as SVG text, PNG bytes, or its data (``fmt="json"``)."""
        accept = {"svg": "image/svg+xml", "png": "image/png", "json": "application/json"}[fmt]
        r = self._http.post(f"/v1/plots/{kind}", json=_body(options), headers={"Accept": accept})
        _raise_for(r)
        if fmt == "json":
            return r.json()
        return r.text if fmt == "svg" else r.content

    def sweep(
        self,
        kcs: Iterable[float] | KcRange | Mapping[str, Any],
        *,
        progress: Progress = None,
        **options: Any,
    ) -> list[TuneResult]:
        """``bilatune.sweep`` on the service: one ``TuneResult`` per kc, in input order."""
        return list(self.iter_sweep(kcs, progress=progress, **options))

    def iter_sweep(
        self,
        kcs: Iterable[float] | KcRange | Mapping[str, Any],
        *,
        progress: Progress = None,
        **options: Any,
    ) -> Iterator[TuneResult]:
        """The results of a sweep, in input order (the synchronous route)."""
        data = self._post("/v1/sweep", _body({"kc": _kcs(kcs), **options}))
        step = _bar(progress, data["count"])
        for i, d in enumerate(data["results"], 1):
            yield TuneResult.from_dict(d, strict=False)
            if step is not None:
                step(i, data["count"])


class AsyncClient:
    """An asynchronous client of a bilatune service (``await client.tune(2.4)``).

    Parameters are those of ``Client``.
    """

    def __init__(
        self,
        url: str,
        api_key: str | None = None,
        *,
        timeout: float = 120.0,
        transport: httpx.AsyncBaseTransport | None = None,
    ) -> None:
        headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self._http = httpx.AsyncClient(
            base_url=url.rstrip("/"), headers=headers, timeout=timeout, transport=transport
        )

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close the connections."""
        await self._http.aclose()

    async def _post(self, path: str, body: Mapping[str, Any]) -> Any:
        r = await self._http.post(path, json=body)
        _raise_for(r)
        return r.json()

    async def tune(self, kc: float, **options: Any) -> TuneResult:
        """``bilatune.tune`` on the service."""
        data = await self._post("/v1/tune", _body({"kc": kc, **options}))
        return TuneResult.from_dict(data, strict=False)

    async def analyze(self, kc: float, **options: Any) -> AnalyzeResult:
        """``bilatune.analyze`` on the service."""
        data = await self._post("/v1/analyze", _body({"kc": kc, **options}))
        return AnalyzeResult.from_dict(data, strict=False)

    async def pareto(self, kc: float, **options: Any) -> ParetoResult:
        """``bilatune.pareto`` on the service."""
        data = await self._post("/v1/pareto", _body({"kc": kc, **options}))
        return ParetoResult.from_dict(data, strict=False)

    async def simulate(self, kc: float, **options: Any) -> SimulateResult:
        """``bilatune.simulate`` on the service (POST /v1/simulate)."""
        data = await self._post("/v1/simulate", _body({"kc": kc, **options}))
        return SimulateResult.from_dict(data, strict=False)

    async def export_controller(self, kc: float, fmt: str = "json", **options: Any) -> Any:
        """``solver.export_controller`` on the service: the JSON dict, or the C header text."""
        accept = {"json": "application/json", "c": "text/x-c"}[fmt]
        body = _body({"kc": kc, **options})
        r = await self._http.post("/v1/export", json=body, headers={"Accept": accept})
        _raise_for(r)
        return r.json() if fmt == "json" else r.text

    async def sweep(
        self, kcs: Iterable[float] | KcRange | Mapping[str, Any], **options: Any
    ) -> list[TuneResult]:
        """``bilatune.sweep`` on the service (the synchronous route)."""
        return [r async for r in self.iter_sweep(kcs, **options)]

    async def iter_sweep(
        self, kcs: Iterable[float] | KcRange | Mapping[str, Any], **options: Any
    ) -> AsyncIterator[TuneResult]:
        """The results of a sweep (the synchronous route), in input order."""
        data = await self._post("/v1/sweep", _body({"kc": _kcs(kcs), **options}))
        for d in data["results"]:
            yield TuneResult.from_dict(d, strict=False)


def connect(url: str, api_key: str | None = None, **kwargs: Any) -> Client:
    """A ``Client`` of the bilatune service at ``url``; see ``Client``."""
    return Client(url, api_key, **kwargs)
