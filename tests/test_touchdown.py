"""Ground-speed matching at touch-down (``wbc.sources.gait.TouchdownRule``): a swing foot's target
comes to rest over the ground at the planned touch-down whatever the trunk's speed, and its velocity
target is the derivative of its position target."""

import numpy as np
import pytest

SPEED = 3.0


def test_the_quintic_meets_its_ends_and_its_velocity_and_acceleration_are_its_derivatives():
    from wbc.sources.gait import hermite

    rng = np.random.default_rng(0)
    p0, v0, p1, v1, a0, a1 = rng.normal(size=(6, 3))
    a0, a1 = 30 * a0, 30 * a1
    w = 0.07
    p, v, a = hermite(0.0, w, p0, v0, p1, v1, a0, a1)
    assert np.allclose(p, p0, atol=1e-15) and np.allclose(v, v0, atol=1e-13) and np.allclose(a, a0, atol=1e-10)
    p, v, a = hermite(1.0, w, p0, v0, p1, v1, a0, a1)
    assert np.allclose(p, p1, atol=1e-13) and np.allclose(v, v1, atol=1e-11) and np.allclose(a, a1, atol=1e-9)
    h = 1e-6
    for u in (0.1, 0.5, 0.93):
        pa, va, _ = hermite(u - h, w, p0, v0, p1, v1, a0, a1)
        pb, vb, _ = hermite(u + h, w, p0, v0, p1, v1, a0, a1)
        _, v, a = hermite(u, w, p0, v0, p1, v1, a0, a1)
        assert np.allclose((pb - pa) / (2 * h * w), v, rtol=1e-7, atol=1e-7)
        assert np.allclose((vb - va) / (2 * h * w), a, rtol=1e-6, atol=1e-5)


def _mode(load_robot, solved_gait, speed_loop):
    from reference_terms import TickTerms

    from wbc.sources.gait import GaitMode, GaitTable, TouchdownRule

    robot = load_robot("pantograph", "planar")
    gait = solved_gait("pantograph", "planar", "bound", SPEED, "impulse").gait
    table = GaitTable(robot, gait)
    src = GaitMode(robot, [table], speed_loop=speed_loop, touchdown=TouchdownRule())
    return robot, gait, table, src, TickTerms(robot)


def _reference_at(src, table, terms, q, v, phase):
    """The reference after a first tick at phase 0 and a second one at ``phase`` (the same state)."""
    terms.update(q, v)
    src.reset(0.0, q, v)
    src.phase = 0.0
    contact = table.contact[0].copy()
    src.reference(0.0, q, v, terms, contact)
    return src.reference(phase * table.period_s, q, v, terms, contact & table.contact[0])


@pytest.mark.parametrize("with_loop", [False, True])
def test_a_swing_foot_is_at_rest_over_the_ground_at_its_planned_touchdown(load_robot, solved_gait, with_loop):
    """Trunk 0.7 m/s faster than the gait: just before a swing foot's planned touch-down its
    velocity target is zero fore-aft (to 1e-9 m/s) and the landing speed down, its height the
    ground's."""
    from wbc.sources.gait import SpeedLoop, TouchdownRule

    loop = SpeedLoop(kp_s=0.4, ki=0.0) if with_loop else None
    robot, gait, table, src, terms = _mode(load_robot, solved_gait, loop)
    q, v = gait.q[0].copy(), gait.v[0].copy()
    v[0] += 0.7
    swing = [i for i in range(len(robot.feet)) if not table.contact[0, i]]
    assert swing
    i = min(swing, key=lambda j: table.touchdown_phase[j] % 1.0)
    td = table.touchdown_phase[i] % 1.0
    ref = _reference_at(src, table, terms, q, v, td - 1e-11)
    assert not ref.contact[i]
    assert ref.feet_velocity[i, 0] == pytest.approx(0.0, abs=1e-9)
    assert ref.feet_velocity[i, 2] == pytest.approx(-TouchdownRule().landing_speed_m_s, abs=1e-9)
    # fore-aft the foot decelerates at a constant rate over the window: it lands behind the
    # gait's foothold (the trunk runs faster than the gait: it must lose speed over the ground)
    s = table.sample(td)
    offset = src.foot_offset_m if with_loop else 0.0
    assert abs(offset) > 0.1 or not with_loop
    assert ref.feet_position_m[i, 0] < terms.trunk_position[0] + s["feet_rel"][i, 0] + offset - 0.01
    assert ref.feet_position_m[i, 2] == pytest.approx(s["feet_z"][i], abs=1e-9)
    # without the rule the gait's swing lands the foot at the trunk's excess speed and faster
    src.touchdown = None
    plain = _reference_at(src, table, terms, q, v, td - 1e-11)
    assert abs(plain.feet_velocity[i, 0]) > 0.5


def _world_targets(src, table, terms, q0, v, phase, i):
    """Foot ``i``'s targets at ``phase`` and 10 us either side, the trunk carried at its velocity."""
    h = 1e-5 / table.period_s
    out = []
    for d in (-h, 0.0, h):
        q = q0.copy()
        q[0] += v[0] * d * table.period_s
        ref = _reference_at(src, table, terms, q, v, phase + d)
        out.append((ref.feet_position_m[i].copy(), ref.feet_velocity[i].copy(), ref.feet_acceleration[i].copy()))
    (pa, va, _), (_, vm, am), (pb, vb, _) = out
    dt = h * table.period_s
    # what the finite differences say the velocity and acceleration are, less what the targets say
    return (pb - pa) / (2 * dt) - vm, (vb - va) / (2 * dt) - am


def _first_swing(robot, table):
    """The foot swinging at phase 0 that touches down first: ``(foot, touch-down phase, swing length)``."""
    swing = [i for i in range(len(robot.feet)) if not table.contact[0, i]]
    i = min(swing, key=lambda j: table.touchdown_phase[j] % 1.0)
    td = table.touchdown_phase[i] % 1.0
    return i, td, (td - table.liftoff_phase[i]) % 1.0


@pytest.mark.parametrize("left", [0.5, 0.2, 0.08])
def test_the_touchdown_correction_has_the_velocity_and_acceleration_of_its_position(load_robot, solved_gait, left):
    """``left`` of the swing before its planned touch-down, the trunk moving at its measured
    velocity: the rule adds to the gait's targets a correction whose velocity and acceleration are
    the time derivatives of its position (the gait's own targets, interpolated node by node, are not
    exactly: the rule leaves their mismatch as it was), finite differences over 10 us."""
    robot, gait, table, src, terms = _mode(load_robot, solved_gait, None)
    q0, v = gait.q[0].copy(), gait.v[0].copy()
    v[0] += 0.4
    i, td, span = _first_swing(robot, table)
    phase = td - left * span
    assert left * span > 1.0 / table.N, "before the gait's last swing node"
    with_rule = _world_targets(src, table, terms, q0, v, phase, i)
    rule, src.touchdown = src.touchdown, None
    plain = _world_targets(src, table, terms, q0, v, phase, i)
    src.touchdown = rule
    assert np.allclose(with_rule[0], plain[0], atol=1e-6)
    assert np.allclose(with_rule[1], plain[1], atol=2e-3)


def test_in_the_gaits_last_swing_node_the_targets_are_one_trajectory(load_robot, solved_gait):
    """Within the node before the touch-down (the gait carried on at its velocity plus the
    correction) the velocity target is the derivative of the position target."""
    robot, gait, table, src, terms = _mode(load_robot, solved_gait, None)
    q0, v = gait.q[0].copy(), gait.v[0].copy()
    v[0] += 0.4
    i, td, _ = _first_swing(robot, table)
    dv, _ = _world_targets(src, table, terms, q0, v, td - 0.5 / table.N, i)
    assert np.allclose(dv, 0.0, atol=1e-6)


def test_the_targets_are_the_gaits_until_the_window_and_continuous_into_it(load_robot, solved_gait):
    """Just before the window the targets are the gait's; across its start they move by less than
    a micrometre per microsecond of phase."""
    robot, gait, table, src, terms = _mode(load_robot, solved_gait, None)
    q, v = gait.q[0].copy(), gait.v[0].copy()
    v[0] += 0.7
    i, td, span = _first_swing(robot, table)
    start = td - src.touchdown.window * span
    eps = 1e-6 / table.period_s  # 1 us
    before = _reference_at(src, table, terms, q, v, start - eps).feet_position_m[i].copy()
    after = _reference_at(src, table, terms, q, v, start + eps).feet_position_m[i].copy()
    rule, src.touchdown = src.touchdown, None
    plain = _reference_at(src, table, terms, q, v, start - eps).feet_position_m[i].copy()
    src.touchdown = rule
    assert np.allclose(before, plain, atol=1e-12)
    assert np.allclose(after, before, atol=2e-5)
