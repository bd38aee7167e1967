"""What a stride costs the actuators: power per sample, and the work and cost of transport per stride.

:func:`actuator_powers` is the one numpy definition of the actuators' power (``u * rate``, the rate a
cylinder's rod speed or a motor's joint speed, ``robot.actuator_rates``); :func:`stride_energy` sums it
over a gait file's stride (node ``k``'s command over ``[t_k, t_k+1)``), as the gait's meta and
``cursorial gait`` report it.

The rate of interval ``k`` is read two ways, which differ by ``dt`` times the acceleration: at
``v_{k+1}`` (the velocity the semi-implicit Euler integrator moves ``q_k`` with, so ``u_k . sdot``
is the work of ``u_k`` along the interval's motion to first order: the headline reading) and at
``v_k``. A gait that resolves its power finely has the two close. The *chord* reading is exact on the
integrator's path: each actuator's travel over the interval (:func:`actuator_travel`: a cylinder's
stroke change, a joint's ``dt v_{k+1}``) times ``u_k``. The chord *behind* node ``k``
(:func:`actuator_travel_behind`: what ``v_k`` moved the actuator along) read with ``u_k`` is the other
integrator-consistent reading; the mean of the two (``positive_work_chords_j``) is the work of the node's
impulse ``dt u_k`` (semi-implicit Euler applies the force between the two intervals), what the
``energy`` objective costs (:mod:`ocp.problem.objectives`). The one-sided readings differ from it by
``dt u_k`` times half the rod's speed change at the node: their spread falls with the grid as ``dt``
(docs/gaits.md), the mean is converged where they are not.

:func:`supply_powers` is the one numpy definition of what a supply pays: a constant-pressure
supply ``F_stall |sdot|`` (the stall force on the side ``u`` pushes: ``p_s`` times the chamber's
area), a load-sensing one ``|u sdot|``; joint motors ``max(0, tau omega) + (tau / K_m)^2`` for both
(positive shaft work and Joule losses; None without a motor constant).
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


def supply_powers(robot, U: np.ndarray, rates: np.ndarray) -> dict[str, np.ndarray | None]:
    """Each sample's supply power summed over actuators (W) at commands ``U`` and actuator rates
    ``rates`` (both (n, nu)): ``constant_pressure`` and ``load_sensing`` (module docstring)."""
    U, rates = np.asarray(U, dtype=float), np.asarray(rates, dtype=float)
    act = robot.actuation
    if act.has_strokes:
        lim = act.limits
        stall = np.where(U >= 0.0, lim.force_max, -lim.force_min)
        return {
            "constant_pressure": np.sum(stall * np.abs(rates), axis=1),
            "load_sensing": np.sum(np.abs(U * rates), axis=1),
        }
    if getattr(act, "motor_constant_n_m_per_sqrt_w", None) is None:
        return {"constant_pressure": None, "load_sensing": None}
    electric = np.sum(np.maximum(U * rates, 0.0) + act.joule_loss_w(U), axis=1)
    return {"constant_pressure": electric, "load_sensing": electric}


def actuator_travel(robot, Q: np.ndarray, step: np.ndarray, dt: float) -> np.ndarray:
    """(n, nu) each actuator's travel over the intervals from ``Q[k]`` to ``Q[k+1]`` (n+1 rows): a
    cylinder's stroke change (m), a joint's ``dt step[k]`` (rad; ``step`` the integrator's velocity
    of each interval, (n, nv): exact on the actuated joints)."""
    import pinocchio as pin

    data = robot.model.createData()
    if robot.actuation.has_strokes:
        strokes = []
        for q in Q:
            pin.framesForwardKinematics(robot.model, data, q)
            strokes.append(robot.actuation.strokes(data))
        return np.diff(np.array(strokes), axis=0)
    return np.array(
        [dt * robot.actuator_rates(Q[k], step[k], robot.update_kinematics(Q[k], data)) for k in range(len(Q) - 1)]
    )


def actuator_travel_behind(robot, Q: np.ndarray, V: np.ndarray, dt: float) -> np.ndarray:
    """(n, nu) each actuator's travel over the interval *behind* each node ``k`` of ``Q`` (n rows),
    from ``q_k-1 = integrate(q_k, -dt v_k)`` to ``q_k``: what semi-implicit Euler moved it along with
    ``v_k`` (exact for that integrator, at node 0 too: a periodic stride's ``q_-1`` is ``q_N-1``
    shifted along x)."""
    import pinocchio as pin

    model = robot.model
    behind = np.array([pin.integrate(model, Q[k], -dt * V[k]) for k in range(len(Q))])
    data = model.createData()
    if robot.actuation.has_strokes:
        out = []
        for q0, q1 in zip(behind, Q, strict=True):
            pin.framesForwardKinematics(model, data, q1)
            s1 = robot.actuation.strokes(data)
            pin.framesForwardKinematics(model, data, q0)
            out.append(s1 - robot.actuation.strokes(data))
        return np.array(out)
    return np.array([dt * robot.actuator_rates(Q[k], V[k], robot.update_kinematics(Q[k], data)) for k in range(len(Q))])


def ground_dissipation_j(gait, robot) -> float:
    """The energy the ground takes out of the robot per stride (J): at each node the ground impulse ``dt f_k``
    on each foot times the mean of the foot's chords behind and ahead of the node (the negative part). Over
    a periodic stride the node impulses' net work (``net_work_chords_j``) makes it up: the touch-downs'
    impacts are the model's one loss (:meth:`ocp.problem.PeriodicGaitProblem._ground_dissipation`)."""
    import pinocchio as pin

    model, n, dt = robot.model, gait.n_nodes, gait.dt
    data = model.createData()
    frames = [model.getFrameId(name) for name in robot.feet]

    def feet(q):
        pin.framesForwardKinematics(model, data, q)
        return np.array([data.oMf[i].translation for i in frames])

    total = 0.0
    for k in range(n):
        chord = feet(gait.q[k + 1]) - feet(pin.integrate(model, gait.q[k], -dt * gait.v[k]))
        total += float(np.maximum(-np.einsum("ij,ij->i", gait.f[k], chord) / 2.0, 0.0).sum())
    return total


def stride_energy(gait, robot) -> dict[str, float | None]:
    """Work per stride of a gait file (:class:`ocp.gaitfile.Gait`) on ``robot`` (J), and per metre.

    ``positive_work_j`` (rates at ``v_{k+1}``), ``positive_work_vk_j`` (at ``v_k``), ``reading_spread``
    (their difference over their mean), ``net_work_j``, ``absolute_work_j``, ``supply_energy_j`` (the
    constant-pressure proxy of :func:`actuator_powers`; the same formula for motors, stall torque times
    |speed|), ``mean_positive_power_w``, and ``cost_of_transport`` = positive work / (m g stride length)
    with ``positive_work_j_per_m`` and ``supply_energy_j_per_m`` (None for a gait in place).

    On the chord reading (each actuator's exact travel, :func:`actuator_travel`):
    ``positive_work_chord_j`` and the supplies of :func:`supply_powers`, ``supply_cp_j`` and
    ``supply_ls_j`` (None for motors without a motor constant), with their per-metre figures; on the
    chord behind each node (:func:`actuator_travel_behind`) ``positive_work_back_chord_j``, their mean
    ``positive_work_chords_j`` (the node impulses' positive work, the ``energy`` objective's reading),
    ``chord_reading_spread`` (the two chords' difference over their mean) and ``net_work_chords_j``
    (the net work of the node impulses: about 0 on a periodic stride without losses) and
    ``ground_dissipation_j`` (:func:`ground_dissipation_j`, what that net work makes up)."""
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
    v = gait.v
    step = 0.5 * (v[:n] + v[1 : n + 1]) if gait.meta.get("integrator") == "trapezoidal" else v[1 : n + 1]
    travel = actuator_travel(robot, gait.q[: n + 1], step, dt)
    chord_work = float(np.maximum(gait.u * travel, 0.0).sum())
    if gait.meta.get("integrator") == "trapezoidal":  # no exact chord behind a node: the previous interval's
        behind = np.roll(travel, 1, axis=0)
    else:
        behind = actuator_travel_behind(robot, gait.q[:n], v[:n], dt)
    back_work = float(np.maximum(gait.u * behind, 0.0).sum())
    chords_work = 0.5 * (chord_work + back_work)
    chord = supply_powers(robot, gait.u, travel / dt)
    cp = None if chord["constant_pressure"] is None else float(chord["constant_pressure"].sum() * dt)
    ls = None if chord["load_sensing"] is None else float(chord["load_sensing"].sum() * dt)

    def per_metre(x):
        return x / length if moving and x is not None else None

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
        "positive_work_chord_j": chord_work,
        "positive_work_back_chord_j": back_work,
        "positive_work_chords_j": chords_work,
        "chord_reading_spread": abs(chord_work - back_work) / chords_work if chords_work > 0 else 0.0,
        "net_work_chords_j": float(0.5 * (gait.u * (travel + behind)).sum()),
        "ground_dissipation_j": ground_dissipation_j(gait, robot),
        "supply_cp_j": cp,
        "supply_ls_j": ls,
        "supply_cp_j_per_m": per_metre(cp),
        "supply_ls_j_per_m": per_metre(ls),
    }
