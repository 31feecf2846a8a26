"""A client generated from the committed openapi.json, used for real: every route, against
the app, with the library's answers beside it.

openapi-python-client (pinned in the dev extra) generates the package once per session
(``conftest.generated``) and must print no warning; its typed calls then serialise requests
with its own models and parse the responses with them. The engine is deterministic, so the
service's answers equal the library's exactly; only the ``solver`` sections (timings) differ.
"""

from __future__ import annotations

import importlib
import json
import types
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from bilatune import solver
from tests.helpers import fig8
from tests.helpers import timeless as _timeless

from .conftest import wait_for

PAPER_GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
#: Every kc its own case (with the default scaling every kc is the same scaled case).
AF = 6e6


class Gen:
    """The generated package and two of its clients on the app (one asks for JSON)."""

    def __init__(self, pkg: types.ModuleType, app: TestClient) -> None:
        self.pkg = pkg
        self.m = importlib.import_module(f"{pkg.__name__}.models")
        self._http = [
            httpx.Client(base_url="http://testserver", transport=app._transport, timeout=120),
            httpx.Client(
                base_url="http://testserver",
                transport=app._transport,
                timeout=120,
                headers={"Accept": "application/json"},
            ),
        ]
        # raise_on_unexpected_status: a status the schema does not declare is an error
        self.client = pkg.Client("http://testserver", raise_on_unexpected_status=True)
        self.client.set_httpx_client(self._http[0])
        # plots, simulate and export offer several media types: the generated call parses
        # the schema's JSON one, which the client asks for (the service's default is PNG)
        self.json = pkg.Client("http://testserver", raise_on_unexpected_status=True)
        self.json.set_httpx_client(self._http[1])

    def api(self, path: str) -> Any:
        return importlib.import_module(f"{self.pkg.__name__}.api.{path}")

    def close(self) -> None:
        for h in self._http:
            h.close()


@pytest.fixture(scope="module")
def gen(generated: types.ModuleType, app_client: TestClient) -> Iterator[Gen]:
    g = Gen(generated, app_client)
    yield g
    g.close()


def _ok(response: Any, status: int = 200) -> Any:
    assert response.status_code == status, response.content[:500]
    return response.parsed


def test_tune_returns_the_librarys_gains(gen: Gen) -> None:
    m = gen.m
    body = m.TuneRequest(kc=2.4, scaling=m.Scaling(af=AF, ad=5e4))
    r = _ok(gen.api("tuning.tune").sync_detailed(client=gen.client, body=body))
    assert isinstance(r, m.TuneResult) and isinstance(r.gains, m.GainsResult)
    local = solver.tune(2.4, scaling={"af": AF, "ad": 5e4})
    assert local.gains is not None
    assert (r.gains.kfp, r.gains.bfp, r.gains.gn) == (
        local.gains.kfp,
        local.gains.bfp,
        local.gains.gn,
    )
    assert _timeless(r.to_dict()) == _timeless(local.to_dict())


def test_dff_and_infeasible_tunings_parse(gen: Gen) -> None:
    m = gen.m
    body = m.TuneRequest.from_dict({"kc": 2.4, "scheme": "dff", "scaling": {"af": 1.2e5}})
    r = _ok(gen.api("tuning.tune").sync_detailed(client=gen.client, body=body))
    assert r.gains is None and r.dff.stable
    assert _timeless(r.to_dict()) == _timeless(
        solver.tune(2.4, scheme="dff", scaling={"af": 1.2e5}).to_dict()
    )
    body = m.TuneRequest(kc=2.4, requirements=m.Requirements(free_motion_damping=0.1))
    r = _ok(gen.api("tuning.tune").sync_detailed(client=gen.client, body=body))
    assert r.status == "infeasible" and r.diagnosis.relax
    local = solver.tune(2.4, requirements={"free_motion_damping": 0.1})
    assert _timeless(r.to_dict()) == _timeless(local.to_dict())


def test_analyze(gen: Gen) -> None:
    m = gen.m
    body = m.AnalyzeRequest(
        kc=2.4, gains=m.Gains(**PAPER_GAINS), scaling=m.Scaling(af=AF, ad=5e4), points=50
    )
    r = _ok(gen.api("analysis.analyze").sync_detailed(client=gen.client, body=body))
    assert isinstance(r, m.AnalyzeResult)
    local = solver.analyze(2.4, gains=PAPER_GAINS, scaling={"af": AF, "ad": 5e4}, points=50)
    assert r.to_dict() == local.to_dict()
    assert r.stability.w_c == local.stability.w_c  # the paper's gains fail at 34.8 rad/s


def test_sweep_as_a_list_and_as_a_grid(gen: Gen) -> None:
    m = gen.m
    sweep = gen.api("tuning.sweep")
    kcs = [0.05, 2.4, 48.0]
    body = m.SweepRequest(kc=kcs, scaling=m.Scaling(af=AF))
    r = _ok(sweep.sync_detailed(client=gen.client, body=body))
    assert isinstance(r, m.SweepResult) and r.count == 3 and r.summary.optimal == 3
    local = solver.sweep(kcs, scaling={"af": AF})
    assert [_timeless(x.to_dict()) for x in r.results] == [_timeless(x.to_dict()) for x in local]
    grid = m.KcRange(min_=0.1, max_=10.0, num=5, spacing=m.Spacing.LINEAR)
    r = _ok(sweep.sync_detailed(client=gen.client, body=m.SweepRequest(kc=grid)))
    local = solver.sweep(solver.kc_values(solver.KcRange(0.1, 10.0, 5, "linear")))
    assert [x.kc for x in r.results] == [x.kc for x in local]
    assert [_timeless(x.to_dict()) for x in r.results] == [_timeless(x.to_dict()) for x in local]


def test_sweep_jobs_create_status_results_and_cancel(gen: Gen) -> None:
    m = gen.m
    jobs = "jobs."
    grid = m.KcRange(min_=0.01, max_=50.0, num=120)
    body = m.SweepRequest(kc=grid, scaling=m.Scaling(af=AF))
    created = gen.api(jobs + "create_sweep_job").sync_detailed(client=gen.client, body=body)
    job = _ok(created, 202)
    assert isinstance(job, m.Job) and job.progress.total == 120
    assert created.headers["location"] == job.links.self_

    def finished() -> Any:
        s = _ok(gen.api(jobs + "get_sweep_job").sync_detailed(job.id, client=gen.client))
        return s if s.status not in (m.JobStatus.QUEUED, m.JobStatus.RUNNING) else None

    done = wait_for(finished, 300, "the job")
    assert done.status == m.JobStatus.DONE and done.progress.done == 120
    assert done.summary.optimal == 120
    text = _ok(gen.api(jobs + "get_sweep_job_results").sync_detailed(job.id, client=gen.client))
    lines = [json.loads(line) for line in text.splitlines()]
    local = solver.sweep(solver.kc_values(solver.KcRange(0.01, 50.0, 120)), scaling={"af": AF})
    assert [_timeless(x) for x in lines] == [_timeless(x.to_dict()) for x in local]
    # a finished job is removed (204), then it is gone (404, a problem)
    gone = gen.api(jobs + "delete_sweep_job").sync_detailed(job.id, client=gen.client)
    assert gone.status_code == 204
    missing = gen.api(jobs + "get_sweep_job").sync_detailed(job.id, client=gen.client)
    assert missing.status_code == 404 and isinstance(missing.parsed, m.Problem)
    # a running job is cancelled (200, its status body), and kept
    big = m.SweepRequest(
        kc=m.KcRange(min_=0.01, max_=50.0, num=10000),
        scaling=m.Scaling(af=AF),
        band=m.Band(w_min=0.001, w_max=300.0),
    )
    job = _ok(gen.api(jobs + "create_sweep_job").sync_detailed(client=gen.client, body=big), 202)
    cancelled = _ok(gen.api(jobs + "cancel_sweep_job").sync_detailed(job.id, client=gen.client))
    assert isinstance(cancelled, m.Job) and cancelled.status == m.JobStatus.CANCELLED
    assert cancelled.progress.done < 10000
    kept = _ok(gen.api(jobs + "get_sweep_job").sync_detailed(job.id, client=gen.client))
    assert kept.status == m.JobStatus.CANCELLED
    gone = gen.api(jobs + "delete_sweep_job").sync_detailed(job.id, client=gen.client)
    assert gone.status_code == 204


def test_pareto(gen: Gen) -> None:
    m = gen.m
    body = m.ParetoRequest(kc=2.4, points=6, scaling=m.Scaling(af=AF))
    r = _ok(gen.api("tuning.pareto").sync_detailed(client=gen.client, body=body))
    assert isinstance(r, m.ParetoResult) and len(r.points) == 6
    local = solver.pareto(2.4, points=6, scaling={"af": AF})
    assert r.to_dict() == local.to_dict()


FIG8 = fig8(6.0)


def test_simulate_and_export(gen: Gen) -> None:
    m = gen.m
    body = m.SimulateRequest.from_dict(FIG8)
    r = _ok(gen.api("simulation.simulate").sync_detailed(client=gen.json, body=body))
    assert isinstance(r, m.SimulateResult) and r.verdict.bounded
    assert r.to_dict() == solver.simulate(**FIG8).to_dict()
    body = m.ExportRequest(kc=2.4, scaling=m.Scaling(af=AF, ad=5e4))
    r = _ok(gen.api("simulation.export_controller").sync_detailed(client=gen.json, body=body))
    assert r.to_dict() == solver.export_controller(2.4, scaling={"af": AF, "ad": 5e4})


PLOTS: dict[str, dict[str, Any]] = {
    "bode": {"kc": 2.4, "scaling": {"af": AF}, "points": 50},
    "llewellyn": {"kc": 2.4, "scaling": {"af": AF}, "gains": PAPER_GAINS, "points": 50},
    "region": {"kc": 2.4, "scaling": {"af": AF, "ad": 5e4}, "points": 10},
    "pareto": {"kc": 2.4, "scaling": {"af": AF}, "points": 5},
    "approach": FIG8,
}


@pytest.mark.parametrize("kind", [*PLOTS, "sweep"])
def test_plots_data(gen: Gen, kind: str) -> None:
    m = gen.m
    request_model = getattr(m, f"Plot{kind.capitalize()}Request")
    call = gen.api(f"plots.plot_{kind}").sync_detailed
    if kind == "sweep":
        options: dict[str, Any] = {"kc": [0.05, 2.4, 48.0], "scaling": {"af": AF}}
        results = solver.sweep(options["kc"], scaling=options["scaling"])
        local = solver.plot_data("sweep", results=[r.to_dict() for r in results])
    else:
        options = PLOTS[kind]
        local = solver.plot_data(kind, **options)
    r = _ok(call(client=gen.json, body=request_model.from_dict(options)))
    assert r.to_dict() == json.loads(json.dumps(local))


def test_defaults_and_probes(gen: Gen) -> None:
    meta = "meta."
    d = _ok(gen.api(meta + "get_defaults").sync_detailed(client=gen.client))
    assert isinstance(d, gen.m.TuneRequest)
    assert d.to_dict() == solver.defaults()
    assert _ok(gen.api(meta + "healthz").sync_detailed(client=gen.client)).status == "ok"
    assert _ok(gen.api(meta + "readyz").sync_detailed(client=gen.client)).workers == 1
    text = _ok(gen.api(meta + "metrics").sync_detailed(client=gen.client))
    assert "bilatune_http_requests_total" in text


def test_a_bad_request_is_a_problem_naming_the_field(gen: Gen) -> None:
    m = gen.m
    body = m.TuneRequest(kc=2.4, plant=m.Plant(mv=-1.0))
    r = gen.api("tuning.tune").sync_detailed(client=gen.client, body=body)
    assert r.status_code == 422 and isinstance(r.parsed, m.Problem)
    assert [e.field for e in r.parsed.errors] == ["plant.mv"]
    assert r.headers["content-type"].startswith("application/problem+json")
