"""One stride on the phase grid (:class:`StrideProfile`) and the resampling every source shares.

Every signal is resampled the same way (:func:`cell_average`): samples are held until the next
sample (zero-order hold, what a fixed-step controller or an OCP interval applies) and each of the
``P`` equal phase cells gets the exact mean over the cell. Integrals over the stride (vertical
impulse, work) are therefore the same on the grid as on the source's own time base.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robots.errors import CursorialError

#: phase cells per stride
PHASE_CELLS = 200


@dataclass(frozen=True)
class StrideProfile:
    """One stride on the phase grid (cell centres ``phase``), phase 0 = reference foot touch-down.

    Signals are cell means (SI units, world frame, x forward, z up, pitch + nose down):
    ``com_z_m``, ``pitch_rad``, ``vx_m_s`` (CoM forward speed), ``forces_n`` (P, feet, 3) ground
    reaction on the robot, ``stance`` (P, feet) fraction of the cell in contact, and the actuator
    powers summed over actuators (W): ``power_w`` (net u*sdot), ``positive_power_w`` (sum of
    max(u_i sdot_i, 0)), ``abs_power_w`` (sum |u_i sdot_i|), ``supply_power_w`` (constant-pressure
    supply proxy, see :func:`actuator_powers`); ``None`` where the source has no actuators.
    """

    source: str
    period_s: float
    stride_length_m: float
    mass_kg: float
    feet: tuple[str, ...]
    phase: np.ndarray
    com_z_m: np.ndarray
    pitch_rad: np.ndarray
    vx_m_s: np.ndarray
    forces_n: np.ndarray
    stance: np.ndarray
    power_w: np.ndarray | None = None
    positive_power_w: np.ndarray | None = None
    abs_power_w: np.ndarray | None = None
    supply_power_w: np.ndarray | None = None
    strides_averaged: int = 1
    stride_periods_s: tuple[float, ...] = ()
    notes: dict = field(default_factory=dict)

    @property
    def frequency_hz(self) -> float:
        return 1.0 / self.period_s

    @property
    def speed_m_s(self) -> float:
        return self.stride_length_m / self.period_s


def cell_average(t: np.ndarray, y: np.ndarray, t0: float, t1: float, cells: int = PHASE_CELLS) -> np.ndarray:
    """Means of the zero-order-hold signal (sample ``y[k]`` holds on [t[k], t[k+1])) over ``cells``
    equal cells of [t0, t1]; ``y`` is (len(t), ...). Exact for piecewise-constant signals."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if not (t[0] <= t0 < t1 <= t[-1]):
        raise CursorialError(f"window [{t0:.4f}, {t1:.4f}] s outside the samples [{t[0]:.4f}, {t[-1]:.4f}] s")
    flat = y.reshape(len(t), -1)
    dt = np.diff(t)
    cum = np.vstack([np.zeros(flat.shape[1]), np.cumsum(flat[:-1] * dt[:, None], axis=0)])
    edges = np.linspace(t0, t1, cells + 1)
    # C(t) is piecewise linear between samples for a ZOH signal: interpolate it at the cell edges
    c_edges = np.column_stack([np.interp(edges, t, cum[:, j]) for j in range(flat.shape[1])])
    means = np.diff(c_edges, axis=0) / np.diff(edges)[:, None]
    return means.reshape((cells, *y.shape[1:]))


def tile(t: np.ndarray, signals: dict, period_s: float) -> tuple[np.ndarray, dict]:
    """Two periods of ZOH samples covering [0, 2T] (samples at t >= T dropped first)."""
    keep = t < period_s - 1e-12
    t1 = t[keep]
    tt = np.concatenate([t1, t1 + period_s, [2.0 * period_s]])
    out = {}
    for k, y in signals.items():
        y1 = np.asarray(y)[keep]
        out[k] = np.concatenate([y1, y1, y1[:1]])
    return tt, out


def average_strides(
    source: str,
    t: np.ndarray,
    signals: dict,
    windows: list[tuple[float, float]],
    stride_length_m: float,
    mass_kg: float,
    feet: tuple[str, ...],
    cells: int,
    notes: dict,
) -> StrideProfile:
    """Average the cell means of ``signals`` over ``windows`` (each one stride) into a profile."""
    avg = {k: np.mean([cell_average(t, y, a, b, cells) for a, b in windows], axis=0) for k, y in signals.items()}
    periods = tuple(float(b - a) for a, b in windows)
    return StrideProfile(
        source=source,
        period_s=float(np.mean(periods)),
        stride_length_m=float(stride_length_m),
        mass_kg=float(mass_kg),
        feet=feet,
        phase=(np.arange(cells) + 0.5) / cells,
        com_z_m=avg["com_z_m"],
        pitch_rad=avg["pitch_rad"],
        vx_m_s=avg["vx_m_s"],
        forces_n=avg["forces_n"],
        stance=avg["stance"],
        power_w=avg.get("power_w"),
        positive_power_w=avg.get("positive_power_w"),
        abs_power_w=avg.get("abs_power_w"),
        supply_power_w=avg.get("supply_power_w"),
        strides_averaged=len(windows),
        stride_periods_s=periods,
        notes=notes,
    )


def short_names(feet) -> tuple[str, ...]:
    """``FL_foot`` -> ``FL`` (the leg names the templates use)."""
    return tuple(str(f).split("_")[0] for f in feet)
