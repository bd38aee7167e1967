"""The controller's attitude filter (wbc.attitude): exact sensing is followed, white orientation noise is
cut to the complementary filter's closed form, on both root kinds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots import load as load_robot
from wbc.attitude import AttitudeFilter

DT = 0.001


def _motion(robot, n: int, rate=(0.4, 1.5, -0.3)):
    """A trunk turning at a rate that changes through the run: configurations and velocities at 1 kHz
    (the orientation from the rate's exact integral, a small rotation per tick)."""
    root = robot.root_kind
    q = robot.q_standing.copy()
    axes = list(root.rotation_axes)
    qs, vs = [], []
    for k in range(n):
        t = k * DT
        w = np.asarray(rate)[axes] * math.sin(2.0 * math.pi * 1.5 * t + 0.3)
        v = np.zeros(robot.nv)
        v[root.angular_velocity] = w
        qs.append(q.copy())
        vs.append(v)
        t1 = t + DT  # the rate's integral over the tick (one axis at a time: a sine's exact integral)
        phase = 2.0 * math.pi * 1.5
        turn = (np.asarray(rate)[axes] / phase) * (math.cos(phase * t + 0.3) - math.cos(phase * t1 + 0.3))
        root.rotate(q, turn)
    return np.array(qs), np.array(vs)


@pytest.mark.parametrize("root", ["planar", "free"])
def test_attitude_filter_follows_exact_sensing_and_cuts_white_noise(root):
    robot = load_robot("pantograph", root)
    rk = robot.root_kind
    n, tau = 2000, 0.02
    qs, vs = _motion(robot, n)
    filt = AttitudeFilter(robot, tau)
    pairs = enumerate(zip(qs, vs, strict=True))
    err = np.array([rk.rotation_between(filt.estimate(k * DT, q, v), q) for k, (q, v) in pairs])
    assert np.abs(err).max() < 2e-4  # the integration's error only (rates to 1.5 rad/s, 14 rad/s^2)
    # the non-orientation coordinates are the measured ones
    filt.reset()
    q_out = filt.estimate(0.0, qs[5], vs[5])
    keep = np.ones(robot.nq, dtype=bool)
    keep[rk.orientation] = False
    assert np.array_equal(q_out[keep], qs[5][keep])
    # white noise on the orientation: the estimate's error is ANG sqrt(a / (2 - a)), a = dt / tau
    rng = np.random.default_rng(3)
    ang = 0.005
    filt.reset()
    raw, est = [], []
    for k, (q, v) in enumerate(zip(qs, vs, strict=True)):
        qm = q.copy()
        rk.rotate(qm, rng.normal(scale=ang, size=len(rk.rotation_axes)))
        raw.append(rk.rotation_between(q, qm))
        est.append(rk.rotation_between(q, filt.estimate(k * DT, qm, v)))
    raw, est = np.array(raw)[200:], np.array(est)[200:]
    a = DT / tau
    assert raw.std() == pytest.approx(ang, rel=0.1)
    assert est.std() == pytest.approx(ang * math.sqrt(a / (2.0 - a)), rel=0.15)


class _Recording:
    """Four feet where they stand; keeps the configuration each tick hands it."""

    def __init__(self, robot) -> None:
        from robots.statics import static_actuator_forces
        from wbc.reference import WbcReference

        self.ref = WbcReference(contact=np.ones(4, dtype=bool))
        self.ref.forces_n = np.array(static_actuator_forces(robot, robot.q_standing)[1], dtype=float)
        self.ref.feet_position_m = robot.foot_positions(robot.q_standing).copy()
        self.ref.trunk_position_m = robot.q_standing[:3].copy()
        self.ref.joint_positions = robot.q_standing[robot.state_map.n_root_q :]
        self.seen: list[np.ndarray] = []

    def reset(self, t, q, v) -> None:
        pass

    def reference(self, t, q, v, terms, contact):
        self.seen.append(np.array(q))
        return self.ref


def test_the_controller_under_the_mpc_hands_its_source_and_qp_the_filtered_orientation():
    """Under the MPC (``MpcSettings.attitude_filter_s``) the source and the QP's terms get the filter's
    orientation, tick after tick; the QP alone gets the measured one."""
    from conftest import standing_config

    from wbc.controller import WholeBodyController
    from wbc.sources.predictive import MpcSettings

    robot = load_robot("pantograph", "free")
    rk = robot.root_kind
    tau = MpcSettings().attitude_filter_s
    assert tau is not None and standing_config().attitude_filter_s is None
    rng = np.random.default_rng(0)
    v = np.zeros(robot.nv)
    noisy = []
    for _ in range(5):
        q = robot.q_standing.copy()
        rk.rotate(q, rng.normal(scale=0.01, size=3))
        noisy.append(q)
    for config, filtered in ((MpcSettings().qp_config(standing_config()), True), (standing_config(), False)):
        source = _Recording(robot)
        ctl = WholeBodyController(robot, source, config)
        ctl.reset(0.0, noisy[0], v)
        filt = AttitudeFilter(robot, tau)
        for k, q in enumerate(noisy):
            ctl.step(k * DT, q, v, np.ones(4, dtype=bool))
            want = filt.estimate(k * DT, q, v) if filtered else q
            assert np.allclose(source.seen[-1], want, atol=1e-12)
            assert np.allclose(ctl.qp.terms.trunk_rotation, rk.rotation(want), atol=1e-9)
        # the filtered orientation is not the measured one (the noise is 10 mrad per axis)
        if filtered:
            assert np.abs(rk.rotation_between(source.seen[-1], noisy[-1])).max() > 1e-3


@pytest.mark.parametrize("root", ["planar", "free"])
def test_a_non_finite_reading_does_not_stay_in_the_estimate(root):
    """One NaN orientation reading reaches the controller as it is (its own fallback handles the tick); the
    filter then starts over from the next reading instead of carrying the NaN on forever."""
    robot = load_robot("pantograph", root)
    f = AttitudeFilter(robot, 0.02)
    q, v = robot.q_standing.copy(), np.zeros(robot.nv)
    for k in range(5):
        f.estimate(0.001 * k, q, v)
    bad = q.copy()
    bad[robot.root_kind.orientation] = np.nan
    assert not np.isfinite(f.estimate(0.005, bad, v)).all()
    after = f.estimate(0.006, q, v)
    np.testing.assert_array_equal(after, q)  # taken as measured: the start of a new estimate
    assert np.isfinite(f.estimate(0.007, q, v)).all()
