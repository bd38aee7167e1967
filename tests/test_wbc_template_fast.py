"""The template mode's fast paths against their readable ones (issue 17: the planar tick)."""

import numpy as np
import pytest


@pytest.mark.parametrize("root", ["planar", "free"])
def test_generated_measurement_equals_the_readable_one(load_robot, root):
    """At random states (the trunk pitched, rolled and yawed off rails, legs bent, every rate
    non-zero) the generated measurement gives the readable one's template state, hips and feet to
    rounding: the same arithmetic in another order."""
    from ocp.templates.robot import template_for_robot
    from wbc.compiled_terms import CompiledTickTerms
    from wbc.sources.template import TemplateMode

    robot = load_robot("pantograph", root)
    template = template_for_robot("bound", robot, "tuned")
    fast, readable = (TemplateMode(robot, template, lambda t: 0.0, compiled_measure=c) for c in (True, False))
    terms = CompiledTickTerms(robot)
    rng = np.random.default_rng(3)
    contact = np.array([True, False, False, True])
    for k in range(5):
        q = robot.q_standing.copy()
        nr = robot.state_map.n_root_q
        q[nr:] += rng.uniform(-0.3, 0.3, robot.nq - nr)
        if root == "free":
            rot = rng.uniform(-0.4, 0.4, 3)
            import pinocchio as pin

            q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rot)).coeffs()
        else:
            q[2] = rng.uniform(-0.4, 0.4)  # pitch
        v = rng.uniform(-2.0, 2.0, robot.nv)
        terms.update(q, v)
        a = fast._measure(0.1 * k, terms, contact)
        a = (a.x, a.z, a.pitch, a.vx, a.vz, a.pitch_rate, *[getattr(lm, f) for lm in a.legs for f in _LEG])
        b = readable._measure(0.1 * k, terms, contact)
        b = (b.x, b.z, b.pitch, b.vx, b.vz, b.pitch_rate, *[getattr(lm, f) for lm in b.legs for f in _LEG])
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        assert [lm.contact for lm in fast.meas.legs] == [lm.contact for lm in readable.meas.legs]
        np.testing.assert_allclose(fast._heading, readable._heading, rtol=0, atol=1e-14)
        for name in ("_hip_p", "_hip_v", "_foot_rel_p", "_foot_rel_v"):
            np.testing.assert_allclose(getattr(fast, name), getattr(readable, name), rtol=1e-12, atol=1e-13)
    assert fast._fast is not None and readable._fast is None, "each took its own path"


_LEG = ("length_m", "length_rate_m_s", "angle_body_rad", "angle_rate_rad_s")


@pytest.mark.parametrize("root", ["planar", "free"])
def test_generated_reference_rows_equal_the_readable_ones(load_robot, root):
    """The generated commands-to-reference step gives the readable one's contacts, forces, the
    template's forces and foot targets to rounding, for legs in stance with both, one (the other
    foot still landing: aimed below its hip) or in swing."""
    import pinocchio as pin

    from ocp.templates.robot import template_for_robot
    from wbc.compiled_terms import CompiledTickTerms
    from wbc.sources.template import TemplateMode

    robot = load_robot("pantograph", root)
    template = template_for_robot("bound", robot, "tuned")
    terms = CompiledTickTerms(robot)
    rng = np.random.default_rng(5)
    patterns = ([True, False, False, True], [True, True, False, False], [False, False, False, False], [True] * 4)
    for k, pattern in enumerate(patterns):
        source = TemplateMode(robot, template, lambda t: 0.5)
        q = robot.q_standing.copy()
        nr = robot.state_map.n_root_q
        q[nr:] += rng.uniform(-0.2, 0.2, robot.nq - nr)
        if root == "free":
            q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rng.uniform(-0.3, 0.3, 3))).coeffs()
        v = rng.uniform(-1.0, 1.0, robot.nv)
        terms.update(q, v)
        contact = np.array(pattern)
        ref = source.reference(0.01 * k, q, v, terms, contact)
        assert source._fast_rows is not None, "the generated step ran"
        fast = [ref.contact.copy(), ref.forces_n.copy(), source.template_forces.copy(), ref.feet_position_m.copy()]
        source._rows_readable(source.meas, terms, source._hold_contacts(0.01 * k, contact))
        readable = [ref.contact, ref.forces_n, source.template_forces, ref.feet_position_m]
        assert np.array_equal(fast[0], readable[0])
        for a, b in zip(fast[1:], readable[1:], strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)
        assert (np.abs(readable[1]).max() > 0) == any(pattern), "stance legs carry force, swing legs none"
