"""The three sources, each turned into a :class:`~cursorial.compare.profile.StrideProfile`.

* ``template`` -- the spring-mass template's periodic orbit (:func:`profile_from_orbit`);
* ``ocp`` -- the full-body periodic OCP gait file (:func:`profile_from_gait`, CoM by Pinocchio);
* ``closed loop`` -- the MuJoCo run of the whole-body controller (:func:`profile_from_log`: strides
  between touch-downs of the reference foot after a settling time, each resampled to the phase grid,
  the last ``K`` averaged).

Phase 0 of every profile is the touch-down of the reference foot (the robot's first foot, FL), so
the three strides line up.
"""

from __future__ import annotations

import math

import numpy as np

from cursorial.compare.contacts import SETTLE_S, STRIDES, first_touchdown, stride_windows
from cursorial.compare.profile import PHASE_CELLS, StrideProfile, average_strides, short_names, tile
from cursorial.compare.signals import actuator_powers, body_signals, template_leg_power
from robots.errors import CursorialError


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
    td0 = first_touchdown(t, contact[:, 0], T)
    tt, tiled = tile(t, signals, T)
    note = {
        "model": f"{info['template']} template ({info['preset']})",
        "power": "template legs are massless springs without actuators: power = sum over legs of "
        "F_ground . v_hip - tau_hip * pitch_rate (leg power into the body); no hydraulic supply figure",
    }
    note.update(notes or {})
    return average_strides(
        "template", tt, tiled, [(td0, td0 + T)], info["stride_length_m"], info["body_mass_kg"], feet, cells, note
    )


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
    tt, tiled = tile(t, signals, T)
    note = {"model": f"full-body OCP, {gait.meta.get('root', robot.root)} root, {n} nodes"}
    note.update(notes or {})
    return average_strides(
        "ocp", tt, tiled, [(td0, td0 + T)], gait.stride_length_m, robot.mass_kg, robot.feet, cells, note
    )


def profile_from_log(
    log: dict,
    robot,
    settle_s: float = SETTLE_S,
    strides: int = STRIDES,
    cells: int = PHASE_CELLS,
    notes: dict | None = None,
    nominal_period_s: float | None = None,
) -> StrideProfile:
    """A closed-loop run (``log.npz`` arrays of :func:`wbc.sim.run.run`) as a profile: strides between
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
    return average_strides("closed loop", ts, signals, windows, stride_length, robot.mass_kg, robot.feet, cells, note)
