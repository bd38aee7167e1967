"""The OCP's symbolic actuation (CasADi SX) equals the robots' numerical one (Pinocchio)."""

import numpy as np
import pytest
from conftest import random_state

from ocp.dynamics import SymbolicDynamics
from ocp.problem.actuation import CylinderSX, JointTorqueSX, symbolic_actuation


@pytest.mark.parametrize("root", ["planar", "free"])
def test_cylinder_matrix_rates_and_strokes_match_robot(load_robot, root):
    robot = load_robot("pantograph", root)
    dyn = SymbolicDynamics(robot.model)
    act = symbolic_actuation(robot, dyn)
    assert isinstance(act, CylinderSX)
    rng = np.random.default_rng(4)
    import pinocchio as pin

    data = robot.model.createData()
    for _ in range(10):
        q, v = random_state(robot, rng)
        B = np.array(act.matrix(q))
        np.testing.assert_allclose(B, robot.actuation_matrix(q), atol=1e-9, rtol=0)
        np.testing.assert_allclose(np.array(act.rates(q, v)).ravel(), robot.actuator_rates(q, v), atol=1e-9, rtol=0)
        pin.framesForwardKinematics(robot.model, data, q)
        np.testing.assert_allclose(np.array(act.strokes(q)).ravel(), robot.actuation.strokes(data), atol=1e-12)


def test_cylinder_matrix_is_virtual_work_of_strokes(load_robot):
    """B^T v equals the finite-difference rate of the strokes along integrate(q, eps v)."""
    robot = load_robot("pantograph", "free")
    dyn = SymbolicDynamics(robot.model)
    act = symbolic_actuation(robot, dyn)
    import pinocchio as pin

    rng = np.random.default_rng(7)
    q, v = random_state(robot, rng)
    eps = 1e-6
    sp = np.array(act.strokes(pin.integrate(robot.model, q, eps * v))).ravel()
    sm = np.array(act.strokes(pin.integrate(robot.model, q, -eps * v))).ravel()
    np.testing.assert_allclose(np.array(act.matrix(q)).T @ v, (sp - sm) / (2 * eps), atol=1e-7)


def test_joint_torque_matrix_is_robot_selection(load_robot):
    robot = load_robot("solo12", "planar")
    act = symbolic_actuation(robot, SymbolicDynamics(robot.model))
    assert isinstance(act, JointTorqueSX)
    q, v = random_state(robot, np.random.default_rng(1))
    np.testing.assert_array_equal(np.array(act.matrix(q)), robot.actuation.B)
    np.testing.assert_allclose(np.array(act.rates(q, v)).ravel(), robot.actuator_rates(q, v))


def test_force_velocity_envelope_is_inside_robot_envelope(load_robot):
    """The smooth OCP envelope never allows a force the robot's envelope (robots.hydraulics) forbids,
    and is within 1 % of push force of it."""
    import casadi as ca

    robot = load_robot("pantograph", "planar")
    act = symbolic_actuation(robot, SymbolicDynamics(robot.model))
    q, v, u = ca.SX.sym("q", robot.nq), ca.SX.sym("v", robot.nv), ca.SX.sym("u", robot.nu)
    cons = {c.name: c.expr for c in act.path_constraints(q, v, u)}
    push = ca.Function("push", [q, v, u], [cons["push_envelope"]])
    pull = ca.Function("pull", [q, v, u], [cons["pull_envelope"]])
    rng = np.random.default_rng(3)
    f0 = robot.limits.force_max
    f_pull = -robot.limits.force_min
    for _ in range(30):
        qk, vk = random_state(robot, rng)
        vk = vk * 0.5
        lo, hi = robot.force_bounds(qk, vk)
        # both constraints are linear in u with slope 1/F0: the largest allowed force in one step
        upper = f0 - np.array(push(qk, vk, f0)).ravel() * f0
        lower = -f_pull + np.array(pull(qk, vk, -f_pull)).ravel() * f_pull
        assert np.all(upper <= hi + 1e-6) and np.all(lower >= lo - 1e-6)
        assert np.all(hi - upper <= 0.01 * f0) and np.all(lower - lo <= 0.01 * f_pull)
