"""Reference strides and contact schedules consumed by the OCP."""

import numpy as np
import pytest

from ocp import OcpError, gaits
from ocp.problem.reference import impulse_reference, reference_from_orbit_export, robot_body, template_reference
from ocp.schedule import ContactSchedule


def _trapezoid(y, x):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


@pytest.mark.parametrize("speed", [3.0, 0.0])
@pytest.mark.parametrize("gait", ["bound", "gallop"])
def test_impulse_reference_is_a_periodic_rigid_body_stride(load_robot, gait, speed):
    """At 3 m/s and in place (0 m/s: the stance time is the timing law's Froude cap, x stays 0)."""
    robot = load_robot("pantograph", "planar")
    body = robot_body(robot)
    ref = impulse_reference(gaits.get(gait), body, speed)
    t, f = ref.t, ref.forces
    weight = body.mass_kg * body.gravity_m_s2
    # vertical impulse over the stride carries the weight; pitch moments cancel (trapezoid rule)
    assert _trapezoid(f[:, :, 2].sum(axis=1), t) == pytest.approx(weight * ref.period_s, rel=1e-3)
    moment = -(f[:, :, 2] * np.asarray(body.hip_x_m)).sum(axis=1)
    assert abs(_trapezoid(moment, t)) < 1e-3 * weight * ref.period_s
    assert ref.body[0, 1] == pytest.approx(ref.body[-1, 1], abs=1e-6)  # z periodic
    assert ref.body[0, 2] == pytest.approx(ref.body[-1, 2], abs=1e-6)  # pitch periodic
    assert ref.speed_m_s == pytest.approx(speed)
    assert ref.stride_length_m == pytest.approx(speed * ref.period_s)
    np.testing.assert_allclose(ref.body[:, 0], speed * t)
    assert ref.period_s == pytest.approx(gaits.get(gait).period_s(speed, body.leg_length_m, body.gravity_m_s2))
    assert ("in place" in ref.description) == (speed == 0.0)
    # the schedule from the reference's events is the gait's schedule
    np.testing.assert_allclose(ref.schedule().duty, gaits.get(gait).schedule.duty)


def test_impulse_reference_refuses_a_backward_speed(load_robot):
    body = robot_body(load_robot("pantograph", "planar"))
    for bad in (-0.5, float("nan")):
        with pytest.raises(OcpError, match=f">= 0, got {bad!r}"):
            impulse_reference(gaits.get("bound"), body, bad)


def test_schedule_from_events_handles_a_stance_across_the_stride_boundary():
    sched = ContactSchedule.from_events("x", 1.0, [[0.9], [0.2]], [[0.1], [0.5]])
    assert sched.touchdown == pytest.approx((0.9, 0.2)) and sched.duty == pytest.approx((0.2, 0.3))
    table = sched.stance_table(10)  # midpoints 0.05, 0.15, ...
    assert table[:, 0].tolist() == [True] + [False] * 8 + [True]
    assert table[:, 1].tolist() == [False, False, True, True, True, False, False, False, False, False]
    with pytest.raises(OcpError, match="one touch-down and one lift-off"):
        ContactSchedule.from_events("x", 1.0, [[0.1, 0.6]], [[0.3, 0.8]])


def test_orbit_export_adapter():
    """A synthetic ``ocp.templates.periodic.export`` (bound: front legs FL+FR, hind HL+HR)."""
    t = np.array([0.0, 0.1, 0.1, 0.2, 0.3, 0.4])
    body = np.column_stack([3.0 * t, np.full_like(t, 0.6), 0.1 * t, np.full_like(t, 3.0), 0 * t, 0 * t])
    arrays = {"t": t, "body": body}
    for leg, value in (("FL", 100.0), ("FR", 100.0), ("HL", 50.0), ("HR", 50.0)):
        arrays[f"force_{leg}"] = np.column_stack([np.full_like(t, 1.0), np.full_like(t, value)])
    legs = {leg: {"touchdown_s": [0.05], "liftoff_s": [0.15]} for leg in ("FL", "FR")}
    legs.update({leg: {"touchdown_s": [0.25], "liftoff_s": [0.35]} for leg in ("HL", "HR")})
    info = {"template": "bound", "period_s": 0.4, "stride_length_m": 1.2, "legs": legs}
    ref = reference_from_orbit_export(info, arrays)
    assert ref.source == "template" and ref.speed_m_s == pytest.approx(3.0)
    assert len(ref.t) == 5  # the repeated event instant is dropped
    assert ref.forces.shape == (5, 4, 3) and ref.forces[0, 2].tolist() == [1.0, 0.0, 50.0]
    assert ref.schedule().touchdown == pytest.approx((0.125, 0.125, 0.625, 0.625))
    body_later, _ = ref.sample(np.array([0.4 + 0.2]))  # one stride later: x advanced by the stride
    assert body_later[0, 0] == pytest.approx(1.2 + 0.6)
    with pytest.raises(OcpError, match="lacks 'legs'"):
        reference_from_orbit_export({k: v for k, v in info.items() if k != "legs"}, arrays)


def test_template_orbit_feeds_the_ocp_reference(load_robot):
    """The template engine finds the pantograph's bound orbit at 3 m/s (the ``auto`` reference of the
    README's gaits uses it), and it feeds the OCP's reference. Not finding it is a failure."""
    robot = load_robot("pantograph", "planar")
    ref = template_reference(robot, "bound", 3.0, source="template")
    assert ref.source == "template" and ref.speed_m_s == pytest.approx(3.0, rel=1e-6)
    sched = ref.schedule()
    assert sched.n_feet == 4 and 0.0 < min(sched.duty) and max(sched.duty) < 1.0


def test_a_gallop_in_place_solves_on_the_impulse_reference(load_robot):
    """The gallop has no template orbit in place; the impulse reference's stride in place is one: the
    OCP solves it (a few IPOPT iterations), the trunk ends the stride where it started and the gait
    passes the independent check."""
    from ocp import gaitfile
    from ocp.gait import generate

    robot = load_robot("pantograph", "planar")
    result = generate(robot, "gallop", 0.0, reference="impulse")
    gait = result.gait
    assert gait.speed_m_s == 0.0 and gait.stride_length_m == 0.0
    assert abs(gait.q[-1, 0] - gait.q[0, 0]) < 1e-6
    assert "in place" in gait.meta["reference_note"]
    assert gaitfile.failures(gaitfile.check(gait, robot)) == {}
