"""The robots stand in MuJoCo: statics plus a stiffness loop (constant forces alone are unstable)."""

import mujoco
import numpy as np
import pytest

from robots.statics import static_actuator_forces

DURATION_S = 2.0
CONTROL_DT_S = 0.001


def _stand(robot, command):
    """Run the scene for DURATION_S with ``command(q, v) -> u`` at 1 kHz; trunk positions per tick."""
    m = robot.mj_model
    d = mujoco.MjData(m)
    q0 = robot.q_standing
    d.qpos[:], d.qvel[:] = robot.to_mujoco(q0, np.zeros(robot.nv))
    u0 = command(q0, np.zeros(robot.nv))
    if m.na:
        d.act[:] = u0  # the cylinder force lag starts at the static forces
    steps = round(CONTROL_DT_S / m.opt.timestep)
    trunk = []
    for _ in range(round(DURATION_S / CONTROL_DT_S)):
        q, v = robot.from_mujoco(d.qpos, d.qvel)
        d.ctrl[:] = np.clip(command(q, v), robot.limits.force_min, robot.limits.force_max)
        mujoco.mj_step(m, d, nstep=steps)
        trunk.append(robot.from_mujoco(d.qpos, d.qvel)[0][:3].copy())
    return np.array(trunk)


def _drift(robot, trunk):
    """Largest distance of the trunk from its initial position over the run (m)."""
    cols = [0, 1] if robot.root == "planar" else [0, 1, 2]
    return float(np.max(np.linalg.norm(trunk[:, cols] - robot.q_standing[cols], axis=1)))


@pytest.mark.parametrize("root", ["planar", "free"])
def test_pantograph_stands_on_statics_plus_stroke_impedance(load_robot, root):
    robot = load_robot("pantograph", root)
    q0 = robot.q_standing
    u_static, f = static_actuator_forces(robot, q0)
    assert np.allclose(f[:, 2].sum(), robot.mass_kg * 9.81, rtol=1e-9)
    t = robot.actuation.transmission
    s0 = t.strokes(robot.update_kinematics(q0))
    n2 = t.n**2
    k_cyl = n2 * 15e3  # 15 kN/m at the foot -> n^2 times that at the cylinder
    c_cyl = n2 * 1.2e3
    data = robot.model.createData()

    def command(q, v):
        robot.update_kinematics(q, data)
        s = t.strokes(data)
        sd = t.stroke_jacobian(robot.model, data) @ v
        return u_static - k_cyl * (s - s0) - c_cyl * sd

    trunk = _stand(robot, command)
    drift = _drift(robot, trunk)
    print(root, "pantograph trunk drift (m):", drift)
    assert drift < 1e-3


@pytest.mark.parametrize("root", ["planar", "free"])
def test_solo12_stands_on_joint_pd(load_robot, root):
    robot = load_robot("solo12", root)
    q0 = robot.q_standing
    u_static, _ = static_actuator_forces(robot, q0)
    act = robot.actuation
    qj0 = q0[robot.state_map.n_root_q :]

    def command(q, v):
        qj = q[robot.state_map.n_root_q :]
        return u_static + 4.0 * (qj0 - qj) - 0.1 * act.rates(robot.model, None, v)

    trunk = _stand(robot, command)
    drift = _drift(robot, trunk)
    print(root, "solo12 trunk drift (m):", drift)
    assert drift < 1e-3


def test_constant_static_forces_alone_do_not_hold_the_pantograph(load_robot):
    """The legs have no stiffness at constant cylinder forces: without the loop the robot sags."""
    robot = load_robot("pantograph", "planar")
    u_static, _ = static_actuator_forces(robot, robot.q_standing)
    trunk = _stand(robot, lambda q, v: u_static)
    assert _drift(robot, trunk) > 1e-2
