"""The "From records" form in a real browser: a CSV record in, its plot and estimates out."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bilatune.models import Plant
from bilatune.sim.records import Sensor, master_records
from tests.page.browser.helpers import Service, open_page

FORM = "#records"
OUT = "#records-output"


def test_a_master_record_is_plotted_and_identified(
    page: Any, service: Service, tmp_path: Path
) -> None:
    t, f, y = master_records(
        Plant(), 1500, 1, np.random.default_rng(7), sensor=Sensor(white=2e-6, quantum=1e-6)
    )
    rows = "\n".join(f"{a:.10g},{b:.10g},{c:.10g}" for a, b, c in zip(t, f[0], y[0], strict=True))
    record = tmp_path / "master.csv"
    record.write_text("t,force,position\n" + rows + "\n", encoding="utf-8")
    open_page(page)
    page.set_input_files(f'{FORM} [name="record"]', str(record))
    page.click(f'{FORM} button[type="submit"]')
    # the plot comes from the identify plot kind (/v1/plots/identify), as an SVG
    img = page.wait_for_selector(f"{OUT} img.records-plot")
    assert img.get_attribute("src").startswith("blob:")
    # the image decodes (a broken SVG has no width): waited on, not slept
    page.wait_for_function(
        "document.querySelector('#records-output img.records-plot').naturalWidth > 0"
    )
    items = page.locator(f"{OUT} li").all_inner_texts()
    assert any(i.startswith("mv: ") for i in items) and any(i.startswith("bv: ") for i in items)
