"""The access log's handler: lines written in batches, none lost, idle lines still appear."""

from __future__ import annotations

import io
import logging
import time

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
