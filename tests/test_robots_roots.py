"""The root kinds (robots.roots) against closed forms and against the loaded Pinocchio and MuJoCo
models: where the height and forward position sit in q, the trunk's rotation and tilt, the pose and
velocity setters, the orientation perturbation of the sensor channel, the axes the rails hold."""

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import ROBOT_ROOTS, random_state

import robots
from robots import roots
from robots.errors import RobotError


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def free_q(R, p=(0.0, 0.0, 0.0)):
    q = np.zeros(7)
    q[:3] = p
    q[3:7] = pin.Quaternion(R).coeffs()  # (x, y, z, w)
    return q


def rodrigues(w):
    """exp([w]x) in closed form."""
    a = float(np.linalg.norm(w))
    if a == 0.0:
        return np.eye(3)
    k = np.asarray(w) / a
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(a) * K + (1.0 - math.cos(a)) * K @ K


def trunk_placement(robot, q):
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(robot.trunk_frame)]


# -- closed forms --
@pytest.mark.parametrize("yaw,pitch,roll", [(0.0, 0.3, 0.0), (0.0, 0.0, -0.4), (0.7, -0.5, 0.2), (-2.0, 1.2, 2.5)])
def test_free_tilt_is_the_zyx_euler_pitch_and_roll(yaw, pitch, roll):
    R = rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)
    q = free_q(R)
    assert roots.FREE.tilt(q) == pytest.approx((pitch, roll), abs=1e-12)
    assert np.allclose(roots.FREE.rotation(q), R, atol=1e-12)
    rpy = pin.rpy.matrixToRpy(R)  # Pinocchio's own (roll, pitch, yaw) of R = Rz Ry Rx
    assert roots.FREE.tilt(q) == pytest.approx((rpy[1], rpy[0]), abs=1e-12)


def test_free_tilt_at_a_quarter_turn_of_pitch():
    """Gimbal lock: the pitch is +-pi/2 exactly (the arcsine's argument is clipped, no nan)."""
    for sign in (1.0, -1.0):
        q = free_q(rot_y(sign * math.pi / 2) @ rot_x(1e-9))
        pitch, roll = roots.FREE.tilt(q)
        assert pitch == pytest.approx(sign * math.pi / 2, abs=1e-6) and math.isfinite(roll)


@pytest.mark.parametrize("pitch", [-1.0, 0.0, 0.4, 2.5])
def test_planar_rotation_and_tilt(pitch):
    q = np.array([0.3, 0.5, pitch])
    assert np.allclose(roots.PLANAR.rotation(q), rot_y(pitch), atol=1e-15)
    assert roots.PLANAR.tilt(q) == (pitch, 0.0)
    assert roots.PLANAR.position(q) == (0.3, 0.0, 0.5)


@pytest.mark.parametrize("root", [roots.PLANAR, roots.FREE])
def test_rotate_is_a_rotation_by_the_drawn_angle(root):
    """R(q') = R(q) exp([d]x) in the trunk frame; ``rotation_between`` gives d back (exactly for the
    planar pitch, 2 sin(|d|/2) d/|d| for the quaternion)."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = np.zeros(root.nq)
        if root.quaternion is None:
            q[2] = rng.uniform(-1.0, 1.0)
        else:
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        d = rng.normal(scale=0.3, size=len(root.rotation_axes))
        q2 = q.copy()
        root.rotate(q2, d)
        w = np.zeros(3)
        w[list(root.rotation_axes)] = d
        assert np.allclose(root.rotation(q).T @ root.rotation(q2), rodrigues(w), atol=1e-12)
        back = root.rotation_between(q[None], q2[None])[0]
        a = float(np.linalg.norm(d))
        expected = d if root.quaternion is None else 2.0 * math.sin(a / 2) * d / a
        assert np.allclose(back, expected, atol=1e-12)
        if root.quaternion is not None:
            assert np.linalg.norm(q2[root.quaternion]) == pytest.approx(1.0, abs=1e-15)


def test_normalize_puts_quaternions_back_on_the_sphere():
    rng = np.random.default_rng(1)
    Q = rng.normal(size=(5, 9))
    before = Q.copy()
    roots.FREE.normalize(Q)
    assert np.allclose(np.linalg.norm(Q[:, 3:7], axis=1), 1.0, atol=1e-15)
    assert np.array_equal(Q[:, :3], before[:, :3]) and np.array_equal(Q[:, 7:], before[:, 7:])
    planar = before[:, :6].copy()
    roots.PLANAR.normalize(planar)  # x, z, pitch: nothing to normalise
    assert np.array_equal(planar, before[:, :6])


def test_unknown_root_names_the_choices():
    with pytest.raises(RobotError, match=r"unknown root 'rails'; valid choices: planar, free"):
        roots.get("rails")
    with pytest.raises(RobotError, match=r"valid choices: planar, free"):
        robots.load("pantograph", "rails")
    assert roots.get("free") == roots.FREE and roots.FREE != roots.PLANAR and str(roots.PLANAR) == "planar"


# -- against the loaded models --
@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_root_coordinates_against_the_models(load_robot, name, root):
    """Pinocchio's trunk frame and MuJoCo's trunk body sit where the root kind says: x at
    ``forward_index``, z at ``height_index``, the rotation and position the root reads from q."""
    robot = load_robot(name, root)
    kind = robot.root_kind
    assert kind.name == robot.root == root
    assert (robot.model.joints[1].nq, robot.model.joints[1].nv) == (kind.nq, kind.nv)
    assert (robot.state_map.n_root_q, robot.state_map.n_root_v) == (kind.nq, kind.nv)
    m = robot.mj_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, v = random_state(robot, rng)
        oMt = trunk_placement(robot, q)
        assert oMt.translation[0] == pytest.approx(q[kind.forward_index], abs=1e-12)
        assert oMt.translation[2] == pytest.approx(q[kind.height_index], abs=1e-12)
        assert np.allclose(kind.position(q), oMt.translation, atol=1e-12)
        assert np.allclose(kind.rotation(q), oMt.rotation, atol=1e-12)
        d.qpos[:], d.qvel[:] = robot.to_mujoco(q, v)
        mujoco.mj_kinematics(m, d)
        body = m.body(robot.trunk_frame).id
        assert np.allclose(d.xpos[body], kind.position(q), atol=1e-12)
        assert np.allclose(d.xmat[body].reshape(3, 3), kind.rotation(q), atol=1e-12)
    # the standing pose rests on the floor: its height coordinate is the trunk's height
    feet = robot.foot_positions(robot.q_standing)
    assert feet[:, 2].min() == pytest.approx(robot.foot_radius_m, abs=1e-9)
    assert trunk_placement(robot, robot.q_standing).translation[2] == robot.q_standing[kind.height_index]


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_rails_hold_the_lateral_axes(load_robot, name, root):
    """The trunk's world-aligned Jacobian: without lateral axes its y, roll and yaw rows vanish and
    the rest (x, z, pitch) has rank 3; with them all six have rank 6. The angular velocity in v is
    the trunk's (trunk frame) about ``rotation_axes``."""
    robot = load_robot(name, root)
    kind = robot.root_kind
    model, data = robot.model, robot.model.createData()
    tid = model.getFrameId(robot.trunk_frame)
    rng = np.random.default_rng(3)
    q, v = random_state(robot, rng)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, tid, pin.LOCAL_WORLD_ALIGNED)[:, : kind.nv]
    if kind.lateral_axes:
        assert np.linalg.matrix_rank(J) == 6
    else:
        assert np.abs(J[[1, 3, 5]]).max() == 0.0 and np.linalg.matrix_rank(J[[0, 2, 4]]) == 3
    pin.forwardKinematics(model, data, q, v)
    w_local = pin.getFrameVelocity(model, data, tid, pin.LOCAL).angular
    assert np.allclose(w_local[list(kind.rotation_axes)], v[kind.angular_velocity], atol=1e-12)
    others = [i for i in range(3) if i not in kind.rotation_axes]
    assert np.abs(w_local[others]).max(initial=0.0) < 1e-12


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_sagittal_pose_and_velocity(load_robot, name, root):
    """``set_sagittal_pose`` puts the trunk at (x, 0, z) pitched about +y; ``set_sagittal_velocity``
    gives it the world velocity (vx, 0, vz) and angular velocity (0, pitch rate, 0)."""
    robot = load_robot(name, root)
    kind = robot.root_kind
    model, data = robot.model, robot.model.createData()
    tid = model.getFrameId(robot.trunk_frame)
    x, z, pitch, vx, vz, w = 1.3, 0.55, -0.35, 2.5, -0.4, 1.7
    q = robot.q_standing.copy()
    kind.set_sagittal_pose(q, x, z, pitch)
    oMt = trunk_placement(robot, q)
    assert np.allclose(oMt.translation, [x, 0.0, z], atol=1e-12)
    assert np.allclose(oMt.rotation, rot_y(pitch), atol=1e-12)
    assert kind.tilt(q) == pytest.approx((pitch, 0.0), abs=1e-12)
    q2 = robot.q_standing.copy()
    kind.set_pitch(q2, pitch)
    assert np.allclose(kind.rotation(q2), rot_y(pitch), atol=1e-12)
    v = np.zeros(robot.nv)
    kind.set_sagittal_velocity(q, v, vx, vz, w)
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    vel = pin.getFrameVelocity(model, data, tid, pin.LOCAL_WORLD_ALIGNED)
    assert np.allclose(vel.linear, [vx, 0.0, vz], atol=1e-12)
    assert np.allclose(vel.angular, [0.0, w, 0.0], atol=1e-12)
    assert not v[kind.nv :].any()


@pytest.mark.parametrize("root", ["planar", "free"])
def test_sensor_channel_rotates_by_the_drawn_angle(load_robot, root):
    """The IMU noise of ``wbc.sim.plant.SensorChannel`` is a rotation of the true orientation by the angle
    drawn from its generator (trunk frame), and the gyro noise lands on the trunk's angular rates."""
    from wbc.sim.plant import SensorChannel, SensorModel

    robot = load_robot("pantograph", root)
    kind = robot.root_kind
    sensors = SensorModel(orientation_noise_rad=0.05, gyro_noise_rad_s=0.2, seed=11)
    channel = SensorChannel(robot, sensors)
    rng = np.random.default_rng(11)  # the channel's draws, in its order: orientation, then rates
    q, v = random_state(robot, np.random.default_rng(4))
    for _ in range(5):
        qm, vm = channel.noisy(q, v)
        n = len(kind.rotation_axes)
        angle, rates = rng.normal(scale=0.05, size=n), rng.normal(scale=0.2, size=n)
        w = np.zeros(3)
        w[list(kind.rotation_axes)] = angle
        assert np.allclose(kind.rotation(q).T @ kind.rotation(qm), rodrigues(w), atol=1e-12)
        assert np.allclose(vm[kind.angular_velocity] - v[kind.angular_velocity], rates, atol=1e-15)
        others = np.ones(robot.nv, bool)
        others[kind.angular_velocity] = False
        assert np.array_equal(vm[others], v[others])
        assert np.array_equal(qm[kind.nq :], q[kind.nq :])


@pytest.mark.parametrize("root", ["planar", "free"])
def test_world_velocity_is_mujocos(load_robot, root):
    """The trunk's world-frame linear and angular velocity from Pinocchio's (q, v) equal MuJoCo's own
    (the trunk body's ``cvel``-based velocity from ``mj_objectVelocity`` in the world frame)."""
    import mujoco

    robot = load_robot("pantograph", root)
    rng = np.random.default_rng(3)
    m = robot.mj_model
    d = mujoco.MjData(m)
    body = m.body(robot.trunk_frame).id
    for _ in range(5):
        q, v = robot.q_standing.copy(), rng.normal(size=robot.nv)
        if root == "free":
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        d.qpos[:], d.qvel[:] = robot.to_mujoco(q, v)
        mujoco.mj_forward(m, d)
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, res, 0)  # [angular; linear], world frame
        lin, ang = robot.root_kind.world_velocity(q, v)
        # MuJoCo gives the velocity at the body's CoM; move it to the trunk frame's origin
        r = d.xpos[body] - d.xipos[body]
        assert np.allclose(ang, res[:3], atol=1e-12)
        assert np.allclose(lin, res[3:] + np.cross(res[:3], r), atol=1e-12)


def test_free_root_rotation_of_one_configuration_is_the_quaternion_algebras():
    """The free root's one-configuration paths (plain floats, the controller's every tick) give the
    quaternion product with the rotation's exponential, normalised, and the batched rotation between
    two orientations, to rounding; tiny rotations included."""
    from robots.roots import FREE, quat_exp_xyzw, quat_mul_xyzw

    rng = np.random.default_rng(4)
    for _ in range(500):
        q = rng.normal(size=7)
        q[3:7] /= np.linalg.norm(q[3:7])
        r = rng.normal(size=3) * 10 ** rng.uniform(-14, 0.5)
        want = quat_mul_xyzw(q[3:7], quat_exp_xyzw(r))
        got = q.copy()
        FREE.rotate(got, r)
        np.testing.assert_allclose(got[3:7], want / np.linalg.norm(want), atol=1e-15)
        # and Pinocchio's own quaternion product with its exponential map (independent of the helpers)
        x, y, z, w = q[3:7]
        pin_q = pin.Quaternion(w, x, y, z) * pin.Quaternion(pin.exp3(r))
        np.testing.assert_allclose(np.abs(got[3:7] @ pin_q.coeffs()), 1.0, atol=1e-12)
        assert np.array_equal(got[:3], q[:3])
        b = rng.normal(size=7)
        b[3:7] /= np.linalg.norm(b[3:7])
        np.testing.assert_allclose(FREE.rotation_between(q, b), FREE.rotation_between(q[None], b[None])[0], atol=1e-15)
