"""Periodic strides: Newton's fixed point, its re-simulation, the OCP export; the long Section-4 runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ocp.templates import models, periodic, scenario


@pytest.fixture(scope="module")
def bound_orbit():
    return periodic.find_orbit(models.build("bound"), 3.0)


def test_newton_fixed_point(bound_orbit):
    o = bound_orbit
    assert o.fixed_point_residual <= 1e-8
    assert o.speed_m_s == pytest.approx(3.0, abs=1e-8)
    assert o.stride_length_m == pytest.approx(o.speed_m_s * o.period_s)


def test_fixed_point_resimulated_returns_to_itself(bound_orbit):
    o = bound_orbit
    smap = periodic.StrideMap(o.model, o.memory)
    y1, period, length = smap(o.section_state, o.speed_command_m_s)
    assert np.max(np.abs(y1 - o.section_state)) <= 1e-8
    # twice round: still on the orbit (no slow drift hidden in one stride)
    y2, _, _ = smap(y1, o.speed_command_m_s)
    assert np.max(np.abs(y2 - o.section_state)) <= 1e-7
    assert period == pytest.approx(o.period_s, abs=1e-12)


def _adapting_strides(model, orbit, speed_m_s: float, strides: int) -> list[np.ndarray]:
    """Section states after each of ``strides`` strides of the *adapting* controller (template
    mode's) started on ``orbit``'s section with its memory, at the set-point ``speed_m_s``."""
    from ocp.templates.controller import TemplateController
    from ocp.templates.engine import TemplateEngine

    engine, ctl = TemplateEngine(model), TemplateController(model)
    ctl.restore(orbit.memory)
    z, th, vx, w = (float(c) for c in orbit.section_state)
    state, out = (0.0, z, th, vx, 0.0, w), []
    for _ in range(strides):
        res = engine.simulate(
            ctl, state, 3.0, lambda t: speed_m_s, log=False, stop_at_section=True, min_section_time_s=1e-9, reset=False
        )
        x, z, th, vx, vz, w = res.state
        out.append(np.array([z, th, vx, w]))
        ctl.restore(ctl.snapshot(res.t))  # the next stride from t = 0 and x = 0, as this one
        for g in ctl.mem.groups:
            g.x_td -= x
        state = (0.0, z, th, vx, vz, w)
    return out


def test_closed_loop_orbit_is_a_fixed_point_of_the_adapting_controller(bound_orbit):
    """Template mode's controller adapts (integrals, timing, stride-averaged speed): from the frozen
    map's memory its first stride leaves the orbit (the warm-up's touch-down positions made the
    first stride-averaged speed absurd and the speed integral jumped to its bound); from
    :func:`periodic.closed_loop_orbit` it returns to the section to 1e-6, stride after stride, at
    the set-point speed, with its apex at the apex set-point on average."""
    model = bound_orbit.model
    frozen = _adapting_strides(model, bound_orbit, 3.0, 1)
    assert np.max(np.abs(frozen[0] - bound_orbit.section_state)) > 1e-2
    closed = periodic.closed_loop_orbit(bound_orbit, 3.0)
    assert closed.fixed_point_residual <= 1e-8
    assert closed.speed_command_m_s == 3.0
    assert closed.stride_length_m / closed.period_s == pytest.approx(3.0, abs=1e-6)
    for y in _adapting_strides(model, closed, 3.0, 3):
        assert np.max(np.abs(y - closed.section_state)) <= 1e-6


def test_export_for_the_ocp(bound_orbit):
    info, arrays = periodic.export(bound_orbit)
    assert set(info["legs"]) == {"FL", "FR", "HL", "HR"}
    assert info["legs"]["FL"]["force_share"] == 0.5
    assert info["legs"]["FL"]["touchdown_s"] == info["legs"]["FR"]["touchdown_s"]
    t = arrays["t"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(info["period_s"])
    # the ground forces carry the weight over a stride: mean vertical force = m g (to the trapezoid
    # error of the 1 kHz samples across the force steps at touch-down and lift-off)
    fz = sum(arrays[f"force_{leg}"][:, 1] for leg in ("FL", "FR", "HL", "HR"))
    mean_fz = np.trapezoid(fz, t) / info["period_s"]
    m_g = info["body_mass_kg"] * 9.81
    assert mean_fz == pytest.approx(m_g, rel=5e-3)
    body = arrays["body"]
    assert body[-1, 0] - body[0, 0] == pytest.approx(info["stride_length_m"], abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", models.template_names())
def test_paper_profile_acceptance(name):
    _, s = scenario.run(name, "tuned", "paper")
    assert not s["fell"]
    assert s["speed_rms_error_m_s"] <= 0.1
    lo, hi = s["apex_height_range_m"]
    assert abs(lo - s["apex_height_setpoint_m"]) <= 0.05 and abs(hi - s["apex_height_setpoint_m"]) <= 0.05


def test_periodic_orbit_is_kept_on_disk_and_read_back_exactly(bound_orbit, tmp_path, monkeypatch):
    """A flying start's orbit is found once per cache: a later process reads the same orbit
    (section state and controller memory bit for bit, so the stride map returns to it), an
    unreadable entry is found again, and nothing is searched when the entry is good."""
    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    monkeypatch.setattr(periodic, "_ORBITS", {})
    model = models.build("bound")
    first = periodic.periodic_orbit(model, 3.0)
    np.testing.assert_array_equal(first.section_state, bound_orbit.section_state)
    (entry,) = (tmp_path / "template_orbit").iterdir()

    def no_search(*args, **kwargs):
        raise AssertionError("the orbit was searched again instead of read from the cache")

    monkeypatch.setattr(periodic, "_ORBITS", {})
    monkeypatch.setattr(periodic, "find_orbit", no_search)
    read = periodic.periodic_orbit(model, 3.0)
    np.testing.assert_array_equal(read.section_state, first.section_state)
    assert read.speed_command_m_s == first.speed_command_m_s and read.period_s == first.period_s
    np.testing.assert_array_equal(read.floquet_multipliers, first.floquet_multipliers)
    from ocp.templates.controller import memory_to_json

    assert json.dumps(memory_to_json(read.memory)) == json.dumps(memory_to_json(first.memory))
    y1, period, _ = periodic.StrideMap(read.model, read.memory)(read.section_state, read.speed_command_m_s)
    assert np.max(np.abs(y1 - read.section_state)) <= 1e-8
    assert period == pytest.approx(first.period_s, abs=1e-12)
    # another speed or the closed-loop orbit is another entry
    assert periodic.orbit_key(model, 3.0, False) == entry.stem
    assert periodic.orbit_key(model, 3.0, True) != entry.stem
    assert periodic.orbit_key(model, 3.5, False) != entry.stem

    monkeypatch.undo()
    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    monkeypatch.setattr(periodic, "_ORBITS", {})
    entry.write_bytes(b"not an orbit")
    again = periodic.periodic_orbit(model, 3.0)
    np.testing.assert_array_equal(again.section_state, first.section_state)
    assert entry.read_bytes() != b"not an orbit"
