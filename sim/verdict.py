"""Verdicts on a run: bounded or not, chatter and limit cycles, and the oscillation after contact.

Chatter: a tip that loses contact (pull-off) and regains it (pull-in) again and again,
``CHATTER_MIN`` times or more, is shaken off the sample by the loop: a limit cycle through
the contact's nonlinearity (each contact's own oscillation may decay). It is never called
bounded; the verdict counts the contact losses and their mean period.

The oscillation is read from the force command fm (the controller's output before the
saturation, Af·Fe for DFF) over the contact: from the first pull-in (or contact) to the
next pull-off, or to the first sample where the force sent saturates (the loop stops being
the linear one whose modes are sought), or the end. Its second difference
y(k+1) − 2y(k) + y(k−1) removes the quasi-static part (constant and ramps: the approach,
the press) and keeps every mode A·z^k of the loop as A·z^{k−1}(z − 1)². A linear predictor
of order ``AR_ORDER`` fitted to it by least squares gives the modes z (Prony's method),
a second least-squares fit their amplitudes. The oscillation reported is the oscillatory
mode with the largest envelope at the end of the window among those above
``SIGNIFICANT`` of the largest (a growing mode if any grows; else the one that lasts):
its amplitude (N, the largest of its envelope in the window), frequency (Hz) and growth
rate σ = ln|z|/Te (1/s, negative: it decays). In the linear regime these are the closed
loop's dominant poles (a test checks them against ``models.dff_poles_sampled``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..models._section import Section, out, section
from .loop import Trace

__all__ = ["AR_ORDER", "CHATTER_MIN", "Oscillation", "Verdict", "chatter", "judge", "oscillation"]

#: Order of the linear predictor (up to AR_ORDER/2 oscillatory modes).
AR_ORDER = 8
#: Longest stretch analysed after contact (s): long enough for slow modes, short enough
#: for the fit to stay cheap.
WINDOW = 6.0
#: Samples skipped after the window's start (the jump into contact).
SKIP = 2
#: A mode counts if its envelope reaches this fraction of the largest mode's.
SIGNIFICANT = 1e-3
#: Oscillations below this fraction of the force scale are rounding, not motion.
FLOOR = 1e-9
#: Slowest oscillation reported (Hz): slower "modes" are the quasi-static trend.
MIN_FREQUENCY = 0.05
#: Contact lost and regained this many times is chatter (once is a bounce on landing).
CHATTER_MIN = 2


@dataclass(frozen=True)
class Oscillation(Section):
    """The dominant oscillation of the force command after contact."""

    amplitude: float = out(unit="N", help="Largest amplitude of its envelope", required=True)
    frequency: float = out(unit="Hz", help="Frequency", required=True)
    growth_rate: float = out(
        unit="1/s",
        help="σ of the envelope A·e^(σt): negative decays, positive grows",
        required=True,
    )
    t_start: float = out(unit="s", help="Start of the window analysed", required=True)
    t_end: float = out(unit="s", help="End of the window analysed", required=True)


@dataclass(frozen=True)
class Verdict(Section):
    """Bounded or not, and why: divergence, chatter, a limit cycle, the oscillation."""

    # Not factored: alike in shape only; each field declares its own unit, help and bounds.
    bounded: bool = out(
        "bool",
        help="Nothing diverged, the tip does not chatter, and the oscillation after contact, "
        "if any, decays (not held by the saturation)",
        required=True,
    )
    oscillation: Oscillation | None = section(
        Oscillation, "The oscillation after contact; null without contact or without one"
    )
    diverged_at: float | None = out(
        unit="s", help="When the run stopped as diverged; null if it did not", required=True
    )
    saturated: bool = out("bool", help="The force sent reached the saturation", required=True)
    reason: str = out("str", help="The verdict in one sentence", required=True)
    chatter: int | None = out(
        "int",
        help="Contact losses, pull-offs, when the tip chatters (contact lost and regained "
        "again and again); null when it does not (count)",
        required=True,
    )
    limit_cycle: bool = out(
        "bool",
        help="A sustained cycle: chatter, or an oscillation the saturation holds",
        default=False,
        required=True,
    )
    cycle_period: float | None = out(
        unit="s", help="Chatter: mean time between contact losses; null otherwise", required=True
    )


def _lstsq(a: NDArray[Any], y: NDArray[Any], rcond: float = 1e-12) -> NDArray[Any]:
    """Least squares min |a·x − y| by classical Gram-Schmidt with reorthogonalization.

    Numerically a QR factorization (CGS2 keeps Q orthogonal to rounding), written with
    elementwise products and sums: LAPACK's least squares and even BLAS's matrix-vector
    products go multi-threaded on these tall and thin systems and, on a shared machine, cost
    tens of milliseconds. Columns whose remainder falls below ``rcond`` of their norm are
    dropped (their coefficient is 0).
    """
    m, n = a.shape
    q = np.zeros((m, n), dtype=a.dtype)
    r = np.zeros((n, n), dtype=a.dtype)
    kept: list[int] = []

    def norm(x: NDArray[Any]) -> float:
        return float(np.sqrt(np.sum((x * x.conj()).real)))

    for j in range(n):
        v = a[:, j].copy()
        norm0 = norm(v)
        for _ in range(2):
            if kept:
                qk = q[:, kept]
                c = np.sum(qk.conj() * v[:, None], axis=0)
                v = v - np.sum(qk * c[None, :], axis=1)
                r[kept, j] += c
        nv = norm(v)
        if norm0 == 0.0 or nv <= rcond * norm0:
            continue
        q[:, j] = v / nv
        r[j, j] = nv
        kept.append(j)
    x = np.zeros(n, dtype=np.result_type(a.dtype, y.dtype))
    if not kept:
        return x
    qk = q[:, kept]
    rhs = np.sum(qk.conj() * y[:, None], axis=0)
    rk = r[np.ix_(kept, kept)]
    x[kept] = np.linalg.solve(rk, rhs)
    return x


def oscillation(y: NDArray[np.float64], te: float, start: int, stop: int) -> Oscillation | None:
    """The dominant oscillation of ``y`` over samples [start, stop) (see the module).

    Parameters
    ----------
    y : numpy.ndarray
        The signal (N).
    te : float
        Sampling period (s).
    start, stop : int
        The window, in samples.

    Returns
    -------
    Oscillation or None
        None when the window is too short or nothing oscillates above rounding.
    """
    p = AR_ORDER
    start += SKIP
    stop = min(stop, start + int(WINDOW / te))
    seg = y[start:stop]
    if seg.size < 4 * p + 3:
        return None
    d2 = seg[2:] - 2.0 * seg[1:-1] + seg[:-2]  # d2[i] belongs to sample start + 1 + i
    scale = float(np.max(np.abs(seg)))
    if not math.isfinite(scale) or float(np.max(np.abs(d2))) <= FLOOR * max(scale, 1e-300):
        return None
    m = d2.size
    # Linear prediction d2[i] = Σ a_j d2[i − j], least squares over the window.
    rows = np.column_stack([d2[p - j : m - j] for j in range(1, p + 1)])
    norm = float(np.max(np.abs(d2)))
    a = _lstsq(rows / norm, d2[p:] / norm)
    z = np.roots(np.concatenate([[1.0], -a]))
    z = z[np.abs(z) > 1e-12]
    if z.size == 0:
        return None
    # Amplitudes: d2[i] = Σ c_j z_j^i (Vandermonde least squares, in powers scaled to the
    # window so growing modes do not overflow the fit).
    i = np.arange(m)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        vander = z[None, :] ** i[:, None]
    ok = np.all(np.isfinite(vander), axis=0)
    z, vander = z[ok], vander[:, ok]
    if z.size == 0:
        return None
    c = _lstsq(vander, d2.astype(np.complex128))
    # Back to y: a mode A·z^k of y is A·z^{k−1}(z − 1)² in d2; a real oscillation is a
    # conjugate pair, 2|A| peak to zero.
    amp0 = 2.0 * np.abs(c) * np.abs(z) / np.abs(z - 1.0) ** 2
    freq = np.abs(np.angle(z)) / (2.0 * math.pi * te)
    env_end = amp0 * np.abs(z) ** (m - 1)
    peak = np.maximum(amp0, env_end)
    osc = (freq >= MIN_FREQUENCY) & (np.imag(z) > 0.0)
    if not np.any(osc) or float(np.max(peak)) <= FLOOR * scale:
        return None
    keep = osc & (peak >= SIGNIFICANT * float(np.max(peak)))
    if not np.any(keep):
        return None
    j = int(np.argmax(np.where(keep, env_end, -np.inf)))
    return Oscillation(
        amplitude=float(peak[j]),
        frequency=float(freq[j]),
        growth_rate=float(math.log(abs(z[j])) / te),
        t_start=float((start + 1) * te),
        t_end=float((start + m) * te),
    )


def chatter(events: list[dict[str, Any]]) -> tuple[int, float | None] | None:
    """Chatter in a run's events: (contact losses, their mean period in s), or None.

    Chatter is contact lost (pull-off) and regained (a later pull-in) at least
    ``CHATTER_MIN`` times.
    """
    offs = [e["t"] for e in events if e["kind"] == "pull_off"]
    ins = [e["t"] for e in events if e["kind"] == "pull_in"]
    regained = sum(any(t_in > t_off for t_in in ins) for t_off in offs)
    if regained < CHATTER_MIN:
        return None
    period = (offs[-1] - offs[0]) / (len(offs) - 1) if len(offs) > 1 else None
    return len(offs), period


def judge(trace: Trace, te: float, saturation: float | None) -> Verdict:
    """The verdict on a run (see ``Verdict``).

    Parameters
    ----------
    trace : Trace
        The run.
    te : float
        Sampling period (s).
    saturation : float or None
        The force saturation of the experiment (N).

    Returns
    -------
    Verdict
    """
    s = trace.series
    fm = s["fm"]
    saturated = bool(saturation is not None and fm.size and np.max(np.abs(fm)) >= saturation)
    if trace.diverged_at is not None:
        return Verdict(
            False, None, trace.diverged_at, saturated, f"diverged at t = {trace.diverged_at:.4g} s"
        )
    chat = chatter(trace.events)
    if chat is not None:
        losses, period = chat
        every = "" if period is None else f", one every {period:.3g} s"
        return Verdict(
            False,
            None,
            None,
            saturated,
            f"chatter: the tip lost contact {losses} times (pull-in, contact, pull-off "
            f"cycles{every}): a limit cycle through the contact, not a stable contact",
            chatter=losses,
            limit_cycle=True,
            cycle_period=period,
        )
    start = None
    stop = fm.size
    for e in trace.events:
        idx = round(e["t"] / te)
        if start is None and e["kind"] in ("pull_in", "contact"):
            start = idx
        elif start is not None and e["kind"] == "pull_off":
            stop = idx
            break
    if start is None:
        return Verdict(True, None, None, saturated, "no contact: nothing to oscillate")
    if saturation is not None:
        hit = np.flatnonzero(np.abs(fm[start:stop]) >= saturation)
        if hit.size:
            stop = start + int(hit[0])
    osc = oscillation(s["fm_command"], te, start, stop)
    if osc is None:
        return Verdict(True, None, None, saturated, "no oscillation after contact")
    if osc.growth_rate >= 0.0:
        return Verdict(
            False,
            osc,
            None,
            saturated,
            f"the oscillation after contact grows ({osc.frequency:.3g} Hz, "
            f"sigma = {osc.growth_rate:.3g} 1/s)",
        )
    if saturation is not None and osc.amplitude >= saturation:
        return Verdict(
            False,
            osc,
            None,
            saturated,
            f"the force command oscillates with {osc.amplitude:.3g} N, beyond the "
            f"{saturation:g} N saturation: a limit cycle the saturation holds",
            limit_cycle=True,
        )
    return Verdict(
        True,
        osc,
        None,
        saturated,
        f"the oscillation after contact decays ({osc.frequency:.3g} Hz, "
        f"sigma = {osc.growth_rate:.3g} 1/s)",
    )
