"""Gait mode follows the measured contact: a foot that touches down before its planned stance (too
early for the stride clock to snap to it) stays in stance, with the plan's ground force of that
stance from its planned touch-down on, and the QP's normal-force bound covers the plan's forces."""

import numpy as np
import pytest

SPEED = 3.0


def _tick(src, t, q, v, terms, contact):
    return src.reference(t, q, v, terms, contact)


def _bound_gait_mode(load_robot, solved_gait):
    """Gait mode on the planar pantograph's 3 m/s bound, its terms at the gait's first node."""
    from reference_terms import TickTerms

    from wbc.sources.gait import GaitMode, GaitTable

    robot = load_robot("pantograph", "planar")
    gait = solved_gait("pantograph", "planar", "bound", SPEED, "impulse").gait
    table = GaitTable(robot, gait)
    terms = TickTerms(robot)
    q, v = gait.q[0].copy(), gait.v[0].copy()
    terms.update(q, v)
    return table, GaitMode(robot, [table]), terms, q, v


def test_an_early_touchdown_stays_in_stance_with_the_plans_force_from_its_touchdown(load_robot, solved_gait):
    """The 3 m/s bound's hind pair touches down 0.15 stride before the plan (beyond the 0.12 snap
    window): the pair is in stance from that tick on, its force reference is the plan's force of its
    stance shifted to the measured touch-down (the plan's at its touch-down phase plus the time since),
    and once the stride clock reaches the planned touch-down it follows the clock again, to the
    planned lift-off. Before, the phase machine dropped such a foot to swing on the next tick (zero
    force on a foot on the ground: the 3 m/s least-energy gallop's nose-down pitch ran away)."""
    table, src, terms, q, v = _bound_gait_mode(load_robot, solved_gait)
    hind = [2, 3]
    td, lo = table.touchdown_phase[2], table.liftoff_phase[2]
    early = td - 0.15
    # the precondition: the pair has swung long enough by then for a touch-down to count
    assert (early - lo) % 1.0 > src.min_swing_fraction and 0.15 > src.snap_window
    T, dt = table.period_s, 1e-3
    t = 0.0
    ref = _tick(src, t, q, v, terms, table.sample(0.0)["contact"].copy())
    while True:  # the plan's contacts up to the early touch-down
        t += dt
        if src.phase + dt / T >= early:
            break
        ref = _tick(src, t, q, v, terms, table.sample(src.phase + dt / T)["contact"].copy())
        assert not ref.contact[hind].any()
    t0 = t
    stance_span = (lo - early) % 1.0  # from the early touch-down to the planned lift-off
    checked_own = checked_clock = 0
    while True:
        contact = table.sample(src.phase + dt / T)["contact"].copy()
        on_ground = (src.phase + dt / T - early) % 1.0 < stance_span
        contact[hind] = on_ground
        ref = _tick(src, t, q, v, terms, contact)
        if not on_ground:
            break
        assert ref.contact[hind].all(), (t, src.phase)
        if (src.phase - early) % 1.0 < (td - early) % 1.0:  # before the planned stance: its own clock
            own = table.sample(td + (t - t0) / T)["forces"][hind]
            assert np.allclose(ref.forces_n[hind], own, atol=1e-9), (t, src.phase)
            checked_own += 1
        else:  # inside the planned stance: the stride clock's
            assert np.allclose(ref.forces_n[hind], table.sample(src.phase)["forces"][hind], atol=1e-9)
            checked_clock += 1
        t += dt
    assert checked_own >= int(0.1 * T / dt) and checked_clock >= int(0.2 * T / dt), (checked_own, checked_clock)
    # the pair lifted off at the planned lift-off
    assert not ref.contact[hind].any() and ((src.phase - lo + 0.5) % 1.0 - 0.5) < 2 * dt / T


def test_gait_modes_normal_force_bound_covers_the_gaits_own_forces(load_robot, solved_gait):
    """``gait_force_bound``: a smooth gait (peaks near 1.4 m g) keeps the QP's 3 m g; a plan that
    loads a foot to 4.5 m g gets a bound 10 % above that, and the QP's friction pyramid admits it."""
    from dataclasses import replace

    from wbc.qp import WbcConfig, WholeBodyQP
    from wbc.sources.gait import GAIT_FORCE_HEADROOM, gait_force_bound

    robot = load_robot("pantograph", "planar")
    gait = solved_gait("pantograph", "planar", "bound", SPEED, "impulse").gait
    mg = robot.mass_kg * 9.81
    config = WbcConfig(backend="casadi-vm")
    peak = float(gait.f[..., 2].max()) / mg
    assert peak < 3.0 / (1.0 + GAIT_FORCE_HEADROOM)
    assert gait_force_bound(config, robot, [gait]) == config
    heavy = replace(gait, f=gait.f * (4.5 / peak))
    bounded = gait_force_bound(config, robot, [gait, heavy])
    assert bounded.normal_force_max_fraction_of_weight == pytest.approx(4.5 * (1.0 + GAIT_FORCE_HEADROOM))
    qp = WholeBodyQP(robot, bounded)
    (pyramid,) = [c for c in qp.inequalities if type(c).__name__ == "FrictionPyramid"]
    assert pyramid.f_max == pytest.approx(4.5 * (1.0 + GAIT_FORCE_HEADROOM) * mg)
    assert pyramid.f_max > float(heavy.f[..., 2].max())


def test_a_late_foot_reaches_for_the_ground_at_the_sources_speed_and_under_the_mpc_faster(load_robot, solved_gait):
    """A foot the plan has on the ground that has not touched it reaches 2 cm below the floor at the
    source's reach speed (gait mode's 0.3 m/s); under the MPC (:meth:`MpcSettings.late_reach_m_s`,
    wired by the MPC controller, which also frees a straight run's lateral position) at 1.0 m/s on the
    pantograph's 0.6 m leg, Froude-scaled on others.
    At 0.3 m/s the free-root gallop's second front foot hovered 3-9 mm high for 60 ms and every run fell
    (docs/mpc.md, "The free-root gallop under the MPC, session 10")."""
    import math

    from wbc.sim.run import _mpc_controller
    from wbc.sources.gait import gait_mode_config
    from wbc.sources.predictive import MpcSettings

    table, src, terms, q, v = _bound_gait_mode(load_robot, solved_gait)
    robot = src.robot
    front = [0, 1]
    td = table.touchdown_phase[0]
    T, dt = table.period_s, 1e-3

    def late_reference(source):
        """Ticks on the plan's contacts, the front pair held in the air past its planned touch-down."""
        t, ref = 0.0, None
        while True:
            contact = table.sample(source.phase + dt / T)["contact"].copy()
            contact[front] = False
            ref = _tick(source, t, q, v, terms, contact)
            if table.sample(source.phase)["contact"][0] and (source.phase - td) % 1.0 > 2 * dt / T:
                return ref
            t += dt

    ref = late_reference(src)
    assert src.reach_speed_m_s == 0.3
    assert np.allclose(ref.feet_velocity[front, 2], -0.3)
    assert np.allclose(ref.feet_position_m[front, 2], robot.foot_radius_m - src.reach_m)
    fast = MpcSettings().late_reach_m_s(robot.leg_rest_length_m)
    assert fast == pytest.approx(1.0, abs=1e-3)
    # the MPC controller switches the source to it (and its foot placement), whatever the gait
    src2 = _bound_gait_mode(load_robot, solved_gait)[1]
    _mpc_controller(robot, src2, gait_mode_config())
    assert src2.reach_speed_m_s == pytest.approx(fast) and src2.speed_loop is not None
    # and frees a straight run's lateral position (the path abreast of the trunk; gait mode alone: the
    # world's x axis)
    assert src2.heading.straight_offset_m == MpcSettings().straight_offset_m == 0.0
    assert src.heading.straight_offset_m == math.inf
    src3 = _bound_gait_mode(load_robot, solved_gait)[1]
    src3.reach_late_feet(fast)
    ref = late_reference(src3)
    assert np.allclose(ref.feet_velocity[front, 2], -fast)
    # Froude units: the same fraction of sqrt(g l) on a 0.24 m leg (solo12's)
    assert MpcSettings().late_reach_m_s(0.24) == pytest.approx(fast * math.sqrt(0.24 / 0.6))
    assert MpcSettings(late_reach_froude=None).late_reach_m_s(0.6) is None


def test_a_blended_library_switches_its_contact_schedule_only_at_a_stride_start(load_robot, solved_gait):
    """A library of two gaits whose schedules differ (the 3 m/s bound and its stride started two nodes
    later, labelled 0.5 m/s faster), the set-point ramping across the pair's middle: the contact
    schedule played (the table ``sample`` returns, its stance along the horizon, the sample's
    contacts) is the nearer gait's as each stride starts and stays that one through the stride, while
    the blended values follow the set-point tick by tick."""
    import copy

    from wbc.sources.gait import GaitMode, GaitTable

    table, _, terms, q, v = _bound_gait_mode(load_robot, solved_gait)
    robot = load_robot("pantograph", "planar")
    gait = solved_gait("pantograph", "planar", "bound", SPEED, "impulse").gait
    other = GaitTable(robot, gait.shifted(2))
    other = copy.copy(other)
    other.speed_m_s = table.speed_m_s + 0.5
    T = table.period_s
    ramp_s = 2.3 * T  # the middle (w = 0.5) is passed 1.15 strides in: inside the second stride
    src = GaitMode(robot, [table, other], speed_setpoint=lambda t: table.speed_m_s + 0.5 * min(t / ramp_s, 1.0))
    none = np.zeros(4, dtype=bool)
    played, phases = [], []
    t = 0.0
    while t < 4.0 * T:
        src.reference(t, q, v, terms, none)
        s, tb = src.sample(t)
        played.append(tb)
        phases.append(src.phase)
        np.testing.assert_array_equal(s["contact"], tb.sample(src.phase)["contact"])
        np.testing.assert_array_equal(
            src.samples(t, np.array([src.phase]))[1].stance_along(src.phase, T, 0.02, 3, none),
            tb.stance_along(src.phase, T, 0.02, 3, none),
        )
        t += 0.001
    starts = [0] + [k for k in range(1, len(phases)) if phases[k] < phases[k - 1]]
    for a, b in zip(starts, [*starts[1:], len(phases)], strict=True):
        assert all(tb is played[a] for tb in played[a:b]), "the schedule changed inside a stride"
        w = min(a * 0.001 / ramp_s, 1.0)
        assert played[a] is (table if w < 0.5 else other)
    # the middle is passed inside the second stride: it plays the slower gait's schedule to its end
    mid = int(0.5 * ramp_s / 0.001)
    assert starts[1] < mid < starts[2] and played[mid] is table and played[starts[2]] is other


def test_under_the_mpc_a_touchdown_keeps_the_stride_clock_and_the_other_feets_swing(load_robot, solved_gait):
    """A hind foot of the 3 m/s bound lands 0.05 stride before its planned touch-down (inside gait
    mode's 0.12 snap window). Gait mode alone snaps the stride clock to the planned touch-down, and
    the swinging front feet's targets jump with it (72 mm on that tick); with the window at 0, which
    the MPC controller sets (``MpcSettings.stride_clock_snap_window``), the clock advances by its tick
    and the front feet's targets move by about the gait's travel over a tick (4.8 mm against 3.8),
    while the foot that landed is in stance (an early stance on its own clock). At 5 m/s the snap sent a
    galloping pair's second foot's target 26-68 mm down its descent and the foot landed 0.04-0.2
    stride late (docs/mpc.md, "The free-root gallop at 5 m/s, session 13")."""
    from wbc import WbcError
    from wbc.sim.run import _mpc_controller
    from wbc.sources.gait import gait_mode_config
    from wbc.sources.predictive import MpcSettings

    table, _, terms, q, v = _bound_gait_mode(load_robot, solved_gait)
    T, dt = table.period_s, 1e-3
    foot, others = 2, [0, 1]
    td = table.touchdown_phase[foot]
    early = td - 0.05

    def land_early(source):
        """Ticks on the plan's contacts until ``foot`` touches at ``early``: the phase before and after
        the touch-down's tick, the other pair's targets on the tick before and on it, and whether
        ``foot`` is in stance."""
        t, before = 0.0, None
        while True:
            nxt = source.phase + dt / T
            contact = table.sample(nxt)["contact"].copy()
            landing = nxt >= early
            contact[foot] = landing
            phase = source.phase
            ref = _tick(source, t, q, v, terms, contact)
            if landing:
                return phase, before, source.phase, ref.feet_position_m[others].copy(), bool(ref.contact[foot])
            before = ref.feet_position_m[others].copy()
            t += dt

    assert 0.05 < _bound_gait_mode(load_robot, solved_gait)[1].snap_window
    assert 0.2 < early and not table.sample(early)["contact"][others].any()  # the front pair is in its swing
    # gait mode alone: the clock jumps to the planned touch-down, the front targets with it
    phase, before, after, feet, down = land_early(_bound_gait_mode(load_robot, solved_gait)[1])
    assert after == pytest.approx(td, abs=1e-9) and after - phase > 0.04 and down
    jump = np.abs(feet - before).max()
    # under the MPC: one tick of the clock, the front targets one tick's travel
    src = _bound_gait_mode(load_robot, solved_gait)[1]
    _mpc_controller(load_robot("pantograph", "planar"), src, gait_mode_config())
    assert src.snap_window == MpcSettings().stride_clock_snap_window == 0.0
    phase, before, after, feet, down = land_early(src)
    assert after - phase == pytest.approx(dt / T, abs=1e-9) and down
    step = np.abs(feet - before).max()
    a, b = table.sample(phase - dt / T), table.sample(phase)  # the gait's own travel over a tick
    travel = max(
        np.abs(b["feet_rel"][others, :2] - a["feet_rel"][others, :2]).max(),
        np.abs(b["feet_z"][others] - a["feet_z"][others]).max(),
    )
    assert step < 3.0 * max(travel, 1e-4) and jump > 10.0 * step, (jump, step, travel)
    with pytest.raises(WbcError, match="0 <= window < 0.5"):
        src.snap_stride_clock_within(0.5)
