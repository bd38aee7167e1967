"""Physical signals of the full body (Pinocchio) and the template's leg power, sample by sample."""

from __future__ import annotations

import numpy as np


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
