"""Every registered robot's actuation answers the protocol of robots.actuation consistently with its
MuJoCo model: kind, strokes, force lag, fore-aft units, supply pressure, foot speed limit."""

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_state

import robots
from ocp.problem.actuation import SYMBOLIC_ACTUATION
from robots.actuation import Actuation, ActuationKind
from robots.errors import RobotError

ROBOTS = robots.available()
LAGGED = (mujoco.mjtDyn.mjDYN_FILTER, mujoco.mjtDyn.mjDYN_FILTEREXACT)


@pytest.mark.parametrize("name", ROBOTS)
def test_actuation_answers_like_its_mujoco_model(load_robot, name):
    robot = load_robot(name, "free")
    act, m = robot.actuation, robot.mj_model
    assert isinstance(act, Actuation) and act.kind in ActuationKind and act.kind in SYMBOLIC_ACTUATION
    assert act.nu == m.nu == len(act.names)
    # force lag: MuJoCo's filter time constant of every actuator, 0 for actuators without dynamics
    lagged = np.isin(m.actuator_dyntype, LAGGED)
    for i in range(m.nu):
        lag = float(m.actuator_dynprm[i, 0]) if lagged[i] else 0.0
        assert lag == pytest.approx(act.force_lag_s, abs=1e-15), act.names[i]
    # strokes: cylinders act through sites (MuJoCo's actuator_length is the stroke), motors on joints
    trn = mujoco.mjtTrn.mjTRN_SITE if act.has_strokes else mujoco.mjtTrn.mjTRN_JOINT
    assert (m.actuator_trntype == trn).all()
    assert (act.limits.stroke_min_m is not None) == act.has_strokes
    # fore-aft units: the stroke axis (MuJoCo gear) along the trunk's x
    fore_aft = act.fore_aft_units()
    assert fore_aft.shape == (act.nu,) and fore_aft.dtype == bool
    assert np.array_equal(fore_aft, act.has_strokes & (m.actuator_gear[:, 0] != 0.0))
    assert fore_aft.sum() == (act.nu // 2 if act.has_strokes else 0)
    # force limits are MuJoCo's control range
    assert np.allclose(m.actuator_ctrlrange[:, 0], act.limits.force_min)
    assert np.allclose(m.actuator_ctrlrange[:, 1], act.limits.force_max)


@pytest.mark.parametrize("name", ROBOTS)
def test_strokes_are_mujocos_actuator_lengths(load_robot, name):
    robot = load_robot(name, "free")
    act = robot.actuation
    q, v = random_state(robot, np.random.default_rng(0))
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    if not act.has_strokes:
        with pytest.raises(RobotError, match="no strokes"):
            act.strokes(data)
        return
    d = mujoco.MjData(robot.mj_model)
    d.qpos[:], d.qvel[:] = robot.to_mujoco(q, v)
    mujoco.mj_forward(robot.mj_model, d)
    assert np.allclose(act.strokes(data), d.actuator_length, atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_supply_pressure_scales_the_envelope(load_robot, name):
    """At f times the supply pressure the stall forces are f times nominal and a rod moving at
    sqrt(f) times the nominal no-load speed can no longer push (or pull, retracting)."""
    robot = load_robot(name, "planar")
    act, lim = robot.actuation, robot.limits
    rates = np.zeros(act.nu)
    lo, hi = act.bounds_at_rates(rates)
    assert np.array_equal(lo, lim.force_min) and np.array_equal(hi, lim.force_max)
    if not act.supports_supply_pressure:
        with pytest.raises(RobotError, match="no supply pressure"):
            act.bounds_at_rates(rates, 0.5)
        return
    f = 0.5
    lo, hi = act.bounds_at_rates(rates, f)
    assert np.allclose(lo, f * lim.force_min) and np.allclose(hi, f * lim.force_max)
    speed = math.sqrt(f) * lim.rod_speed_max_m_s
    assert np.allclose(act.bounds_at_rates(speed, f)[1], 0.0, atol=1e-9)
    assert np.allclose(act.bounds_at_rates(-speed, f)[0], 0.0, atol=1e-9)
    assert np.allclose(act.bounds_at_rates(speed, f)[0], f * lim.force_min)  # against the motion: all of it


@pytest.mark.parametrize("name", ROBOTS)
def test_foot_speed_limit_from_the_kinematics(load_robot, name):
    """The foot's speed relative to its hip (trunk frame) when one actuator runs at its speed limit
    and the others stand still, at the standing pose: the largest over the actuators, per unit
    moved axis, is at most the stated foot speed limit (cylinders: exactly n times the rod speed)."""
    robot = load_robot(name, "planar")
    act = robot.actuation
    model, data = robot.model, robot.model.createData()
    q = robot.q_standing
    robot.update_kinematics(q, data)
    B = act.matrix(model, data, q)  # rates = B^T v: joint velocities that move one actuator alone
    nr = robot.root_kind.nv
    Bj = B[nr:]  # actuated block (square: as many actuators as leg joints)
    limit = act.foot_speed_limit_m_s(robot.leg_rest_length_m)
    speed_max = act.limits.rod_speed_max_m_s if act.has_strokes else act.limits.velocity_max
    lwa = pin.LOCAL_WORLD_ALIGNED
    R = data.oMf[model.getFrameId(robot.trunk_frame)].rotation
    J = [
        pin.getFrameJacobian(model, data, model.getFrameId(f), lwa)[:3, nr:]
        - pin.getFrameJacobian(model, data, model.getFrameId(h), lwa)[:3, nr:]
        for f, h in zip(robot.feet, robot.hip_frames, strict=True)
    ]
    fastest = 0.0
    for i in range(act.nu):
        rates = np.zeros(act.nu)
        rates[i] = speed_max[i]
        vj = np.linalg.solve(Bj.T, rates)
        fastest = max(fastest, max(float(np.abs(R.T @ Ji @ vj).max()) for Ji in J))
    if act.has_strokes:
        assert fastest == pytest.approx(limit, rel=1e-9)
    else:
        assert fastest <= limit * (1 + 1e-9)
