"""How template mode realises massless template legs on a robot with real legs and actuators."""

import math
from dataclasses import replace

import numpy as np
import pytest

from ocp.templates.controller import LIFTOFF, LegMeasurement, MeasuredState, PhaseEvent, TemplateController
from robots.hydraulics import lag_step


@pytest.fixture(scope="module")
def bound_mode(load_robot):
    from ocp.templates.robot import template_for_robot
    from wbc.sources.template import TemplateMode

    robot = load_robot("pantograph", "planar")
    template = template_for_robot("bound", robot, "tuned")
    return robot, TemplateMode(robot, template, lambda t: 0.0)


def test_lag_compensated_spring_is_delivered_through_the_force_lag(bound_mode):
    """A stance leg compressing and extending like a spring-mass: the cylinders' first-order lag
    delivers the command late. Commanding the spring one lag ahead (template mode's compensation)
    delivers the template's spring; the raw command delivers a spring with negative damping, whose
    work over the stance is positive (it pumps energy into the bounce)."""
    robot, mode = bound_mode
    tau = robot.actuation.force_lag_s
    assert tau > 0.0
    leg = mode.model.legs[0]
    k, c_lag = leg.stiffness_n_per_m, mode._lag_damping[0]
    assert c_lag == pytest.approx(k * tau)
    dt, ts, amp = 2.5e-4, 0.08, 0.04
    t = np.arange(0.0, ts, dt)
    w = math.pi / ts
    dl = -amp * np.sin(w * t)  # l - l0 (compression)
    rate = -amp * w * np.cos(w * t)
    want = -k * dl
    delivered = {}
    for name, cmd in (("raw", want), ("compensated", want - c_lag * rate)):
        f = np.zeros_like(t)
        for i in range(1, t.size):
            f[i] = lag_step(f[i - 1], cmd[i - 1], dt, tau)
        delivered[name] = f
    err = {n: np.abs(f - want)[t > 3 * tau].max() for n, f in delivered.items()}
    assert err["compensated"] < 0.25 * err["raw"], err
    # work of the delivered force on the leg over the stance (the ideal spring does none)
    work = {n: float(np.sum(f * rate) * dt) for n, f in delivered.items()}
    assert work["raw"] > 0.5 * abs(work["compensated"]) and work["raw"] > 1.0, work


def _swing_angles(model, t_lo=1.0, steps=400):
    ctl = TemplateController(model)
    legs = [LegMeasurement(contact=True, length_m=0.6, angle_body_rad=-0.35) for _ in model.legs]
    meas = MeasuredState(t_lo - 0.08, 0.0, 0.64, 0.0, 4.0, 0.0, 0.0, legs=legs)
    ctl.reset(meas)  # an 80 ms stance ends at t_lo
    meas.t = t_lo
    for lm in legs:
        lm.contact = False
    ctl.update(meas, [PhaseEvent(t_lo, 0, LIFTOFF), PhaseEvent(t_lo, 1, LIFTOFF)], 4.0)
    out = []
    air = ctl.mem.legs[0].air_last
    for k in range(steps):
        meas.t = t_lo + k * 1e-3
        cmds = ctl.update(meas, [], 4.0)
        out.append(cmds[0].angle_body_rad)
    a_td = cmds[0].touchdown_angle_world_rad + meas.pitch
    return np.array(out), a_td, air, ctl.mem.groups[0].ts


def test_swing_speed_limit_lengthens_the_swing_within_the_flight(load_robot):
    """With a foot-speed limit the swing angle's rate stays within it (l0 times the angle rate),
    and the swing still ends at the touch-down angle, by ``swing_fraction`` of the air time."""
    from ocp.templates.robot import template_for_robot

    robot = load_robot("pantograph", "planar")
    free = template_for_robot("bound", robot, "tuned")
    limit = 3.0
    slow = replace(free, control=replace(free.control, max_swing_foot_speed_m_s=limit))
    a_free, a_td, air, ts = _swing_angles(free)
    a_slow, a_td2, _, _ = _swing_angles(slow)
    assert a_td == pytest.approx(a_td2)
    l0 = free.legs[0].rest_length_m
    peak_free = np.abs(np.diff(a_free)).max() / 1e-3 * l0
    peak_slow = np.abs(np.diff(a_slow)).max() / 1e-3 * l0
    assert peak_free > limit  # the template's own swing (one stance time) is faster than the limit
    assert peak_slow <= limit * 1.01
    t_end = free.control.swing_fraction * air
    assert 1.5 * abs(a_td - (-0.35)) * l0 / limit < t_end  # the limit is reachable within the flight
    assert a_slow[int(t_end / 1e-3) + 1] == pytest.approx(a_td, abs=1e-9)
    assert a_free[int(ts / 1e-3) + 1] == pytest.approx(a_td, abs=1e-9)


def test_posture_leaves_stance_legs_to_the_contact_and_forces(load_robot):
    from reference_terms import TickTerms

    from wbc.layout import Layout
    from wbc.reference import WbcReference
    from wbc.tasks import PostureTask

    robot = load_robot("pantograph", "planar")
    terms = TickTerms(robot).update(robot.q_standing, np.zeros(robot.nv))
    nr = robot.state_map.n_root_v
    layout = Layout(robot.nv, 4, robot.nu)
    task = PostureTask(layout, nr, weight=0.1, stance_weight=0.0, foot_joints=robot.foot_joint_mask())
    ref = WbcReference(contact=np.array([True, True, False, False]))
    ref.joint_positions = robot.q_standing[robot.state_map.n_root_q :].copy()
    rows = task.evaluate(terms, ref)  # the task's symbolic rows at this tick
    J = terms.J_feet[:, :, nr:]
    front = np.abs(J[:2]).max(axis=(0, 1)) > 0
    assert front.sum() == 4 and np.all(rows.w[front] == 0.0) and np.all(rows.w[~front] == 0.1)


def test_flying_start_puts_the_legs_where_the_orbit_controller_commands_them(load_robot):
    """A flying start from the template's periodic orbit: the trunk at the section state, each foot
    at the commanded length and world angle from its hip (a front pair about to land at its
    touch-down angle), and the centre of mass at the section height."""
    import pinocchio as pin

    from ocp.templates.periodic import find_orbit
    from ocp.templates.robot import template_for_robot
    from wbc.sources.template import flying_start

    robot = load_robot("pantograph", "planar")
    template = template_for_robot("bound", robot, "tuned")
    orbit = find_orbit(template, 3.0)
    q, v = flying_start(robot, template, 3.0, orbit)
    z0, pitch0, vx0, _ = (float(c) for c in orbit.section_state)
    ctl = TemplateController(template)
    ctl.restore(orbit.memory)
    legs = [LegMeasurement() for _ in template.legs]
    cmds = ctl.update(MeasuredState(0.0, 0.0, z0, pitch0, vx0, 0.0, 0.0, legs=legs), [], 3.0)
    model, data = robot.model, robot.model.createData()
    com = pin.centerOfMass(model, data, q)
    assert q[2] == pytest.approx(pitch0) and com[2] == pytest.approx(z0 + robot.foot_radius_m, abs=1e-9)
    pin.framesForwardKinematics(model, data, q)
    for i, (foot, hip) in enumerate(zip(robot.feet, robot.hip_frames, strict=True)):
        d = data.oMf[model.getFrameId(foot)].translation - data.oMf[model.getFrameId(hip)].translation
        c = cmds[0 if i < 2 else 1]
        assert math.hypot(d[0], d[2]) == pytest.approx(c.length_m, abs=1e-5)
        assert math.atan2(d[0], -d[2]) == pytest.approx(c.angle_body_rad - pitch0, abs=1e-5)


def test_speed_integral_anti_windup_bounds_the_foot_offset():
    """A bound that cannot reach its set-point (the body does not advance): without a bound the
    integral's share of the foot offset grows every stride; the tuned bound's ``max_speed_integral``
    holds it at the bound, so the touch-down angle settles."""
    from ocp.templates.controller import TOUCHDOWN
    from ocp.templates.models import build

    tuned = build("bound", "tuned")
    cap = tuned.control.max_speed_integral
    assert cap is not None
    unbounded = replace(tuned, control=replace(tuned.control, max_speed_integral=None))
    ki = tuned.control.gains.speed_ki
    share = {}
    for name, model in (("tuned", tuned), ("unbounded", unbounded)):
        ctl = TemplateController(model)
        legs = [LegMeasurement(contact=False, length_m=0.6) for _ in model.legs]
        meas = MeasuredState(0.0, 0.0, 0.64, 0.0, 1.0, 0.0, 0.0, legs=legs)
        ctl.reset(meas)
        t, angles = 0.0, []
        for _ in range(60):  # strides of 0.3 s in which the body stays at x = 0 (set-point 5 m/s)
            for leg in (0, 1):
                t += 0.075
                meas.t = t
                ctl.update(meas, [PhaseEvent(t, leg, TOUCHDOWN)], 5.0)
                t += 0.075
                meas.t = t
                cmds = ctl.update(meas, [PhaseEvent(t, leg, LIFTOFF)], 5.0)
            angles.append(cmds[0].touchdown_angle_world_rad)
        share[name] = ki * ctl.mem.groups[0].sum_v
        if name == "tuned":
            assert angles[-1] == pytest.approx(angles[-10])
    assert share["tuned"] == pytest.approx(-cap)
    assert share["unbounded"] < -3 * cap


def test_stance_contacts_bridge_force_gaps_but_swing_contacts_do_not(load_robot):
    """A stance foot whose contact force flickers keeps its contact through gaps up to
    ``contact_hold_s``; a longer gap, or a foot of a swinging leg, shows as measured."""
    from ocp.templates.robot import template_for_robot
    from wbc.sources.template import TemplateMode

    robot = load_robot("pantograph", "planar")
    mode = TemplateMode(robot, template_for_robot("bound", robot, "tuned"), lambda t: 0.0, contact_hold_s=0.0035)
    mode.in_stance = [True, False]  # front pair in stance, hind pair swinging
    down = np.array([True, True, True, True])
    gap = np.array([False, True, False, True])  # FL and HL lose their force
    assert np.array_equal(mode._hold_contacts(0.0, down), down)
    seen = [mode._hold_contacts(k * 1e-3, gap) for k in range(1, 6)]
    assert [s[0] for s in seen] == [True, True, True, False, False]  # FL held 3 ms, then released
    assert not any(s[2] for s in seen)  # HL swings: no hold
    assert all(s[1] and s[3] for s in seen)


def test_without_rails_template_mode_works_in_the_trunks_heading_frame(load_robot):
    """Without rails the template's sagittal plane is the vertical plane through the trunk's x axis
    (the legs move their feet only in it): turning the whole robot by a yaw angle about the vertical
    leaves every template measurement unchanged and turns the reference forces and the feet's
    targets about their hips with it. In world axes instead, a yawed trunk's legs were asked for
    forces and footholds out of their plane, and yaw ran away (falls at 5 s with 0.002 m/s noise)."""
    import pinocchio as pin
    from reference_terms import TickTerms

    from ocp.templates.robot import template_for_robot
    from wbc.sources.template import TemplateMode

    robot = load_robot("pantograph", "free")
    template = template_for_robot("bound", robot, "tuned")
    rng = np.random.default_rng(4)
    q = robot.q_standing.copy()
    q[7:] += rng.normal(scale=0.05, size=q.size - 7)
    v = rng.normal(scale=0.3, size=robot.nv)  # trunk-frame velocities: a yaw of the world leaves them
    contact = np.array([True, True, False, False])  # front pair down, hind pair swinging
    runs = []
    for yaw in (0.0, 0.7):
        Rz = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
        qy = q.copy()
        qy[:3] = Rz @ q[:3]
        qy[3:7] = pin.Quaternion(Rz @ pin.rpy.rpyToMatrix(0.0, 0.1, 0.0)).coeffs()
        terms = TickTerms(robot)
        terms.update(qy, v)
        mode = TemplateMode(robot, template, lambda t: 2.0)
        mode.reference(0.0, qy, v, terms, contact)
        ref = mode.reference(0.05, qy, v, terms, contact)
        m = mode.meas
        state = [m.x, m.z, m.pitch, m.vx, m.vz, m.pitch_rate]
        legs = [(lm.length_m, lm.length_rate_m_s, lm.angle_body_rad, lm.angle_rate_rad_s) for lm in m.legs]
        runs.append((Rz, state, legs, ref.forces_n.copy(), ref.feet_position_m - mode._hip_p))
    (_, s0, l0, f0, d0), (Rz, s1, l1, f1, d1) = runs
    assert np.allclose(s0, s1, atol=1e-12) and np.allclose(l0, l1, atol=1e-12)
    assert np.abs(f0[:2]).max() > 10.0, "the front pair carries template forces"
    assert np.allclose(f1, f0 @ Rz.T, atol=1e-9)
    assert np.allclose(d1, d0 @ Rz.T, atol=1e-12)


def _overrun(rate0, room, arrest, max_m_s2=400.0, kd=40.0, dt=1e-5):
    """Largest extension beyond the lift-off length of a foot leaving at ``rate0`` along its leg,
    braked by the swing task's damping ``kd * rate`` and (with ``arrest``) the extension arrest."""
    from wbc.sources.template import extension_arrest

    x, v, x_max = 0.0, rate0, 0.0
    for _ in range(int(0.2 / dt)):  # 0.2 s: the damping alone leaves v ~ rate0 * exp(-8)
        if v <= 0.0:
            break
        a = kd * v + (extension_arrest(v, room - x, max_m_s2, kd) if arrest else 0.0)
        v -= a * dt
        x += v * dt
        x_max = max(x_max, x)
    return x_max


@pytest.mark.parametrize("rate0, room", [(2.5, 0.034), (3.0, 0.05), (1.5, 0.01)])
def test_extension_arrest_stops_a_lengthening_swing_foot_at_the_leg_limit(rate0, room):
    """A foot that lifts off lengthening at 1.5-3 m/s (a hind foot far behind its hip at speed)
    overruns its leg's maximum length under the swing task's damping alone (the run-on is about
    rate / kd); with the arrest's constant deceleration on top it stops within the room left."""
    assert _overrun(rate0, room, arrest=False) > room
    assert _overrun(rate0, room, arrest=True) <= room + 1e-4


def test_extension_arrest_leaves_slow_feet_to_the_swing_task():
    """When the damping alone stops the foot well within its room, the arrest asks for nothing;
    a foot moving towards its hip is never braked by it."""
    from wbc.sources.template import extension_arrest

    assert extension_arrest(0.3, 0.08, 400.0, 40.0) == 0.0  # 0.3^2 / 0.16 < 40 * 0.3
    assert _overrun(0.3, 0.08, arrest=True) == pytest.approx(_overrun(0.3, 0.08, arrest=False))
    assert extension_arrest(-2.0, 0.0, 400.0, 40.0) == 0.0
    assert extension_arrest(3.0, -0.01, 400.0, 40.0) == pytest.approx(400.0 - 120.0)  # past the limit: the cap


def test_template_mode_brakes_only_lengthening_swing_feet_along_their_legs(load_robot):
    """The tuned gallop's template mode gives a swinging foot that moves away from its hip the
    arrest deceleration along the leg, towards the hip; stance feet and feet moving in get none.
    The tuned bound has no arrest."""
    from types import SimpleNamespace

    from ocp.templates.robot import template_for_robot
    from wbc.sources.template import TemplateMode, extension_arrest

    robot = load_robot("pantograph", "planar")
    bound = TemplateMode(robot, template_for_robot("bound", robot, "tuned"), lambda t: 0.0)
    assert bound.arrest_max_m_s2 is None
    mode = TemplateMode(robot, template_for_robot("gallop", robot, "tuned"), lambda t: 0.0)
    order = [mode.leg_names.index(n) for n in ("FL", "FR", "HL", "HR")]  # robot foot -> template leg
    hl = order[2]
    mode.in_stance = [j != hl and j != order[3] for j in range(4)]  # HL and HR swing
    u = np.array([math.sin(-0.5), 0.0, -math.cos(-0.5)])  # a hind leg far behind its hip
    l_max = mode._foot_max_length[2]  # where the arrest stops HL's foot
    assert l_max > mode.model.legs[hl].max_length_m
    p = np.tile(0.6 * u, (4, 1))
    p[2] = (l_max - 0.02) * u
    v = np.tile(3.0 * u, (4, 1))
    v[3] = -1.0 * u  # HR shortens
    ref = SimpleNamespace(feet_acceleration=np.ones((4, 3)))
    mode._foot_rel_p[:], mode._foot_rel_v[:] = p, v  # feet relative to their hips, as _measure leaves them
    mode._arrest(ref)
    a = extension_arrest(3.0, 0.02, mode.arrest_max_m_s2, mode.swing_kd_1_s)
    assert a > 0.0
    assert ref.feet_acceleration[2] == pytest.approx(-a * u)
    assert np.all(ref.feet_acceleration[[0, 1, 3]] == 0.0)  # FL, FR in stance; HR shortening


def test_robot_pitch_damping_acts_in_template_mode_only(load_robot):
    """The tuned gallop's ``robot_pitch_kd`` is added to the differential thrust's pitch-rate gain
    in template mode, not in the template: on the robot a nose-down pitch rate in a front stance
    raises the front legs' thrust by ``kd * rate / n`` (a nose-up couple, against the rate)."""
    from ocp.templates.robot import template_for_robot
    from wbc.sources.template import TemplateMode

    robot = load_robot("pantograph", "planar")
    template = template_for_robot("gallop", robot, "tuned")
    extra = template.control.robot_pitch_kd
    assert extra > 0.0
    mode = TemplateMode(robot, template, lambda t: 0.0)
    assert mode.model.control.gains.pitch_kd == pytest.approx(template.control.gains.pitch_kd + extra)
    thrust = {}
    for name, model in (("template", template), ("robot", mode.model)):
        ctl = TemplateController(model)
        legs = [LegMeasurement(contact=True, length_m=0.58) for _ in model.legs]
        for rate in (0.0, 2.0):
            meas = MeasuredState(0.0, 0.0, 0.6, 0.0, 3.0, 0.0, rate, legs=legs)
            ctl.reset(meas)
            thrust[name, rate] = ctl.update(meas, [], 3.0)[0].thrust_n  # FR, a front leg
    n_front = 2
    assert thrust["template", 2.0] - thrust["template", 0.0] == pytest.approx(
        template.control.gains.pitch_kd * 2.0 / n_front
    )
    assert thrust["robot", 2.0] - thrust["robot", 0.0] == pytest.approx(
        (template.control.gains.pitch_kd + extra) * 2.0 / n_front
    )
