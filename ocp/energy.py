"""What a stride costs the actuators: power per sample, and the work and cost of transport per stride.

:func:`actuator_powers` is the one numpy definition of the actuators' power (``u * rate``, the rate a
cylinder's rod speed or a motor's joint speed, ``robot.actuator_rates``); :func:`stride_energy` sums it
over a gait file's stride (node ``k``'s command over ``[t_k, t_k+1)``), as the gait's meta and
``cursorial gait`` report it.

The rate of interval ``k`` is read two ways, which differ by ``dt`` times the acceleration: at
``v_{k+1}`` (the velocity the semi-implicit Euler integrator moves ``q_k`` with, so ``u_k . sdot``
is the work of ``u_k`` along the interval's motion to first order: the headline reading) and at
``v_k``. A gait that resolves its power finely has the two close; the energy objective costs their
mean so that it can exploit neither.
"""

from __future__ import annotations

import numpy as np


def actuator_powers(robot, Q: np.ndarray, V: np.ndarray, U: np.ndarray) -> dict[str, np.ndarray]:
    """Per-sample actuator powers summed over actuators (W).

    ``power_w`` = sum u_i sdot_i (u cylinder force or joint torque, sdot rod or joint speed from
    ``robot.actuator_rates``); ``positive_power_w`` = sum max(u_i sdot_i, 0) (the actuators do not
    regenerate, so negative work is lost); ``abs_power_w`` = sum |u_i sdot_i|, the hydraulic power proxy of
    the comparison (what a supply would deliver if every watt of absorbed work also had to be driven by
    the valve); ``supply_power_w`` = sum F_stall,i |sdot_i| with F_stall the actuator's force limit on the
    side u pushes (= p_supply * chamber area for a cylinder): the flow a constant-pressure supply delivers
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


def stride_energy(gait, robot) -> dict[str, float | None]:
    """Work per stride of a gait file (:class:`ocp.gaitfile.Gait`) on ``robot`` (J), and per metre.

    ``positive_work_j`` (rates at ``v_{k+1}``), ``positive_work_vk_j`` (at ``v_k``), ``reading_spread``
    (their difference over their mean), ``net_work_j``, ``absolute_work_j``, ``supply_energy_j`` (the
    constant-pressure proxy of :func:`actuator_powers`; the same formula for motors, stall torque times
    |speed|), ``mean_positive_power_w``, and ``cost_of_transport`` = positive work / (m g stride length)
    with ``positive_work_j_per_m`` and ``supply_energy_j_per_m`` (None for a gait in place)."""
    n, dt = gait.n_nodes, gait.dt
    late = actuator_powers(robot, gait.q[:n], gait.v[1 : n + 1], gait.u)
    early = actuator_powers(robot, gait.q[:n], gait.v[:n], gait.u)
    mid = actuator_powers(robot, gait.q[:n], 0.5 * (gait.v[:n] + gait.v[1 : n + 1]), gait.u)
    pos1 = float(late["positive_power_w"].sum() * dt)
    pos0 = float(early["positive_power_w"].sum() * dt)
    supply = float(late["supply_power_w"].sum() * dt)
    length = float(gait.stride_length_m)
    weight = float(robot.mass_kg * np.linalg.norm(robot.model.gravity.linear))
    moving = length > 0.0
    mean = 0.5 * (pos1 + pos0)
    return {
        "positive_work_j": pos1,
        "positive_work_vk_j": pos0,
        "positive_work_mid_j": float(mid["positive_power_w"].sum() * dt),
        "reading_spread": abs(pos1 - pos0) / mean if mean > 0 else 0.0,
        "net_work_j": float(late["power_w"].sum() * dt),
        "net_work_mid_j": float(mid["power_w"].sum() * dt),
        "absolute_work_j": float(late["abs_power_w"].sum() * dt),
        "supply_energy_j": supply,
        "mean_positive_power_w": pos1 / gait.period_s,
        "cost_of_transport": pos1 / (weight * length) if moving else None,
        "positive_work_j_per_m": pos1 / length if moving else None,
        "supply_energy_j_per_m": supply / length if moving else None,
    }
