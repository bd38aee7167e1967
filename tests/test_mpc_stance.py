"""The stance legs' kinematic rows on the trunk's twist (wbc/mpc/stance.py): the left null space of
the legs' joint columns against finite differences of the robot's own kinematics, and the MPC's
plan against the rows."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.mpc import ContactPlan, LegForceMap, MpcWeights, RigidBodyModel, build_horizon, make_solver
from wbc.mpc.horizon import constant_velocity_reference
from wbc.mpc.stance import leg_null_directions, twist_row


def _terms(robot, q, v=None):
    from wbc.compiled_terms import CompiledTickTerms

    terms = CompiledTickTerms(robot, compiled=False)
    terms.update(q, np.zeros(robot.nv) if v is None else v)
    return terms


def _perturbed(robot, rng, scale=0.1):
    import pinocchio as pin

    q = robot.q_standing.copy()
    nr = robot.state_map.n_root_q
    q[nr:] += rng.normal(scale=scale, size=robot.nq - nr)
    turn = pin.exp3(rng.normal(scale=0.3, size=3))  # a tilted, turned trunk
    q[3:7] = pin.Quaternion(turn @ pin.Quaternion(q[3:7]).toRotationMatrix()).coeffs()
    return q


@pytest.mark.parametrize(("name", "rows"), [("pantograph", 1), ("solo12", 0)])
def test_rows_are_the_legs_left_null_space(load_robot, name, rows):
    """At tilted, turned configurations: a trunk twist on the rows keeps each stance foot still
    with some joint velocity (finite differences of the robot's foot positions along the motion);
    a twist off the rows moves the foot by the row's value whatever the joints do. Legs without
    abduction leave one row per foot, solo12's (with abduction) none."""
    import pinocchio as pin

    robot = load_robot(name, "free")
    rng = np.random.default_rng(11)
    nrv = robot.state_map.n_root_v
    data = robot.model.createData()
    for _ in range(3):
        q = _perturbed(robot, rng)
        terms = _terms(robot, q)
        R = np.asarray(terms.trunk_rotation)
        d = leg_null_directions(terms.J_feet, nrv, R)
        assert d.shape == (len(robot.feet), rows, 3)
        if rows == 0:
            continue
        com = pin.centerOfMass(robot.model, data, q)
        feet = robot.foot_positions(q, data)
        J = np.asarray(terms.J_feet)
        for i in range(len(robot.feet)):
            n = R @ d[i, 0]
            assert np.linalg.norm(n) == pytest.approx(1.0)
            assert np.max(np.abs(n @ J[i][:, nrv:])) < 1e-9  # no joint moves the foot along n
            row = twist_row(n, feet[i] - com)  # on (v_com, omega), world
            twist = rng.normal(size=6)
            on = twist - row * (row @ twist) / (row @ row)  # projected onto the row
            for twist_c, expected in ((on, 0.0), (twist, row @ twist)):
                # the root's velocity (local frame) of the trunk moving with twist_c about the CoM
                v_c, omega = twist_c[:3], twist_c[3:]
                v_root = np.concatenate([R.T @ (v_c + np.cross(omega, q[:3] - com)), R.T @ omega])
                v = np.zeros(robot.nv)
                v[:nrv] = v_root
                foot_root = J[i][:, :nrv] @ v_root
                qdot, *_ = np.linalg.lstsq(J[i][:, nrv:], -foot_root, rcond=None)
                v[nrv:] = qdot
                eps = 1e-6
                moved = (robot.foot_positions(pin.integrate(robot.model, q, v * eps), data)[i] - feet[i]) / eps
                # the joints cancel all but the row's direction; along it the foot moves by the row
                assert np.linalg.norm(moved - n * expected) < 1e-4 * (1.0 + np.linalg.norm(twist))


def _turning_problem(robot, model, leg_directions, yaw_rate=0.5, phase=0.0):
    from ocp.gaits import get

    q = robot.q_standing
    x0 = model.state_from_robot(robot, q, np.zeros(robot.nv))
    points = model.contact_points(robot, q)
    T, N, dt = 0.28, 14, 0.02
    x0[model.velocity][0] = 3.0
    height = x0[model.position][-1]
    ref = constant_velocity_reference(model, x0, N, dt, np.array([3.0, 0.0, 0.0]), height, yaw_rate_rad_s=yaw_rate)
    plan = ContactPlan.from_schedule(get("bound").schedule, phase, T, dt, N, points)
    legs = LegForceMap.at_state(robot, q)
    weights = MpcWeights(stance_twist=100.0)  # the rows are opt-in (off by default)
    return build_horizon(model, plan, x0, ref, weights=weights, legs=legs, leg_directions=leg_directions)


def _row_rms(problem, states):
    """RMS of the stance rows (m/s, the weight taken out) over the predicted states."""
    K = problem.stance_rows
    w = np.sqrt(problem.model.gravity_m_s2 * problem.model.leg_length_m) / 10.0  # 1 / sqrt(100 / (g l))
    values = np.einsum("kri,ki->kr", K, states[1:])[np.any(K != 0, axis=2)] * w
    return float(np.sqrt(np.mean(values**2)))


def test_the_plan_meets_the_stance_rows(load_robot):
    """The pantograph bounding at 3 m/s asked to turn at 0.5 rad/s: without the rows its plan yaws
    the trunk against what the stance legs allow; with them (the default weight 100) the predicted
    states keep the rows to a small fraction of that, by the cost the condensed QP adds (the
    compiled and the numpy products give the same forces to 1e-8 N), and the cost the solver
    minimised is the problem's own (the rows included)."""
    from wbc.mpc.condensed import condense
    from wbc.mpc.solver import ProxSuiteDense

    robot = load_robot("pantograph", "free")
    model = RigidBodyModel.from_robot(robot, backend="casadi-vm")
    terms = _terms(robot, robot.q_standing)
    d = leg_null_directions(terms.J_feet, robot.state_map.n_root_v, terms.trunk_rotation)
    for phase in (0.0, 0.5):
        free = _turning_problem(robot, model, None, phase=phase)
        kept = _turning_problem(robot, model, d, phase=phase)
        assert free.stance_rows is None and kept.stance_rows is not None
        a = make_solver("proxsuite").solve(free)
        b = ProxSuiteDense().solve(kept)
        c = ProxSuiteDense(compiled=False).solve(kept)
        assert a.ok and b.ok and c.ok
        np.testing.assert_allclose(b.forces_n, c.forces_n, rtol=0, atol=1e-8)
        rms_free = _row_rms(kept, a.states)
        rms_kept = _row_rms(kept, b.states)
        assert rms_kept < 0.25 * rms_free, (rms_free, rms_kept)
        # the condensed QP's objective is the problem's cost (up to its constant)
        cq = condense(kept)
        u_hat = b.u / cq.scale
        lhs = 0.5 * u_hat @ cq.H @ u_hat + cq.g @ u_hat  # minus its value at zero forces, 0
        rhs = kept.cost(b.u) - kept.cost(np.zeros_like(b.u))
        assert lhs == pytest.approx(rhs, rel=1e-8)


def test_solo12_and_rails_get_no_rows(load_robot):
    """Legs with abduction leave no direction; on rails the rows lie on axes the model does not have."""
    for name, root in (("solo12", "free"), ("pantograph", "planar")):
        robot = load_robot(name, root)
        model = RigidBodyModel.from_robot(robot, backend="casadi-vm")
        terms = _terms(robot, robot.q_standing)
        d = leg_null_directions(terms.J_feet, robot.state_map.n_root_v, terms.trunk_rotation)
        q = robot.q_standing
        x0 = model.state_from_robot(robot, q, np.zeros(robot.nv))
        from ocp.gaits import get

        plan = ContactPlan.from_schedule(get("bound").schedule, 0.0, 0.28, 0.02, 14, model.contact_points(robot, q))
        ref = constant_velocity_reference(model, x0, 14, 0.02, np.array([1.0, 0.0, 0.0]), x0[model.position][-1])
        weights = MpcWeights(stance_twist=100.0)
        assert build_horizon(model, plan, x0, ref, weights=weights, leg_directions=d).stance_rows is None, (name, root)
