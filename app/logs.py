"""A log handler that writes its lines in batches: the access log's, one line per request.

A ``StreamHandler`` writes and flushes each record: under load that is a write system call
per request, and when stderr is a pipe (systemd, Docker, a supervisor) a wake-up of the
reader for each line. ``BatchingStreamHandler`` keeps the formatted lines and writes them in
one call when ``capacity`` lines are waiting, when ``interval`` seconds have passed since the
last write, or at the latest ``interval`` seconds after a line arrives (a background thread),
so an idle service's lines still appear promptly. Records at WARNING and above are written at
once. A write per line wakes the log's reader per request: under load that cost the server
CPU of its own (bench/load.py measures the server's CPU per request).
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from typing import IO

__all__ = ["BatchingStreamHandler", "direct_handler"]


class BatchingStreamHandler(logging.Handler):
    """Formatted records written to ``stream`` in batches (see the module's docstring).

    Parameters
    ----------
    stream : text stream, optional
        Where to write (default: ``sys.stderr``, looked up at each write).
    capacity : int
        Lines that make a write (count).
    interval : float
        Longest time a line waits (s).
    """

    def __init__(
        self, stream: IO[str] | None = None, capacity: int = 256, interval: float = 0.25
    ) -> None:
        super().__init__()
        self.stream = stream
        self.capacity = capacity
        self.interval = interval
        self._lines: list[str] = []
        self._last = time.monotonic()
        self._wake = threading.Event()
        self._closed = False
        threading.Thread(target=self._timer, name="bilatune-log-flush", daemon=True).start()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            line = self.format(record)
        except Exception:
            self.handleError(record)
            return
        self.write_line(line, record.levelno >= logging.WARNING)

    def write_line(self, line: str, now: bool = False) -> None:
        """Write ``line`` (a formatted record, or a message to write as it is) in the next
        batch; ``now``: at once, with the lines waiting."""
        with self.lock:  # type: ignore[union-attr]
            self._lines.append(line)
            due = (
                now
                or len(self._lines) >= self.capacity
                or time.monotonic() - self._last >= self.interval
            )
        if due:
            self.flush()
        elif not self._wake.is_set():  # set: the timer is up already and will flush this line
            self._wake.set()

    def flush(self) -> None:
        with self.lock:  # type: ignore[union-attr]
            lines, self._lines = self._lines, []
            self._last = time.monotonic()
        if not lines:
            return
        stream = self.stream or sys.stderr
        try:
            stream.write("\n".join(lines) + "\n")
            stream.flush()
        except (OSError, ValueError):  # the stream is gone (shutdown): nothing to write to
            pass

    def _timer(self) -> None:
        while not self._closed:
            self._wake.wait()
            self._wake.clear()
            time.sleep(self.interval)
            self.flush()

    def close(self) -> None:
        self.flush()
        self._closed = True
        self._wake.set()
        super().close()


def direct_handler(logger: logging.Logger) -> BatchingStreamHandler | None:
    """The handler a message of ``logger`` at INFO may be written to directly, without a
    record: its one handler, a ``BatchingStreamHandler`` that writes messages as they are (no
    formatter), when nothing else would see the record (no filter, no propagation) and the
    logger writes INFO at all (not disabled, its level and ``logging.disable`` allow it).
    None otherwise (the message then goes through ``logger``, which decides)."""
    if logger.propagate or logger.filters or len(logger.handlers) != 1:
        return None
    if logger.disabled or not logger.isEnabledFor(logging.INFO):
        return None
    handler = logger.handlers[0]
    if (
        type(handler) is not BatchingStreamHandler
        or handler.filters
        or handler.formatter is not None
        or handler.level > logging.INFO
    ):
        return None
    return handler
