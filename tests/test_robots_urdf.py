"""URDFs as shipped: degenerate inertias repaired the same way for both engines (and the two still
agree on the dynamics), typed frame lookups where a link and a joint share a name."""

import logging

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_state

import robots
from robots.actuation import JointTorqueActuation
from robots.description import LEG_ORDER, RobotDescription
from robots.erd import erd_file
from robots.registry import _DESCRIPTIONS
from robots.urdf import TRIANGLE_MARGIN, is_degenerate, repaired_moments


@pytest.mark.parametrize(
    "moments",
    [(0.0, 0.0, 3e-6), (-1e-12, 1e-9, 3e-6), (1e-4, 2e-4, 5e-4), (8.67e-6, 6.688e-4, 1.37355e-3)],
)
def test_repaired_moments_are_a_rigid_bodys(moments):
    e = repaired_moments(np.array(moments))
    top = max(moments)
    assert e.max() == top  # the largest principal moment is kept
    assert np.all(e > 0) and e[0] + e[1] >= e[2] + 0.5 * TRIANGLE_MARGIN * top
    assert np.all(e >= np.sort(moments))  # only raised


def test_a_valid_inertia_is_left_alone():
    inertia = np.diag([1e-3, 2e-3, 2.5e-3])
    assert not is_degenerate(inertia) and not is_degenerate(np.zeros((3, 3)))
    assert np.array_equal(repaired_moments(np.diag(inertia)), np.diag(inertia))


def _description(name, urdf, feet, hips, joints):
    return RobotDescription(
        name=name,
        summary="test robot from example-robot-data",
        urdf=lambda: erd_file(urdf),
        trunk="base",
        feet=feet,
        hips=hips,
        foot_radius_m=0.02,
        leg_rest_length_m=0.3,
        standing_joints=lambda model: {},
        actuation=lambda model: JointTorqueActuation(model, joints, 30.0, 20.0),
    )


@pytest.fixture(scope="module")
def go1():
    """go1 from example-robot-data: its dummy root link ``base`` (1e-6 kg) has an inertia with a zero
    principal moment, which MuJoCo refuses as shipped."""
    legs = ("FL", "FR", "RL", "RR")
    joints = tuple(f"{leg}_{j}_joint" for leg in legs for j in ("hip", "thigh", "calf"))
    desc = _description(
        "test_go1",
        "go1_description/urdf/go1.urdf",
        tuple(f"{leg}_foot" for leg in legs),
        tuple(f"{leg}_thigh_joint" for leg in legs),
        joints,
    )
    _DESCRIPTIONS[desc.name] = desc
    yield desc
    del _DESCRIPTIONS[desc.name]


def test_repair_warns_once_naming_the_links(go1, caplog):
    from robots import urdf

    urdf._WARNED.discard(go1.urdf())
    with caplog.at_level(logging.WARNING, logger="cursorial.robots"):
        robots.load(go1.name, "free")
        robots.load(go1.name, "planar")
    lines = [r.getMessage() for r in caplog.records if "degenerate inertias" in r.getMessage()]
    assert len(lines) == 1 and "base" in lines[0] and "\n" not in lines[0]


@pytest.mark.parametrize("root", ["planar", "free"])
def test_repaired_robot_engines_agree(go1, root):
    """The repaired go1: Pinocchio's and MuJoCo's mass, mass matrix, bias forces and forward
    dynamics agree as for the built-in robots (tests/test_robots_consistency.py)."""
    robot = robots.load(go1.name, root)
    model, data = robot.model, robot.model.createData()
    m = robot.mj_model
    d = mujoco.MjData(m)
    base = m.body("base").id
    e = np.sort(m.body_inertia[base])
    assert e[0] > 0 and e[0] + e[1] >= e[2]  # what MuJoCo refused before the repair
    assert abs(pin.computeTotalMass(model) - m.body_mass.sum()) < 1e-12
    rng = np.random.default_rng(3)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    for _ in range(10):
        q, v = random_state(robot, rng)
        d.qpos[:], d.qvel[:] = robot.to_mujoco(q, v)
        mujoco.mj_forward(m, d)
        M_mj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_mj)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        M_from_mj = robot.state_map.mass_matrix_from_mujoco(q, M_mj)
        assert np.linalg.norm(M_from_mj - M) < 1e-9 * np.linalg.norm(M)
        bias = robot.state_map.bias_from_mujoco(q, v, d.qfrc_bias, M_mj)
        h = pin.nonLinearEffects(model, data, q, v)
        assert np.linalg.norm(bias - h) < 1e-9 * max(np.linalg.norm(h), 1.0)
        # the smallest eigenvalue of M: the repaired dummy link keeps the robot's dynamics as it was
        assert np.linalg.eigvalsh(M).min() > 0


def test_link_and_joint_with_one_name_resolve_by_type():
    """anymal_c names a link and a joint LF_HFE (the leg's pitch joint and the link before it): the
    hips are looked up as joints, and the description loads without an ambiguous-frame error."""
    legs = ("LF", "RF", "LH", "RH")
    joints = tuple(f"{leg}_{j}" for leg in legs for j in ("HAA", "HFE", "KFE"))
    desc = _description(
        "test_anymal_c",
        "anymal_c_simple_description/urdf/anymal.urdf",
        tuple(f"{leg}_FOOT" for leg in legs),
        tuple(f"{leg}_HFE" for leg in legs),
        joints,
    )
    _DESCRIPTIONS[desc.name] = desc
    try:
        robot = robots.load(desc.name, "free")
    finally:
        del _DESCRIPTIONS[desc.name]
    model = robot.model
    assert len([f for f in model.frames if f.name == "LF_HFE"]) == 2
    assert [model.frames[i].type for i in robot.hip_frame_ids] == [pin.FrameType.JOINT] * len(LEG_ORDER)
    d = mujoco.MjData(robot.mj_model)
    d.qpos[:], d.qvel[:] = robot.to_mujoco(robot.q_standing, np.zeros(robot.nv))
    mujoco.mj_kinematics(robot.mj_model, d)
    data = robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.q_standing)
    for name, fid in zip(robot.hip_frames, robot.hip_frame_ids, strict=True):
        assert np.allclose(d.site(name).xpos, data.oMf[fid].translation, atol=1e-12)
