"""Pinocchio and MuJoCo describe the same robots: mass, CoM, mass matrix, bias forces, feet,
accelerations and generalised forces through the state map, actuation moment arms."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import ROBOT_ROOTS, random_state

N_STATES = 20
REL = 1e-6


def rel_err(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1.0))


def mj_state(robot, q, v):
    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = robot.to_mujoco(q, v)
    mujoco.mj_forward(m, d)
    return m, d


def full_m(m, d):
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_state_map_roundtrip(load_robot, name, root):
    robot = load_robot(name, root)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v = random_state(robot, rng)
        q2, v2 = robot.from_mujoco(*robot.to_mujoco(q, v))
        assert np.allclose(q2, q, atol=1e-12) and np.allclose(v2, v, atol=1e-12)


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_pinocchio_and_mujoco_agree(load_robot, name, root):
    robot = load_robot(name, root)
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(1)
    assert rel_err(pin.computeTotalMass(model), sum(robot.mj_model.body_mass)) < 1e-12
    worst = {}
    for _ in range(N_STATES):
        q, v = random_state(robot, rng)
        m, d = mj_state(robot, q, v)
        M_mj = full_m(m, d)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        errs = {
            "com": rel_err(pin.centerOfMass(model, data, q), d.subtree_com[0]),
            "mass_matrix": rel_err(robot.state_map.mass_matrix_from_mujoco(q, M_mj), M),
            "bias": rel_err(
                robot.state_map.bias_from_mujoco(q, v, d.qfrc_bias, M_mj),
                pin.nonLinearEffects(model, data, q, v),
            ),
        }
        feet = robot.foot_positions(q, data)
        sites = np.array([d.site(f).xpos for f in robot.feet])
        errs["feet"] = rel_err(sites, feet)
        for k, e in errs.items():
            worst[k] = max(worst.get(k, 0.0), e)
    print(name, root, worst)
    assert all(e < REL for e in worst.values()), worst


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_acceleration_and_force_maps(load_robot, name, root):
    """MuJoCo's forward dynamics under an applied generalised force equals Pinocchio's ABA, once
    accelerations (with the Tdot v term) and forces are mapped."""
    robot = load_robot(name, root)
    model, data = robot.model, robot.model.createData()
    m = robot.mj_model
    rng = np.random.default_rng(2)
    saved = m.opt.disableflags
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    try:
        for _ in range(N_STATES):
            q, v = random_state(robot, rng)
            d = mujoco.MjData(m)
            d.qpos[:], d.qvel[:] = robot.to_mujoco(q, v)
            d.qfrc_applied[:] = rng.normal(size=m.nv) * 10
            mujoco.mj_forward(m, d)
            a_mj = robot.state_map.acc_from_mujoco(q, v, d.qacc)
            tau = robot.state_map.force_from_mujoco(q, d.qfrc_applied)
            a_pin = pin.aba(model, data, q, v, tau)
            assert rel_err(a_mj, a_pin) < REL
            assert np.allclose(robot.state_map.force_to_mujoco(q, tau), d.qfrc_applied)
            assert rel_err(robot.state_map.acc_to_mujoco(q, v, a_pin), d.qacc) < REL
    finally:
        m.opt.disableflags = saved


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_actuation_matrix_equals_mujoco_moments(load_robot, name, root):
    robot = load_robot(name, root)
    m = robot.mj_model
    rng = np.random.default_rng(3)
    for _ in range(N_STATES):
        q, v = random_state(robot, rng)
        m, d = mj_state(robot, q, v)
        moment = np.zeros((m.nu, m.nv))
        mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        B_mj = robot.state_map.force_from_mujoco(q, moment.T)  # tau_pin = T^T tau_mj, column by column
        B = robot.actuation_matrix(q)
        assert np.max(np.abs(B - B_mj)) < 1e-9 * max(1.0, np.max(np.abs(B)))
        # virtual work with MuJoCo's own actuator forces and velocities: tau^T v = u^T s_dot
        u = rng.uniform(robot.limits.force_min, robot.limits.force_max)
        d.act[:] = u if m.na else 0.0
        d.ctrl[:] = u
        mujoco.mj_forward(m, d)
        tau = robot.state_map.force_from_mujoco(q, d.qfrc_actuator)
        assert np.isclose(tau @ v, u @ d.actuator_velocity, rtol=1e-9, atol=1e-9)
        assert np.allclose(robot.actuator_rates(q, v), d.actuator_velocity, atol=1e-10)


@pytest.mark.parametrize("root", ["planar", "free"])
def test_stroke_jacobian_finite_differences(load_robot, root):
    robot = load_robot("pantograph", root)
    model, data = robot.model, robot.model.createData()
    t = robot.actuation.transmission
    rng = np.random.default_rng(4)
    eps = 1e-6
    for _ in range(N_STATES):
        q, v = random_state(robot, rng)
        robot.update_kinematics(q, data)
        J = t.stroke_jacobian(model, data)
        s0 = t.strokes(data)
        m, d = mj_state(robot, q, v)
        assert np.allclose(s0, d.actuator_length, atol=1e-12), "strokes differ from MuJoCo's actuator_length"
        Jfd = np.zeros_like(J)
        for i in range(model.nv):
            dv = np.zeros(model.nv)
            dv[i] = eps
            sp = t.strokes(robot.update_kinematics(pin.integrate(model, q, dv), data))
            sm = t.strokes(robot.update_kinematics(pin.integrate(model, q, -dv), data))
            Jfd[:, i] = (sp - sm) / (2 * eps)
        assert np.max(np.abs(J - Jfd)) < 1e-7


def test_cylinder_force_torque_maps_invert(load_robot):
    robot = load_robot("pantograph", "free")
    t = robot.actuation.transmission
    rng = np.random.default_rng(5)
    q, _ = random_state(robot, rng)
    robot.update_kinematics(q)
    J = t.stroke_jacobian(robot.model, robot.data)
    F = rng.uniform(-5000, 9000, size=robot.nu)
    assert np.allclose(t.forces(J, t.torques(J, F)), F, rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_mujoco_force_lag_is_the_actuation_models(load_robot, name, root):
    """One parameter source: the first-order force lag MuJoCo simulates (``dynprm[0]`` of filter
    actuators) is the one the controllers compensate (``robot.actuation.force_lag_s``)."""
    robot = load_robot(name, root)
    m = robot.mj_model
    lagged = np.isin(m.actuator_dyntype, (mujoco.mjtDyn.mjDYN_FILTER, mujoco.mjtDyn.mjDYN_FILTEREXACT))
    simulated = float(m.actuator_dynprm[lagged, 0].max()) if lagged.any() else 0.0
    assert simulated == pytest.approx(robot.actuation.force_lag_s, abs=1e-12)
