"""The SX dynamics of ``ocp.dynamics`` against Pinocchio, and their derivatives against finite differences.

Every quantity is compared with Pinocchio at 20 random states (q within finite bounds, v and a
standard normal) on solo12 with a free-flyer root, a planar composite root (PX, PZ, RY) and a fixed
base, plus a small synthetic model that exercises the remaining joint types.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from ocp import OcpError
from ocp.dynamics import SymbolicDynamics

N_STATES = 20
TOL = 1e-9


def _solo12_urdf() -> Path:
    """solo12's URDF from example-robot-data (a dependency of the project: missing, it is an error)."""
    from robots.erd import erd_file

    return erd_file("solo_description/robots/solo12.urdf")


def _planar_root() -> pin.JointModelComposite:
    root = pin.JointModelComposite()
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    return root


def _random_inertia(rng: np.random.Generator) -> pin.Inertia:
    a = rng.normal(size=(3, 3))
    return pin.Inertia(float(rng.uniform(0.5, 2.0)), rng.normal(size=3) * 0.1, a @ a.T + 0.1 * np.eye(3))


def _random_placement(rng: np.random.Generator) -> pin.SE3:
    return pin.exp6(rng.normal(size=6) * 0.5)


def _unit(axis: list[float]) -> np.ndarray:
    return np.asarray(axis) / np.linalg.norm(axis)


def _synthetic_model() -> pin.Model:
    """Free root → composite (RevoluteUnaligned, PY with offsets) → RUBY → PrismaticUnaligned → RZ,
    with a second branch, random placements and inertias, and a frame on the universe."""
    rng = np.random.default_rng(7)
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.3, -0.2, -9.81]), np.zeros(3))
    base = model.addJoint(0, pin.JointModelFreeFlyer(), _random_placement(rng), "base")
    model.appendBodyToJoint(base, _random_inertia(rng), pin.SE3.Identity())
    composite = pin.JointModelComposite()
    composite.addJoint(pin.JointModelRevoluteUnaligned(_unit([0.2, 0.5, -0.8])), _random_placement(rng))
    composite.addJoint(pin.JointModelPY(), _random_placement(rng))
    parent = base
    joints = [
        ("composite", composite),
        ("unbounded", pin.JointModelRUBY()),
        ("slider", pin.JointModelPrismaticUnaligned(_unit([1.0, 1.0, 0.0]))),
        ("roll", pin.JointModelRZ()),
    ]
    for name, joint in joints:
        parent = model.addJoint(parent, joint, _random_placement(rng), name)
        model.appendBodyToJoint(parent, _random_inertia(rng), pin.SE3.Identity())
    side = model.addJoint(base, pin.JointModelRX(), _random_placement(rng), "side")
    model.appendBodyToJoint(side, _random_inertia(rng), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", parent, _random_placement(rng), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("side_tip", side, _random_placement(rng), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("world_marker", 0, _random_placement(rng), pin.FrameType.OP_FRAME))
    return model


def _build(kind: str) -> pin.Model:
    if kind == "synthetic":
        return _synthetic_model()
    urdf = str(_solo12_urdf())
    roots = {"free": pin.JointModelFreeFlyer(), "planar": _planar_root()}
    return pin.buildModelFromUrdf(urdf, roots[kind]) if kind in roots else pin.buildModelFromUrdf(urdf)


MODEL_KINDS = ["free", "planar", "fixed", "synthetic"]


@pytest.fixture(scope="module", params=MODEL_KINDS)
def case(request):
    model = _build(request.param)
    return model, SymbolicDynamics(model)


def _bounds(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    lower = np.maximum(model.lowerPositionLimit, -1.0)
    upper = np.minimum(model.upperPositionLimit, 1.0)
    return lower, upper


def _states(model: pin.Model, seed: int = 0):
    rng = np.random.default_rng(seed)
    lower, upper = _bounds(model)
    np.random.seed(seed)  # pin.randomConfiguration draws from its own generator; keep runs repeatable
    for _ in range(N_STATES):
        q = pin.randomConfiguration(model, lower, upper)
        yield q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def _close(actual, expected, tol: float = TOL) -> float:
    """Assert ``|actual - expected|_inf <= tol * max(1, |expected|_inf)``; return the error."""
    actual = np.asarray(actual, dtype=float).reshape(np.shape(expected))
    error = float(np.max(np.abs(actual - expected))) if np.size(expected) else 0.0
    assert error <= tol * max(1.0, float(np.max(np.abs(expected), initial=0.0))), error
    return error


def _full(upper: np.ndarray) -> np.ndarray:
    return np.triu(upper) + np.triu(upper, 1).T


def _frames_function(dyn: SymbolicDynamics) -> ca.Function:
    """Positions, rotations and Jacobians of every frame in one Function (the expression API)."""
    q = ca.SX.sym("q", dyn.nq)
    e = dyn.expressions
    outs = []
    for name in dyn.frame_names:
        outs += [e.frame_position(name, q), e.frame_rotation(name, q), e.frame_jacobian(name, q)]
    return ca.Function("frames", [q], outs)


def test_rnea_matches_pinocchio(case):
    model, dyn = case
    data = model.createData()
    for q, v, a in _states(model):
        _close(dyn.rnea(q, v, a), pin.rnea(model, data, q, v, a))


def test_mass_matrix_matches_pinocchio_and_is_symmetric(case):
    model, dyn = case
    data = model.createData()
    for q, _, _ in _states(model):
        mass = np.array(dyn.mass_matrix(q))
        _close(mass, _full(pin.crba(model, data, q)))
        np.testing.assert_array_equal(mass, mass.T)


def test_nonlinear_effects_and_gravity_match_pinocchio(case):
    model, dyn = case
    data = model.createData()
    for q, v, _ in _states(model):
        _close(dyn.nonlinear_effects(q, v), pin.nonLinearEffects(model, data, q, v))
        _close(dyn.generalized_gravity(q), pin.computeGeneralizedGravity(model, data, q))


def test_rnea_is_mass_matrix_times_a_plus_nle(case):
    model, dyn = case
    for q, v, a in _states(model, seed=3):
        expected = np.array(dyn.mass_matrix(q)) @ a + np.array(dyn.nonlinear_effects(q, v)).ravel()
        _close(dyn.rnea(q, v, a), expected)


def test_frame_placements_and_jacobians_match_pinocchio(case):
    model, dyn = case
    data = model.createData()
    frames = _frames_function(dyn)
    for q, _, _ in _states(model):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        values = frames(q)
        for k, name in enumerate(dyn.frame_names):
            fid = model.getFrameId(name)
            _close(values[3 * k], data.oMf[fid].translation)
            _close(values[3 * k + 1], data.oMf[fid].rotation)
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            _close(values[3 * k + 2], jac)


def test_frame_function_wrappers_match_pinocchio(case):
    model, dyn = case
    data = model.createData()
    name = dyn.frame_names[-1]
    fid = model.getFrameId(name)
    for q, _, _ in _states(model, seed=5):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        _close(dyn.frame_position(name)(q), data.oMf[fid].translation)
        _close(dyn.frame_rotation(name)(q), data.oMf[fid].rotation)
        _close(dyn.frame_jacobian(name)(q), pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3])
    assert dyn.frame_position(name) is dyn.frame_position(name)


def test_frame_velocity_and_drift_match_pinocchio(case):
    model, dyn = case
    data = model.createData()
    q_sym, v_sym = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv)
    e = dyn.expressions
    outs = []
    for name in dyn.frame_names:
        outs += [e.frame_velocity(name, q_sym, v_sym), e.frame_acceleration_drift(name, q_sym, v_sym)]
    motions = ca.Function("motions", [q_sym, v_sym], outs)
    name = dyn.frame_names[-1]
    for q, v, _ in _states(model):
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        values = motions(q, v)
        for k, frame in enumerate(dyn.frame_names):
            fid = model.getFrameId(frame)
            _close(values[2 * k], pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear)
            drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
            _close(values[2 * k + 1], drift)
        fid = model.getFrameId(name)  # the Function wrappers give the same
        _close(dyn.frame_velocity(name)(q, v), pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear)
        drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        _close(dyn.frame_acceleration_drift(name)(q, v), drift)


def test_frame_expressions_on_one_symbol_share_one_forward_pass(case):
    """Many frames on the same q cost about one tree, not one tree per frame."""
    _, dyn = case
    q = ca.SX.sym("q", dyn.nq)
    names = dyn.frame_names
    tree_outputs = []
    for body in dyn.expressions.forward(q):
        tree_outputs += [body.world.rotation, body.world.translation]
    tree = ca.Function("tree", [q], tree_outputs).n_instructions()
    every = ca.Function("every", [q], [dyn.expressions.frame_position(n, q) for n in names]).n_instructions()
    assert every < tree + 30 * len(names)


def test_drift_is_the_time_derivative_of_jacobian_times_v(case):
    """p̈ = J a + J̇v, checked by differentiating ṗ(q(t), v(t)) along q̇ = v, v̇ = a with AD."""
    model, dyn = case
    name = dyn.frame_names[-1]
    q_sym, v_sym, a_sym = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv), ca.SX.sym("a", dyn.nv)
    t = ca.SX.sym("t")
    q_t = dyn.expressions.integrate(q_sym, t * v_sym)
    velocity = dyn.expressions.frame_velocity(name, q_t, v_sym + t * a_sym)
    acceleration = ca.Function("acc", [q_sym, v_sym, a_sym, t], [ca.jacobian(velocity, t)])
    for q, v, a in _states(model, seed=11):
        expected = (
            np.array(dyn.frame_jacobian(name)(q)) @ a + np.array(dyn.frame_acceleration_drift(name)(q, v)).ravel()
        )
        _close(acceleration(q, v, a, 0.0), expected)


def test_com_and_total_mass_match_pinocchio(case):
    model, dyn = case
    data = model.createData()
    assert dyn.total_mass == pytest.approx(pin.computeTotalMass(model), rel=1e-14)
    for q, _, _ in _states(model):
        _close(dyn.com(q), pin.centerOfMass(model, data, q))


@pytest.mark.parametrize("scale", [0.5, 1e-3, 1e-7, 0.0])
def test_integrate_matches_pinocchio(case, scale):
    model, dyn = case
    rng = np.random.default_rng(1)
    for q, v, _ in _states(model):
        dv = scale * v * rng.uniform(0.2, 2.0)
        _close(dyn.integrate(q, dv), pin.integrate(model, q, dv))


def test_difference_matches_pinocchio_and_inverts_integrate(case):
    model, dyn = case
    lower, upper = _bounds(model)
    for q0, v, _ in _states(model):
        q1 = pin.randomConfiguration(model, lower, upper)
        _close(dyn.difference(q0, q1), pin.difference(model, q0, q1))
        for step in (0.5 * v, 1e-4 * v):
            _close(dyn.difference(q0, dyn.integrate(q0, step)), step)


def test_integrate_and_difference_have_finite_derivatives_at_zero(case):
    """The Taylor branches make d/d(dv) [difference(q, integrate(q, dv))] = I exactly at dv = 0."""
    model, dyn = case
    q_sym, dv_sym = ca.SX.sym("q", dyn.nq), ca.SX.sym("dv", dyn.nv)
    roundtrip = dyn.expressions.difference(q_sym, dyn.expressions.integrate(q_sym, dv_sym))
    jac = ca.Function("roundtrip_jacobian", [q_sym, dv_sym], [ca.jacobian(roundtrip, dv_sym)])
    for q, _, _ in _states(model, seed=2):
        _close(jac(q, np.zeros(dyn.nv)), np.eye(dyn.nv))


def test_frame_jacobian_equals_derivative_along_integrate(case):
    """J e_i = d/dε p(integrate(q, ε e_i)) at ε = 0, by AD (1e-9) and by central differences."""
    model, dyn = case
    q_sym, dv_sym = ca.SX.sym("q", dyn.nq), ca.SX.sym("dv", dyn.nv)
    name = dyn.frame_names[-1]
    position = dyn.expressions.frame_position(name, dyn.expressions.integrate(q_sym, dv_sym))
    ad_jacobian = ca.Function("ad", [q_sym, dv_sym], [ca.jacobian(position, dv_sym)])
    frame_position = dyn.frame_position(name)
    eps = 1e-6
    for q, _, _ in _states(model):
        jac = np.array(dyn.frame_jacobian(name)(q))
        _close(ad_jacobian(q, np.zeros(dyn.nv)), jac)
        numeric = np.zeros((3, dyn.nv))
        for i in range(dyn.nv):
            step = np.zeros(dyn.nv)
            step[i] = eps
            plus = np.array(frame_position(pin.integrate(model, q, step))).ravel()
            minus = np.array(frame_position(pin.integrate(model, q, -step))).ravel()
            numeric[:, i] = (plus - minus) / (2 * eps)
        _close(numeric, jac, tol=1e-7)


def _has_composite(model: pin.Model) -> bool:
    return any(model.joints[i].shortname() == "JointModelComposite" for i in range(1, model.njoints))


def _central_difference(fn, x0: np.ndarray, step, n: int, eps: float = 1e-6) -> np.ndarray:
    """Columns ``(fn(step(x0, eps e_i)) - fn(step(x0, -eps e_i))) / (2 eps)`` for ``i < n``."""
    columns = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        columns.append((fn(step(x0, e)) - fn(step(x0, -e))) / (2 * eps))
    return np.stack(columns, axis=1)


def test_rnea_derivatives_match_pinocchio(case):
    """AD of the SX graph (through integrate for ∂/∂q) against central differences of pin.rnea (1e-6)
    and against pin.computeRNEADerivatives (1e-9).

    pin 4.1.0's computeRNEADerivatives is wrong for models with a composite joint (∂tau/∂q and ∂tau/∂v
    off by O(1-10) on the planar root, while central differences of its own pin.rnea agree with the
    SX derivatives to 1e-9), so for those only ∂tau/∂a = M is compared with it.
    """
    model, dyn = case
    data = model.createData()
    q_sym, dq_sym = ca.SX.sym("q", dyn.nq), ca.SX.sym("dq", dyn.nv)
    v_sym, a_sym = ca.SX.sym("v", dyn.nv), ca.SX.sym("a", dyn.nv)
    tau = dyn.expressions.rnea(dyn.expressions.integrate(q_sym, dq_sym), v_sym, a_sym)
    derivatives = ca.Function(
        "d_rnea",
        [q_sym, dq_sym, v_sym, a_sym],
        [ca.jacobian(tau, dq_sym), ca.jacobian(tau, v_sym), ca.jacobian(tau, a_sym)],
    )
    for q, v, a in list(_states(model, seed=4))[:5]:
        ours = [np.array(x) for x in derivatives(q, np.zeros(dyn.nv), v, a)]
        numeric_q = _central_difference(
            lambda x, v=v, a=a: pin.rnea(model, data, x, v, a), q, lambda x, e: pin.integrate(model, x, e), dyn.nv
        )
        numeric_v = _central_difference(
            lambda x, q=q, a=a: pin.rnea(model, data, q, x, a), v, lambda x, e: x + e, dyn.nv
        )
        _close(ours[0], numeric_q, tol=1e-6)
        _close(ours[1], numeric_v, tol=1e-6)
        dtau_dq, dtau_dv, dtau_da = pin.computeRNEADerivatives(model, data, q, v, a)
        if not _has_composite(model):
            _close(ours[0], dtau_dq)
            _close(ours[1], dtau_dv)
        _close(ours[2], _full(dtau_da))


def test_expressions_embed_in_an_sx_graph(case):
    """The expression API returns SX of the documented shapes."""
    _, dyn = case
    q, v, a = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv), ca.SX.sym("a", dyn.nv)
    e = dyn.expressions
    assert e.rnea(q, v, a).shape == (dyn.nv, 1)
    assert e.mass_matrix(q).shape == (dyn.nv, dyn.nv)
    assert e.frame_jacobian(dyn.frame_names[-1], q).shape == (3, dyn.nv)
    assert e.integrate(q, v).shape == (dyn.nq, 1)
    assert e.difference(q, q).shape == (dyn.nv, 1)


def test_unknown_frame_lists_the_valid_names():
    dyn = SymbolicDynamics(_synthetic_model())
    with pytest.raises(OcpError, match="valid choices: .*tip"):
        dyn.frame_position("no_such_frame")


def test_unsupported_joint_names_the_supported_ones():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(joint, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(OcpError, match="JointModelSpherical.*JointModelFreeFlyer"):
        SymbolicDynamics(model)


def test_non_unit_joint_axis_is_refused():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, 2.0])), pin.SE3.Identity(), "j")
    model.appendBodyToJoint(joint, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(OcpError, match="norm 2"):
        SymbolicDynamics(model)


def test_mx_input_to_expressions_is_refused_with_advice():
    dyn = SymbolicDynamics(_synthetic_model())
    with pytest.raises(OcpError, match="casadi.Function"):
        dyn.expressions.com(ca.MX.sym("q", dyn.nq))
    # ... while the Functions accept MX
    assert dyn.com(ca.MX.sym("q", dyn.nq)).shape == (3, 1)


def _project_robots() -> list[tuple[str, str]]:
    import robots

    return [(name, root) for name in robots.available() for root in ("planar", "free")]


@pytest.mark.parametrize(("name", "root"), _project_robots())
def test_project_robots_match_pinocchio(name, root):
    import robots

    model = robots.load(name, root=root).model
    dyn = SymbolicDynamics(model)
    data = model.createData()
    q_sym, v_sym = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv)
    outs = []
    for frame in dyn.frame_names:
        outs += [
            dyn.expressions.frame_position(frame, q_sym),
            dyn.expressions.frame_jacobian(frame, q_sym),
            dyn.expressions.frame_acceleration_drift(frame, q_sym, v_sym),
        ]
    frames = ca.Function("frames", [q_sym, v_sym], outs)
    for q, v, a in list(_states(model))[:5]:
        _close(dyn.rnea(q, v, a), pin.rnea(model, data, q, v, a))
        _close(dyn.mass_matrix(q), _full(pin.crba(model, data, q)))
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        values = frames(q, v)
        for k, frame in enumerate(dyn.frame_names):
            fid = model.getFrameId(frame)
            _close(values[3 * k], data.oMf[fid].translation)
            _close(values[3 * k + 1], pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3])
            drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
            _close(values[3 * k + 2], drift)
        _close(dyn.integrate(q, 0.3 * v), pin.integrate(model, q, 0.3 * v))


def test_shared_instance_follows_the_model_content():
    """``SymbolicDynamics.of``: one instance per model content; a changed model gets its own, whose RNEA
    follows the change (the cache cannot hand out stale dynamics)."""
    model = pin.buildSampleModelHumanoidRandom()
    model.lowerPositionLimit[:7] = -1.0
    model.upperPositionLimit[:7] = 1.0
    first = SymbolicDynamics.of(model)
    assert SymbolicDynamics.of(model) is first
    heavier = model.copy()
    heavier.inertias[1].mass = heavier.inertias[1].mass * 2.0
    other = SymbolicDynamics.of(heavier)
    assert other is not first
    q = pin.randomConfiguration(heavier)
    v, a = np.ones(heavier.nv) * 0.3, np.ones(heavier.nv) * 0.2
    expected = pin.rnea(heavier, heavier.createData(), q, v, a)
    np.testing.assert_allclose(np.array(other.rnea(q, v, a)).ravel(), expected, atol=1e-9)
    assert not np.allclose(np.array(first.rnea(q, v, a)).ravel(), expected, atol=1e-6)
