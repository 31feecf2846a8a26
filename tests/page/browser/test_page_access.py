"""The page by keyboard, with labels: every control named and labelled, views by arrow keys."""

from __future__ import annotations

from typing import Any

from tests.page.browser.helpers import open_page

VIEWS = {"tune": "tune", "check": "analyze", "sweep": "sweep", "approach": "simulate"}


def test_every_control_has_a_label(page: Any) -> None:
    open_page(page)
    unlabelled = page.evaluate(
        """() => [...document.querySelectorAll('input, select, textarea')]
            .filter(e => e.type !== 'hidden' && e.labels.length === 0)
            .map(e => e.name || e.id)"""
    )
    assert unlabelled == []
    nameless = page.evaluate(
        """() => [...document.querySelectorAll('button')]
            .filter(b => !b.textContent.trim()).map(b => b.outerHTML)"""
    )
    assert nameless == []
    for form in VIEWS.values():  # each form has its submit button, reachable by Enter
        assert page.locator(f'#{form} button[type="submit"]').count() == 1


def test_views_by_keyboard(page: Any) -> None:
    open_page(page)
    page.focus("#tab-tune")
    for view in ("check", "sweep", "approach"):
        page.keyboard.press("ArrowRight")
        assert page.evaluate("document.activeElement.id") == f"tab-{view}"
        assert page.locator(f"#view-{view}").is_visible()
        assert page.get_attribute(f"#tab-{view}", "aria-selected") == "true"
        assert f"view={view}" in page.url
    page.keyboard.press("ArrowRight")  # round to the first
    assert page.locator("#view-tune").is_visible()
    page.keyboard.press("End")
    assert page.locator("#view-approach").is_visible()
    page.keyboard.press("Home")
    assert page.locator("#view-tune").is_visible()
    # Tab from the tab list reaches the form's first field
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.closest('section').id") == "view-tune"
    # the advanced options open by keyboard
    summary = page.locator("#tune details.section > summary")
    summary.focus()
    page.keyboard.press("Enter")
    assert page.locator('#tune [name="band.w_max"]').is_visible()
