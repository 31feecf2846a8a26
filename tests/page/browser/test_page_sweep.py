"""Sweep as a job in a real browser: live progress to 100 %, the plot, the CSV, cancel."""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

import pytest

from tests.page.browser.helpers import Service, open_page, shoot

FORM = "#sweep"
OUT = "#sweep-output"


def _start(page: Any, num: int) -> None:
    open_page(page, "?view=sweep")
    page.fill(f'{FORM} [name="kc.min"]', "0.01")
    page.fill(f'{FORM} [name="kc.max"]', "50")
    page.fill(f'{FORM} [name="kc.num"]', str(num))
    # af fixed: every kc is a new case (with the default scaling, one solve serves them all)
    page.click(f"{FORM} details.section > summary")
    page.fill(f'{FORM} [name="scaling.af"]', "6e6")
    page.click(f"{FORM} details.section > summary")
    page.click(f'{FORM} button[type="submit"]')


def _job(page: Any) -> str:
    (job,) = parse_qs(urlsplit(page.url).query)["job"]
    return job


def test_a_sweep_job_reaches_100_percent_and_its_csv_downloads(page: Any, service: Service) -> None:
    _start(page, 200)
    page.locator(f'{OUT} [data-field="status"][data-value="done"]').wait_for()
    progress = page.locator(f'{OUT} [data-field="progress"]')
    assert progress.get_attribute("data-value") == "100"
    assert "200 of 200 stiffnesses (100 %)" in progress.inner_text()
    assert page.locator(f"{OUT} progress").evaluate("p => p.value") == 100
    job = _job(page)
    status = service.client.get(f"/v1/sweeps/{job}").json()
    assert status["status"] == "done" and status["progress"]["done"] == 200
    assert page.inner_text(f'{OUT} [data-field="summary"]').startswith(
        f"{status['summary']['optimal']} optimal"
    )
    page.locator(f'{OUT} figure[data-plot="sweep"] svg').wait_for()
    assert page.locator(f'{OUT} figure[data-plot="sweep"] svg path.line').count() >= 5
    with page.expect_download() as download:
        page.click(f'{OUT} button[data-action="csv"]')
    assert download.value.suggested_filename == f"sweep-{job}.csv"
    got = Path(download.value.path()).read_bytes()
    api = service.client.get(f"/v1/sweeps/{job}/results", headers={"Accept": "text/csv"})
    assert got == api.content
    lines = got.decode().splitlines()
    assert len(lines) == 201 and "gains.kfp" in lines[0].split(",")
    assert page.locator(f"{FORM} button.cancel").is_disabled()
    shoot(page, "sweep")
    # the link follows the job: a new tab shows the finished job without starting another
    other = page.context.new_page()
    other.goto(page.url)
    other.locator(f'{OUT} [data-field="status"][data-value="done"]').wait_for()
    assert other.locator(f'{OUT} [data-field="id"]').inner_text() == job
    other.close()


def test_cancel_a_running_sweep(page: Any, service: Service) -> None:
    _start(page, 10_000)
    page.locator(f'{OUT} [data-field="status"][data-value="running"]').wait_for()
    cancel = page.locator(f"{FORM} button.cancel")
    assert cancel.is_enabled()
    cancel.click()
    page.locator(f'{OUT} [data-field="status"][data-value="cancelled"]').wait_for()
    status = service.client.get(f"/v1/sweeps/{_job(page)}").json()
    assert status["status"] == "cancelled"
    assert status["progress"]["done"] < 10_000
    shown = page.locator(f'{OUT} [data-field="progress"]').get_attribute("data-value")
    assert int(shown) == 100 * status["progress"]["done"] // 10_000
    assert cancel.is_disabled()
    # the next tuning is answered at once: the job freed the worker
    r = service.post("/v1/tune", {"kc": 3.3, "scaling": {"af": 7e6}})
    assert r.status_code == 200


@pytest.mark.console_allows("status of 422")
def test_a_bad_grid_is_refused_at_its_field(page: Any, service: Service) -> None:
    open_page(page, "?view=sweep")
    page.fill(f'{FORM} [name="kc.min"]', "-1")
    page.fill(f'{FORM} [name="kc.max"]', "50")
    page.fill(f'{FORM} [name="kc.num"]', "2.5")
    page.click(f'{FORM} button[type="submit"]')
    page.locator(f'{FORM} [data-error-for="kc.min"]').wait_for()
    api = service.post("/v1/sweeps", {"kc": {"min": -1, "max": 50, "num": 2.5}})
    assert api.status_code == 422
    reasons = {e["field"]: e["reason"] for e in api.json()["errors"]}
    assert set(reasons) == {"kc.min", "kc.num"}
    for field, reason in reasons.items():
        assert page.inner_text(f'{FORM} [data-error-for="{field}"]') == reason
    assert page.locator(f"{OUT} .job").count() == 0  # no job was started
