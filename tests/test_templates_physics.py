"""Physics of the template engine: energy, closed-form stance, exact events, controller signs."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ocp.templates import models
from ocp.templates.controller import LIFTOFF, TOUCHDOWN, LegMeasurement, MeasuredState, PhaseEvent, TemplateController
from ocp.templates.engine import TemplateEngine
from ocp.templates.params import Gains

ZERO = Gains(0, 0, 0, 0, 0, 0, 0, 0, 0, 0)


def passive(name: str):
    """``name`` with no damping, no thrust and no pitch control: a conservative hybrid system."""
    m = models.build(name)
    legs = tuple(replace(leg, damping_n_s_per_m=0.0) for leg in m.legs)
    ctl = replace(m.control, gains=ZERO, hip_pitch_kp_nm_per_rad=0.0, hip_pitch_kd_nm_s_per_rad=0.0)
    return replace(m, legs=legs, control=ctl)


def energy(model, log) -> np.ndarray:
    b = model.body
    e = 0.5 * b.mass_kg * (log["vx"] ** 2 + log["vz"] ** 2) + 0.5 * b.pitch_inertia_kg_m2 * log["pitch_rate"] ** 2
    e = e + b.mass_kg * b.gravity_m_s2 * log["z"]
    for i, leg in enumerate(model.legs):
        rest = log["rest_length"][:, i]
        d = np.where(np.isnan(log["leg_length"][:, i]), rest, log["leg_length"][:, i])
        e = e + 0.5 * leg.stiffness_n_per_m * (rest - d) ** 2
    return e


@pytest.mark.parametrize("name", ["slip", "bound", "gallop"])
def test_energy_conserved_over_a_passive_stride(name):
    model = passive(name)
    eng = TemplateEngine(model)
    ctl = TemplateController(model)
    res = eng.simulate(ctl, (0.0, 0.66, 0.02, 1.5, 0.0, 0.3), 1.5, lambda t: 1.5)
    kinds = {k for _, _, k in res.events}
    assert TOUCHDOWN in kinds and LIFTOFF in kinds
    e = energy(model, res.log)
    assert np.max(np.abs(e - e[0])) / e[0] <= 1e-6


def test_vertical_hop_stance_time_closed_form():
    """Linear spring, gravity, vertical leg: zeta = z - (l0 - mg/k) is harmonic with omega = sqrt(k/m).

    Touch-down at l = l0 (zeta = delta = mg/k) falling at v0; lift-off at zeta = delta rising:
    T = 2 (pi - psi) / omega with psi = atan(v0 / (omega delta)) (T -> pi / omega as delta -> 0)."""
    model = passive("slip")
    leg = model.legs[0]
    m, k, g, l0 = model.body.mass_kg, leg.stiffness_n_per_m, model.body.gravity_m_s2, leg.rest_length_m
    h = 0.70
    res = TemplateEngine(model).simulate(TemplateController(model), (0.0, h, 0.0, 0.0, 0.0, 0.0), 0.6, log=False)
    (t_td, _, k1), (t_lo, _, k2) = [e for e in res.events if e[2] in (TOUCHDOWN, LIFTOFF)][:2]
    assert (k1, k2) == (TOUCHDOWN, LIFTOFF)
    assert t_td == pytest.approx(math.sqrt(2 * (h - l0) / g), abs=1e-12)  # ballistic, exact event
    omega = math.sqrt(k / m)
    v0 = math.sqrt(2 * g * (h - l0))
    psi = math.atan(v0 / (omega * (m * g / k)))
    assert t_lo - t_td == pytest.approx(2 * (math.pi - psi) / omega, abs=1e-9)


def test_too_slow_robot_speeds_up():
    model = models.build("slip")
    res = TemplateEngine(model).simulate(TemplateController(model), (0.0, 0.7, 0.0, 1.0, 0.0, 0.0), 3.0, lambda t: 2.0)
    assert res.log["vx"][-1] > 1.3
    # and the foot is placed behind the neutral point: smaller touch-down angle than at v = v_d
    ctl = TemplateController(model)
    meas = MeasuredState(0.0, 0.0, 0.7, 0.0, 1.0, 0.0, 0.0, legs=[LegMeasurement()])
    ctl.reset(meas)
    slow = ctl.update(meas, (), 2.0)[0].touchdown_angle_world_rad
    ctl.reset(meas)
    matched = ctl.update(meas, (), 1.0)[0].touchdown_angle_world_rad
    assert slow < matched


def test_nose_down_pitch_error_is_corrected():
    model = models.build("slip")
    res = TemplateEngine(model).simulate(TemplateController(model), (0.0, 0.7, 0.1, 0.0, 0.0, 0.0), 0.5, log=True)
    stance = res.log["contact"][:, 0] > 0
    assert stance.any()
    # during stance the hip torque turns the body nose up (pitch decreases from +0.1)
    assert res.log["pitch"][-1] < 0.05
    # the commanded hip torque on the leg is positive, so the body feels a nose-up couple -tau
    assert np.all(res.log["hip_torque"][stance, 0][:5] > 0)


def test_differential_thrust_sign():
    """Nose-down mean pitch at the deepest compressions -> more front thrust, less hind thrust."""
    model = models.build("bound")
    ctl = TemplateController(model)
    ctl.mem.fp_n = 0.0
    for g in ctl.mem.groups:
        g.pitch_ext = 0.1
    meas = MeasuredState(
        1.0, 0.0, 0.6, 0.1, 1.0, 0.0, 0.0, legs=[LegMeasurement(True, 0.58, -0.1), LegMeasurement(True, 0.58, -0.1)]
    )
    ctl.reset(meas)
    for g in ctl.mem.groups:
        g.pitch_ext = 0.1
        g.n_bottom = 1
        g.pitch_bottom_sum = 0.1
    ctl._liftoff(1, 1.0, meas)  # hind lifts off: dpitch = 0.1 - 0 > 0
    assert ctl.mem.fp_n > 0
    ctl._touchdown(1, 1.1, meas)
    for lm in ctl.mem.legs:
        lm.bottomed = True
    cmds = ctl.update(meas, (), 1.0)
    assert cmds[0].thrust_n > cmds[1].thrust_n


@pytest.mark.parametrize("commanded", [0.57, 0.6])
def test_stance_spring_rests_at_the_commanded_touchdown_length(commanded):
    """A template leg that touches down before it has re-extended to its rest length l0 starts its
    stance spring there, as in the template engine: no force (and no energy) from a pre-loaded spring.
    The rest length is the commanded one (the massless template leg's), not the robot's measured one.
    The bound's 0.60 m command is its rest length: that stance is the paper's spring."""
    model = models.build("bound")
    leg = model.legs[0]
    ctl = TemplateController(model)
    flying = MeasuredState(
        1.0, 0.0, 0.65, 0.0, 1.0, -0.5, 0.0, legs=[LegMeasurement(False, 0.58, -0.5), LegMeasurement(False, 0.6, 0.0)]
    )
    ctl.reset(flying)
    ctl.mem.legs[0].t_lo = 0.8  # lifted off 0.2 s ago: swinging, re-extending
    ctl.update(flying, (), 1.0)
    ctl.commands[0].length_m = commanded  # the swing command at the touch-down tick
    measured = 0.56  # the real leg lags its command by 1-3 cm
    down = MeasuredState(
        1.01,
        0.01,
        0.64,
        0.0,
        1.0,
        -0.5,
        0.0,
        legs=[LegMeasurement(True, measured, -0.5), LegMeasurement(False, 0.6, 0.0)],
    )
    cmds = ctl.update(down, (PhaseEvent(1.01, 0, TOUCHDOWN),), 1.0)
    assert cmds[0].stance
    rest = min(commanded, leg.rest_length_m)
    spring = cmds[0].axial_force_n - cmds[0].thrust_n - leg.damping_n_s_per_m * 0.5
    assert spring == pytest.approx(leg.stiffness_n_per_m * (rest - measured), rel=1e-12)
