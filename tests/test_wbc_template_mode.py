"""Template mode's reference: the actuator-lag lead of the stance legs' spring force."""

import numpy as np
import pytest

from ocp.templates.robot import template_for_robot
from wbc import WbcError
from wbc.context import TickTerms
from wbc.run import actuator_force_lag_s
from wbc.template_mode import TemplateMode


def _stance_forces(robot, template, lead_s, vz):
    """Reference foot forces of the first tick with every foot down and the trunk moving at ``vz``."""
    q = robot.q_standing.copy()
    v = np.zeros(robot.nv)
    v[1] = vz  # planar root: slide z; the joints move so that the feet stay on the ground
    terms = TickTerms(robot).update(q, v)
    nr = robot.state_map.n_root_v
    J = terms.J_feet[:, [0, 2], :].reshape(-1, robot.nv)
    v[nr:] = np.linalg.lstsq(J[:, nr:], -J[:, :nr] @ v[:nr], rcond=None)[0]
    terms.update(q, v)
    assert np.abs(terms.v_feet).max() < 1e-9
    source = TemplateMode(robot, template, lambda t: 0.0, force_lead_s=lead_s)
    ref = source.reference(0.0, q, v, terms, np.ones(4, dtype=bool))
    return ref.forces_n.copy(), source.meas


def test_lead_evaluates_the_spring_at_the_predicted_length(load_robot):
    """With lead d, each stance leg's axial force is k (l0 - (l + dl/dt d)) - c dl/dt + thrust: the
    reference differs from the unled one by -k (dl/dt) d along the leg, nothing else."""
    robot = load_robot("pantograph", "planar")
    template = template_for_robot("gallop", robot)
    lead = 0.006
    f0, meas = _stance_forces(robot, template, 0.0, -0.5)
    f1, _ = _stance_forces(robot, template, lead, -0.5)
    for j, leg in enumerate(template.legs):
        lm = meas.legs[j]
        assert lm.length_rate_m_s < -0.1, "the trunk moves down: the legs must compress (or this proves nothing)"
        phi = lm.angle_body_rad - meas.pitch
        u = np.array([-np.sin(phi), 0.0, np.cos(phi)])  # foot -> hip
        i = ("FL", "FR", "HL", "HR").index(leg.name)
        expected = -leg.stiffness_n_per_m * lm.length_rate_m_s * lead * u
        np.testing.assert_allclose(f1[i] - f0[i], expected, rtol=1e-9, atol=1e-9)


def test_lead_cancels_the_negative_damping_of_a_lagging_spring():
    """A mass on a spring whose force reaches it through a first-order lag tau gains energy every
    cycle (the lag is a negative damper ~ k tau); led by tau, the same spring keeps its energy to
    within a few per cent over ten cycles."""
    m, k, tau, dt = 75.0, 40000.0, 0.005, 1e-4

    def energy_ratio(lead):
        x, v, f = -0.05, 0.0, 0.0
        e0 = 0.5 * k * x * x
        for _ in range(int(10 * 2 * np.pi * np.sqrt(m / k) / dt)):
            cmd = -k * (x + v * lead)
            f += (cmd - f) * (1.0 - np.exp(-dt / tau))
            v += f / m * dt
            x += v * dt
        return (0.5 * m * v * v + 0.5 * k * x * x) / e0

    assert energy_ratio(0.0) > 3.0
    assert abs(energy_ratio(tau) - 1.0) < 0.1


def test_actuator_lag_of_the_models(load_robot):
    assert actuator_force_lag_s(load_robot("pantograph", "planar")) == pytest.approx(0.005)
    assert actuator_force_lag_s(load_robot("solo12", "free")) == 0.0


def test_negative_lead_is_rejected(load_robot):
    robot = load_robot("pantograph", "planar")
    with pytest.raises(WbcError, match="force_lead_s"):
        TemplateMode(robot, template_for_robot("gallop", robot), lambda t: 0.0, force_lead_s=-1.0)
