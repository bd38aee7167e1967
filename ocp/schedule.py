"""Contact schedules as data: which feet are in stance, when, over one stride.

A :class:`ContactSchedule` gives, per foot (robot order FL, FR, HL, HR), the touch-down phase and
the duty factor (fraction of the stride in stance) as fractions of the stride period. It turns into
the per-node stance table of the OCP (:meth:`ContactSchedule.stance_table`) and into the swing phase
used by the clearance profile (:meth:`ContactSchedule.swing_progress`).

:data:`GAIT_PATTERNS` holds the gaits this project knows. A :class:`GaitPattern` adds the stance
timing law used when no template orbit is available (stance time from the foot's sweep under the
hip, period from the duty factor). Adding a trot or a pronk is a new entry here, not new code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ocp import OcpError
from robots.errors import choices_message


def _fraction(name: str, value: float, upper_open: bool = True) -> float:
    value = float(value)
    ok = 0.0 <= value < 1.0 if upper_open else 0.0 < value < 1.0
    if not (math.isfinite(value) and ok):
        raise OcpError(f"{name} must be a fraction of the stride in [0, 1), got {value!r}")
    return value


@dataclass(frozen=True)
class ContactSchedule:
    """Per-foot touch-down phase and duty factor, fractions of the stride (touch-down in [0, 1))."""

    name: str
    touchdown: tuple[float, ...]
    duty: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.touchdown) != len(self.duty) or not self.touchdown:
            raise OcpError(
                f"schedule {self.name!r}: touchdown ({len(self.touchdown)}) and duty ({len(self.duty)}) "
                "must list the same, non-zero number of feet"
            )
        for i, (td, d) in enumerate(zip(self.touchdown, self.duty, strict=True)):
            _fraction(f"schedule {self.name!r} foot {i} touchdown", td)
            _fraction(f"schedule {self.name!r} foot {i} duty", d, upper_open=False)

    @property
    def n_feet(self) -> int:
        return len(self.touchdown)

    def in_stance(self, phase: float) -> np.ndarray:
        """Bool per foot: in stance at ``phase`` (fraction of the stride, any real number)."""
        rel = (phase - np.asarray(self.touchdown)) % 1.0
        return rel < np.asarray(self.duty)

    def stance_table(self, n_nodes: int) -> np.ndarray:
        """(n_nodes, feet) bool: stance at the midpoint of each of ``n_nodes`` equal intervals."""
        phases = (np.arange(n_nodes) + 0.5) / n_nodes
        return np.array([self.in_stance(p) for p in phases])

    def swing_progress(self, phase: float) -> np.ndarray:
        """Per foot, the elapsed fraction of the swing in [0, 1] (0 in stance)."""
        rel = (phase - np.asarray(self.touchdown)) % 1.0
        duty = np.asarray(self.duty)
        out = (rel - duty) / (1.0 - duty)
        return np.where(rel < duty, 0.0, np.clip(out, 0.0, 1.0))

    @classmethod
    def from_events(
        cls, name: str, period_s: float, touchdown_s: list[list[float]], liftoff_s: list[list[float]]
    ) -> ContactSchedule:
        """Schedule from per-foot touch-down and lift-off times (s) of one stride ``[0, period_s)``.

        Each foot needs exactly one stance per stride; a stance that wraps across the stride
        boundary may appear as a lift-off before its touch-down.
        """
        tds, duties = [], []
        for i, (td, lo) in enumerate(zip(touchdown_s, liftoff_s, strict=True)):
            if len(td) != 1 or len(lo) != 1:
                raise OcpError(
                    f"schedule {name!r} foot {i}: one touch-down and one lift-off per stride expected, "
                    f"got {len(td)} and {len(lo)}"
                )
            t_td = (td[0] / period_s) % 1.0
            duty = ((lo[0] - td[0]) / period_s) % 1.0
            tds.append(t_td)
            duties.append(duty)
        return cls(name, tuple(tds), tuple(duties))


@dataclass(frozen=True)
class GaitPattern:
    """A gait: its contact schedule and the timing law of the reference when no orbit is at hand.

    Stance time ``t_st = min(sweep_leg_lengths * l0 / v, max_stance_froude * sqrt(l0 / g))`` (the foot
    sweeps ``sweep_leg_lengths`` leg lengths under the hip), period ``T = t_st / duty`` of the feet.
    ``template`` names the template of :mod:`ocp.templates` that describes the gait.
    """

    name: str
    template: str
    touchdown: tuple[float, ...]
    duty: float
    sweep_leg_lengths: float = 0.6
    max_stance_froude: float = 0.4
    nodes: int = 40

    def schedule(self) -> ContactSchedule:
        return ContactSchedule(self.name, self.touchdown, (self.duty,) * len(self.touchdown))

    def stance_time_s(self, speed_m_s: float, leg_length_m: float, gravity_m_s2: float = 9.81) -> float:
        sweep = self.sweep_leg_lengths * leg_length_m / max(abs(speed_m_s), 1e-6)
        return min(sweep, self.max_stance_froude * math.sqrt(leg_length_m / gravity_m_s2))

    def period_s(self, speed_m_s: float, leg_length_m: float, gravity_m_s2: float = 9.81) -> float:
        return self.stance_time_s(speed_m_s, leg_length_m, gravity_m_s2) / self.duty


#: the gaits (feet in robot order FL, FR, HL, HR)
GAIT_PATTERNS: dict[str, GaitPattern] = {
    # double-flight bound: front pair, flight, hind pair, flight
    "bound": GaitPattern("bound", "bound", touchdown=(0.0, 0.0, 0.5, 0.5), duty=0.35, nodes=40),
    # rotary gallop: FR, FL, HL, HR (leading then following leg in each pair), two flights
    "gallop": GaitPattern("gallop", "gallop", touchdown=(0.1, 0.0, 0.5, 0.6), duty=0.3, nodes=48),
}


def gait_pattern(name: str) -> GaitPattern:
    """The :class:`GaitPattern` called ``name`` (see :data:`GAIT_PATTERNS`)."""
    if name not in GAIT_PATTERNS:
        raise OcpError(choices_message("gait", name, sorted(GAIT_PATTERNS)))
    return GAIT_PATTERNS[name]
