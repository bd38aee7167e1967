"""The heading frame of a steered run (:mod:`wbc.sources.heading`): closed-form cases of its maths."""

import math

import numpy as np
import pytest

from wbc import WbcError
from wbc.sources.heading import (
    HeadingFrame,
    Steering,
    bank_angle,
    banked_matrix,
    predict_path,
    rotate,
    steered_offsets,
    turn,
    unwrap_near,
    yaw_matrix,
)


def test_rotation_of_a_trajectory_is_the_yaw_matrix_and_keeps_lengths_and_heights():
    rng = np.random.default_rng(3)
    psi = rng.uniform(-4.0, 4.0, size=7)
    vectors = rng.normal(size=(7, 4, 3))  # (steps, feet, xyz), one yaw per step
    out = rotate(psi, vectors)
    for k in range(7):
        np.testing.assert_allclose(out[k], vectors[k] @ yaw_matrix(psi[k]).T, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), np.linalg.norm(vectors, axis=-1), atol=1e-13)
    np.testing.assert_array_equal(out[..., 2], vectors[..., 2])
    R = yaw_matrix(0.3)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(R @ [1.0, 0.0, 0.0], [math.cos(0.3), math.sin(0.3), 0.0])  # x turns left
    np.testing.assert_array_equal(rotate(0.0, vectors), vectors)  # no steering: the world's frame, exactly


@pytest.mark.parametrize("yaw_rate, speed, lateral", [(0.5, 3.0, 0.0), (-0.8, 2.0, 0.3), (1.5, 0.5, -0.2)])
def test_a_constant_yaw_rate_gives_a_circle_of_radius_v_over_w(yaw_rate, speed, lateral):
    """Forward ``v`` and lateral ``VY`` at a constant ``W``: the path is a circle of radius
    ``sqrt(v^2 + VY^2) / |W|`` about ``c0 + R(psi0) (-VY, v) / W``, its yaw ``psi0 + W t``, whatever
    the step (exact arcs)."""
    s = Steering(yaw_rate_rad_s=yaw_rate, lateral_speed_m_s=lateral)
    c0, psi0, dt = np.array([1.0, -2.0, 0.0]), 0.7, 0.05
    path = predict_path(s, 0.0, psi0, c0, dt, 200, speed)
    centre = c0 + rotate(psi0, np.array([-lateral, speed, 0.0])) / yaw_rate
    radius = math.hypot(speed, lateral) / abs(yaw_rate)
    np.testing.assert_allclose(np.linalg.norm(path.origin_m - centre, axis=1), radius, rtol=1e-12)
    np.testing.assert_allclose(path.yaw_rad, psi0 + yaw_rate * dt * np.arange(201), atol=1e-12)
    np.testing.assert_array_equal(path.yaw_rate_rad_s, yaw_rate)
    # a quarter turn at W takes (pi / 2) / W and ends a radius further along and across
    q = predict_path(s, 0.0, 0.0, np.zeros(3), math.pi / 2 / abs(yaw_rate) / 100, 100, speed, 0.0)
    r = speed / yaw_rate  # to the left of the start for a left turn, to the right for a right one
    np.testing.assert_allclose(q.origin_m[-1], [abs(r), r, 0.0], atol=1e-12)


def test_no_yaw_rate_is_a_straight_line_and_the_command_starts_at_its_time():
    s = Steering(yaw_rate_rad_s=0.5, start_s=1.0)
    path = predict_path(s, 0.0, 0.0, np.zeros(3), 0.1, 20, 3.0)
    assert path.yaw_rad[10] == 0.0 and path.yaw_rad[20] == pytest.approx(0.5)
    np.testing.assert_allclose(path.origin_m[:11, 1], 0.0, atol=1e-15)
    np.testing.assert_allclose(path.origin_m[:11, 0], 0.3 * np.arange(11), atol=1e-13)


def test_a_trunk_on_the_circle_stays_on_the_path_and_its_reference_turns_with_it():
    """The trunk driven along the commanded circle (yawed with it): the frame's yaw is the command's,
    the trunk stays abreast (offset 0), and the reference of a straight run at v becomes the turn's:
    velocity along the heading, yaw rate W, centripetal acceleration v W towards the centre."""
    W, v, dt = 0.5, 3.0, 0.001
    frame = HeadingFrame(Steering(yaw_rate_rad_s=W))
    for k in range(3001):
        t = k * dt
        psi = W * t
        p = np.array([math.sin(psi), 1.0 - math.cos(psi), 0.0]) * v / W + [0.0, 0.0, 0.6]
        frame.update(t, p, psi)
    assert frame.yaw_rad == pytest.approx(1.5, abs=1e-9)
    assert frame.lateral_offset_m(p) == pytest.approx(0.0, abs=1e-6)
    ref = frame.trunk_reference(np.array([0.0, 0.0, 0.6]), np.eye(3), np.array([v, 0, 0, 0, 0, 0.0]), np.zeros(6), p)
    np.testing.assert_allclose(ref.position_m, p, atol=1e-6)
    np.testing.assert_allclose(ref.rotation, yaw_matrix(1.5), atol=1e-9)
    np.testing.assert_allclose(ref.velocity, [v * math.cos(1.5), v * math.sin(1.5), 0, 0, 0, W], atol=1e-9)
    centre = np.array([0.0, v / W, 0.6])
    inward = (centre - p) / np.linalg.norm(centre - p)
    np.testing.assert_allclose(ref.acceleration[:3], v * W * inward, atol=1e-6)


def test_the_frame_waits_for_a_trunk_that_does_not_turn_and_drags_the_path_along():
    frame = HeadingFrame(Steering(yaw_rate_rad_s=1.0), max_yaw_lead_rad=0.05, max_offset_m=0.05)
    for k in range(1001):
        frame.update(k * 0.001, np.array([3.0 * k * 0.001, 0.0, 0.6]), 0.0)  # straight on, not turning
    assert frame.yaw_rad == pytest.approx(0.05)
    assert abs(frame.lateral_offset_m(np.array([3.0, 0.0, 0.6]))) <= 0.05 + 1e-12
    # no command: the world's axes whatever the trunk's yaw, and a path along x that the trunk drags
    # along beyond ``straight_offset_m`` (the default inf: the world's x axis; the MPC's 0: abreast of it)
    for limit, offset in ((math.inf, 0.21), (0.05, 0.05), (0.0, 0.0)):
        straight = HeadingFrame(straight_offset_m=limit)
        straight.update(0.0, np.array([0.0, 0.02, 0.6]), 0.0)
        straight.update(0.001, np.array([0.003, 0.21, 0.6]), 0.3)
        assert straight.yaw_rad == 0.0 and straight.forward @ [1.0, 0.0, 0.0] == 1.0
        assert straight.lateral_offset_m(np.array([0.003, 0.21, 0.6])) == pytest.approx(offset, abs=1e-15)
        assert straight.origin_m[1] == pytest.approx(0.21 - offset, abs=1e-15)
    assert HeadingFrame().straight_offset_m == math.inf


def test_unwrap_near_a_measured_yaw():
    yaw = np.array([3.1, -3.1, -3.0])  # crossing pi
    out = unwrap_near(yaw, -3.1)  # measured just past -pi
    np.testing.assert_allclose(np.diff(out), [2 * math.pi - 6.2, 0.1], atol=1e-12)
    assert abs(out[0] - (-3.1)) <= math.pi


@pytest.mark.parametrize("field", ["yaw_rate_rad_s", "lateral_speed_m_s", "start_s"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), "1"])
def test_steering_rejects_what_is_not_a_finite_number(field, value):
    with pytest.raises(WbcError, match=field):
        Steering(**{field: value})


def test_the_banked_frame_is_the_yaw_after_a_roll_and_rotating_by_it_is_taking_the_reference_in_it():
    """``turn`` (rotate into the banked heading frame) is ``Rz(psi) Rx(bank)`` row by row, keeps lengths,
    is exactly :func:`rotate` without a bank, and turning a reference by a yaw is the same as taking it
    in the frame turned by that yaw (the composition of the two rotations)."""
    rng = np.random.default_rng(5)
    psi, bank = rng.uniform(-4.0, 4.0, size=6), rng.uniform(-0.5, 0.5, size=6)
    vectors = rng.normal(size=(6, 4, 3))
    out = turn(psi, bank, vectors)
    for k in range(6):
        R = banked_matrix(psi[k], bank[k])
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(out[k], vectors[k] @ R.T, atol=1e-14)
        np.testing.assert_allclose(
            R @ [1.0, 0.0, 0.0], yaw_matrix(psi[k]) @ [1.0, 0.0, 0.0], atol=1e-15
        )  # x stays level
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), np.linalg.norm(vectors, axis=-1), atol=1e-13)
    np.testing.assert_array_equal(turn(psi, 0.0, vectors), rotate(psi, vectors))
    # a reference turned by a further yaw a: the same as taken in the frame (psi + a, bank)
    a = 0.4
    np.testing.assert_allclose(rotate(a, turn(psi, bank, vectors)), turn(psi + a, bank, vectors), atol=1e-13)


@pytest.mark.parametrize("yaw_rate, speed", [(0.5, 3.0), (-0.8, 2.0), (1.5, 0.5)])
def test_the_bank_carries_the_centripetal_acceleration_of_the_predicted_path(yaw_rate, speed):
    """A force along the banked trunk's vertical that holds the weight (``m g / cos(bank)``) has a
    horizontal part ``m v W`` pointing at the centre of the path's circle: the path's acceleration by
    finite differences of :func:`predict_path` (a left turn banks left, a negative roll)."""
    g, dt = 9.81, 1e-3
    path = predict_path(Steering(yaw_rate_rad_s=yaw_rate), 0.0, 0.3, np.zeros(3), dt, 400, speed)
    accel = (path.origin_m[2:] - 2.0 * path.origin_m[1:-1] + path.origin_m[:-2]) / dt**2
    bank = float(bank_angle(speed, yaw_rate, g))
    assert np.sign(bank) == -np.sign(yaw_rate)
    for k in (1, 200, 398):
        z_body = banked_matrix(path.yaw_rad[k], bank) @ [0.0, 0.0, 1.0]
        force = z_body * g / math.cos(bank)  # per kg
        np.testing.assert_allclose(force[2], g, rtol=1e-12)
        np.testing.assert_allclose(force[:2], accel[k - 1, :2], rtol=1e-5, atol=1e-6)


def test_a_ramped_command_rises_linearly_and_its_yaw_is_the_integral_of_its_rate():
    s = Steering(yaw_rate_rad_s=0.5, lateral_speed_m_s=0.3, start_s=1.0, ramp_s=2.0)
    assert s.yaw_rate(0.5) == 0.0 and s.yaw_rate(2.0) == pytest.approx(0.25) and s.yaw_rate(4.0) == 0.5
    assert s.lateral_speed(2.5) == pytest.approx(0.225)
    t = np.linspace(0.0, 6.0, 6001)
    yaw = s.yaw(t)
    np.testing.assert_allclose(np.diff(yaw) / np.diff(t), s.yaw_rate(0.5 * (t[1:] + t[:-1])), atol=1e-9)
    assert s.yaw(6.0) == pytest.approx(0.5 * (6.0 - 1.0) - 0.5 * 2.0 * 0.5)
    # the predicted frame's yaw is the command's (midpoint rule: exact where the rate is linear in each step)
    path = predict_path(s, 0.0, 0.0, np.zeros(3), 0.01, 600, 3.0)
    np.testing.assert_allclose(path.yaw_rad, s.yaw(0.01 * np.arange(601)), atol=1e-12)
    with pytest.raises(WbcError, match="ramp_s"):
        Steering(yaw_rate_rad_s=0.5, ramp_s=-1.0)


def test_steered_offsets_turn_each_foot_by_the_yaw_of_half_its_stance_and_stagger_a_pair():
    """MIT Cheetah's foothold rule for a turn: foot i's offset from the trunk turned by ``W T_i / 2``
    about the vertical (row by row against ``Rz``; one rate per row of a horizon); a pair abreast at
    half-width ``b`` lands staggered, the inner foot ``2 b sin(W T / 2)`` behind; no turn: unchanged."""
    rng = np.random.default_rng(5)
    offsets = rng.normal(size=(4, 3))
    stance = np.array([0.09, 0.09, 0.12, 0.05])
    out = steered_offsets(offsets, 0.5, stance)
    for i in range(4):
        np.testing.assert_allclose(out[i], yaw_matrix(0.25 * stance[i]) @ offsets[i], atol=1e-15)
    np.testing.assert_array_equal(steered_offsets(offsets, 0.0, stance), offsets)
    rates = rng.uniform(-1.0, 1.0, size=6)
    rows = rng.normal(size=(6, 4, 3))
    many = steered_offsets(rows, rates, stance)
    for k in range(6):
        np.testing.assert_allclose(many[k], steered_offsets(rows[k], rates[k], stance), atol=1e-15)
    b, x, T, W = 0.2, 0.36, 0.09, 0.5
    pair = steered_offsets(np.array([[x, b, -0.56], [x, -b, -0.56]]), W, np.array([T, T]))
    assert pair[0, 0] - pair[1, 0] == pytest.approx(
        -2.0 * b * math.sin(W * T / 2.0), abs=1e-15
    )  # left turn: left behind
    np.testing.assert_allclose(np.linalg.norm(pair[:, :2], axis=1), math.hypot(x, b), atol=1e-15)
