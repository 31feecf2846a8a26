"""A second process that holds a job store's write lock, for the store's fault tests."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

_LOCKER = """
import sqlite3, sys
db = sqlite3.connect(sys.argv[1], isolation_level=None)
db.execute("BEGIN EXCLUSIVE")
print("locked", flush=True)
sys.stdin.readline()
db.execute("COMMIT")
"""


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """Another process holds the store's write lock (``BEGIN EXCLUSIVE``) until the block
    ends; it has the lock when the block starts."""
    p = subprocess.Popen(
        [sys.executable, "-c", _LOCKER, str(path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout is not None and p.stdout.readline().strip() == "locked"
        yield
    finally:
        assert p.stdin is not None
        with contextlib.suppress(BrokenPipeError):
            p.stdin.write("\n")
            p.stdin.close()
        p.wait(30)
