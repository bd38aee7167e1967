"""Templates fitted to a robot's actuator limits (``ocp.templates.effort``): the stance torques J^T f of
the fitted template along its periodic orbit are inside the joint limits; the pantograph's fit is the
similar template itself."""

from __future__ import annotations

import copy
import os

import numpy as np
import pytest

import robots
from ocp.templates import effort, periodic
from ocp.templates.effort import EFFORT_TARGET, leg_reach_m, stance_effort
from ocp.templates.robot import similar_template, template_for_robot


def _orbit_run(model, speed_m_s: float):
    """One stride of ``model``'s periodic orbit at ``speed_m_s``, logged."""
    orbit = periodic.find_orbit(model, speed_m_s)
    return periodic.StrideMap(model, orbit.memory).run(orbit.section_state, orbit.speed_command_m_s, log=True)


@pytest.fixture(scope="module")
def solo12():
    return robots.load("solo12", "planar")


def test_solo12_fitted_stance_inside_joint_limits(solo12):
    """The similar (Froude) bound asks solo12's knees for more than their 2.7 N m along its 1 m/s
    orbit; the fitted one stays inside every joint's limit on the same orbit speed."""
    similar = similar_template("bound", solo12)
    fitted = template_for_robot("bound", solo12)
    assert fitted != similar
    before = stance_effort(solo12, similar, _orbit_run(similar, 1.0))
    after = stance_effort(solo12, fitted, _orbit_run(fitted, 1.0))
    assert before > 1.1
    assert after < 1.0
    # the relief stays within the leg's reach (straight knee: thigh + shank, 0.32 m)
    assert leg_reach_m(solo12) == pytest.approx(0.32, abs=2e-3)
    assert max(leg.max_length_m for leg in fitted.legs) < leg_reach_m(solo12)


def test_leg_force_capacity_matches_finite_differences_of_the_feet(solo12):
    """The capacity of a template leg is the axial force at which the first of its feet's joints
    reaches its torque limit: each joint's torque for a unit force along the leg is the virtual
    work ``f . dp_foot/dq`` (central differences of the feet's positions, no Jacobian), summed over
    the pair's two feet. Shorter legs bend the knee more and carry less."""
    import pinocchio as pin

    model = template_for_robot("bound", solo12)
    lengths = np.array([0.20, 0.26])
    cap = effort.leg_force_capacity_n(solo12, model, lengths)
    assert cap.shape == (2, 2)
    assert np.all(cap[:, 0] < cap[:, 1])  # the bent knee carries less
    # the stance configuration of the 0.20 m column: feet straight below their hips
    pm, data = solo12.model, solo12.model.createData()
    q = solo12.q_standing.copy()
    pin.framesForwardKinematics(pm, data, q)
    targets = np.array([data.oMf[f].translation for f in solo12.foot_frame_ids])
    hips = np.array([data.oMf[h].translation for h in solo12.hip_frame_ids])
    targets[:, 0] = hips[:, 0]
    targets[:, 2] = hips[:, 2] - lengths[0]
    q = solo12.feet_inverse_kinematics(q, targets)
    nrv = solo12.state_map.n_root_v

    def feet(qq):
        pin.framesForwardKinematics(pm, data, qq)
        return np.array([data.oMf[f].translation for f in solo12.foot_frame_ids])

    p0 = feet(q)
    per_foot = []
    for i in range(4):
        along = hips[i] - p0[i]
        along[1] = 0.0
        along /= np.linalg.norm(along)
        tau = np.zeros(pm.nv - nrv)
        for j in range(pm.nv - nrv):
            dq = np.zeros(pm.nv)
            dq[nrv + j] = 1e-6
            dp = feet(pin.integrate(pm, q, dq)) - feet(pin.integrate(pm, q, -dq))
            tau[j] = along @ dp[i] / 2e-6
        per_foot.append(1.0 / np.max(np.abs(tau) / solo12.limits.force_max))
    assert cap[0, 0] == pytest.approx(per_foot[0] + per_foot[1], rel=1e-5)  # front: FL + FR
    assert cap[1, 0] == pytest.approx(per_foot[2] + per_foot[3], rel=1e-5)


def test_solo12_fitted_template_peak_force_within_the_legs_capacity(solo12):
    """Along its periodic 1 m/s stride the fitted solo12 bound asks each template leg at most 0.9 of
    the force its legs can push at that leg length (the similar template asks more than they can)."""
    fitted = template_for_robot("bound", solo12)
    similar = similar_template("bound", solo12)

    def peak_ratio(model):
        lengths = np.linspace(0.5 * model.legs[0].rest_length_m, model.legs[0].max_length_m, 12)
        cap = effort.leg_force_capacity_n(solo12, model, lengths)
        log = _orbit_run(model, 1.0).log
        force = np.hypot(log["force_x"], log["force_z"])
        down = log["contact"] > 0.5
        return max(
            float(np.max(force[down[:, j], j] / np.interp(log["leg_length"][down[:, j], j], lengths, cap[j])))
            for j in range(len(model.legs))
        )

    assert peak_ratio(fitted) < 0.9
    assert peak_ratio(similar) > 1.0


def test_solo12_knee_effort_matches_the_leg_triangle(solo12):
    """For a vertical stance force under the hip the knee torque is F times the knee's distance from
    the hip-foot line, sqrt(a^2 - (l/2)^2) for solo12's equal 0.16 m thigh and shank: the effort of a
    one-sample stance equals that over 2.7 N m (the hip pitch joint carries nothing)."""
    from types import SimpleNamespace

    model = similar_template("bound", solo12)
    length, force = 0.22, 20.0  # m, N per foot
    front = model.legs[0]
    log = {
        "t": np.array([0.0]),
        "x": np.array([0.0]),
        "z": np.array([length - front.hip_z_m]),
        "pitch": np.array([0.0]),
        "contact": np.array([[1.0, 0.0]]),
        "foot_x": np.array([[front.hip_x_m, np.nan]]),
        "force_x": np.array([[0.0, 0.0]]),
        "force_z": np.array([[2.0 * force, 0.0]]),
    }
    effort = stance_effort(solo12, model, SimpleNamespace(fell=False, log=log))
    knee_arm = np.sqrt(0.16**2 - (length / 2) ** 2)
    assert effort == pytest.approx(force * knee_arm / 2.7, rel=0.03)


@pytest.mark.parametrize("name", ["bound", "gallop"])
def test_pantograph_fit_unchanged(name):
    """The pantograph's cylinders carry its template's stance with room (effort about 0.4): the fit
    returns the similar template, field for field."""
    robot = robots.load("pantograph", "planar")
    similar = similar_template(name, robot)
    assert template_for_robot(name, robot) == similar
    before = _robot_arrays(robot)
    assert stance_effort(robot, similar) < EFFORT_TARGET
    # the evaluation works on its own Pinocchio data and copies: the robot the run uses is untouched
    after = _robot_arrays(robot)
    assert before.keys() == after.keys()
    assert all(np.array_equal(before[k], after[k]) for k in before)


def _robot_arrays(robot) -> dict[str, np.ndarray]:
    """Copies of what a closed loop reads from ``robot``: its Pinocchio model and data (placements,
    Jacobians), standing pose, actuation matrix and limits."""
    import pinocchio as pin

    out = {"model": np.frombuffer(robot.model.saveToString().encode(), dtype=np.uint8).copy()}
    out["q_standing"] = robot.q_standing.copy()
    for name, value in robot.limits.as_dict().items():
        if name != "unit":
            out[f"limits.{name}"] = np.array(value)
    data = robot.data if robot.data is not None else robot.model.createData()
    out["data.oMf"] = np.array([m.homogeneous for m in data.oMf])
    out["data.J"] = np.array(data.J)
    out["B"] = np.array(
        robot.actuation_matrix(robot.q_standing, robot.update_kinematics(robot.q_standing, pin.Data(robot.model)))
    )
    return out


def test_fit_cache_key(solo12):
    """The key of a cached fit is the same in every process (a frozenset's order, which repr shows,
    is not: the string hash is salted per process) and changes with the robot's limits and the target."""
    import dataclasses
    import subprocess
    import sys

    # the gallop's schedule has two-leg stance sets; under hash seeds 1 and 4 their repr differs
    code = (
        "import hashlib; from ocp.templates import models; from ocp.templates.digest import canonical as _canonical;"
        "m = models.build('gallop', 'tuned');"
        "print(*(hashlib.sha256(repr(x).encode()).hexdigest() for x in (m, _canonical(m))))"
    )
    reprs, keys = set(), set()
    for seed in (1, 4):
        env = {**os.environ, "PYTHONHASHSEED": str(seed)}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        plain, canonical = out.stdout.split()
        reprs.add(plain)
        keys.add(canonical)
    assert len(reprs) == 2  # the test can see the salt
    assert len(keys) == 1
    bound = similar_template("bound", solo12)
    key = effort.fit_key(bound, solo12, EFFORT_TARGET)
    assert effort.fit_key(bound, solo12, 0.9) != key
    weaker = copy.copy(solo12)
    weaker.actuation = copy.copy(solo12.actuation)
    lim = solo12.limits
    weaker.actuation.limits = dataclasses.replace(lim, force_max=0.9 * lim.force_max)
    assert effort.fit_key(bound, weaker, EFFORT_TARGET) != key
    assert effort.fit_key(similar_template("gallop", solo12), solo12, EFFORT_TARGET) != key


def test_fit_cache_round_trip(solo12, tmp_path, monkeypatch):
    """A fit on disk gives back the template the fit made: :func:`relieved` of the similar template
    at the stored relief and reach (solo12's bound: s > 0), read without running the template."""
    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    similar = similar_template("bound", solo12)
    fit = effort.EffortFit(1.33, 0.89, 0.75, 0.27, 0.625, 0.28)
    key = effort.fit_key(similar, solo12, EFFORT_TARGET)
    effort._store_fit(tmp_path / "template_fit" / f"{key}.json", fit)
    monkeypatch.setattr(effort, "_FITS", {})
    monkeypatch.setattr(effort, "_fit", lambda *a: pytest.fail("a cached fit ran the template"))
    fitted, loaded = effort.fit_to_limits(similar, solo12)
    assert loaded == fit
    assert fitted == effort.relieved(similar, 0.75, 0.28)
    assert fitted.legs[0].rest_length_m == pytest.approx(similar.legs[0].rest_length_m + 0.75 * (0.28 - 0.24))
