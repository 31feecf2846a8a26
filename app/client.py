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
from typing import Any, Generic, TypeVar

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


_T = TypeVar("_T")

#: The ``Accept`` header of each format of ``export_controller`` and ``plot``.
_EXPORT_ACCEPT = {"json": "application/json", "c": "text/x-c"}
_PLOT_ACCEPT = {"svg": "image/svg+xml", "png": "image/png", "json": "application/json"}


def _json(r: httpx.Response) -> Any:
    return r.json()


def _text(r: httpx.Response) -> str:
    return r.text


def _content(r: httpx.Response) -> bytes:
    return r.content


@dataclasses.dataclass(frozen=True)
class _Call(Generic[_T]):
    """One request and how its answer becomes the result.

    Every method is built here once (``_solve``, ``_export``, ``_plot``, ...); the sync and
    the async client only send it, so the two cannot drift apart.
    """

    method: str
    path: str
    parse: Callable[[httpx.Response], _T]
    json: Any = None
    headers: Mapping[str, str] | None = None


def _solve(
    path: str, result: Callable[..., _T], kc: float, options: Mapping[str, Any]
) -> _Call[_T]:
    """A POST of ``{"kc": kc, **options}`` whose JSON answer is read by ``result.from_dict``."""
    body = _body({"kc": kc, **options})
    return _Call("POST", path, lambda r: result(r.json(), strict=False), body)


def _export(kc: float, fmt: str, options: Mapping[str, Any]) -> _Call[Any]:
    headers = {"Accept": _EXPORT_ACCEPT[fmt]}
    parse = _json if fmt == "json" else _text
    return _Call("POST", "/v1/export", parse, _body({"kc": kc, **options}), headers)


def _plot(kind: str, fmt: str, options: Mapping[str, Any]) -> _Call[Any]:
    headers = {"Accept": _PLOT_ACCEPT[fmt]}
    parse = {"json": _json, "svg": _text, "png": _content}[fmt]
    return _Call("POST", f"/v1/plots/{kind}", parse, _body(options), headers)


_DEFAULTS: _Call[dict[str, Any]] = _Call("GET", "/v1/defaults", _json)


class _Sweep:
    """A sweep job as a client follows it: what to ask next and what each answer means.

    The loop that sends and sleeps is the clients' own (sync or async); everything it
    decides is here, once.
    """

    def __init__(self, kcs: Kcs, options: Mapping[str, Any], progress: Progress) -> None:
        self.submit = _Call("POST", "/v1/sweeps", _json, _body({"kc": _kcs(kcs), **options}))
        self.ordered = _Ordered(kc_values(self.submit.json["kc"]))
        self.progress = progress
        self.job: dict[str, Any] = {"status": "submitting"}
        self.wait = _POLL_FIRST
        self.gap = False  # the last line read is not the next item: stop reading
        self._complete = False
        self._line = 0

    def start(self, job: dict[str, Any]) -> None:
        """The job as created: from here on progress is reported."""
        self.job = job
        self.report, self.close = _reporter(self.progress, job["progress"]["total"])
        self.report(job["progress"]["done"])

    def update(self, job: dict[str, Any]) -> None:
        self.job = job
        self.report(job["progress"]["done"])

    @property
    def active(self) -> bool:
        return self.job["status"] in _ACTIVE

    def _path(self, tail: str = "") -> str:
        return f"/v1/sweeps/{self.job['id']}{tail}"

    def status(self) -> _Call[dict[str, Any]]:
        return _Call("GET", self._path(), _json)

    def cancel(self) -> _Call[Any]:
        return _Call("POST", self._path("/cancel"), _json)

    def results(self) -> str | None:
        """The path of the results when they are due to be read, else None: the job has
        stopped, or at least half as many new items are done as were yielded (each read
        streams the results from the start, so all the reads of a job come to at most about
        three times its results)."""
        new = self.job["progress"]["done"] - self.ordered.count
        if self.active and new < max(1, self.ordered.count // 2):
            return None
        self._complete = self.job["status"] == "done"
        self._line = 0
        self.gap = False
        return self._path("/results")

    def take(self, line: str) -> TuneResult | None:
        """A line of the results stream: its item when it is the next one (None for a blank
        line, one yielded before, or at a gap, which sets ``gap``)."""
        if not line.strip():
            return None
        item = self.ordered.take(self._line, line, self._complete)
        self._line += 1
        self.gap = item is False
        return item if isinstance(item, TuneResult) else None

    def items(self, lines: Iterable[str]) -> Iterator[TuneResult]:
        """The new items of a results stream, up to its first gap."""
        for line in lines:
            item = self.take(line)
            if self.gap:
                return
            if item is not None:
                yield item

    def pause(self) -> float | None:
        """The next pause before looking at the job again (s), None once it has stopped:
        growing from _POLL_FIRST to _POLL_MAX, and no longer than the service's estimate
        of the time left."""
        if not self.active:
            return None
        wait, self.wait = self.wait, min(self.wait * 1.5, _POLL_MAX)
        estimate = self.job["progress"].get("estimate")
        if estimate is not None:
            return min(wait, max(float(estimate), _POLL_FIRST / 2))
        return wait

    def finish(self) -> None:
        """The job is over: it must be done with every item (JobError, ServiceError else)."""
        if self.job["status"] != "done":
            raise JobError(self.job)
        _check_count(self.job, self.ordered)


class _Connection:
    """What both clients share: the base URL, the key and the time limit."""

    _http: Any
    _open: Callable[..., Any]  # httpx.Client or httpx.AsyncClient

    def __init__(
        self,
        url: str,
        api_key: str | None = None,
        *,
        timeout: float = 120.0,
        transport: httpx.BaseTransport | httpx.AsyncBaseTransport | None = None,
    ) -> None:
        headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self._http = self._open(
            base_url=url.rstrip("/"), headers=headers, timeout=timeout, transport=transport
        )


class Client(_Connection):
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
    _open = httpx.Client

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connections."""
        self._http.close()

    def _send(self, call: _Call[_T]) -> _T:
        r = self._http.request(call.method, call.path, json=call.json, headers=call.headers)
        _raise_for(r)
        return call.parse(r)

    # -- the library's functions -----------------------------------------------------------------
    def tune(self, kc: float, **options: Any) -> TuneResult:
        """``bilatune.tune`` on the service: the same arguments, the same ``TuneResult``."""
        return self._send(_solve("/v1/tune", TuneResult.from_dict, kc, options))

    def analyze(self, kc: float, **options: Any) -> AnalyzeResult:
        """``bilatune.analyze`` on the service."""
        return self._send(_solve("/v1/analyze", AnalyzeResult.from_dict, kc, options))

    def pareto(self, kc: float, **options: Any) -> ParetoResult:
        """``bilatune.pareto`` on the service."""
        return self._send(_solve("/v1/pareto", ParetoResult.from_dict, kc, options))

    def simulate(self, kc: float, **options: Any) -> SimulateResult:
        """``bilatune.simulate`` on the service (POST /v1/simulate)."""
        return self._send(_solve("/v1/simulate", SimulateResult.from_dict, kc, options))

    def export_controller(self, kc: float, fmt: str = "json", **options: Any) -> Any:
        """``solver.export_controller`` on the service: the JSON dict, or the C header text."""
        return self._send(_export(kc, fmt, options))

    def defaults(self) -> dict[str, Any]:
        """The default request (GET /v1/defaults)."""
        return self._send(_DEFAULTS)

    def plot(self, kind: str, fmt: str = "svg", **options: Any) -> Any:
        """A plot as SVG text, PNG bytes, or its data (``fmt="json"``)."""
        return self._send(_plot(kind, fmt, options))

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
        sweep = _Sweep(kcs, options, progress)
        sweep.start(self._send(sweep.submit))
        try:
            while True:
                path = sweep.results()
                if path is not None:
                    with self._http.stream("GET", path) as r:
                        if r.status_code >= 400:
                            r.read()
                            _raise_for(r)
                        yield from sweep.items(r.iter_lines())
                wait = sweep.pause()
                if wait is None:
                    break
                time.sleep(wait)
                sweep.update(self._send(sweep.status()))
            sweep.finish()
        finally:
            sweep.close()
            if sweep.active:  # left early: the job is of no use to anyone
                with contextlib.suppress(httpx.HTTPError, ServiceError, RuntimeError):  # closed
                    self._send(sweep.cancel())


class AsyncClient(_Connection):
    """An asynchronous client of a bilatune service (``await client.tune(2.4)``).

    Parameters are those of ``Client`` (``transport`` an ``httpx.AsyncBaseTransport``).
    ``iter_sweep`` is an async generator: ``async for r in client.iter_sweep(...)``; when
    left early it cancels its job as it is closed (at once within
    ``contextlib.aclosing(...)``, else when the event loop finalizes it).
    """

    _http: httpx.AsyncClient
    _open = httpx.AsyncClient

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close the connections."""
        await self._http.aclose()

    async def _send(self, call: _Call[_T]) -> _T:
        r = await self._http.request(call.method, call.path, json=call.json, headers=call.headers)
        _raise_for(r)
        return call.parse(r)

    async def tune(self, kc: float, **options: Any) -> TuneResult:
        """``bilatune.tune`` on the service."""
        return await self._send(_solve("/v1/tune", TuneResult.from_dict, kc, options))

    async def analyze(self, kc: float, **options: Any) -> AnalyzeResult:
        """``bilatune.analyze`` on the service."""
        return await self._send(_solve("/v1/analyze", AnalyzeResult.from_dict, kc, options))

    async def pareto(self, kc: float, **options: Any) -> ParetoResult:
        """``bilatune.pareto`` on the service."""
        return await self._send(_solve("/v1/pareto", ParetoResult.from_dict, kc, options))

    async def simulate(self, kc: float, **options: Any) -> SimulateResult:
        """``bilatune.simulate`` on the service (POST /v1/simulate)."""
        return await self._send(_solve("/v1/simulate", SimulateResult.from_dict, kc, options))

    async def export_controller(self, kc: float, fmt: str = "json", **options: Any) -> Any:
        """``solver.export_controller`` on the service: the JSON dict, or the C header text."""
        return await self._send(_export(kc, fmt, options))

    async def defaults(self) -> dict[str, Any]:
        """The default request (GET /v1/defaults)."""
        return await self._send(_DEFAULTS)

    async def plot(self, kind: str, fmt: str = "svg", **options: Any) -> Any:
        """A plot as SVG text, PNG bytes, or its data (``fmt="json"``)."""
        return await self._send(_plot(kind, fmt, options))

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
        sweep = _Sweep(kcs, options, progress)
        sweep.start(await self._send(sweep.submit))
        try:
            while True:
                path = sweep.results()
                if path is not None:
                    async with self._http.stream("GET", path) as r:
                        if r.status_code >= 400:
                            await r.aread()
                            _raise_for(r)
                        async for line in r.aiter_lines():
                            item = sweep.take(line)
                            if sweep.gap:
                                break
                            if item is not None:
                                yield item
                wait = sweep.pause()
                if wait is None:
                    break
                await asyncio.sleep(wait)
                sweep.update(await self._send(sweep.status()))
            sweep.finish()
        finally:
            sweep.close()
            if sweep.active:
                with contextlib.suppress(httpx.HTTPError, ServiceError, RuntimeError):  # closed
                    await self._send(sweep.cancel())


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
