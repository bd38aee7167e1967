"""The floor under gait mode's swing feet (:class:`wbc.ground.SwingClearance`): its rate and curvature
are its value's derivatives, and over a stride every swing target stays on or above it, the gait's
own swing kept where that is higher."""

import numpy as np
import pytest

SPEED = 3.0


def test_the_floors_rate_and_curvature_are_the_derivatives_of_its_height():
    from wbc.ground import SwingClearance

    rule = SwingClearance.for_leg(0.6)
    swing_s = 0.19
    u = np.linspace(0.0, 1.0, 4001)
    h, dh, ddh = np.array([rule.floor(x, swing_s) for x in u]).T
    dt = swing_s * (u[1] - u[0])
    # central differences of the value against the rate, of the rate against the curvature
    assert np.abs(np.gradient(h, dt) - dh)[2:-2].max() < 1e-3 * np.abs(dh).max()
    assert np.abs(np.gradient(dh, dt) - ddh)[2:-2].max() < 2e-2 * np.abs(ddh).max()
    # on the ground at lift-off and touch-down, at rest there; at its height between the ramps
    assert h[0] == 0.0 and h[-1] == 0.0 and dh[0] == 0.0 and dh[-1] == 0.0
    plateau = (u >= rule.rise) & (u <= 1.0 - rule.fall)
    assert h[plateau] == pytest.approx(0.06) and h.max() == pytest.approx(0.06)


def test_swing_targets_stay_on_or_above_the_floor_and_keep_the_gaits_swing_where_higher(load_robot, solved_gait):
    """The planar pantograph's 3 m/s bound played over a stride with the plan's contacts: every target of
    a foot in the plan's swing is the larger of the gait's own height and the floor (the foot radius
    plus :meth:`SwingClearance.floor` at the swing's progress); a 3 cm floor lifts the swing's ends and
    leaves its middle to the gait."""
    from reference_terms import TickTerms

    from wbc.ground import SwingClearance
    from wbc.sources.gait import GaitMode, GaitTable

    robot = load_robot("pantograph", "planar")
    gait = solved_gait("pantograph", "planar", "bound", SPEED, "impulse").gait
    table = GaitTable(robot, gait)
    terms = TickTerms(robot)
    q, v = gait.q[0].copy(), gait.v[0].copy()
    terms.update(q, v)
    rule = SwingClearance(height_m=0.03)  # below the gait's own apex, so that both sides of the max are seen
    plain, lifted = GaitMode(robot, [table]), GaitMode(robot, [table], swing_clearance=rule)
    T, dt, r = table.period_s, 1e-3, robot.foot_radius_m
    raised = kept = 0
    for k in range(int(1.5 * T / dt)):
        t = k * dt
        contact = table.sample(t / T)["contact"].copy()
        a = plain.reference(t, q, v, terms, contact).feet_position_m[:, 2].copy()
        b = lifted.reference(t, q, v, terms, contact).feet_position_m[:, 2]
        assert lifted.phase == pytest.approx(plain.phase, abs=1e-12)
        swing = ~contact & ~table.sample(lifted.phase)["contact"]
        for i in range(len(contact)):
            if not swing[i]:
                assert b[i] == a[i]
                continue
            td, length, done = lifted._swing_progress(i, table)
            floor = r + rule.floor(min(done / length, 1.0), length * T)[0]
            assert b[i] == pytest.approx(max(a[i], floor), abs=1e-12)
            raised += floor > a[i] + 1e-3
            kept += a[i] > floor + 1e-3
    assert raised > 0.1 * T / dt and kept > 0, (raised, kept)


def test_the_ground_relative_wrapper_switches_the_floor_on_for_gait_mode(load_robot, solved_gait):
    from wbc.sources.gait import GaitMode, GaitTable
    from wbc.sources.ground_relative import GroundRelative

    robot = load_robot("pantograph", "planar")
    gait = solved_gait("pantograph", "planar", "bound", SPEED, "impulse").gait
    src = GaitMode(robot, [GaitTable(robot, gait)])
    assert src.swing_clearance is None
    GroundRelative(robot, src)
    assert src.swing_clearance.height_m == pytest.approx(0.1 * robot.leg_rest_length_m)
