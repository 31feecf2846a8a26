"""GET /metrics: the Prometheus text format, with prometheus-client.

Per request (``Observe``): ``bilatune_http_requests_total{route,method,status}`` and
``bilatune_http_request_duration_seconds{route}``. Read at each scrape from the live state:
``bilatune_queue_depth{kind}`` (short requests and sweep chunks waiting for a worker),
``bilatune_workers{state}`` (busy_short, busy_bulk, idle), ``bilatune_workers_restarted_total``,
``bilatune_workers_ready``, ``bilatune_jobs{state}``, ``bilatune_job_store_up`` and
``bilatune_job_chunks_total{executor}``.
Each app has its own registry (tests build many apps in one process).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric
from prometheus_client.registry import Collector

__all__ = ["CONTENT_TYPE", "Metrics"]

#: The text format's media type (version 0.0.4).
CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"
#: Latency buckets (s): from a tune (milliseconds) to a plot or a Pareto front (seconds).
BUCKETS = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30)


class _State(Collector):
    def __init__(self, state: Callable[[], Any]) -> None:
        self.state = state

    def collect(self) -> Iterator[Metric]:
        app_state = self.state()
        pool = getattr(app_state, "pool", None)
        jobs = getattr(app_state, "jobs", None)
        if pool is not None:
            q = GaugeMetricFamily(
                "bilatune_queue_depth", "Work waiting for a solver worker.", labels=["kind"]
            )
            for kind, n in pool.queued.items():
                q.add_metric([kind], n)
            yield q
            w = GaugeMetricFamily("bilatune_workers", "Solver workers by state.", labels=["state"])
            busy = pool.busy
            w.add_metric(["busy_short"], busy["short"])
            w.add_metric(["busy_bulk"], busy["bulk"])
            w.add_metric(["idle"], max(0, len(pool.pids()) - busy["short"] - busy["bulk"]))
            yield w
            yield CounterMetricFamily(
                "bilatune_workers_restarted",
                "Solver workers replaced (lost, killed past a time limit).",
                value=pool.restarts,
            )
            yield GaugeMetricFamily(
                "bilatune_workers_ready", "1 when every worker is warm and alive.", value=pool.ready
            )
        if jobs is not None:
            g = GaugeMetricFamily("bilatune_jobs", "Sweep jobs by state.", labels=["state"])
            for status, n in jobs.counts.items():  # read by the /metrics route
                g.add_metric([status], n)
            yield g
            yield GaugeMetricFamily(
                "bilatune_job_store_up",
                "1 when the job store is open (jobs routes served), 0 when it is unavailable.",
                value=jobs.unavailable is None,
            )
            c = CounterMetricFamily(
                "bilatune_job_chunks", "Job chunks finished.", labels=["executor"]
            )
            c.add_metric([jobs.chunks.name], jobs.chunks_run)
            yield c


class Metrics:
    """The service's metrics; ``observe`` per request, ``render`` per scrape."""

    def __init__(self, state: Callable[[], Any]) -> None:
        self.registry = CollectorRegistry(auto_describe=False)
        self.requests = Counter(
            "bilatune_http_requests",
            "HTTP requests answered.",
            ["route", "method", "status"],
            registry=self.registry,
        )
        self.latency = Histogram(
            "bilatune_http_request_duration_seconds",
            "Time to answer a request (s).",
            ["route"],
            buckets=BUCKETS,
            registry=self.registry,
        )
        self.registry.register(_State(state))
        self._children: dict[tuple[str, str, int], tuple[Any, Any]] = {}

    def observe(self, route: str, method: str, status: int, seconds: float) -> None:
        key = (route, method, status)
        pair = self._children.get(key)
        if pair is None:
            pair = (self.requests.labels(route, method, str(status)), self.latency.labels(route))
            self._children[key] = pair
        pair[0].inc()
        pair[1].observe(seconds)

    def render(self) -> bytes:
        return generate_latest(self.registry)
