"""The access log's handler: lines written in batches, none lost, idle lines still appear."""

from __future__ import annotations

import http
import io
import json
import logging
import logging.config
import math
import time
from typing import Any

import numpy as np
import pytest

from bilatune.app import middleware
from bilatune.app.logs import BatchingStreamHandler


def _logger(handler: logging.Handler) -> logging.Logger:
    lg = logging.getLogger(f"bilatune.test.{id(handler)}")
    lg.propagate = False
    lg.setLevel(logging.INFO)
    lg.addHandler(handler)
    return lg


def test_lines_are_written_in_batches_and_all_arrive() -> None:
    out = io.StringIO()
    writes = []

    class Counting(io.StringIO):
        def write(self, s: str) -> int:
            writes.append(s)
            return out.write(s)

    h = BatchingStreamHandler(Counting(), capacity=100, interval=60.0)
    lg = _logger(h)
    for i in range(250):
        lg.info("line %d", i)
    assert len(writes) == 2  # two full batches of 100
    h.close()  # the rest on close
    assert out.getvalue().splitlines() == [f"line {i}" for i in range(250)]


def test_an_idle_line_appears_within_the_interval_and_warnings_at_once() -> None:
    out = io.StringIO()
    h = BatchingStreamHandler(out, capacity=1000, interval=0.05)
    lg = _logger(h)
    lg.warning("now")
    assert out.getvalue() == "now\n"
    lg.info("soon")
    deadline = time.monotonic() + 10
    while "soon" not in out.getvalue():  # the flush thread writes it after ~0.05 s
        assert time.monotonic() < deadline, "an idle line was never written"
        time.sleep(0.01)
    h.close()


def test_the_access_log_goes_straight_to_its_handler_only_where_nothing_else_sees_it() -> None:
    """``bilatune serve``'s access log (one batching handler, no formatter, no propagation)
    takes lines directly; anything that would see a record (a formatter, a filter, another
    handler, propagation) gets it through logging."""
    from bilatune.app.logs import direct_handler
    from bilatune.app.server import log_config

    cfg = log_config("warning")  # as bilatune serve configures it (not applied here)
    spec, access = cfg["handlers"]["raw"], cfg["loggers"]["bilatune.access"]
    assert access["handlers"] == ["raw"] and access["propagate"] is False
    served = logging.config._resolve(spec["()"])()  # type: ignore[attr-defined]
    assert "formatter" not in spec and direct_handler(_logger(served)) is served
    served.close()

    out = io.StringIO()
    h = BatchingStreamHandler(out, capacity=1000, interval=60.0)
    lg = _logger(h)
    assert direct_handler(lg) is h
    h.write_line('{"a":1}')
    lg.info('{"b":2}')  # the same bytes through logging (no formatter: the message)
    h.flush()
    assert out.getvalue() == '{"a":1}\n{"b":2}\n'

    h.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
    assert direct_handler(lg) is None
    h.setFormatter(None)  # type: ignore[arg-type]
    lg.propagate = True
    assert direct_handler(lg) is None
    lg.propagate = False
    lg.addFilter(lambda r: True)
    assert direct_handler(lg) is None
    h.close()


def test_a_silenced_access_log_is_not_written_directly() -> None:
    """The direct path honours what silences a logger: its level, ``disabled`` and
    ``logging.disable`` (an operator cutting the access log must cut it)."""
    from bilatune.app.logs import direct_handler

    out = io.StringIO()
    h = BatchingStreamHandler(out, capacity=1000, interval=60.0)
    lg = _logger(h)
    assert direct_handler(lg) is h
    level = lg.level
    lg.setLevel(logging.WARNING)
    assert direct_handler(lg) is None
    lg.setLevel(level)
    lg.disabled = True
    assert direct_handler(lg) is None
    lg.disabled = False
    logging.disable(logging.INFO)
    try:
        assert direct_handler(lg) is None
    finally:
        logging.disable(logging.NOTSET)
    assert direct_handler(lg) is h
    h.close()


@pytest.mark.parametrize(
    "values",
    [
        (1765990000.123, "ab12-1", "POST", "/v1/tune", "/v1/tune", 200, 0.731, 986, "127.0.0.1"),
        (1.0, "x", "GET", '/a"b\\c/µ/\u2028\x00', "unmatched", 404, 0.0, 0, None),
        (1e22, "x", "GET", "/", "/", 200, 1e-7, 10**20, "::1"),
        (math.nan, "x", "GET", "/", "/", 200, math.inf, 0, None),  # not the template's
        (1.5, "x", "GET", "/", "/", http.HTTPStatus.OK, 2.0, 0, None),
        (1.5, "x", "GET", "/", "/", True, 2.0, 0, None),
        (1.5, "x", "GET", "/", "/", 200, np.float64(2.0), 3, None),
    ],
)
def test_the_access_lines_template_writes_what_its_json_would(values: tuple[Any, ...]) -> None:
    fields = ("ts", "id", "method", "path", "route", "status", "ms", "bytes", "client")
    expected = json.dumps(dict(zip(fields, values, strict=True)), separators=(",", ":"))
    assert middleware._access_line(*values) == expected
    assert json.loads(expected)["path"] == values[3]
