"""The simulation log's preallocated rows (:mod:`wbc.ticklog`) hold exactly the readable per-tick values, in both
harness loops (the compiled tick of wbc/sim/fast_tick.c and the readable one).

A short closed loop of each controller and source kind runs with an observer that computes, every
tick, what the log used to be filled with: a dict of copies of the controller's and the source's
values, and the feet's contact forces from one ``mj_contactForce`` and one frame product per contact
(the observer runs after the tick is logged, before MuJoCo steps: the same state). Every channel of
the log must equal it bit for bit, with the same names, order and dtypes."""

import mujoco
import numpy as np
import pytest

DURATION_S = 0.3


def readable_contacts(sim) -> tuple[np.ndarray, np.ndarray]:
    """Foot contact flags and world forces on the feet, one contact struct at a time."""
    m, d, fc = sim.m, sim.d, sim.contacts
    feet = fc.foot_geoms.tolist()
    forces = np.zeros((len(feet), 3))
    f6 = np.zeros(6)
    for k in range(d.ncon):
        con = d.contact[k]
        g1, g2 = int(con.geom[0]), int(con.geom[1])
        if g1 not in feet and g2 not in feet:
            continue
        i = feet.index(g1) if g1 in feet else feet.index(g2)
        mujoco.mj_contactForce(m, d, k, f6)
        f = con.frame.reshape(3, 3).T @ f6[:3]  # the force on geom2 from geom1, world
        forces[i] += f if g2 == feet[i] else -f
    return forces[:, 2] > fc.threshold_n, forces


def readable_template(src) -> dict:
    m, n = src.meas, src.n_legs
    cmds = src.commands
    return {
        "template_state": src.controller.state,
        "leg_length_m": [lm.length_m for lm in m.legs],
        "leg_angle_rad": [lm.angle_body_rad for lm in m.legs],
        "speed_setpoint_m_s": src.speed_setpoint(m.t),
        "com": [m.x, m.z, m.vx, m.vz],
        "ref_forces_n": src.ref.forces_n.copy(),
        "template_forces_n": src.template_forces.copy(),
        "cmd_angle_rad": [c.angle_body_rad for c in cmds] if cmds else [0.0] * n,
        "cmd_length_m": [c.length_m for c in cmds] if cmds else [0.0] * n,
        "cmd_touchdown_angle_rad": [c.touchdown_angle_world_rad for c in cmds] if cmds else [0.0] * n,
        "template_stance": list(src.in_stance),
    }


def readable_gait(src) -> dict:
    return {
        "gait_phase": src.phase,
        "ref_forces_n": src.ref.forces_n.copy(),
        "leg_length_m": list(src._lengths),
        "foot_offset_m": src.foot_offset_m,
    }


def readable_source(src) -> dict:
    from wbc.sources.gait import GaitMode
    from wbc.sources.ground_relative import GroundRelative
    from wbc.sources.predictive import PredictiveSource
    from wbc.sources.template import TemplateMode

    if isinstance(src, PredictiveSource):
        return {**readable_source(src.inner), "mpc_forces_n": src.planned_forces_n.copy()}
    if isinstance(src, GroundRelative):
        p = src.estimate.plane
        return {**readable_source(src.inner), "ground_m": [float(p.height(src._trunk_xy)), p.slope_x, p.slope_y]}
    if isinstance(src, TemplateMode):
        return readable_template(src)
    assert isinstance(src, GaitMode), type(src)
    return readable_gait(src)


def readable_controller(ctrl) -> dict:
    from wbc.baseline import BaselineController

    if isinstance(ctrl, BaselineController):
        info = {"qp_ok": True, "qp_iterations": 0, "qp_contact": ctrl.last_reference.contact.copy()}
    else:
        sol, ref, terms = ctrl.last_solution, ctrl.last_reference, ctrl.qp.terms
        info = {
            "qp_ok": bool(sol.ok),
            "qp_iterations": int(sol.iterations),
            "qp_contact": ref.contact.copy(),
            "qp_forces_n": sol.f.copy(),
            "strokes_m": terms.strokes.copy(),
            "rod_speed_m_s": terms.actuator_rates.copy(),
        }
    return {**info, **readable_source(ctrl.source)}


def readable_tick(sim) -> dict:
    robot, d, ctrl = sim.robot, sim.d, sim.controller
    q, v = robot.from_mujoco(d.qpos.copy(), d.qvel.copy())
    contact, forces = readable_contacts(sim)
    base = {"t": d.time, "q": q, "v": v, "u_cmd": ctrl.last_u.copy(), "u": d.actuator_force.copy()}
    return {**base, "contact": contact, "foot_forces": forces, **readable_controller(ctrl)}


@pytest.mark.parametrize(
    "controller,reference,tick",
    [
        ("qp", "template", "compiled"),
        ("baseline", "template", "compiled"),
        ("mpc", "template", "compiled"),
        ("qp", "gait", "compiled"),
        ("qp", "template", "readable"),
    ],
)
def test_log_rows_equal_the_readable_values(gait_file, controller, reference, tick):
    """Both harness loops (``SimConfig.compiled_tick``: wbc/sim/fast_tick.c, or the readable one)."""
    import dataclasses

    from wbc.sim import fast_tick
    from wbc.sim.run import SimRequest, build

    if tick == "compiled" and fast_tick.library() is None:
        pytest.skip("no C compiler or no MuJoCo headers: the readable loop only")

    if reference == "gait":
        path = str(gait_file("pantograph", "planar", "bound", 3.0))
        request = SimRequest(gait="bound", profile="flying:3", reference=path, duration_s=DURATION_S)
    else:
        request = SimRequest(gait="bound", profile="paper", controller=controller, duration_s=DURATION_S)
    robot, ctrl, sim, *_ = build(request)
    sim.config = dataclasses.replace(sim.config, compiled_tick=tick == "compiled")
    ticks: list[dict] = []
    sim.observers.append(lambda s, t: ticks.append(readable_tick(s)))
    slog = sim.run()
    A = slog.arrays()
    assert slog.tick_kind == tick
    assert slog.status == "completed" and len(ticks) == len(A["t"]) == round(DURATION_S * 1000)
    assert list(A) == list(ticks[0]), "channels and their order"
    assert any(row["contact"].any() for row in ticks) and any(row["foot_forces"].any() for row in ticks)
    for name, arr in A.items():
        expected = np.array([row[name] for row in ticks])
        assert arr.dtype == expected.dtype and arr.shape == expected.shape, (name, arr.dtype, expected.dtype)
        assert arr.tobytes() == expected.tobytes(), f"{name}: rows differ from the readable values"
