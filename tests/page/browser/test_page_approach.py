"""Approach–retract and the exported controller in a real browser (POST /v1/simulate and
POST /v1/export)."""

from __future__ import annotations

import json
from typing import Any

from tests.page.browser.helpers import Service, open_page, shoot

OUT = "#approach-output"
#: The paper's FP case at kc = 2.4 N/m (Fig. 15): Af 6e6, Ad 5e4.
CASE = {"kc": 2.4, "scaling": {"af": 6e6, "ad": 5e4}}
LINK = "?kc=2.4&scaling.af=6e6&scaling.ad=5e4"


def test_approach_retract_with_the_tuned_gains(page: Any, service: Service) -> None:
    open_page(page, LINK)  # the link tunes
    page.click('#tune-output button[data-action="approach"]')  # and one click simulates
    page.locator(f'{OUT} figure[data-plot="approach"] svg').wait_for()
    tuned = service.post("/v1/tune", CASE).json()["gains"]
    for k in ("kfp", "bfp", "gn"):
        assert page.input_value(f'#simulate [name="gains.{k}"]') == repr(tuned[k])
        assert (
            float(page.get_attribute(f'{OUT} [data-field="gains.{k}"]', "data-value")) == tuned[k]
        )
    api = service.post("/v1/simulate", {**CASE, "gains": tuned}).json()
    events = api["events"]
    assert [e["kind"] for e in events] == ["pull_in", "contact", "pull_off"]
    for i, e in enumerate(events):
        assert page.inner_text(f'{OUT} [data-field="events[{i}].kind"]') == e["kind"]
        for k in ("t", "force_tip", "force_felt"):
            got = page.get_attribute(f'{OUT} [data-field="events[{i}].{k}"]', "data-value")
            assert float(got) == e[k]
    verdict = api["verdict"]
    assert (
        page.get_attribute(f'{OUT} [data-field="verdict.bounded"]', "data-value")
        == str(verdict["bounded"]).lower()
    )
    assert page.inner_text(f'{OUT} [data-field="verdict.bounded"]') == "Bounded"
    # the force felt against time, each event marked on both panels of both charts
    for plot in ("approach", "around-events"):
        fig = page.locator(f'{OUT} figure[data-plot="{plot}"]')
        assert fig.locator('svg path[data-series="fm"]').count() == 1
        for e in events:
            assert fig.locator(f'svg line[data-event="{e["kind"]}"]').count() == 2
    shoot(page, "approach")


def test_copy_the_exported_controller(page: Any, service: Service) -> None:
    open_page(page, LINK)
    page.locator('#tune-output [data-field="gains.kfp"]').wait_for()
    page.click("#tune-output details.controller > summary")
    header = page.locator('#tune-output pre[data-field="controller.h"]')
    header.wait_for()
    tuned = service.post("/v1/tune", CASE).json()["gains"]
    body = {**CASE, "scheme": "fp", "gains": tuned}
    c_header = service.post("/v1/export", body, Accept="text/x-c").text
    coefficients = service.post("/v1/export", body).json()
    assert header.inner_text().strip() == c_header.strip()
    page.click('#tune-output button[data-copy="controller.h"]')
    page.locator("#tune-output .copied", has_text="Copied").first.wait_for()
    assert page.evaluate("navigator.clipboard.readText()") == c_header
    page.click('#tune-output button[data-copy="controller.json"]')
    page.wait_for_function(
        "() => navigator.clipboard.readText().then(t => t.trim().startsWith('{'))"
    )
    assert json.loads(page.evaluate("navigator.clipboard.readText()")) == coefficients


def test_dff_above_the_sampled_bound_oscillates_on_contact(page: Any, service: Service) -> None:
    # Fig. 9: DFF at Af = 6e6, R = 120 > Rmax: the oscillation on contact does not decay
    open_page(page, "?view=approach&kc=2.4&scheme=dff&scaling.af=6e6&scaling.ad=5e4")
    bounded = page.locator(f'{OUT} [data-field="verdict.bounded"]')
    bounded.wait_for()
    assert page.locator('#simulate [name="gains.kfp"]').is_disabled()  # DFF takes no gains
    api = service.post("/v1/simulate", {**CASE, "scheme": "dff"}).json()
    assert api["verdict"]["bounded"] is False and api["verdict"]["oscillation"]["growth_rate"] > 0
    assert bounded.inner_text() == "Not bounded"
    reason = page.inner_text(f'{OUT} [data-field="verdict.reason"]')
    assert reason.lower().startswith(api["verdict"]["reason"].lower())
