"""The destabilizing pair in a real browser: the paper's gains get a passive hand and sample
whose loop grows, and "Simulate it" runs exactly that pair in the Approach–retract view."""

from __future__ import annotations

import json
import math
from typing import Any

from bilatune.sim.destabilize import pair_experiment
from tests.page.browser.helpers import CHECK_FORM as FORM
from tests.page.browser.helpers import CHECK_OUT as OUT
from tests.page.browser.helpers import PAPER, Service, fill_box, fill_paper_gains, open_page, shoot

APPROACH = "#approach-output"
PAIR = '[data-field="stability.destabilizing"]'


def _value(page: Any, field: str) -> str:
    return page.get_attribute(f'{OUT} [data-field="{field}"]', "data-value") or ""


def _unit(page: Any, field: str) -> str:
    cell = page.locator(f'{OUT} [data-field="{field}"]')
    return str(cell.locator("xpath=following-sibling::td[1]").inner_text())


def test_the_papers_gains_show_a_pair_that_grows_and_simulate_it(
    page: Any, service: Service
) -> None:
    open_page(page, "?view=check")
    fill_paper_gains(page)
    page.click(f"{FORM} details.section > summary")
    page.click(f'{FORM} button[type="submit"]')
    page.locator(f"{OUT} {PAIR}").wait_for()

    api = service.post("/v1/analyze", PAPER).json()
    d = api["stability"]["destabilizing"]
    assert d["found"] is True
    assert page.get_attribute(f"{OUT} {PAIR}", "data-value") == "true"
    # the hand and the sample, each coefficient with its unit, exactly the service's
    units = {"mass": "kg", "damping": "N·s/m", "stiffness": "N/m"}
    for part in ("hand", "environment"):
        for k, unit in units.items():
            field = f"stability.destabilizing.{part}.{k}"
            assert float(_value(page, field)) == d[part][k]
            assert _unit(page, field) == unit
    # the pole: |z| > 1, its growth rate and frequency
    pole = d["pole"]
    assert pole["modulus"] > 1
    for k, unit in (("modulus", ""), ("growth_rate", "1/s"), ("frequency", "Hz")):
        field = f"stability.destabilizing.pole.{k}"
        assert float(_value(page, field)) == pole[k]
        assert _unit(page, field) == unit
    assert _value(page, "stability.destabilizing.in_band") == str(d["in_band"]).lower()
    assert float(_value(page, "stability.destabilizing.w")) == d["w"]
    summary = page.inner_text(f'{OUT} [data-field="stability.destabilizing.summary"]')
    assert "|z| = 1.196" in summary and "35.84 1/s" in summary and "41.98 Hz" in summary
    assert ("above the band" if d["in_band"] is False else "inside the band") in summary
    assert "on the plant Mv = 0.4 kg, Bv = 0.1 N·s/m, Te = 0.005 s." in summary
    # the pair is in its own panel, not flattened into the certificate's table
    assert page.locator(f'{OUT} table [data-field="stability.destabilizing.found"]').count() == 0
    shoot(page, "check-destabilizing")

    with page.expect_request(
        lambda r: r.url.endswith("/v1/simulate") and r.method == "POST"
    ) as sent:
        page.click(f'{OUT} button[data-action="simulate-pair"]')
    body = json.loads(sent.value.post_data or "")
    verdict = page.locator(f'{APPROACH} [data-field="verdict.bounded"]')
    verdict.wait_for()
    assert page.is_visible("#view-approach") and not page.is_visible("#view-check")

    # exactly that pair with the same request: the library's experiment of it, the gains,
    # the scaling and the pair's plant
    exp = body["experiment"]
    assert exp == pair_experiment(d["hand"], d["environment"], exp["duration"])
    assert body["gains"] == PAPER["gains"] and body["kc"] == PAPER["kc"]
    assert body["scaling"] == PAPER["scaling"] and body["scheme"] == "fp"
    assert body["plant"] == d["plant"]
    # long enough for the envelope to grow by e^10, a whole number of samples
    te = d["plant"]["te"]
    assert exp["duration"] * pole["growth_rate"] >= 10
    assert abs(exp["duration"] / te - round(exp["duration"] / te)) < 1e-9

    assert verdict.get_attribute("data-value") == "false"
    assert verdict.inner_text() == "Not bounded"
    sim = service.post("/v1/simulate", body).json()
    assert sim["verdict"]["bounded"] is False
    osc = sim["verdict"]["oscillation"]
    # the run grows at the pole's rate and frequency (the issue asks 1e-3)
    assert math.isclose(osc["growth_rate"], pole["growth_rate"], rel_tol=1e-3)
    assert math.isclose(osc["frequency"], pole["frequency"], rel_tol=1e-3)
    measured = page.get_attribute(f'{APPROACH} [data-field="pair.measured"]', "data-value")
    assert float(measured or "nan") == osc["growth_rate"]
    predicted = page.get_attribute(f'{APPROACH} [data-field="pair.predicted"]', "data-value")
    assert float(predicted or "nan") == pole["growth_rate"]
    assert "grows" in page.inner_text(f'{APPROACH} [data-field="verdict.reason"]')
    fig = page.locator(f'{APPROACH} figure[data-plot="approach"]')
    assert fig.locator('svg path[data-series="fm"]').count() == 1
    shoot(page, "approach-destabilizing")

    # the link reproduces it: a new tab checks the link's gains and runs the same pair
    assert "pair=1" in page.url and "view=approach" in page.url
    other = page.context.new_page()
    with other.expect_request(
        lambda r: r.url.endswith("/v1/simulate") and r.method == "POST"
    ) as again:
        other.goto(page.url)
    assert json.loads(again.value.post_data or "") == body
    other.locator(f'{APPROACH} [data-field="pair.measured"]').wait_for()
    assert other.get_attribute(f'{APPROACH} [data-field="pair.measured"]', "data-value") == measured
    other.close()
    # a run of the form itself is no longer the pair's: the link drops it
    page.click('#simulate button[type="submit"]')
    page.locator(f'{APPROACH} [data-field="pair"]').wait_for(state="detached")
    assert "pair=1" not in page.url


def test_certified_gains_show_no_pair(page: Any, service: Service) -> None:
    """The tuned gains are certified: no pair, no button."""
    open_page(page, "?kc=2.4&scaling.af=6e6&scaling.ad=5e4")
    page.locator('#tune-output [data-field="stability.certified"]').wait_for()
    tuned = service.post("/v1/tune", {"kc": 2.4, "scaling": {"af": 6e6, "ad": 5e4}}).json()
    assert "destabilizing" not in tuned["stability"]
    assert page.locator(f"#tune-output {PAIR}").count() == 0
    assert page.locator('#tune-output button[data-action="simulate-pair"]').count() == 0


def test_the_pair_of_a_box_runs_on_the_boxs_plant(page: Any, service: Service) -> None:
    """With one sample of delay and a ±20 % mv, bv box the paper's gains are certified at the
    nominal plant only: the pair is built on the box's failing plant, and "Simulate it" runs
    that plant (with its delay), not the nominal one, and no box."""
    open_page(page, "?view=check")
    fill_paper_gains(page)
    page.fill(f'{FORM} [name="plant.delay"]', "1")
    fill_box(page, "0.32, 0.48", "0.08, 0.12")
    page.click(f'{FORM} button[type="submit"]')
    page.locator(f"{OUT} {PAIR}").wait_for()
    box = {"mv": [0.32, 0.48], "bv": [0.08, 0.12]}
    api = service.post("/v1/analyze", {**PAPER, "plant": {"delay": 1}, "uncertainty": box})
    s = api.json()["stability"]
    assert s["certified"] is True and s["robust"]["certified"] is False
    d = s["destabilizing"]
    assert d["plant"]["mv"] != 0.4 and d["plant"]["delay"] == 1
    assert float(_value(page, "stability.destabilizing.plant.mv")) == d["plant"]["mv"]
    summary = page.inner_text(f'{OUT} [data-field="stability.destabilizing.summary"]')
    assert f"Mv = {d['plant']['mv']:.4g} kg" in summary and "delay 1 sample" in summary
    assert "the box's, where the robust certificate fails" in summary
    assert page.get_attribute(f'{OUT} [data-field="verdict.robust"]', "data-value") == "false"
    with page.expect_request(
        lambda r: r.url.endswith("/v1/simulate") and r.method == "POST"
    ) as sent:
        page.click(f'{OUT} button[data-action="simulate-pair"]')
    body = json.loads(sent.value.post_data or "")
    assert body["plant"] == d["plant"] and "uncertainty" not in body
    assert body["experiment"] == pair_experiment(
        d["hand"], d["environment"], body["experiment"]["duration"]
    )
    verdict = page.locator(f'{APPROACH} [data-field="verdict.bounded"]')
    verdict.wait_for()
    assert verdict.get_attribute("data-value") == "false"
    measured = page.get_attribute(f'{APPROACH} [data-field="pair.measured"]', "data-value")
    assert math.isclose(float(measured or "nan"), d["pole"]["growth_rate"], rel_tol=1e-3)
    assert "the certificate checked" in page.inner_text(f'{APPROACH} [data-field="gains_source"]')


def test_no_pair_says_why_and_offers_nothing_to_run(page: Any, service: Service) -> None:
    """Where no pair verifies (a marginal failure), the answer is found false with a reason:
    the page says so and why, with no button. Such a request is rare through analyze, so the
    service's real answer to the paper's gains has its pair replaced by the one
    ``destabilizing_pair`` gives just above w_c (tests/sim: marginal)."""
    reason = "marginal: the failure at 34.84 rad/s is too shallow (test)"

    def answer(route: Any) -> None:
        real = route.fetch()
        body = real.json()
        body["stability"]["destabilizing"] = {"found": False, "reason": reason}
        route.fulfill(response=real, json=body)

    page.route("**/v1/analyze", answer)
    q = "?view=check&kc=2.4&gains.kfp=100&gains.bfp=2&gains.gn=48&scaling.af=6e6&scaling.ad=5e4"
    open_page(page, q)
    panel = page.locator(f"{OUT} {PAIR}")
    panel.wait_for()
    assert panel.get_attribute("data-value") == "false"
    assert "No destabilizing pair" in panel.inner_text()
    assert page.inner_text(f'{OUT} [data-field="stability.destabilizing.reason"]') == reason
    assert page.locator(f'{OUT} button[data-action="simulate-pair"]').count() == 0
