"""A client of a bilatune service that returns the library's own types: local and remote alike.

>>> import bilatune
>>> rig = bilatune.connect("http://rig:8000")             # doctest: +SKIP
>>> rig.tune(2.4).gains.kfp == bilatune.tune(2.4).gains.kfp  # doctest: +SKIP
True

``Client`` (sync) and ``AsyncClient`` (async, ``await``) mirror the library's functions
(``tune``, ``analyze``, ``pareto``, ``sweep``/``iter_sweep``, ``simulate``,
``export_controller``, ``defaults``, ``plot``) with the same keyword arguments, and return
``TuneResult``, ``AnalyzeResult``, ``ParetoResult``, ``SimulateResult``; the engine is
deterministic, so they equal the local results (timings in ``solver`` aside).

Sweeps run as jobs (``POST /v1/sweeps``, up to 10,000 kc): the client follows the job's
status and yields its results in input order as they are done; ``progress=True`` draws a
tqdm bar, a callable gets ``(done, total)``; leaving the iteration early (``break``, an
exception, Ctrl-C) cancels the job (``POST /v1/sweeps/{id}/cancel``: its record stays until
the service's retention removes it; ``DELETE`` would remove it at once).

Errors
------
Every error the service answers is a ``ServiceError`` (``status``, ``problem``: the RFC 9457
body)::

    ServiceError                    any 4xx/5xx answer (and a job that did not finish)
    ├── RemoteValidationError       422; also a bilatune.ValidationError: .field, .reason
    ├── AuthenticationError         401: no API key, or a wrong one
    ├── BusyError                   503: .retry_after (s)
    └── JobError                    a sweep job failed, was cancelled or interrupted: .job

``except bilatune.ValidationError`` therefore catches bad input locally and remotely alike.
Connection failures are httpx's (``httpx.TransportError``).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import time
from collections.abc import AsyncGenerator, Callable, Iterable, Iterator, Mapping
from typing import Any

import httpx

from ..models._validate import ValidationError
from ..solver._section import Section
from ..solver.options import KcRange, kc_values
from ..solver.result import AnalyzeResult, ParetoResult, SimulateResult, TuneResult
from .store import ACTIVE as _ACTIVE  # a job's statuses with work left

__all__ = [
    "AsyncClient",
    "AuthenticationError",
    "BusyError",
    "Client",
    "JobError",
    "RemoteValidationError",
    "ServiceError",
    "connect",
]

#: ``progress`` of a sweep: True for a tqdm bar, a callable for ``(done, total)``.
Progress = bool | Callable[[int, int], None] | None
Kcs = Iterable[float] | KcRange | Mapping[str, Any]

#: First and largest wait between two looks at a job's status (s).
_POLL_FIRST, _POLL_MAX = 0.05, 0.5


class ServiceError(Exception):
    """The service answered with an error; the base of this module's exceptions.

    Attributes
    ----------
    status : int
        HTTP status code.
    problem : dict
        The RFC 9457 body (``type``, ``title``, ``status``, ``detail``, ...).
    """

    def __init__(self, status: int, problem: Mapping[str, Any]) -> None:
        self.status = status
        self.problem = dict(problem)
        super().__init__(f"{status} {problem.get('title', '')}: {problem.get('detail', '')}")


class AuthenticationError(ServiceError):
    """The service needs an API key, or this one is wrong (401)."""


class BusyError(ServiceError):
    """The service is busy (503); retry after ``retry_after`` seconds (s)."""

    def __init__(self, status: int, problem: Mapping[str, Any], retry_after: float) -> None:
        super().__init__(status, problem)
        self.retry_after = retry_after


class JobError(ServiceError):
    """A sweep job stopped short of done (failed, cancelled or interrupted); ``job`` is its
    last status (``message`` says why)."""

    def __init__(self, job: Mapping[str, Any]) -> None:
        self.job = dict(job)
        detail = f"job {job.get('id')} {job.get('status')}: {job.get('message') or ''}".strip()
        super().__init__(200, {"title": "Sweep job stopped", "detail": detail})


class RemoteValidationError(ValidationError, ServiceError):
    """Bad input (422), as the library raises it: ``field`` names the (first) field.

    Attributes
    ----------
    field : str
        Dotted path of the first invalid field ("plant.mv", "kc[3]"); "" for the request.
    reason : str
        What is wrong with it.
    errors : list of dict
        Every invalid field: ``{field, location, reason, type}``.
    """

    def __init__(self, problem: Mapping[str, Any]) -> None:
        errors = list(problem.get("errors") or [])
        first = errors[0] if errors else {}
        field = str(first.get("field", ""))
        reason = str(first.get("reason") or problem.get("detail") or "invalid input")
        ValidationError.__init__(self, "" if field == "body" else field, reason)
        self.status = 422
        self.problem = dict(problem)
        self.errors = errors

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.problem,))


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


def _kcs(kcs: Kcs) -> Any:
    """The sweep's ``kc`` as JSON: a list of floats, or the grid's dict."""
    if isinstance(kcs, KcRange):
        return {"min": kcs.min, "max": kcs.max, "num": kcs.num, "spacing": kcs.spacing}
    if isinstance(kcs, Mapping):
        return dict(kcs)
    return [float(k) for k in kcs]


def _raise_for(r: httpx.Response) -> None:
    """The library's exception for an error answer (nothing for a success)."""
    if r.status_code < 400:
        return
    try:
        problem: dict[str, Any] = r.json()
        if not isinstance(problem, dict):
            raise ValueError
    except ValueError:
        problem = {"status": r.status_code, "title": r.reason_phrase, "detail": r.text[:200]}
    if r.status_code == 422:
        raise RemoteValidationError(problem)
    if r.status_code == 401:
        raise AuthenticationError(r.status_code, problem)
    if r.status_code == 503:
        try:
            retry = float(r.headers.get("retry-after", "1"))
        except ValueError:
            retry = 1.0
        raise BusyError(r.status_code, problem, retry)
    raise ServiceError(r.status_code, problem)


def _reporter(progress: Progress, total: int) -> tuple[Callable[[int], None], Callable[[], None]]:
    """(report(done), close()) for ``progress``: a tqdm bar, a callback, or nothing."""
    if progress is None or progress is False:
        return (lambda done: None), (lambda: None)
    if callable(progress):
        callback = progress
        return (lambda done: callback(done, total)), (lambda: None)
    from tqdm import tqdm

    bar = tqdm(total=total, unit="kc")

    def report(done: int) -> None:
        bar.update(done - bar.n)

    return report, bar.close


class _Ordered:
    """Which lines of a job's results are the next ones in input order.

    ``GET /v1/sweeps/{id}/results`` streams the finished items in input order, but while
    the job runs its chunks finish out of order, and a line does not say its index. A
    line is taken as the next item when its ``kc`` is the next one requested: even if it
    is a later item with the same kc, its result is the same (the engine is deterministic:
    the same request, the same answer), so what is yielded is right either way. Once the
    job is done every item is there and the lines are taken as they come.
    """

    def __init__(self, kcs: list[Any]) -> None:
        self.kcs = kcs
        self.count = 0  # items yielded so far

    def take(self, i: int, line: str, complete: bool) -> TuneResult | bool | None:
        """Line ``i`` of a results stream: its item when it is the next one, None when it
        was yielded before, False at a gap (the next item is not done: stop reading)."""
        d = json.loads(line)
        if not complete and (i >= len(self.kcs) or d.get("kc") != self.kcs[i]):
            return False
        if i < self.count:
            return None
        self.count += 1
        return TuneResult.from_dict(d, strict=False)


def _check_count(job: Mapping[str, Any], ordered: _Ordered) -> None:
    """A done job gave every item: anything else is the service's fault, not a result."""
    total = job["progress"]["total"]
    if ordered.count != total:
        detail = f"job {job['id']} is done but gave {ordered.count} of its {total} results"
        raise ServiceError(200, {"title": "Incomplete results", "detail": detail})


class _Base:
    """What both clients share: the base URL, the key, how answers become results."""

    _http: httpx.Client | httpx.AsyncClient

    @staticmethod
    def _headers(api_key: str | None) -> dict[str, str]:
        return {"Authorization": f"Bearer {api_key}"} if api_key else {}

    @staticmethod
    def _job_request(kcs: Kcs, options: Mapping[str, Any]) -> tuple[dict[str, Any], list[Any]]:
        body = _body({"kc": _kcs(kcs), **options})
        return body, kc_values(body["kc"])

    @staticmethod
    def _wait(job: Mapping[str, Any], wait: float) -> float:
        """The next pause before looking at the job again (s): growing from _POLL_FIRST to
        _POLL_MAX, and no longer than the service's estimate of the time left."""
        estimate = job["progress"].get("estimate")
        if estimate is not None:
            return min(wait, max(float(estimate), _POLL_FIRST / 2))
        return wait

    @staticmethod
    def _fetch_due(job: Mapping[str, Any], yielded: int) -> bool:
        """Whether to read the results now: the job has stopped, or at least half as many
        new items are done as were yielded (each read streams the results from the start,
        so all the reads of a job come to at most about three times its results)."""
        new = job["progress"]["done"] - yielded
        return job["status"] not in _ACTIVE or new >= max(1, yielded // 2)


class Client(_Base):
    """A synchronous client of a bilatune service.

    Parameters
    ----------
    url : str
        The service's base URL ("http://rig:8000").
    api_key : str, optional
        Sent as ``Authorization: Bearer <key>`` when the service has one.
    timeout : float
        Seconds to wait for each response (s).
    transport : httpx.BaseTransport, optional
        For tests (e.g. a TestClient's transport).
    """

    _http: httpx.Client

    def __init__(
        self,
        url: str,
        api_key: str | None = None,
        *,
        timeout: float = 120.0,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        self._http = httpx.Client(
            base_url=url.rstrip("/"),
            headers=self._headers(api_key),
            timeout=timeout,
            transport=transport,
        )

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connections."""
        self._http.close()

    def _call(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        r = self._http.request(method, path, **kwargs)
        _raise_for(r)
        return r

    def _post(self, path: str, body: Mapping[str, Any]) -> Any:
        return self._call("POST", path, json=body).json()

    # -- the library's functions -----------------------------------------------------------------
    def tune(self, kc: float, **options: Any) -> TuneResult:
        """``bilatune.tune`` on the service: the same arguments, the same ``TuneResult``."""
        data = self._post("/v1/tune", _body({"kc": kc, **options}))
        return TuneResult.from_dict(data, strict=False)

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
        r = self._call("POST", "/v1/export", json=body, headers={"Accept": accept})
        return r.json() if fmt == "json" else r.text

    def defaults(self) -> dict[str, Any]:
        """The default request (GET /v1/defaults)."""
        out: dict[str, Any] = self._call("GET", "/v1/defaults").json()
        return out

    def plot(self, kind: str, fmt: str = "svg", **options: Any) -> Any:
        """A plot as SVG text, PNG bytes, or its data (``fmt="json"``)."""
        accept = {"svg": "image/svg+xml", "png": "image/png", "json": "application/json"}[fmt]
        r = self._call("POST", f"/v1/plots/{kind}", json=_body(options), headers={"Accept": accept})
        if fmt == "json":
            return r.json()
        return r.text if fmt == "svg" else r.content

    def sweep(self, kcs: Kcs, *, progress: Progress = None, **options: Any) -> list[TuneResult]:
        """``bilatune.sweep`` on the service, as a job: one ``TuneResult`` per kc, in order.

        Parameters
        ----------
        kcs : iterable of float, KcRange or dict
            Cantilever stiffnesses (N/m): a list, or a grid ``{min, max, num, spacing}``; at
            most 10,000 (the service's limit of a job).
        progress : bool or callable, optional
            True draws a tqdm bar; a callable gets ``(done, total)`` (count) as the job runs.
        **options
            The options of ``bilatune.tune``.
        """
        return list(self.iter_sweep(kcs, progress=progress, **options))

    def iter_sweep(
        self, kcs: Kcs, *, progress: Progress = None, **options: Any
    ) -> Iterator[TuneResult]:
        """The results of a sweep job in input order, each as soon as it and those before
        it are done; stopping early (``break``, an exception) cancels the job.

        Raises
        ------
        JobError
            The job failed, or was cancelled or interrupted by someone else.
        """
        body, expected = self._job_request(kcs, options)
        job = self._call("POST", "/v1/sweeps", json=body).json()
        report, close = _reporter(progress, job["progress"]["total"])
        ordered = _Ordered(expected)
        wait = _POLL_FIRST
        try:
            while True:
                report(job["progress"]["done"])
                if self._fetch_due(job, ordered.count):
                    complete = job["status"] == "done"
                    path = f"/v1/sweeps/{job['id']}/results"
                    with self._http.stream("GET", path) as r:
                        if r.status_code >= 400:
                            r.read()
                            _raise_for(r)
                        lines = (line for line in r.iter_lines() if line.strip())
                        for i, line in enumerate(lines):
                            item = ordered.take(i, line, complete)
                            if item is False:
                                break
                            if isinstance(item, TuneResult):
                                yield item
                if job["status"] not in _ACTIVE:
                    break
                time.sleep(self._wait(job, wait))
                wait = min(wait * 1.5, _POLL_MAX)
                job = self._call("GET", f"/v1/sweeps/{job['id']}").json()
            if job["status"] != "done":
                raise JobError(job)
            _check_count(job, ordered)
        finally:
            close()
            if job["status"] in _ACTIVE:  # left early: the job is of no use to anyone
                with contextlib.suppress(httpx.HTTPError, ServiceError, RuntimeError):  # closed
                    self._call("POST", f"/v1/sweeps/{job['id']}/cancel")


class AsyncClient(_Base):
    """An asynchronous client of a bilatune service (``await client.tune(2.4)``).

    Parameters are those of ``Client`` (``transport`` an ``httpx.AsyncBaseTransport``).
    ``iter_sweep`` is an async generator: ``async for r in client.iter_sweep(...)``; when
    left early it cancels its job as it is closed (at once within
    ``contextlib.aclosing(...)``, else when the event loop finalizes it).
    """

    _http: httpx.AsyncClient

    def __init__(
        self,
        url: str,
        api_key: str | None = None,
        *,
        timeout: float = 120.0,
        transport: httpx.AsyncBaseTransport | None = None,
    ) -> None:
        self._http = httpx.AsyncClient(
            base_url=url.rstrip("/"),
            headers=self._headers(api_key),
            timeout=timeout,
            transport=transport,
        )

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close the connections."""
        await self._http.aclose()

    async def _call(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        r = await self._http.request(method, path, **kwargs)
        _raise_for(r)
        return r

    async def _post(self, path: str, body: Mapping[str, Any]) -> Any:
        return (await self._call("POST", path, json=body)).json()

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
        r = await self._call("POST", "/v1/export", json=body, headers={"Accept": accept})
        return r.json() if fmt == "json" else r.text

    async def defaults(self) -> dict[str, Any]:
        """The default request (GET /v1/defaults)."""
        out: dict[str, Any] = (await self._call("GET", "/v1/defaults")).json()
        return out

    async def plot(self, kind: str, fmt: str = "svg", **options: Any) -> Any:
        """A plot as SVG text, PNG bytes, or its data (``fmt="json"``)."""
        accept = {"svg": "image/svg+xml", "png": "image/png", "json": "application/json"}[fmt]
        r = await self._call(
            "POST", f"/v1/plots/{kind}", json=_body(options), headers={"Accept": accept}
        )
        if fmt == "json":
            return r.json()
        return r.text if fmt == "svg" else r.content

    async def sweep(
        self, kcs: Kcs, *, progress: Progress = None, **options: Any
    ) -> list[TuneResult]:
        """``bilatune.sweep`` on the service, as a job (see ``Client.sweep``)."""
        async with contextlib.aclosing(self.iter_sweep(kcs, progress=progress, **options)) as it:
            return [r async for r in it]

    async def iter_sweep(
        self, kcs: Kcs, *, progress: Progress = None, **options: Any
    ) -> AsyncGenerator[TuneResult, None]:
        """The results of a sweep job in input order, as they are done (see
        ``Client.iter_sweep``); closing it early cancels the job."""
        body, expected = self._job_request(kcs, options)
        job = (await self._call("POST", "/v1/sweeps", json=body)).json()
        report, close = _reporter(progress, job["progress"]["total"])
        ordered = _Ordered(expected)
        wait = _POLL_FIRST
        try:
            while True:
                report(job["progress"]["done"])
                if self._fetch_due(job, ordered.count):
                    complete = job["status"] == "done"
                    path = f"/v1/sweeps/{job['id']}/results"
                    async with self._http.stream("GET", path) as r:
                        if r.status_code >= 400:
                            await r.aread()
                            _raise_for(r)
                        i = 0
                        async for line in r.aiter_lines():
                            if not line.strip():
                                continue
                            item = ordered.take(i, line, complete)
                            i += 1
                            if item is False:
                                break
                            if isinstance(item, TuneResult):
                                yield item
                if job["status"] not in _ACTIVE:
                    break
                await asyncio.sleep(self._wait(job, wait))
                wait = min(wait * 1.5, _POLL_MAX)
                job = (await self._call("GET", f"/v1/sweeps/{job['id']}")).json()
            if job["status"] != "done":
                raise JobError(job)
            _check_count(job, ordered)
        finally:
            close()
            if job["status"] in _ACTIVE:
                with contextlib.suppress(httpx.HTTPError, ServiceError, RuntimeError):  # closed
                    await self._call("POST", f"/v1/sweeps/{job['id']}/cancel")


def connect(url: str, api_key: str | None = None, **kwargs: Any) -> Client:
    """A ``Client`` of the bilatune service at ``url`` (``AsyncClient`` for asyncio).

    Parameters
    ----------
    url : str
        The service's base URL ("http://rig:8000").
    api_key : str, optional
        The service's API key, when it has one.
    **kwargs
        ``timeout`` (s), ``transport``: see ``Client``.
    """
    return Client(url, api_key, **kwargs)
