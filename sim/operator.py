"""The operator: a prescribed approach-retract motion or force, through a hand impedance.

Motion (the default): the operator intends the paper's protocol (Section 2.1): approach the
sample at ``speed`` (at the handle: 1 cm/s is 0.2 µm/s at the slave with Ad = 0.05e6), press
until the force felt reaches ``press_force``, hold ``dwell``, retract at ``speed`` back to the
start and on, as long as the tip is held by adhesion, until it is released (the pull-off,
felt as the force's jump), and hold. The hand follows that intention xd(t) through its
impedance: a mass that moves with the handle, a spring and a damper to xd (Hogan's model
of the arm's endpoint).
Without a hand the handle follows xd exactly (a motion source: the force felt then cannot
act back on the handle, and the coupling's own loop through the master is cut).

Force: the operator pushes toward the sample with ``push_force`` (ramped over ``ramp_time``),
then from ``release_time`` pulls away with ``pull_force``; a hand, if any, holds the handle
around its start (spring and damper to xd = 0) and adds its mass.

The operator decides at the samples (the handle's intended speed and the force are held
over each period; the force profile is a staircase of Te steps), from the force felt at
that sample: no reaction time.

Hand defaults. Endpoint impedances measured on hands holding a handle range over about
0.1-2 kg, 1-20 N·s/m and 50-1000 N/m depending on grip, posture and co-contraction
(N. Hogan, "Controlling impedance at the man/machine interface", ICRA 1989; J. M. Dolan,
M. B. Friedman, M. L. Nagurka, "Dynamic and loaded impedance components in the maintenance
of human arm posture", IEEE Trans. SMC 23(3):698-709, 1993; T. Tsuji, P. G. Morasso,
K. Goto, K. Ito, "Human hand impedance characteristics during maintained posture",
Biol. Cybern. 72:475-485, 1995). The default is a light grip at the low end, 0.2 kg,
1 N·s/m, 100 N/m: the least damping a holding hand adds, the most demanding for stability
(with it, the sampled DFF loop of the paper's plant tolerates R·keq ≈ 143 N/m, against
12.96 N/m with no hand at all).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..models._validate import ValidationError, nonnegative, positive, quantity, validate

__all__ = ["MODES", "Hand", "Operator", "OperatorModel"]

MODES = ("motion", "force")


@dataclass(frozen=True)
class Hand:
    """The operator's hand as a mass-spring-damper holding the handle.

    Parameters
    ----------
    held : bool
        Whether the hand holds the handle. False: in motion mode the handle follows the
        intended motion exactly; in force mode the prescribed force acts alone.
    mass : float
        Mass of the hand, moving with the handle (kg).
    damping : float
        Damping of the grip (N·s/m).
    stiffness : float
        Stiffness of the grip, toward the intended position (N/m).
    """

    held: bool = quantity(
        True,
        unit="",
        kind="bool",
        help="The hand holds the handle through this impedance; false: in motion mode the "
        "handle follows the intended motion exactly, in force mode the force acts alone",
        flag="--hand",
    )
    mass: float = nonnegative(
        0.2, "kg", "Mass of the hand, moving with the handle", flag="--hand-mass"
    )
    damping: float = nonnegative(1.0, "N·s/m", "Damping of the grip", flag="--hand-damping")
    stiffness: float = nonnegative(
        100.0,
        "N/m",
        "Stiffness of the grip, pulling the handle toward the intended position",
        flag="--hand-stiffness",
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class Operator:
    """What the operator does: the approach-retract motion, or a force profile.

    Parameters
    ----------
    mode : {"motion", "force"}
        Prescribed motion (through the hand) or prescribed force.
    speed : float
        Motion: handle speed of the approach and the retraction (m/s).
    press_force : float
        Motion: force felt at which the operator stops pressing (N).
    dwell : float
        Motion: time held at the deepest point before retracting (s).
    push_force : float
        Force: force pushing the handle toward the sample (N).
    pull_force : float
        Force: force pulling the handle away from the sample after ``release_time`` (N).
    release_time : float or None
        Force: when the push turns into the pull (s); None: never.
    ramp_time : float
        Force: duration of each change of force (s); 0: steps.
    """

    mode: str = quantity(
        "motion",
        unit="",
        kind="str",
        help="Prescribed motion (approach, press, retract, through the hand) or force",
        choices=MODES,
        flag="--operator",
    )
    speed: float = positive(
        0.01,
        "m/s",
        "Handle speed of the approach and the retraction (1 cm/s: 0.2 µm/s at the "
        "slave with ad 0.05e6)",
    )
    press_force: float = positive(
        0.3, "N", "Force felt at which the operator stops pressing and retracts (0.30 in Fig. 8)"
    )
    dwell: float = nonnegative(0.0, "s", "Time held at the deepest point before retracting")
    push_force: float = nonnegative(
        0.1, "N", "Force mode: force pushing the handle toward the sample"
    )
    pull_force: float = nonnegative(
        0.0, "N", "Force mode: force pulling the handle away after release_time"
    )
    release_time: float | None = nonnegative(
        None, "s", "Force mode: when the push turns into the pull; null: never", nullable=True
    )
    ramp_time: float = nonnegative(
        0.0, "s", "Force mode: duration of each change of force; 0: steps"
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.mode == "force" and self.push_force == 0.0 and self.pull_force == 0.0:
            raise ValidationError("push_force", "force mode needs push_force or pull_force > 0")


class OperatorModel:
    """The operator's decisions at the samples (a small state machine).

    Parameters
    ----------
    operator : Operator
        The profile.
    te : float
        Sampling period (s).

    Attributes
    ----------
    phase : str
        Motion: "approach", "dwell", "retract" or "hold"; force: "push" or "pull".
    reversed_at : float or None
        Time the operator stopped pressing (s).
    """

    def __init__(self, operator: Operator, te: float) -> None:
        self.op = operator
        self.te = te
        self.motion = operator.mode == "motion"
        self.phase = "approach" if self.motion else "push"
        self.reversed_at: float | None = None
        self._dwell_end = 0.0

    def decide(self, t: float, fm: float, xd: float, held: bool) -> tuple[float, float]:
        """The held inputs over [t, t + Te): the operator's force (N) and intended speed (m/s).

        Parameters
        ----------
        t : float
            Time of the sample (s).
        fm : float
            Force felt at that sample (N, positive: pushing the handle away from the sample).
        xd : float
            Intended handle position at that sample (m, from the start; approach is < 0).
        held : bool
            Whether the tip is still held by the sample (the retraction goes on until not).
        """
        op = self.op
        if not self.motion:
            return self._force(t), 0.0
        if self.phase == "approach":
            if fm >= op.press_force:
                self.reversed_at = t
                self._dwell_end = t + op.dwell
                self.phase = "dwell" if op.dwell > 0.0 else "retract"
            else:
                return 0.0, -op.speed
        if self.phase == "dwell":
            if t + 0.5 * self.te < self._dwell_end:
                return 0.0, 0.0
            self.phase = "retract"
        if self.phase == "retract":
            if held or xd + op.speed * self.te < 0.0:
                return 0.0, op.speed
            self.phase = "hold"
            if xd < 0.0:
                return 0.0, -xd / self.te  # land exactly on the start at the next sample
        return 0.0, 0.0

    def _force(self, t: float) -> float:
        op = self.op
        ramp = op.ramp_time
        push = -op.push_force * (min(t / ramp, 1.0) if ramp > 0.0 else 1.0)
        if op.release_time is None or t < op.release_time:
            return push
        self.phase = "pull"
        s = t - op.release_time
        w = min(s / ramp, 1.0) if ramp > 0.0 else 1.0
        return (1.0 - w) * push + w * op.pull_force
