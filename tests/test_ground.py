"""The sensed ground (:mod:`wbc.ground`) and the references put on it
(:mod:`wbc.sources.ground_relative`): closed-form cases."""

import math

import numpy as np
import pytest

PLANE = (0.12, math.tan(math.radians(10.0)), -0.05)  # height at the origin (m), dz/dx, dz/dy


def touchdowns(n: int, noise_m: float, seed: int = 0) -> np.ndarray:
    """``n`` points scattered over a quadruped's footprint, on :data:`PLANE` with noise."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform((1.0, -0.2), (1.7, 0.2), size=(n, 2))
    h, sx, sy = PLANE
    z = h + sx * xy[:, 0] + sy * xy[:, 1] + rng.normal(0.0, noise_m, n)
    return np.column_stack([xy, z])


def test_the_plane_fit_is_the_closed_form_least_squares_and_recovers_the_plane():
    from wbc.ground import fit_plane

    p = touchdowns(200, 0.002)
    # without the ridge: the ordinary least-squares plane (numpy's solver, another route)
    fit = fit_plane(p, ridge_m2=0.0)
    A = np.column_stack([np.ones(len(p)), p[:, :2]])
    coef = np.linalg.lstsq(A, p[:, 2], rcond=None)[0]
    assert (fit.height_m, fit.slope_x, fit.slope_y) == pytest.approx(tuple(coef), abs=1e-12)
    # and it recovers the plane to the noise's standard error (2 mm over a 0.7 x 0.4 m footprint)
    assert fit.slope_x == pytest.approx(PLANE[1], abs=0.005)
    assert fit.slope_y == pytest.approx(PLANE[2], abs=0.01)
    assert float(fit.height(np.array([1.35, 0.0]))) == pytest.approx(PLANE[0] + 1.35 * PLANE[1], abs=0.001)
    # the ridge pulls the slopes towards level, never past it
    ridged = fit_plane(p, ridge_m2=0.05)
    assert 0.0 < ridged.slope_x < fit.slope_x


def test_feet_on_one_line_fit_a_level_plane_across_it():
    """Four feet at one x (a planar pair pair, or the first touch-downs): no slope along x is
    known, the ridge keeps it level; the height is theirs."""
    from wbc.ground import fit_plane

    p = np.array([[1.0, -0.15, 0.05], [1.0, 0.15, 0.05], [1.0, -0.1, 0.05]])
    fit = fit_plane(p)
    assert fit.slope_x == pytest.approx(0.0, abs=1e-12)
    assert fit.slope_y == pytest.approx(0.0, abs=1e-12)
    assert fit.height_m == pytest.approx(0.05)


def test_the_estimate_starts_level_at_zero_and_settles_on_the_touchdowns_plane():
    from wbc.ground import GroundEstimate, GroundSettings

    settings = GroundSettings()
    est = GroundEstimate(4, settings)
    assert est.advance(0.0).height(np.array([3.0, 1.0])) == 0.0
    p = touchdowns(4, 0.0, seed=3)
    for i, point in enumerate(p):
        est.touchdown(i, point)
    # one height time constant after the fit: the height at the feet's centroid is 1 - 1/e of the way
    c = p[:, :2].mean(axis=0)
    target = PLANE[0] + PLANE[1] * c[0] + PLANE[2] * c[1]
    plane = est.advance(settings.height_time_constant_s)
    assert float(plane.height(c)) == pytest.approx((1.0 - math.exp(-1.0)) * target, rel=1e-9)
    # and the slope 1 - 1/e of the way after its own
    est2 = GroundEstimate(4, settings)
    est2.advance(0.0)
    for i, point in enumerate(p):
        est2.touchdown(i, point)
    full = est2.advance(20.0)  # long after: the fitted plane, exactly (four points, ridge off below)
    assert full.slope_x == pytest.approx(PLANE[1], rel=0.05)
    assert float(full.height(c)) == pytest.approx(target, abs=1e-9)


def test_the_references_ride_on_the_ground_a_step_shifts_their_heights_by_the_step(load_robot):
    from wbc.ground import GroundPlane
    from wbc.mpc.model import euler_zyx
    from wbc.reference import WbcReference
    from wbc.sources.ground_relative import GroundRelative
    from wbc.sources.standing import StandingReference

    robot = load_robot("pantograph", "free")
    wrapped = GroundRelative(robot, StandingReference(robot))
    ref = WbcReference()
    ref.trunk_position_m = np.array([2.0, 0.1, 0.6])
    ref.trunk_velocity = np.array([3.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    ref.feet_position_m = np.array([[2.3, 0.1, 0.05], [2.3, -0.1, 0.0], [1.7, 0.1, 0.1], [1.7, -0.1, 0.02]])
    ref.feet_velocity = np.tile([4.0, 0.0, -0.5], (4, 1))
    step = 0.05
    up = wrapped.on_ground(ref.copy(), GroundPlane(step))
    assert up.trunk_position_m - ref.trunk_position_m == pytest.approx([0.0, 0.0, step], abs=1e-15)
    assert up.feet_position_m - ref.feet_position_m == pytest.approx(np.tile([0.0, 0.0, step], (4, 1)), abs=1e-15)
    assert up.trunk_velocity == pytest.approx(ref.trunk_velocity, abs=1e-15)
    assert up.trunk_rotation == pytest.approx(np.eye(3), abs=1e-15)
    # on a 10 degree ramp up along x: heights on the ramp, the trunk rising with it and pitched along it
    s = math.tan(math.radians(10.0))
    ramp = wrapped.on_ground(ref.copy(), GroundPlane(-1.0 * s, s, 0.0))
    assert ramp.trunk_position_m[2] == pytest.approx(0.6 + (2.0 - 1.0) * s)
    assert ramp.feet_position_m[:, 2] == pytest.approx(ref.feet_position_m[:, 2] + (ref.feet_position_m[:, 0] - 1) * s)
    assert ramp.trunk_velocity[2] == pytest.approx(0.2 + 3.0 * s)
    assert ramp.feet_velocity[:, 2] == pytest.approx(-0.5 + 4.0 * s)
    assert euler_zyx(ramp.trunk_rotation) == pytest.approx([0.0, -math.radians(10.0), 0.0], abs=1e-12)


def test_stances_to_come_push_on_the_ground_the_stance_feet_where_they_stand():
    from wbc.ground import GroundPlane
    from wbc.sources.ground_relative import on_ground_footholds

    stance = np.array([[1, 0], [1, 0], [0, 1], [1, 1]], dtype=bool)
    feet = np.zeros((4, 2, 3))
    feet[..., 0] = np.arange(4)[:, None] + 0.5
    feet[0:2, 0, 2] = 0.013  # foot 0 stands now, measured 13 mm up
    out = on_ground_footholds(feet, stance, np.array([True, False]), GroundPlane(0.0, 0.1, 0.0))
    assert out[0:2, 0, 2] == pytest.approx(0.013)  # where it stands, until it lifts off
    assert out[3, 0, 2] == pytest.approx(0.1 * 3.5)  # its next stance on the plane
    assert out[2:, 1, 2] == pytest.approx(0.1 * np.array([2.5, 3.5]))
    assert out[0:2, 1, 2] == pytest.approx(0.0) and out[2, 0, 2] == pytest.approx(0.0)  # swing: untouched


def test_stances_to_come_on_random_patterns_are_the_step_by_step_rule():
    """The stances to come (put on the plane) are, on random patterns, those of the rule step by
    step: every stance step except, for a foot down now, those from step 0 until it first lifts off."""
    from wbc.ground import GroundPlane
    from wbc.sources.ground_relative import on_ground_footholds

    rng = np.random.default_rng(5)
    plane = GroundPlane(0.02, 0.1, -0.05)
    for _ in range(200):
        steps, n = int(rng.integers(1, 16)), int(rng.integers(1, 5))
        stance = rng.random((steps, n)) < rng.random()
        contact = rng.random(n) < 0.5
        feet = rng.normal(size=(steps, n, 3))
        to_come = stance.copy()
        for i in np.flatnonzero(contact):
            k = 0
            while k < steps and stance[k, i]:
                to_come[k, i] = False
                k += 1
        expected = feet.copy()
        expected[..., 2] = np.where(to_come, plane.height(feet), feet[..., 2])
        assert np.array_equal(on_ground_footholds(feet, stance, contact, plane), expected)


def test_swing_targets_that_hang_from_the_hips_are_left_where_the_source_put_them(load_robot):
    """Template mode's swing targets follow the measured hips (the trunk already rides on the
    ground): the plane is added to its trunk, not again to its feet."""
    from wbc.ground import GroundPlane
    from wbc.reference import WbcReference
    from wbc.sources.ground_relative import GroundRelative
    from wbc.sources.standing import StandingReference
    from wbc.sources.template import TemplateMode

    robot = load_robot("pantograph", "free")
    assert TemplateMode.feet_targets_from_hips

    class FromHips(StandingReference):
        feet_targets_from_hips = True

    ref = WbcReference()
    ref.trunk_position_m = np.array([2.0, 0.0, 0.6])
    ref.feet_position_m = np.array([[2.3, 0.1, 0.05], [2.3, -0.1, 0.0], [1.7, 0.1, 0.1], [1.7, -0.1, 0.02]])
    out = GroundRelative(robot, FromHips(robot)).on_ground(ref.copy(), GroundPlane(0.05))
    assert out.trunk_position_m[2] == pytest.approx(0.65)
    assert np.array_equal(out.feet_position_m, ref.feet_position_m)
