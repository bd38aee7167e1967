"""Template versus full body: one stride of the same gait at the same speed from three sources.

Sources, each turned into a :class:`StrideProfile` by a small adapter:

* ``template`` -- the spring-mass template's periodic orbit (:func:`profile_from_orbit`);
* ``ocp`` -- the full-body periodic OCP gait file (:func:`profile_from_gait`, CoM by Pinocchio);
* ``closed loop`` -- the MuJoCo run of the whole-body controller (:func:`profile_from_log`: strides
  between touch-downs of the reference foot after a settling time, each resampled to the phase grid,
  the last ``K`` averaged).

Every signal is resampled the same way (:func:`cell_average`): samples are held until the next
sample (zero-order hold, what a fixed-step controller or an OCP interval applies) and each of the
``P`` equal phase cells gets the exact mean over the cell. Integrals over the stride (vertical
impulse, work) are therefore the same on the grid as on the source's own time base.

Phase 0 of every profile is the touch-down of the reference foot (the robot's first foot, FL), so
the three strides line up. Metrics (:func:`metrics`) and deviations (:func:`deviation`) are one set
of functions over any list of profiles; nothing here is per source or per gait.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robots.errors import CursorialError

#: forward speeds ``compare`` and ``demo`` accept (m/s): the templates and the OCP are built for this band
SPEED_RANGE_M_S = (0.5, 8.0)
#: phase cells per stride
PHASE_CELLS = 200
#: closed loop: ignore touch-downs before this time (s), then average the last ``STRIDES`` strides
SETTLE_S = 1.0
STRIDES = 5
GRAVITY = 9.81

DEVIATION_DEFINITION = (
    "normalised deviation of a signal s over one stride = RMS over the phase grid of (s_other - s_ref) "
    "divided by the range (max - min) of s_ref over the stride; for ground forces the divisor is the "
    "largest |force component| of the reference over all feet and the stride. Scalars: relative "
    "difference (other - ref) / |ref|. com_height_shape: the same with each profile's mean removed "
    "(the template's point-mass height and the full body's CoM differ by a constant). Stance: a cell "
    "is stance when the foot is in contact for more than half of it; stance or flight runs shorter than "
    "3 cells are contact chatter and merged away."
)


def check_speed(speed_m_s: float) -> float:
    lo, hi = SPEED_RANGE_M_S
    if not (math.isfinite(speed_m_s) and lo <= speed_m_s <= hi):
        raise CursorialError(f"speed {speed_m_s!r} m/s out of range; valid: {lo:g} to {hi:g} m/s")
    return float(speed_m_s)


# --------------------------------------------------------------------------------------------------
# the data
# --------------------------------------------------------------------------------------------------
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


def _tile(t: np.ndarray, signals: dict, period_s: float) -> tuple[np.ndarray, dict]:
    """Two periods of ZOH samples covering [0, 2T] (samples at t >= T dropped first)."""
    keep = t < period_s - 1e-12
    t1 = t[keep]
    tt = np.concatenate([t1, t1 + period_s, [2.0 * period_s]])
    out = {}
    for k, y in signals.items():
        y1 = np.asarray(y)[keep]
        out[k] = np.concatenate([y1, y1, y1[:1]])
    return tt, out


def _profile(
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


# --------------------------------------------------------------------------------------------------
# full-body helpers (Pinocchio)
# --------------------------------------------------------------------------------------------------
def body_signals(robot, Q: np.ndarray, V: np.ndarray) -> dict[str, np.ndarray]:
    """CoM height, trunk pitch and CoM forward speed along a trajectory (Pinocchio, world frame)."""
    import pinocchio as pin

    from wbc.sim import trunk_tilt

    data = robot.model.createData()
    z, vx, pitch = np.empty(len(Q)), np.empty(len(Q)), np.empty(len(Q))
    for k, (q, v) in enumerate(zip(Q, V, strict=True)):
        pin.centerOfMass(robot.model, data, q, v)
        z[k], vx[k] = data.com[0][2], data.vcom[0][0]
        pitch[k] = trunk_tilt(robot, q)[0]
    return {"com_z_m": z, "vx_m_s": vx, "pitch_rad": pitch}


def actuator_powers(robot, Q: np.ndarray, V: np.ndarray, U: np.ndarray) -> dict[str, np.ndarray]:
    """Per-sample actuator powers summed over actuators (W).

    ``power_w`` = sum u_i sdot_i (u cylinder force, sdot rod speed from ``robot.actuator_rates``);
    ``positive_power_w`` = sum max(u_i sdot_i, 0) (cylinders do not regenerate, so negative work is
    lost); ``abs_power_w`` = sum |u_i sdot_i|, the hydraulic power proxy of the comparison (what a
    supply would deliver if every watt of absorbed work also had to be driven by the valve);
    ``supply_power_w`` = sum F_stall,i |sdot_i| with F_stall the actuator's force limit on the side u
    pushes (= p_supply * chamber area for a cylinder): the flow a constant-pressure supply delivers
    through a valve-controlled cylinder, an upper bound without regeneration or leakage.
    """
    lim = robot.limits
    data = robot.model.createData()
    n = len(U)
    net, pos, ab, sup = (np.empty(n) for _ in range(4))
    for k in range(n):
        sd = robot.actuator_rates(Q[k], V[k], robot.update_kinematics(Q[k], data))
        p = U[k] * sd
        net[k], pos[k], ab[k] = p.sum(), np.maximum(p, 0.0).sum(), np.abs(p).sum()
        stall = np.where(U[k] >= 0.0, lim.force_max, -lim.force_min)
        sup[k] = float(np.sum(stall * np.abs(sd)))
    return {"power_w": net, "positive_power_w": pos, "abs_power_w": ab, "supply_power_w": sup}


def _first_touchdown(t: np.ndarray, contact: np.ndarray, period_s: float) -> float:
    """Time of the first rising edge of a periodic contact signal (sample k in [t_k, t_k+1))."""
    c = np.asarray(contact, dtype=bool)
    rise = np.flatnonzero(c & ~np.roll(c, 1))
    if rise.size == 0:
        raise CursorialError("the reference foot never touches down in this stride")
    return float(t[rise[0]]) % period_s


# --------------------------------------------------------------------------------------------------
# adapters
# --------------------------------------------------------------------------------------------------
def profile_from_orbit(
    orbit, feet: tuple[str, ...], cells: int = PHASE_CELLS, notes: dict | None = None
) -> StrideProfile:
    """The template's periodic orbit (:func:`ocp.templates.periodic.export`) as a profile.

    ``feet``: the robot's foot order (names starting with the template's robot-leg names FL..HR).
    Template legs are massless springs, so there are no actuators; the power signals hold the leg
    power delivered to the body, sum over template legs of F_ground . v_hip - tau_hip * pitch_rate
    (spring, damper, thrust and hip torque together; see :func:`template_leg_power`).
    """
    from ocp.templates import periodic

    info, arrays = periodic.export(orbit)
    T = float(info["period_s"])
    t = np.asarray(arrays["t"], dtype=float)
    body = np.asarray(arrays["body"], dtype=float)
    names = short_names(feet)
    forces = np.zeros((len(t), len(feet), 3))
    contact = np.zeros((len(t), len(feet)))
    for i, n in enumerate(names):
        if f"force_{n}" not in arrays:
            continue
        f = np.asarray(arrays[f"force_{n}"])
        forces[:, i, 0], forces[:, i, 2] = f[:, 0], f[:, 1]
        leg = info["legs"][n]
        for td in leg["touchdown_s"]:
            later = [lo for lo in leg["liftoff_s"] if lo > td]
            lo = later[0] if later else min(leg["liftoff_s"]) + T
            contact[:, i] += ((t >= td) & (t < lo)) | ((t + T >= td) & (t + T < lo))
    contact = np.minimum(contact, 1.0)
    power = template_leg_power(orbit)
    signals = {
        "com_z_m": body[:, 1],
        "pitch_rad": body[:, 2],
        "vx_m_s": body[:, 3],
        "forces_n": forces,
        "stance": contact,
        "power_w": np.interp(t, power["t"], power["power_w"]),
        "positive_power_w": np.interp(t, power["t"], power["positive_power_w"]),
        "abs_power_w": np.interp(t, power["t"], power["abs_power_w"]),
    }
    td0 = _first_touchdown(t, contact[:, 0], T)
    tt, tiled = _tile(t, signals, T)
    note = {
        "model": f"{info['template']} template ({info['preset']})",
        "power": "template legs are massless springs without actuators: power = sum over legs of "
        "F_ground . v_hip - tau_hip * pitch_rate (leg power into the body); no hydraulic supply figure",
    }
    note.update(notes or {})
    return _profile(
        "template", tt, tiled, [(td0, td0 + T)], info["stride_length_m"], info["body_mass_kg"], feet, cells, note
    )


def template_leg_power(orbit) -> dict[str, np.ndarray]:
    """Leg power of the template's stride (W): per leg F . v_hip - tau * pitch_rate, where F is the
    ground force (it reaches the body at the hip through the massless leg) and tau the hip torque
    (the body feels -tau); summed net, positive and absolute over legs."""
    from ocp.templates.periodic import StrideMap

    model = orbit.model
    log = StrideMap(model, orbit.memory).run(orbit.section_state, orbit.speed_command_m_s, log=True).log
    th, w = log["pitch"], log["pitch_rate"]
    c, s = np.cos(th), np.sin(th)
    per_leg = []
    for i, leg in enumerate(model.legs):
        rx = leg.hip_x_m * c + leg.hip_z_m * s
        rz = leg.hip_z_m * c - leg.hip_x_m * s
        vhx, vhz = log["vx"] + w * rz, log["vz"] - w * rx
        p = log["force_x"][:, i] * vhx + log["force_z"][:, i] * vhz - log["hip_torque"][:, i] * w
        per_leg.append(np.where(log["contact"][:, i] > 0.5, p, 0.0))
    P = np.array(per_leg).T
    return {
        "t": log["t"],
        "power_w": P.sum(axis=1),
        "positive_power_w": np.maximum(P, 0.0).sum(axis=1),
        "abs_power_w": np.abs(P).sum(axis=1),
    }


def profile_from_gait(gait, robot, cells: int = PHASE_CELLS, notes: dict | None = None) -> StrideProfile:
    """A full-body gait file (:class:`ocp.gaitfile.Gait`) as a profile: node k's ``u, f, contact``
    hold over [t_k, t_k+1); kinematic signals take the mean of nodes k and k+1 over that interval;
    actuator power u_k . sdot(q_k, v_k+1) (the velocity the integrator moves q_k with)."""
    n = gait.n_nodes
    T = gait.period_s
    t = np.asarray(gait.t[:n], dtype=float) - float(gait.t[0])
    kin = body_signals(robot, gait.q, gait.v)
    signals = {k: 0.5 * (y[:n] + y[1 : n + 1]) for k, y in kin.items()}
    signals["forces_n"] = np.asarray(gait.f, dtype=float)
    signals["stance"] = np.asarray(gait.contact, dtype=float)
    signals.update(actuator_powers(robot, gait.q[:n], gait.v[1 : n + 1], gait.u))
    td0 = float(gait.schedule.node_phases(n)[0][0]) * T  # the planned touch-down of the first foot (its meta)
    if not math.isfinite(td0):
        raise CursorialError("the reference foot never touches down in this stride")
    tt, tiled = _tile(t, signals, T)
    note = {"model": f"full-body OCP, {gait.meta.get('root', robot.root)} root, {n} nodes"}
    note.update(notes or {})
    return _profile("ocp", tt, tiled, [(td0, td0 + T)], gait.stride_length_m, robot.mass_kg, robot.feet, cells, note)


def touchdowns(t: np.ndarray, contact: np.ndarray, min_flight_s: float = 0.03) -> np.ndarray:
    """Touch-down times of one foot from a sampled contact flag: rising edges that follow at least
    ``min_flight_s`` without contact (debounces contact chatter at impact)."""
    c = np.asarray(contact, dtype=bool)
    out = []
    last_contact = -np.inf
    for k in range(1, len(c)):
        if c[k]:
            if not c[k - 1] and t[k] - last_contact >= min_flight_s:
                out.append(t[k])
            last_contact = t[k]
    return np.array(out)


def stride_windows(
    t: np.ndarray,
    contact: np.ndarray,
    settle_s: float = SETTLE_S,
    strides: int = STRIDES,
    end_s: float | None = None,
    min_stride_s: float = 0.0,
) -> list[tuple[float, float]]:
    """The last ``strides`` complete strides (successive touch-downs of the foot) after ``settle_s``
    and before ``end_s`` (default: the last sample). A touch-down less than ``min_stride_s`` after
    the previous one is a bounce within the same stance, not a new stride."""
    end = float(t[-1]) if end_s is None else end_s
    td: list[float] = []
    for x in touchdowns(t, contact):
        if settle_s <= x <= end and (not td or x - td[-1] >= min_stride_s):
            td.append(float(x))
    pairs = list(zip(td[:-1], td[1:], strict=False))
    return [(float(a), float(b)) for a, b in pairs[-strides:]]


def profile_from_log(
    log: dict,
    robot,
    settle_s: float = SETTLE_S,
    strides: int = STRIDES,
    cells: int = PHASE_CELLS,
    notes: dict | None = None,
    nominal_period_s: float | None = None,
) -> StrideProfile:
    """A closed-loop run (``log.npz`` arrays of :func:`wbc.run.run`) as a profile: strides between
    touch-downs of the first foot after ``settle_s``, the last ``strides`` averaged (measured MuJoCo
    foot forces and contacts, actuator forces ``u``, Pinocchio CoM of the logged states).
    A run that fell contributes the complete strides before the fall (``notes['status']`` says so).
    ``nominal_period_s`` (the planned stride): touch-downs closer than half of it are bounces."""
    t = np.asarray(log["t"], dtype=float)
    contact = np.asarray(log["contact"], dtype=bool)
    if t.size < 2:
        raise CursorialError("closed loop: the log is empty")
    min_stride = 0.5 * nominal_period_s if nominal_period_s else 0.1
    windows = stride_windows(t, contact[:, 0], settle_s, strides, min_stride_s=min_stride)
    if not windows:
        raise CursorialError(
            f"closed loop: no complete stride after {settle_s:g} s (run lasted {t[-1]:.2f} s); nothing to compare"
        )
    lo = np.searchsorted(t, windows[0][0]) - 1
    hi = np.searchsorted(t, windows[-1][1]) + 2
    sl = slice(max(lo, 0), min(hi, len(t)))
    Q, V, U = log["q"][sl], log["v"][sl], log["u"][sl]
    signals = body_signals(robot, Q, V)
    signals["forces_n"] = np.asarray(log["foot_forces"][sl], dtype=float)
    signals["stance"] = contact[sl].astype(float)
    signals.update(actuator_powers(robot, Q, V, U))
    ts = t[sl]
    x0, x1 = np.interp([windows[0][0], windows[-1][1]], ts, [float(q[0]) for q in Q])
    # CoM travel per stride: trunk x is what the log has; over whole strides the two agree
    stride_length = (x1 - x0) / len(windows)
    note = {
        "strides": [[round(a, 4), round(b, 4)] for a, b in windows],
        "settle_s": settle_s,
    }
    note.update(notes or {})
    return _profile("closed loop", ts, signals, windows, stride_length, robot.mass_kg, robot.feet, cells, note)


# --------------------------------------------------------------------------------------------------
# metrics: one set over any profile
# --------------------------------------------------------------------------------------------------
def intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """Circular runs of True in a boolean cell array as (first cell, cells) pairs."""
    m = np.asarray(mask, dtype=bool)
    n = len(m)
    if m.all():
        return [(0, n)]
    if not m.any():
        return []
    start = int(np.flatnonzero(~m)[0])  # rotate so the array starts in a False cell
    r = np.roll(m, -start)
    out, k = [], 0
    while k < n:
        if r[k]:
            j = k
            while j < n and r[j]:
                j += 1
            out.append(((k + start) % n, j - k))
            k = j
        else:
            k += 1
    return out


#: stance and flight runs shorter than this many phase cells are contact chatter, not phases
MIN_PHASE_CELLS = 3


def debounce(mask: np.ndarray, cells: int = MIN_PHASE_CELLS) -> np.ndarray:
    """Circular boolean cells with gaps shorter than ``cells`` filled, then runs shorter than
    ``cells`` removed (a foot bouncing at touch-down stays one stance)."""
    m = np.asarray(mask, dtype=bool).copy()
    n = len(m)
    for s, c in intervals(~m):
        if c < cells and c < n:
            m[np.arange(s, s + c) % n] = True
    for s, c in intervals(m):
        if c < cells:
            m[np.arange(s, s + c) % n] = False
    return m


def metrics(p: StrideProfile) -> dict:
    """Every scalar of the comparison for one profile (SI units)."""
    P = len(p.phase)
    dphi_s = p.period_s / P
    g = GRAVITY
    stance = np.column_stack([debounce(p.stance[:, i] > 0.5) for i in range(p.stance.shape[1])])
    fz_total = p.forces_n[:, :, 2].sum(axis=1)
    impulse = float(fz_total.sum() * dphi_s)
    feet = short_names(p.feet)
    stance_s = {}
    for i, n in enumerate(feet):
        runs = intervals(stance[:, i])
        stance_s[n] = {
            "duration_s": [round(c * dphi_s, 5) for _, c in runs],
            "touchdown_phase": [round(s / P, 4) for s, _ in runs],
            "duty_factor": round(float(stance[:, i].mean()), 4),
        }
    flights = intervals(debounce(~stance.any(axis=1)))
    out = {
        "source": p.source,
        "strides_averaged": p.strides_averaged,
        "period_s": p.period_s,
        "stride_frequency_hz": p.frequency_hz,
        "stride_length_m": p.stride_length_m,
        "mean_speed_m_s": p.speed_m_s,
        "mass_kg": p.mass_kg,
        "com_height_m": {"mean": float(p.com_z_m.mean()), "min": float(p.com_z_m.min()), "max": float(p.com_z_m.max())},
        "pitch_rad": {
            "mean": float(p.pitch_rad.mean()),
            "min": float(p.pitch_rad.min()),
            "max": float(p.pitch_rad.max()),
        },
        "forward_speed_m_s": {
            "mean": float(p.vx_m_s.mean()),
            "min": float(p.vx_m_s.min()),
            "max": float(p.vx_m_s.max()),
        },
        "stance": stance_s,
        "flight_s": [round(c * dphi_s, 5) for _, c in flights],
        "peak_vertical_force_n": {n: float(p.forces_n[:, i, 2].max()) for i, n in enumerate(feet)},
        "peak_force_norm_n": {n: float(np.linalg.norm(p.forces_n[:, i], axis=1).max()) for i, n in enumerate(feet)},
        "peak_total_vertical_force_n": float(fz_total.max()),
        "peak_total_vertical_force_body_weights": float(fz_total.max() / (p.mass_kg * g)),
        "vertical_impulse_n_s": impulse,
        "weight_impulse_n_s": p.mass_kg * g * p.period_s,
        "vertical_impulse_ratio": impulse / (p.mass_kg * g * p.period_s),
    }
    if p.power_w is not None:
        pos = float(p.positive_power_w.sum() * dphi_s)
        out["work"] = {
            "net_j": float(p.power_w.sum() * dphi_s),
            "positive_j": pos,
            "absolute_j": float(p.abs_power_w.sum() * dphi_s),
            "mean_abs_power_w": float(p.abs_power_w.mean()),
            "peak_abs_power_w": float(p.abs_power_w.max()),
            "cost_of_transport": pos / (p.mass_kg * g * p.stride_length_m),
        }
        if p.supply_power_w is not None:
            out["work"]["mean_supply_power_w"] = float(p.supply_power_w.mean())
    out["notes"] = p.notes
    return out


def _nrmse(ref: np.ndarray, other: np.ndarray, scale: float) -> float | None:
    if not scale > 1e-12:
        return None
    return float(np.sqrt(np.mean((np.asarray(other) - np.asarray(ref)) ** 2)) / scale)


def _rel(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or abs(a) < 1e-12:
        return None
    return float((b - a) / abs(a))


def deviation(ref: StrideProfile, other: StrideProfile) -> dict:
    """Normalised deviations of ``other`` from ``ref`` (see :data:`DEVIATION_DEFINITION`)."""
    if len(ref.phase) != len(other.phase):
        raise CursorialError("profiles on different phase grids")
    fscale = float(np.abs(ref.forces_n).max())
    feet = short_names(ref.feet)
    out = {
        "reference": ref.source,
        "other": other.source,
        "com_height": _nrmse(ref.com_z_m, other.com_z_m, float(np.ptp(ref.com_z_m))),
        "com_height_shape": _nrmse(
            ref.com_z_m - ref.com_z_m.mean(), other.com_z_m - other.com_z_m.mean(), float(np.ptp(ref.com_z_m))
        ),
        "pitch": _nrmse(ref.pitch_rad, other.pitch_rad, float(np.ptp(ref.pitch_rad))),
        "forward_speed": _nrmse(ref.vx_m_s, other.vx_m_s, float(np.ptp(ref.vx_m_s))),
        "vertical_force": {
            n: _nrmse(ref.forces_n[:, i, 2], other.forces_n[:, i, 2], fscale) for i, n in enumerate(feet)
        },
        "forward_force": {
            n: _nrmse(ref.forces_n[:, i, 0], other.forces_n[:, i, 0], fscale) for i, n in enumerate(feet)
        },
        "stance_mismatch_fraction": float(np.mean((ref.stance > 0.5) != (other.stance > 0.5))),
    }
    out["vertical_force_mean"] = float(np.mean([v for v in out["vertical_force"].values() if v is not None]))
    ma, mb = metrics(ref), metrics(other)
    out["relative"] = {
        "period": _rel(ma["period_s"], mb["period_s"]),
        "stride_length": _rel(ma["stride_length_m"], mb["stride_length_m"]),
        "peak_total_vertical_force": _rel(ma["peak_total_vertical_force_n"], mb["peak_total_vertical_force_n"]),
        "vertical_impulse": _rel(ma["vertical_impulse_n_s"], mb["vertical_impulse_n_s"]),
        "mean_com_height": _rel(ma["com_height_m"]["mean"], mb["com_height_m"]["mean"]),
    }
    if "work" in ma and "work" in mb:
        out["relative"]["positive_work"] = _rel(ma["work"]["positive_j"], mb["work"]["positive_j"])
    return out


def comparison(profiles: list[StrideProfile]) -> dict:
    """Metrics per profile and deviations between neighbours in the list (template -> OCP -> closed loop)."""
    return {
        "definition": DEVIATION_DEFINITION,
        "phase": "phase 0 = touch-down of the reference foot "
        + (short_names(profiles[0].feet)[0] if profiles else "")
        + f"; {len(profiles[0].phase) if profiles else 0} cells per stride",
        "metrics": {p.source: metrics(p) for p in profiles},
        "deviations": {
            f"{a.source} vs {b.source}": deviation(a, b) for a, b in zip(profiles[:-1], profiles[1:], strict=True)
        },
    }


# --------------------------------------------------------------------------------------------------
# plots and table
# --------------------------------------------------------------------------------------------------
COLOURS = {"template": "tab:blue", "ocp": "tab:orange", "closed loop": "tab:green"}


def plot(profiles: list[StrideProfile], out_dir: Path, title: str) -> dict[str, Path]:
    """Overlay plots: ``stride.png`` (CoM height, pitch, forward speed, power), ``forces.png`` (per-foot
    vertical and forward ground force) and ``footfalls.png`` (stance bars per foot and source)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    paths = {}
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for p in profiles:
        c = COLOURS.get(p.source)
        lab = f"{p.source} (T {p.period_s * 1e3:.0f} ms)"
        axes[0].plot(p.phase, p.com_z_m, color=c, label=lab)
        axes[1].plot(p.phase, p.pitch_rad, color=c)
        axes[2].plot(p.phase, p.vx_m_s, color=c)
        if p.abs_power_w is not None:
            axes[3].plot(p.phase, p.power_w / 1e3, color=c)
    axes[0].set_ylabel("CoM height (m)")
    axes[1].set_ylabel("pitch (rad, + nose down)")
    axes[2].set_ylabel("CoM forward speed (m/s)")
    axes[3].set_ylabel("net power (kW)")
    axes[3].set_xlabel("stride phase (0 = FL touch-down)")
    axes[0].legend(fontsize=8)
    axes[0].set_title(title)
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    paths["stride"] = out_dir / "stride.png"
    fig.savefig(paths["stride"], dpi=90)
    plt.close(fig)

    feet = short_names(profiles[0].feet)
    fig, axes = plt.subplots(2, len(feet), figsize=(12, 5.5), sharex=True, sharey="row")
    for p in profiles:
        for i, n in enumerate(feet):
            axes[0, i].plot(p.phase, p.forces_n[:, i, 2], color=COLOURS.get(p.source), label=p.source)
            axes[1, i].plot(p.phase, p.forces_n[:, i, 0], color=COLOURS.get(p.source))
            axes[0, i].set_title(n)
    axes[0, 0].set_ylabel("vertical force (N)")
    axes[1, 0].set_ylabel("forward force (N)")
    axes[0, 0].legend(fontsize=8)
    for a in axes.flat:
        a.grid(alpha=0.3)
    for a in axes[1]:
        a.set_xlabel("stride phase")
    fig.suptitle(f"{title}: ground reaction forces")
    fig.tight_layout()
    paths["forces"] = out_dir / "forces.png"
    fig.savefig(paths["forces"], dpi=90)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 0.6 + 0.45 * len(feet) * len(profiles)))
    labels = []
    row = 0
    for i, n in enumerate(feet):
        for p in profiles:
            P = len(p.phase)
            for s, c in intervals(p.stance[:, i] > 0.5):
                spans = [(s / P, c / P)] if s + c <= P else [(s / P, (P - s) / P), (0.0, (s + c - P) / P)]
                ax.broken_barh(spans, (row - 0.4, 0.8), color=COLOURS.get(p.source))
            labels.append(f"{n} {p.source}")
            row += 1
    ax.set_yticks(range(row))
    ax.set_yticklabels(labels, fontsize=7)
    ax.set_xlim(0, 1)
    ax.invert_yaxis()
    ax.set_xlabel("stride phase")
    ax.set_title(f"{title}: stance per foot")
    fig.tight_layout()
    paths["footfalls"] = out_dir / "footfalls.png"
    fig.savefig(paths["footfalls"], dpi=90)
    plt.close(fig)
    return paths


def _f(x, fmt: str = ".3g") -> str:
    return "n/a" if x is None else format(x, fmt)


def table(result: dict) -> str:
    """A Markdown table of the key metrics, one column per source."""
    ms = result["metrics"]
    names = list(ms)
    rows: list[tuple[str, Callable[[dict], str]]] = [
        ("strides averaged", lambda m: str(m["strides_averaged"])),
        ("stride period (s)", lambda m: _f(m["period_s"], ".4f")),
        ("stride frequency (Hz)", lambda m: _f(m["stride_frequency_hz"], ".3f")),
        ("stride length (m)", lambda m: _f(m["stride_length_m"], ".4f")),
        ("mean speed (m/s)", lambda m: _f(m["mean_speed_m_s"], ".3f")),
        (
            "CoM height mean / range (m)",
            lambda m: f"{m['com_height_m']['mean']:.3f} / {m['com_height_m']['max'] - m['com_height_m']['min']:.3f}",
        ),
        ("pitch min / max (rad)", lambda m: f"{m['pitch_rad']['min']:.3f} / {m['pitch_rad']['max']:.3f}"),
        (
            "forward speed min / max (m/s)",
            lambda m: f"{m['forward_speed_m_s']['min']:.2f} / {m['forward_speed_m_s']['max']:.2f}",
        ),
        ("stance FL FR HL HR (ms)", lambda m: " ".join(_stance_ms(m["stance"][n]) for n in m["stance"])),
        ("flight phases (ms)", lambda m: " ".join(f"{1e3 * x:.0f}" for x in m["flight_s"]) or "none"),
        (
            "peak vertical force FL FR HL HR (N)",
            lambda m: " ".join(f"{x:.0f}" for x in m["peak_vertical_force_n"].values()),
        ),
        ("peak total vertical force (body weights)", lambda m: _f(m["peak_total_vertical_force_body_weights"], ".2f")),
        ("vertical impulse / (m g T)", lambda m: _f(m["vertical_impulse_ratio"], ".4f")),
        ("positive work per stride (J)", lambda m: _f(m.get("work", {}).get("positive_j"), ".1f")),
        ("absolute work per stride (J)", lambda m: _f(m.get("work", {}).get("absolute_j"), ".1f")),
        ("hydraulic proxy: mean sum abs(u sdot) (W)", lambda m: _f(m.get("work", {}).get("mean_abs_power_w"), ".0f")),
        ("constant-pressure supply proxy (W)", lambda m: _f(m.get("work", {}).get("mean_supply_power_w"), ".0f")),
        ("cost of transport (positive work / m g L)", lambda m: _f(m.get("work", {}).get("cost_of_transport"), ".3f")),
    ]
    lines = ["| quantity | " + " | ".join(names) + " |", "| --- |" + " --- |" * len(names)]
    for label, fn in rows:
        lines.append(f"| {label} | " + " | ".join(fn(ms[n]) for n in names) + " |")
    lines.append("")
    lines.append("| normalised deviation | " + " | ".join(result["deviations"]) + " |")
    lines.append("| --- |" + " --- |" * len(result["deviations"]))
    devs = list(result["deviations"].values())
    for label, key in (
        ("CoM height", "com_height"),
        ("CoM height, means removed", "com_height_shape"),
        ("pitch", "pitch"),
        ("forward speed", "forward_speed"),
        ("vertical force (mean of feet)", "vertical_force_mean"),
        ("stance mismatch (fraction of stride)", "stance_mismatch_fraction"),
    ):
        lines.append(f"| {label} | " + " | ".join(_f(d[key]) for d in devs) + " |")
    for key in ("period", "stride_length", "peak_total_vertical_force", "vertical_impulse", "positive_work"):
        lines.append(
            f"| relative {key.replace('_', ' ')} | "
            + " | ".join(_f(d["relative"].get(key), "+.3f") for d in devs)
            + " |"
        )
    return "\n".join(lines) + "\n"


def _stance_ms(s: dict) -> str:
    return "+".join(f"{1e3 * d:.0f}" for d in s["duration_s"]) or "0"


# --------------------------------------------------------------------------------------------------
# the pipeline: template orbit -> OCP gait -> closed loop -> comparison (used by compare and demo)
# --------------------------------------------------------------------------------------------------
#: closed-loop run of the comparison: flying start at the gait's speed, this long (s)
SIM_DURATION_S = 8.0
SIM_REFERENCES = ("ocp", "template")


@dataclass
class GaitRun:
    """Everything one gait's comparison produced; a source that failed has ``None`` and a reason."""

    gait: str
    speed_m_s: float
    robot: str = "pantograph"
    root: str = "planar"
    sim_reference: str = "ocp"
    orbit: object = None
    ocp_gait: object = None
    sim_summary: dict | None = None
    sim_log: dict | None = None
    status: dict = field(default_factory=dict)  # source -> one-line status
    notes: dict = field(default_factory=dict)  # source -> notes
    timings_s: dict = field(default_factory=dict)
    profiles: list = field(default_factory=list)
    result: dict | None = None
    files: dict = field(default_factory=dict)  # name -> path (absolute)


def template_step(run: GaitRun, out: Path) -> None:
    """The template's periodic orbit at the run's speed: the template fitted to the robot (mass,
    pitch inertia, hips, leg length); if that one has no orbit, the paper's template (75 kg body),
    with the reason noted. Writes ``orbit.json`` and ``orbit.npz``."""
    import json

    import robots
    from ocp import gaits
    from ocp.templates import models, periodic
    from ocp.templates.robot import template_for_robot

    t0 = _now()
    if gaits.get(run.gait).template is None:
        run.status["template"] = f"no template for {run.gait}"
        run.notes["template"] = {"template": f"no template for {run.gait} (its OCP starts from the impulse reference)"}
        run.timings_s["template"] = _now() - t0
        return
    robot = robots.load(run.robot, "planar")
    notes: dict = {}
    try:
        orbit = periodic.find_orbit(template_for_robot(run.gait, robot, "tuned"), run.speed_m_s)
        notes["template"] = f"{run.gait} template fitted to {run.robot} (tuned gains)"
    except CursorialError as exc:
        notes["fitted_template"] = f"no periodic orbit for the template fitted to {run.robot}: {exc}"
        try:
            orbit = periodic.find_orbit(models.build(run.gait, "tuned"), run.speed_m_s)
            notes["template"] = (
                f"{run.gait} template with the paper's body (fallback: the {run.robot}-fitted one has no orbit)"
            )
        except CursorialError as exc2:
            run.status["template"] = f"no periodic orbit: {exc2}"
            run.notes["template"] = notes
            run.timings_s["template"] = _now() - t0
            return
    info, arrays = periodic.export(orbit)
    (out / "orbit.json").write_text(json.dumps(info, indent=2) + "\n")
    np.savez_compressed(out / "orbit.npz", **arrays)
    run.orbit = orbit
    run.notes["template"] = notes
    run.status["template"] = (
        f"orbit T {info['period_s']:.4f} s, L {info['stride_length_m']:.4f} m, stable {info['stable']}"
        + (" (paper's template body: the robot-fitted one has no orbit)" if "fitted_template" in notes else "")
    )
    run.timings_s["template"] = _now() - t0


def ocp_step(run: GaitRun, out: Path, progress=None) -> None:
    """The full-body periodic gait by the OCP (IPOPT), checked by Pinocchio; writes ``gait.npz``."""
    import robots
    from ocp import gaitfile
    from ocp.gait import generate

    t0 = _now()
    robot = robots.load(run.robot, run.root)
    try:
        res = generate(robot, run.gait, run.speed_m_s, progress=progress)
    except CursorialError as exc:
        run.status["ocp"] = f"failed: {exc}"
        run.timings_s["ocp"] = _now() - t0
        return
    residuals = gaitfile.check(res.gait, robot)
    bad = gaitfile.failures(residuals)
    path = gaitfile.save(res.gait, out / "gait.npz")
    run.ocp_gait = res.gait
    run.files["gait"] = path
    s = res.solution
    run.notes["ocp"] = {
        "ipopt": s.status,
        "iterations": s.iterations,
        "solve_s": round(s.wall_s, 3),
        "build_s": round(s.build_s, 3),
        "reference": res.gait.meta.get("reference"),
        "dynamics_rel": residuals["dynamics_rel"],
        "check_failures": bad,
    }
    run.status["ocp"] = (
        f"IPOPT {s.status} in {s.iterations} it, T {res.gait.period_s:.4f} s, dynamics residual "
        f"{residuals['dynamics_rel']:.1e}" + (f", check failures {sorted(bad)}" if bad else "")
    )
    run.timings_s["ocp"] = _now() - t0


def sim_step(run: GaitRun, out: Path, duration_s: float = SIM_DURATION_S, progress=None) -> None:
    """The closed loop: flying start at the gait's speed, ``duration_s`` of MuJoCo with the 1 kHz
    controller tracking the OCP gait (``sim_reference='ocp'``) or driven by the template's
    controllers (``'template'``); writes ``sim/`` (log.npz, summary.json, plots.png)."""
    from wbc.run import SimRequest
    from wbc.run import run as run_sim

    t0 = _now()
    if run.sim_reference == "ocp":
        if "gait" not in run.files:
            run.status["closed loop"] = "not run: no OCP gait to track"
            return
        reference = str(run.files["gait"])
    else:
        reference = "template"
    req = SimRequest(
        gait=run.gait,
        robot=run.robot,
        root=run.root,
        profile=f"flying:{run.speed_m_s:g}",
        reference=reference,
        duration_s=duration_s,
    )
    sim_dir = out / "sim"
    sim_dir.mkdir(exist_ok=True)
    try:
        summary = run_sim(req, sim_dir, progress=progress)
    except CursorialError as exc:
        run.status["closed loop"] = f"failed: {exc}"
        run.timings_s["closed loop"] = _now() - t0
        return
    if run.sim_reference == "ocp":  # the gait file lives beside sim/; do not record the temporary path
        import json

        summary["reference"] = "../gait.npz"
        (sim_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    with np.load(sim_dir / "log.npz") as z:
        run.sim_log = {k: z[k] for k in ("t", "q", "v", "u", "contact", "foot_forces")}
    run.sim_summary = summary
    run.files["sim_plots"] = sim_dir / "plots.png"
    state = summary["status"]
    run.status["closed loop"] = (
        f"{state} ({'tracking the OCP gait' if run.sim_reference == 'ocp' else 'template controllers'}), "
        f"real-time factor {summary.get('real_time_factor')}"
    )
    run.timings_s["closed loop"] = _now() - t0


def compare_step(run: GaitRun, out: Path) -> None:
    """Profiles of the sources that exist, metrics, deviations, plots, ``compare.json``, ``table.md``."""
    import json

    import robots

    t0 = _now()
    robot = robots.load(run.robot, run.root)
    profiles = []
    if run.orbit is not None:
        profiles.append(profile_from_orbit(run.orbit, robot.feet, notes=run.notes.get("template")))
    if run.ocp_gait is not None:
        profiles.append(profile_from_gait(run.ocp_gait, robot, notes=run.notes.get("ocp")))
    if run.sim_log is not None:
        s = run.sim_summary or {}
        try:
            profiles.append(
                profile_from_log(
                    run.sim_log,
                    robot,
                    notes={"status": s.get("status"), "fell": s.get("fell")},
                    nominal_period_s=profiles[-1].period_s if profiles else None,
                )
            )
        except CursorialError as exc:
            run.status["closed loop"] += f"; not compared: {exc}"
    run.profiles = profiles
    if not profiles:
        run.status["comparison"] = "nothing to compare"
        return
    result = comparison(profiles)
    result.update(
        {
            "gait": run.gait,
            "speed_m_s": run.speed_m_s,
            "robot": run.robot,
            "root": run.root,
            "closed_loop_reference": run.sim_reference,
            "status": run.status,
            "closed_loop": {
                k: (run.sim_summary or {}).get(k)
                for k in ("status", "fell", "sim_time_s", "real_time_factor", "controller_step_us", "qp_failures")
            },
        }
    )
    run.files.update(plot(profiles, out, f"{run.robot} {run.root} {run.gait} at {run.speed_m_s:g} m/s"))
    run.result = result
    (out / "compare.json").write_text(json.dumps(_jsonable(result), indent=2) + "\n")
    (out / "table.md").write_text(table(result))
    run.files["compare"] = out / "compare.json"
    run.files["table"] = out / "table.md"
    run.status["comparison"] = f"{len(profiles)} sources: " + ", ".join(p.source for p in profiles)
    run.timings_s["comparison"] = _now() - t0


def headline(run: GaitRun) -> dict:
    """The numbers a reader quotes: impulse ratios and the main deviations."""
    if run.result is None:
        return {}
    ms, ds = run.result["metrics"], run.result["deviations"]
    out = {f"impulse_ratio_{k.replace(' ', '_')}": round(m["vertical_impulse_ratio"], 4) for k, m in ms.items()}
    for name, d in ds.items():
        key = name.replace(" ", "_")
        out[f"{key}_com_height"] = _round(d["com_height"])
        out[f"{key}_pitch"] = _round(d["pitch"])
        out[f"{key}_forward_speed"] = _round(d["forward_speed"])
        out[f"{key}_vertical_force"] = _round(d["vertical_force_mean"])
    return out


def _round(x, n: int = 3):
    return None if x is None else round(float(x), n)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Path):
        return str(x)
    return x


def _now() -> float:
    import time

    return time.perf_counter()
