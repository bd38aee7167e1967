"""The hydraulics module: force-velocity envelope and force lag in closed form."""

import math

import numpy as np

from robots.hydraulics import CylinderSpec, force_envelope, lag_step


def test_envelope_closed_form():
    spec = CylinderSpec()
    push, pull, vmax = spec.push_force_n, spec.pull_force_n, spec.rod_speed_max_m_s
    speeds = vmax * np.array([-1.5, -0.5, 0.0, 0.5, 1.5])
    lo, hi = force_envelope(speeds, np.full(5, push), np.full(5, pull), np.full(5, vmax))
    # pushing while extending at half the speed limit keeps 3/4 of the force; beyond the limit none
    assert np.allclose(hi, [push, push, push, 0.75 * push, 0.0])
    assert np.allclose(lo, [-0.0, -0.75 * pull, -pull, -pull, -pull])


def test_lag_step_is_exact_first_order_response():
    tau, dt = 0.005, 0.0005
    f = np.zeros(1)
    for _ in range(20):
        f = lag_step(f, np.ones(1), dt, tau)
    assert math.isclose(f[0], 1.0 - math.exp(-20 * dt / tau), rel_tol=1e-12)
