"""The Tune view in a real browser: the form, its result against the API's, errors, links."""

from __future__ import annotations

import json
from typing import Any
from urllib.parse import parse_qs, urlsplit

import pytest

from tests.page.browser.helpers import API_KEY, Service, open_page, shoot

TUNE = "#tune"
OUT = "#tune-output"


def _leaves(doc: dict[str, Any], node: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted paths of a request schema's leaf fields (groups through $ref and anyOf null)."""
    out = []
    for name, prop in node.get("properties", {}).items():
        path = f"{prefix}{name}"
        target = prop
        for option in prop.get("anyOf", []):
            if "$ref" in option:
                target = option
        if "$ref" in target:
            sub = doc["components"]["schemas"][target["$ref"].rsplit("/", 1)[1]]
            if "properties" in sub:
                out += _leaves(doc, sub, path + ".")
                continue
        out.append(path)
    return out


def _value(page: Any, path: str) -> str:
    return page.get_attribute(f'{OUT} [data-field="{path}"]', "data-value")


def test_tune_through_the_form_gives_the_api_gains(page: Any, service: Service) -> None:
    open_page(page)
    kc = page.locator(f'{TUNE} [name="kc"]')
    kc.focus()  # by keyboard: type the stiffness, Enter submits
    page.keyboard.type("2.4")
    page.keyboard.press("Enter")
    page.wait_for_selector(f'{OUT} [data-field="gains.kfp"]')
    api = service.post("/v1/tune", {"kc": 2.4}).json()
    for k in ("kfp", "bfp", "gn"):
        assert float(_value(page, f"gains.{k}")) == api["gains"][k]
    assert page.inner_text(f'{OUT} [data-field="stability.certified"]') == "certified"
    assert float(_value(page, "stability.w_c")) == api["stability"]["w_c"]
    assert json.loads(_value(page, "stability.band")) == api["stability"]["band"]
    method = page.inner_text(f'{OUT} [data-field="stability.method"]')
    assert method == api["stability"]["method"] == "exact"
    for k in ("contact_stiffness_ratio", "free_motion_damping"):
        assert float(_value(page, f"transparency.{k}")) == api["transparency"][k]
    for k in ("gn_lim", "kfp_max", "bfp_min", "bfp_max"):
        assert float(_value(page, f"limits.{k}")) == api["limits"][k]
    active = page.locator(f'{OUT} [data-field="active"] li').all_inner_texts()
    assert active == api["active"]
    # the units come from the schema's descriptions
    unit = page.locator(f'{OUT} [data-field="gains.gn"] + td.unit').inner_text()
    assert unit == "m/(N·s)"
    # the plots, drawn from /v1/plots' JSON, with the first failure above the band marked
    page.wait_for_selector(
        f'{OUT} figure[data-plot="llewellyn"] svg [data-mark="w_c"]', state="attached"
    )
    page.wait_for_selector(f'{OUT} figure[data-plot="bode"] svg')
    query = parse_qs(urlsplit(page.url).query)
    assert query["kc"] == ["2.4"] and query["view"] == ["tune"]
    assert API_KEY not in page.url
    shoot(page, "tune")


def test_copy_the_gains(page: Any, service: Service) -> None:
    open_page(page, "?view=tune&kc=0.05&scaling.af=6e6")  # a shared link runs the tuning
    page.wait_for_selector(f'{OUT} [data-field="gains.kfp"]')
    assert page.input_value(f'{TUNE} [name="kc"]') == "0.05"
    assert page.input_value(f'{TUNE} [name="scaling.af"]') == "6e6"
    api = service.post("/v1/tune", {"kc": 0.05, "scaling": {"af": 6e6}}).json()
    page.click(f'{OUT} button[data-copy="gains"]')
    page.wait_for_selector(f"{OUT} .copied")
    assert json.loads(page.evaluate("navigator.clipboard.readText()")) == api["gains"]


def test_the_schemas_example_fills_the_form(page: Any, service: Service) -> None:
    open_page(page)
    doc = service.client.get("/openapi.json").json()
    examples = doc["components"]["schemas"]["TuneRequest"]["examples"]
    example = max(examples, key=len)  # the paper's case: kc, scheme, scaling, band, margin
    page.click(f"{TUNE} button.example")
    assert float(page.input_value(f'{TUNE} [name="scaling.af"]')) == example["scaling"]["af"]
    assert float(page.input_value(f'{TUNE} [name="band.w_max"]')) == example["band"]["w_max"]
    page.click(f'{TUNE} button[type="submit"]')
    page.locator(f'{OUT} [data-field="gains.kfp"]').wait_for()
    api = service.post("/v1/tune", example).json()
    assert float(_value(page, "gains.kfp")) == api["gains"]["kfp"]
    assert float(_value(page, "scaling.af")) == example["scaling"]["af"]


@pytest.mark.console_allows("status of 422")
def test_invalid_input_shows_the_api_message_at_the_field(page: Any, service: Service) -> None:
    open_page(page)
    page.fill(f'{TUNE} [name="kc"]', "-1")
    page.click(f'{TUNE} button[type="submit"]')
    error = page.locator(f'{TUNE} [data-error-for="kc"]')
    error.wait_for()
    api = service.post("/v1/tune", {"kc": -1})
    assert api.status_code == 422
    (reason,) = [e["reason"] for e in api.json()["errors"] if e["field"] == "kc"]
    assert error.inner_text() == reason
    kc = page.locator(f'{TUNE} [name="kc"]')
    assert kc.get_attribute("aria-invalid") == "true"
    assert error.get_attribute("id") in kc.get_attribute("aria-describedby").split()
    assert page.evaluate("document.activeElement.name") == "kc"
    # a field deep in the folded options: the message goes there, and the fold opens
    page.fill(f'{TUNE} [name="kc"]', "2.4")
    page.click(f"{TUNE} details.section > summary")
    page.fill(f'{TUNE} [name="band.w_max"]', "700")
    page.click(f"{TUNE} details.section > summary")  # folded again
    page.click(f'{TUNE} button[type="submit"]')
    deep = page.locator(f'{TUNE} [data-error-for="band.w_max"]')
    deep.wait_for()
    api = service.post("/v1/tune", {"kc": 2.4, "band": {"w_max": 700}}).json()
    assert deep.inner_text() == api["errors"][0]["reason"]
    assert "Nyquist" in deep.inner_text()
    assert page.locator(f'{TUNE} [data-error-for="kc"]').is_hidden()
    assert deep.is_visible()


def test_infeasible_is_explained_in_words(page: Any, service: Service) -> None:
    open_page(page, "?kc=2.4&requirements.free_motion_damping=0.1")
    msg = page.locator(f'{OUT} [data-field="diagnosis.message"]')
    msg.wait_for()
    api = service.post("/v1/tune", {"kc": 2.4, "requirements": {"free_motion_damping": 0.1}})
    diagnosis = api.json()["diagnosis"]
    assert msg.inner_text() == diagnosis["message"]
    relax = page.locator(f'{OUT} [data-field="diagnosis.relax"] li').all_inner_texts()
    assert relax == diagnosis["relax"] and relax
    assert "Infeasible" in page.inner_text(f'{OUT} [data-field="verdict"]')
    shoot(page, "infeasible")


def test_the_form_is_the_schema_with_the_service_defaults(page: Any, service: Service) -> None:
    open_page(page)
    doc = service.client.get("/openapi.json").json()
    defaults = service.client.get("/v1/defaults").json()
    request = doc["components"]["schemas"]["TuneRequest"]
    paths = _leaves(doc, request)
    assert {"kc", "scheme", "scaling.af", "band.w_max", "contact.tip_radius"} <= set(paths)
    for path in paths:  # every field of the contract has one input, named by its path, labelled
        control = page.locator(f'{TUNE} [name="{path}"]')
        assert control.count() == 1, path
        assert control.evaluate("e => e.labels.length") == 1, path
    # advanced options are folded, their defaults and units shown
    assert page.locator(f'{TUNE} [name="band.w_max"]').is_hidden()
    page.click(f"{TUNE} details.section > summary")
    w_max = page.locator(f'{TUNE} [name="band.w_max"]')
    assert w_max.get_attribute("placeholder") == f"{defaults['band']['w_max']:g}"
    assert page.inner_text(f'label[for="{w_max.get_attribute("id")}"]') == "w_max (rad/s)"
    help_text = page.inner_text(f'[id="{w_max.get_attribute("aria-describedby")}"]')
    assert "Default: 35 rad/s." in help_text
    assert page.locator(f'{TUNE} [name="plant.te"]').get_attribute("placeholder") == "0.005"
    # the Hertz contact is off (null) until switched on; then its fields are sent
    tip = page.locator(f'{TUNE} [name="contact.tip_radius"]')
    assert tip.is_hidden() and tip.is_disabled()
    page.check(f'{TUNE} [name="contact"]')
    assert tip.is_visible() and tip.is_enabled()
    page.fill(f'{TUNE} [name="kc"]', "2.4")
    page.click(f'{TUNE} button[type="submit"]')
    keq = page.locator(f'{OUT} [data-field="gains.kfp"]')
    keq.wait_for()
    api = service.post("/v1/tune", {"kc": 2.4, "contact": {}}).json()
    assert float(keq.get_attribute("data-value")) == api["gains"]["kfp"]
    assert api["keq"] < 2.4  # the contact in series softens the environment
    assert float(_value(page, "keq")) == api["keq"]


@pytest.mark.no_key
@pytest.mark.console_allows("status of 401")
def test_the_api_key_is_asked_for_and_kept_out_of_the_url(page: Any, service: Service) -> None:
    open_page(page)
    assert "API key" in page.inner_text("#auth-status")
    page.fill(f'{TUNE} [name="kc"]', "2.4")
    page.click(f'{TUNE} button[type="submit"]')
    page.wait_for_selector(f"{TUNE} .form-error:not([hidden])")
    assert "API key" in page.inner_text(f"{TUNE} .form-error")
    assert page.evaluate("document.activeElement.id") == "api-key"
    page.keyboard.type(API_KEY)
    page.keyboard.press("Enter")
    page.locator("#auth-status", has_text="accepts").wait_for()
    assert page.evaluate("sessionStorage.getItem('bilatune.apiKey')") == API_KEY
    page.click(f'{TUNE} button[type="submit"]')
    page.wait_for_selector(f'{OUT} [data-field="gains.kfp"]')
    assert API_KEY not in page.url
