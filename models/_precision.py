"""flint's working precision, set for the project's ball computations under one lock.

python-flint keeps one working precision for the whole process (``flint.ctx.prec``). A ball
computed at more bits is narrower, so a decision at an edge (a Bernstein coefficient whose
ball holds 0 at 53 bits, not at 106) would depend on what another thread, or the user, last
set. Every entry point that decides with balls runs at ``BALL_BITS``, under one process-wide
lock (reentrant: an entry point may call another), and gives the caller's setting back. A
caller who wants narrower balls asks for them explicitly, ``with ball_precision(200):``;
the entry points called inside use that precision.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import ParamSpec, TypeVar

__all__ = ["BALL_BITS", "ball_precision", "fixed_precision"]

#: The working precision of the project's ball arithmetic (bits): double precision.
BALL_BITS = 53

_LOCK = threading.RLock()
#: The precision asked for by the innermost ``ball_precision`` block of this thread, if any.
_asked = threading.local()

P = ParamSpec("P")
R = TypeVar("R")


@contextmanager
def ball_precision(bits: int = BALL_BITS) -> Iterator[None]:
    """Hold the precision lock with flint's working precision at ``bits`` (the entry points
    called inside compute at it too); give the previous setting back after."""
    from flint import ctx  # here: importing the project must not import flint

    with _LOCK:
        old, outer = ctx.prec, getattr(_asked, "bits", None)
        ctx.prec = _asked.bits = bits
        try:
            yield
        finally:
            ctx.prec, _asked.bits = old, outer


def fixed_precision(f: Callable[P, R]) -> Callable[P, R]:
    """``f`` at ``BALL_BITS`` (or at the precision of an enclosing ``ball_precision`` block),
    whatever ``flint.ctx.prec`` the caller left."""

    @functools.wraps(f)
    def run(*args: P.args, **kwargs: P.kwargs) -> R:
        if getattr(_asked, "bits", None) is not None:  # inside a block: lock held, set
            return f(*args, **kwargs)
        with ball_precision():
            return f(*args, **kwargs)

    return run
