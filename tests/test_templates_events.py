"""The template engine's event detectors against closed forms: touch-down of a ballistic flight,
deepest compression and lift-off (zero force, full extension) of a vertical hop, the apex section,
the touch-down point of a late-swing foot; the fused end-of-step values against the plain ones."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ocp.templates import models
from ocp.templates.controller import BOTTOM, LIFTOFF, TOUCHDOWN, LegCommand, TemplateController
from ocp.templates.engine import TemplateEngine
from ocp.templates.engine.events import (
    FOOT_OR_FORCE,
    TOL_H,
    apex_step,
    event_value,
    event_values,
    illinois,
    leg_event_data,
    step_end_values,
    touchdown_point,
)
from ocp.templates.engine.state import Contacts, fresh_measurement, leg_constants, measure
from ocp.templates.engine.stepper import compile_step
from ocp.templates.params import Gains

ZERO = Gains(0, 0, 0, 0, 0, 0, 0, 0, 0, 0)


def _passive_slip(thrust_n: float = 0.0, extra_length_m: float | None = None):
    """The SLIP with no damping and no control; a constant stance thrust ``thrust_n`` (N)."""
    m = models.build("slip")
    leg = replace(m.legs[0], damping_n_s_per_m=0.0)
    if extra_length_m is not None:
        leg = replace(leg, max_length_m=leg.rest_length_m + extra_length_m)
    ctl = replace(m.control, gains=replace(ZERO, thrust_ff_n=thrust_n), thrust_phase="stance")
    return replace(m, legs=(leg,), control=ctl)


def _vertical_hop(model, h: float):
    res = TemplateEngine(model).simulate(TemplateController(model), (0.0, h, 0.0, 0.0, 0.0, 0.0), 0.6, log=False)
    first = {}
    for t, _, kind in res.events:
        first.setdefault(kind, t)
    return first


@pytest.mark.parametrize("name", ["slip", "bound", "gallop"])
@pytest.mark.parametrize(("vz0", "phi", "pitch"), [(-1.2, 0.0, 0.0), (-0.05, 0.25, 0.1), (-2.5, -0.4, -0.2)])
def test_touchdown_of_a_ballistic_flight_is_the_analytic_root(name, vz0, phi, pitch):
    """Foot height ``z + vz0 t - g t^2 / 2 + r_z - L cos(phi)`` (pitch held, no pitch rate): its root is
    found on the flight's step map to the root finder's tolerance."""
    model = models.build(name)
    legs = leg_constants(model)
    g = model.body.gravity_m_s2
    i = len(legs) - 1
    leg = legs[i]
    length = leg.rest_length_m - 0.01
    rz = leg.hip_z_m * math.cos(pitch) - leg.hip_x_m * math.sin(pitch)
    t_target = 0.37e-3
    z0 = length * math.cos(phi) - rz - (vz0 * t_target - 0.5 * g * t_target**2)  # lands near t_target
    s0 = (0.1, z0, pitch, 1.5, vz0, 0.0)
    contacts = Contacts.start(legs, None)
    contacts.phi_held[i], contacts.cos_phi_held[i] = phi, math.cos(phi)
    cmds = [LegCommand(name=lp.name, length_m=length) for lp in model.legs]
    flight = compile_step((), g, 1.0 / model.body.mass_kg, 1.0 / model.body.pitch_inertia_kg_m2)

    def foot(st):
        return event_value(st, i, FOOT_OR_FORCE, legs, contacts, cmds)

    c0 = z0 + rz - length * math.cos(phi)
    t_exact = (vz0 + math.sqrt(vz0 * vz0 + 2.0 * g * c0)) / g
    assert foot(s0) > 0.0
    h = illinois(foot, s0, 1e-3, flight)
    assert abs(h - t_exact) <= TOL_H
    assert foot(flight(s0, h)) <= 0.0 < foot(flight(s0, h - TOL_H))


def test_deepest_compression_is_half_the_stance():
    """Vertical hop on a linear spring: the deepest compression comes (pi - psi) / omega after the
    touch-down, psi = atan(v0 / (omega delta)), delta = m g / k, and the stance is symmetric about it."""
    model = _passive_slip()
    m, k, g = model.body.mass_kg, model.legs[0].stiffness_n_per_m, model.body.gravity_m_s2
    h = 0.70
    ev = _vertical_hop(model, h)
    omega = math.sqrt(k / m)
    v0 = math.sqrt(2 * g * (h - model.legs[0].rest_length_m))
    psi = math.atan(v0 / (omega * (m * g / k)))
    assert ev[BOTTOM] - ev[TOUCHDOWN] == pytest.approx((math.pi - psi) / omega, abs=1e-9)
    assert ev[LIFTOFF] - ev[BOTTOM] == pytest.approx(ev[BOTTOM] - ev[TOUCHDOWN], abs=1e-9)


def test_liftoff_at_full_extension():
    """With a thrust F > k (l_max - l0) the leg still pushes at its maximum length: it lifts off there,
    where ``z = l_max`` on the harmonic stance about ``l0 + (F - m g) / k``."""
    thrust, extra = 500.0, 0.02
    model = _passive_slip(thrust, extra)
    leg = model.legs[0]
    m, k, g, l0 = model.body.mass_kg, leg.stiffness_n_per_m, model.body.gravity_m_s2, leg.rest_length_m
    assert k * (l0 - leg.max_length_m) + thrust > 0.0
    h = 0.70
    ev = _vertical_hop(model, h)
    omega = math.sqrt(k / m)
    v0 = math.sqrt(2 * g * (h - l0))
    z_eq = l0 + (thrust - m * g) / k
    zeta0, zeta_max = l0 - z_eq, leg.max_length_m - z_eq
    amp = math.hypot(zeta0, v0 / omega)
    phase = math.atan2(v0 / omega, zeta0)
    stance = (2.0 * math.pi - math.acos(zeta_max / amp) - phase) / omega
    assert ev[LIFTOFF] - ev[TOUCHDOWN] == pytest.approx(stance, abs=1e-9)


def test_apex_step_is_the_ballistic_apex():
    model = models.build("bound")
    g = model.body.gravity_m_s2
    flight = compile_step((), g, 1.0 / model.body.mass_kg, 1.0 / model.body.pitch_inertia_kg_m2)
    s0 = (0.0, 0.62, 0.05, 3.0, 0.004, 0.2)
    hs = apex_step(s0[4], 1e-3, g)
    assert hs is not None
    top = flight(s0, hs)
    assert abs(top[4]) <= 1e-17
    assert top[1] == pytest.approx(s0[1] + s0[4] ** 2 / (2 * g), abs=1e-15)
    assert apex_step(0.02, 1e-3, g) is None  # the apex comes after the step
    assert apex_step(-0.001, 1e-3, g) is None  # falling: past the apex


def test_late_swing_touchdown_point():
    """A foot commanded below the ground lands where its leg meets the ground, ``hz tan(phi)`` ahead of
    the hip, its spring resting at that length; a leg whose body rises (a damper pulling) grazes."""
    model = models.build("bound")
    leg = leg_constants(model)[0]
    phi, pitch = 0.2, 0.05
    s = (0.3, 0.58, pitch, 2.0, -0.6, 0.0)
    hx = s[0] + leg.hip_x_m * math.cos(pitch) + leg.hip_z_m * math.sin(pitch)
    hz = s[1] - leg.hip_x_m * math.sin(pitch) + leg.hip_z_m * math.cos(pitch)
    px, rest = touchdown_point(s, leg, phi, None)
    assert px == pytest.approx(hx + hz * math.tan(phi), abs=1e-15)
    assert rest == pytest.approx(min(leg.rest_length_m, hz / math.cos(phi)), abs=1e-15)
    rising = (0.3, 0.58, pitch, 2.0, 0.6, 0.0)
    assert touchdown_point(rising, leg, phi, None) is None


@pytest.mark.parametrize("name", ["slip", "dslip", "bound", "gallop"])
def test_step_end_values_are_the_event_values_and_the_measurement(name):
    """The event values at a step's end (fused with the stance legs' measurement) are the event
    values (stance legs to the bit, swing feet to rounding) and leave ``meas`` as :func:`measure` does."""
    model = models.build(name)
    legs = leg_constants(model)
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = (rng.uniform(-1, 1), rng.uniform(0.5, 0.7), rng.uniform(-0.3, 0.3), 2.0, rng.uniform(-1, 1), 0.7)
        stance = rng.random(len(legs)) < 0.5
        feet = [
            s[0] + leg.hip_x_m + rng.uniform(-0.2, 0.2) if on else None for leg, on in zip(legs, stance, strict=True)
        ]
        contacts = Contacts.start(legs, feet)
        contacts.bottomed[:] = (rng.random(len(legs)) < 0.5).tolist()
        contacts.rest[:] = [leg.rest_length_m - rng.uniform(0, 0.03) for leg in legs]
        cmds = [
            LegCommand(lp.name, length_m=0.55, angle_body_rad=0.1, thrust_n=rng.uniform(0, 300)) for lp in model.legs
        ]
        contacts.hold_swing_angles(cmds, s[2])
        fused = fresh_measurement(0.0, s, len(legs))
        for lm in fused.legs:
            lm.contact = True  # as if every leg had been in stance: swing legs report their swing pose
        data = leg_event_data(legs, contacts, cmds, fused.legs)
        values, _ = step_end_values(s, [(0.0, 1.0, 1.0)] * len(legs), data, cmds, contacts.cos_phi_held)
        reference = event_values(s, legs, contacts, cmds)
        for i, on in enumerate(stance):
            if on:
                assert values[i] == reference[i]
            else:
                assert values[i] == pytest.approx(reference[i], abs=1e-15)
        measured = measure(0.0, s, legs, feet, cmds, fresh_measurement(0.0, s, len(legs)), swing_pose=True)
        assert fused.legs == measured.legs
