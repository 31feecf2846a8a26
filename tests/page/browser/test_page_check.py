"""Check given gains in a real browser: the paper's hand-tuned gains are not certified."""

from __future__ import annotations

import json
from typing import Any
from urllib.parse import urlsplit

from tests.page.browser.helpers import CHECK_FORM as FORM
from tests.page.browser.helpers import CHECK_OUT as OUT
from tests.page.browser.helpers import PAPER, Service, fill_box, fill_paper_gains, open_page, shoot


def _check_paper_gains(page: Any) -> None:
    fill_paper_gains(page)
    page.click(f'{FORM} button[type="submit"]')


def _shows_not_certified(page: Any, service: Service) -> None:
    cell = page.locator(f'{OUT} [data-field="stability.certified"]')
    cell.wait_for()
    assert cell.inner_text() == "not certified"
    w_c = page.locator(f'{OUT} [data-field="stability.w_c"]')
    assert w_c.inner_text() == "34.83"
    assert w_c.locator("xpath=following-sibling::td[1]").inner_text() == "rad/s"
    api = service.post("/v1/analyze", PAPER).json()
    assert float(w_c.get_attribute("data-value")) == api["stability"]["w_c"]
    assert page.inner_text(f'{OUT} [data-field="checks.llewellyn.ok"]') == "FAILS"
    # the failing condition, pointed out on the plot: C3 < 0 from w_c, inside the band
    assert (
        api["stability"]["c3_min"]
        < 0
        <= min(api["stability"]["c1_min"], api["stability"]["c2_min"])
    )
    fig = page.locator(f'{OUT} figure[data-plot="llewellyn"]')
    mark = fig.locator('svg [data-mark="failure"]')
    mark.wait_for()
    assert mark.get_attribute("data-condition") == "c3"
    assert "C3 < 0" in (mark.text_content() or "")
    assert fig.locator('svg [data-mark="w_c"]').count() == 3  # across the three panels
    caption = fig.locator("figcaption").inner_text()
    assert caption.startswith("C3 < 0 from ω_c = 34.83 rad/s, inside the band")
    verdict = page.inner_text(f'{OUT} [data-field="verdict"]')
    assert "Not certified" in verdict and "34.83 rad/s" in verdict


def test_the_papers_gains_are_not_certified(page: Any, service: Service) -> None:
    open_page(page, "?view=check")
    _check_paper_gains(page)
    _shows_not_certified(page, service)
    page.click(f"{FORM} details.section > summary")  # folded again for the picture
    shoot(page, "check")
    # the link reproduces it: a new tab, the same URL, the same report without typing
    url = page.url
    query = urlsplit(url).query
    for part in ("view=check", "gains.kfp=100", "scaling.af=6e6"):
        assert part in query
    other = page.context.new_page()
    other.goto(url)
    _shows_not_certified(other, service)
    other.close()


def test_tuned_gains_go_to_the_check_with_one_click(page: Any, service: Service) -> None:
    open_page(page, "?kc=2.4&scaling.af=6e6&scaling.ad=5e4")
    page.click('#tune-output button[data-action="check"]')
    cell = page.locator(f'{OUT} [data-field="stability.certified"]')
    cell.wait_for()
    assert cell.inner_text() == "certified"
    tuned = service.post("/v1/tune", {"kc": 2.4, "scaling": {"af": 6e6, "ad": 5e4}}).json()
    assert page.input_value(f'{FORM} [name="gains.kfp"]') == repr(tuned["gains"]["kfp"])
    assert page.get_attribute(f'{OUT} [data-field="gains.gn"]', "data-value") == repr(
        tuned["gains"]["gn"]
    )


def test_the_papers_gains_on_a_box_show_the_counterexample(page: Any, service: Service) -> None:
    """Uncertainty under Advanced: the robust verdict names the failing plant and ω."""
    open_page(page, "?view=check")
    fill_paper_gains(page)
    page.fill(f'{FORM} [name="band.w_max"]', "32")
    fill_box(page, "0.32, 0.48", "0.08 0.12")
    page.fill(f'{FORM} [name="operator_damping"]', "0")
    page.click(f'{FORM} button[type="submit"]')
    robust = page.locator(f'{OUT} [data-field="verdict.robust"]')
    robust.wait_for()
    box = {"mv": [0.32, 0.48], "bv": [0.08, 0.12]}
    body = {**PAPER, "band": {"w_max": 32.0}, "uncertainty": box}
    api = service.post("/v1/analyze", body).json()["stability"]["robust"]
    # Certified at the nominal plant on this band, not at the corner (0.48 kg, 0.08 N·s/m).
    assert api["certified"] is False
    assert robust.get_attribute("data-value") == "false"
    assert "Not robust" in robust.inner_text()
    ce = page.locator(f'{OUT} [data-field="verdict.robust.counterexample"]')
    assert json.loads(ce.get_attribute("data-value") or "") == api["counterexample"]
    assert "0.48 kg" in ce.inner_text()
