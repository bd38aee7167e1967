"""Template mode's MPC horizon (``TemplateMode.horizon``): its contact schedule against the template's
own contact sequence, its footholds against the measured feet, and a short closed loop under
``--controller mpc``; the stride-clock helpers it shares with gait mode in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ocp import gaits
from ocp.templates.controller import LIFTOFF, TOUCHDOWN, TemplateController
from ocp.templates.engine import TemplateEngine
from ocp.templates.periodic import find_orbit
from wbc.sources.lookahead import footholds_along, periodic_motion, stance_along
from wbc.sources.template import template_timing

DT = 0.02


def test_stance_along_is_the_schedule_at_each_step_midpoint():
    # a foot down from phase 0.2 for 0.3 of a 0.5 s stride, from phase 0.1 on: steps of 0.02 s are
    # 0.04 of the stride; the stance covers phases [0.2, 0.5): midpoints 0.12 + 0.04 k
    stance = stance_along(np.array([0.2]), np.array([0.3]), 0.1, 0.5, DT, 25, np.array([True]))
    mids = 0.1 + (np.arange(25) + 0.5) * 0.04
    expected = ((mids - 0.2) % 1.0) < 0.3
    expected[0] = True  # step 0 is the measured contact
    assert np.array_equal(stance[:, 0], expected)
    assert np.array_equal(np.flatnonzero(stance[1:, 0]) + 1, np.arange(2, 10))  # midpoints 0.20 .. 0.48


def test_footholds_stay_where_a_stance_began():
    stance = np.array([[1, 0], [1, 1], [0, 1], [1, 1]], dtype=bool)
    now = np.array([[1.0, 0.0, 0.0], [9.0, 9.0, 9.0]])
    landing = np.arange(4 * 2 * 3, dtype=float).reshape(4, 2, 3)
    out = footholds_along(stance, np.array([True, False]), now, landing)
    assert np.array_equal(out[0, 0], now[0]) and np.array_equal(out[1, 0], now[0])
    assert np.array_equal(out[3, 0], landing[3, 0])  # a new stance: its landing of the step it begins
    assert np.array_equal(out[1, 1], landing[1, 1]) and np.array_equal(out[3, 1], landing[1, 1])
    assert not out[2, 0].any() and not out[0, 1].any()


def test_capped_half_sine_keeps_the_impulse_within_the_cap():
    """The horizon's nominal stance force: a foot within its force capacity keeps the half sine
    (bit for bit); one above it gets a clipped sine at the cap with the half sine's impulse; one
    whose mean force is above the cap the constant mean (the impulse, not the cap, is kept)."""
    from wbc.sources.template import capped_half_sine

    phase = np.linspace(0.0, 1.0, 200001)[:, None]
    peak = np.array([10.0, 40.0, 70.0])
    cap = np.array([30.0, 30.0, 30.0])
    f = capped_half_sine(phase, peak, cap)
    assert np.array_equal(f[:, 0], peak[0] * np.sin(math.pi * phase[:, 0]))
    impulse = np.trapezoid(f, phase[:, 0], axis=0)
    assert np.allclose(impulse, 2.0 * peak / math.pi, rtol=1e-6)
    assert f[:, 1].max() == pytest.approx(30.0, rel=1e-12)
    assert np.allclose(f[1:-1, 2], 2.0 * peak[2] / math.pi)


def test_periodic_motion_returns_to_its_start_and_integrates_its_acceleration():
    # a stance push of 2 g for 0.3 of the stride against -g: the net impulse over a stride is zero
    n = 20
    a = np.full(n, -9.81)
    a[:6] += 9.81 / 0.3
    p, v = periodic_motion(a, DT, n)
    assert abs(p[n] - p[0]) < 1e-12
    assert np.allclose(np.diff(v), a * DT)  # its velocity integrates the acceleration
    assert np.allclose(np.diff(p), (v[:-1] + 0.5 * a * DT) * DT)
    assert abs(p[:n].mean()) < 1e-12


@pytest.mark.parametrize("gait", ["bound", pytest.param("gallop", marks=pytest.mark.slow)])
def test_schedule_is_the_templates_own_contact_sequence(gait):
    """On the template's periodic orbit at 3 m/s, the horizon's stances (each leg's last touch-down
    continued at the controller's stride period, as long as its last stance) are the contacts the
    template engine then runs through over the next stride, except at steps whose midpoint lies
    within half a step of an event. (The engine under the orbit's frozen memory is not exactly
    periodic: the gallop's legs' touch-downs come up to 7 ms off the last interval.)"""
    model = gaits.get(gait).template_model("tuned")
    orbit = find_orbit(model, 3.0)
    z, pitch, vx, w = (float(c) for c in orbit.section_state)
    T = orbit.period_s
    t_a = 3.0 * T + 0.37 * T  # mid-stride, after three strides on the orbit

    def run(duration):
        controller = TemplateController(model, adapt=False)  # the orbit's own stride map
        controller.restore(orbit.memory)
        res = TemplateEngine(model).simulate(
            controller, (0.0, z, pitch, vx, 0.0, w), duration, lambda t: orbit.speed_command_m_s, reset=False
        )
        assert not res.fell
        return controller, res

    controller, res_a = run(t_a)
    n = len(model.legs)
    last_td = np.full(n, math.nan)
    stance_s, stride_s = np.full(n, math.nan), np.full(n, math.nan)
    for t, leg, kind in res_a.events:  # what TemplateMode records of its events
        if kind == TOUCHDOWN:
            stride_s[leg] = t - last_td[leg]
            last_td[leg] = t
        elif kind == LIFTOFF:
            stance_s[leg] = t - last_td[leg]
    touchdown, stance_time, period = template_timing(controller, stance_s, stride_s, t_a)
    assert np.array_equal(touchdown, last_td)
    steps = int(math.ceil(T / DT))
    in_stance_now = np.array([lm.contact for lm in controller.mem.legs])
    predicted = stance_along(
        (touchdown / period) % 1.0, stance_time / period, (t_a / period) % 1.0, period, DT, steps, in_stance_now
    )

    _, res_b = run(t_a + T + 0.05)
    log = res_b.log
    mids = t_a + (np.arange(steps) + 0.5) * DT
    rows = np.searchsorted(log["t"], mids)
    actual = log["contact"][rows].astype(bool)
    events = np.array([t for t, _, kind in res_b.events if kind in (TOUCHDOWN, LIFTOFF) and t > t_a - 0.01])
    near = np.array([np.abs(events - m).min() < 0.5 * DT for m in mids])
    assert actual[1:].any(axis=0).all()  # every leg has a stance in the stride
    assert np.array_equal(predicted[1:][~near[1:]], actual[1:][~near[1:]])
    assert np.array_equal(predicted[0], actual[0])


@pytest.fixture(scope="module")
def template_mpc_run():
    """A 0.5 s flying start of the free-root bound at 3 m/s in template mode under ``--controller mpc``,
    with every horizon the MPC asked for and the measurement it was built from."""
    from wbc.sim.run import SimRequest, build

    setup = build(SimRequest(gait="bound", root="free", profile="flying:3", controller="mpc", duration_s=0.5))
    source = setup.source
    seen = []
    horizon = source.horizon

    def recording(t, terms, ref, dt_s, steps, com_offset_m):
        h = horizon(t, terms, ref, dt_s, steps, com_offset_m)
        seen.append((np.array(terms.p_feet), ref.contact.copy(), h))
        return h

    source.horizon = recording
    slog = setup.sim.run()
    return setup, slog, seen


def test_stance_footholds_are_the_measured_feet(template_mpc_run):
    setup, _, seen = template_mpc_run
    r = setup.robot.foot_radius_m
    checked = 0
    for p_feet, contact, h in seen:
        assert h.stance.shape == (h.footholds_m.shape[0], 4) and h.com_m.shape == (h.stance.shape[0] + 1, 3)
        for i in np.flatnonzero(contact):
            ground = p_feet[i] - np.array([0.0, 0.0, r])
            k = 0
            while k < h.stance.shape[0] and h.stance[k, i]:  # until it lifts off, where it stands
                assert np.array_equal(h.footholds_m[k, i], ground)
                k += 1
                checked += 1
        assert not h.footholds_m[~h.stance].any() and not h.forces_n[~h.stance].any()
    assert checked > 50


def test_template_mode_runs_under_the_mpc(template_mpc_run):
    setup, slog, seen = template_mpc_run
    assert slog.status == "completed"
    stats = setup.controller.source.stats
    assert stats.plans >= 20 and stats.failures == 0  # every 20 ms, each solved
    vx = slog.arrays()["v"][:, 0]
    assert abs(vx[-100:].mean() - 3.0) < 0.5
