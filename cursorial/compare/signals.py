"""Physical signals of the full body (Pinocchio) and the template's leg power, sample by sample."""

from __future__ import annotations

import numpy as np

from ocp.energy import actuator_powers  # noqa: F401  (the one definition; the adapters import it from here)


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
