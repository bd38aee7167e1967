"""A gait's stride started at another node (``Gait.shifted``) and a library's phases lined up
(``wbc.sources.gait.align_phases``): gait mode blends two gaits node by node at the same phase, so
two gaits whose strides start at different events must be brought to one phase origin first.

Cheap: the planar 3 m/s bound (solved once per session) shifted by a few nodes keeps its dynamics
(the independent check's residuals) and its schedule matches its stance table; the alignment finds
the shift back, and the blend of a gait with its aligned shifted copy is the gait again (its stance
impulse the weight's), where the unaligned blend loses it.
"""

from __future__ import annotations

import numpy as np
import pytest

from ocp import gaitfile

SHIFT = 7


@pytest.fixture(scope="module")
def bound3(gait_file, load_robot):
    robot = load_robot("pantograph", "planar")
    return robot, gaitfile.load(gait_file("pantograph", "planar", "bound", 3.0), robot)


def test_shifted_stride_keeps_its_dynamics_and_schedule(bound3):
    robot, g = bound3
    s = g.shifted(SHIFT)
    n = g.n_nodes
    before, after = gaitfile.check(g, robot), gaitfile.check(s, robot)
    for key in ("dynamics_abs", "integrator_q", "integrator_v", "periodic_q", "periodic_v", "mean_speed_error_m_s"):
        assert after[key] <= before[key] + 1e-9, (key, before[key], after[key])
    assert np.array_equal(s.schedule.stance_table(n), s.contact)
    np.testing.assert_allclose((np.asarray(g.schedule.touchdown) - SHIFT / n) % 1.0, s.schedule.touchdown)
    # node k of the shifted stride is node k + SHIFT of the gait, x carried continuously from the same start
    np.testing.assert_allclose(s.f[0], g.f[SHIFT])
    np.testing.assert_allclose(s.q[0, 1:], g.q[SHIFT, 1:])
    assert s.q[0, 0] == pytest.approx(g.q[0, 0])
    assert np.all(np.diff(s.q[:, 0]) > 0.0)  # running forward over the whole stride, no jump back
    # and back again
    back = s.shifted(n - SHIFT)
    for name in ("q", "v", "a", "u", "f"):
        np.testing.assert_allclose(getattr(back, name), getattr(g, name), atol=1e-9)


def test_alignment_finds_the_shift_and_the_blend_keeps_the_impulse(bound3):
    from wbc.sources.gait import GaitTable, align_phases, blend, schedule_agreement

    robot, g = bound3
    late = g.shifted(SHIFT)
    assert schedule_agreement(g.schedule, late.schedule) < 0.9
    aligned = align_phases([g, late])[1]
    assert schedule_agreement(g.schedule, aligned.schedule) == pytest.approx(1.0)
    np.testing.assert_allclose(aligned.f, g.f, atol=1e-9)

    # the stride's vertical impulse of the 50/50 blend (gait mode's between two library speeds)
    def impulse(a, b):
        ta, tb = GaitTable(robot, a), GaitTable(robot, b)
        phases = (np.arange(g.n_nodes) + 0.5) / g.n_nodes
        fz = [blend(ta.sample(p), tb.sample(p), 0.5)["forces"][:, 2].sum() for p in phases]
        return float(np.sum(fz) * g.dt)

    weight_impulse = robot.mass_kg * 9.81 * g.period_s
    assert impulse(g, aligned) == pytest.approx(impulse(g, g), rel=1e-9)
    assert impulse(g, g) == pytest.approx(weight_impulse, rel=0.02)
    # unaligned, the blend halves each stance's force where the copy is in flight: the pairs' stances
    # disagree, and the peak force of the blended stride drops
    ta, tl = GaitTable(robot, g), GaitTable(robot, late)
    phases = (np.arange(g.n_nodes) + 0.5) / g.n_nodes
    peak_aligned = max(
        blend(ta.sample(p), GaitTable(robot, aligned).sample(p), 0.5)["forces"][:, 2].sum() for p in phases
    )
    peak_late = max(blend(ta.sample(p), tl.sample(p), 0.5)["forces"][:, 2].sum() for p in phases)
    assert peak_late < 0.8 * peak_aligned
