"""Robot description files: ``robots describe`` derives one from a URDF, ``--robot FILE`` reads it
back (a round trip), solo12 described from its URDF is the built-in solo12, bad files are one line
naming the field, and other packages' robots arrive through the ``cursorial.robots`` entry points."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import robots
from robots.describe import describe
from robots.description_file import load_description, write_description
from robots.erd import resolve_urdf, srdf_for
from robots.errors import RobotError

ROOT = Path(__file__).resolve().parent.parent


def _cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "cursorial.cli", *args], capture_output=True, text=True, cwd=cwd, env=env
    )


def _one_line(proc, *words):
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.strip().splitlines() if "degenerate inertias" not in ln]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for w in words:
        assert w in lines[0], lines[0]


@pytest.fixture(scope="module")
def go1_file(tmp_path_factory):
    urdf = resolve_urdf("go1")
    described = describe(urdf, srdf_for(urdf))
    path = write_description(described, tmp_path_factory.mktemp("go1") / "go1.toml")
    return described, path


def test_description_file_round_trip(go1_file):
    """What describe derives, the file carries: feet, hips, per-joint limits and the standing pose
    reach both engines unchanged."""
    described, path = go1_file
    desc = load_description(path)
    assert desc.feet == tuple(leg.foot_link for leg in described.legs.values())
    assert desc.hips == tuple(leg.hip for leg in described.legs.values())
    assert desc.leg_rest_length_m == described.leg_rest_length_m
    assert desc.foot_radius_m == described.foot_radius_m
    robot = robots.load(str(path), "free")
    lim = robot.limits
    # per joint: the URDF's efforts differ (hip and thigh 23.7 N m, calf 35.55 N m)
    want = np.array([described.limits[j].torque_n_m for j in robot.actuator_names])
    assert sorted(set(want)) == [23.7, 35.55]
    assert np.array_equal(lim.force_max, want) and np.array_equal(lim.force_min, -want)
    assert np.array_equal(lim.velocity_max, [described.limits[j].velocity_rad_s for j in robot.actuator_names])
    m = robot.mj_model
    assert [m.actuator(i).name for i in range(m.nu)] == list(robot.actuator_names)
    assert np.array_equal(m.actuator_ctrlrange[:, 1], want) and np.array_equal(m.actuator_ctrlrange[:, 0], -want)
    for joint, angle in described.standing_joints.items():
        assert robot.q_standing[robot.model.idx_qs[robot.model.getJointId(joint)]] == angle
    # the standing robot's feet rest on the floor, under their hips
    feet = robot.foot_positions(robot.q_standing)
    assert np.allclose(feet[:, 2], robot.foot_radius_m, atol=2e-3)


def test_describe_solo12_is_the_builtin_solo12(tmp_path):
    builtin = robots.load("solo12", "free")
    proc = _cli("robots", "describe", "--urdf", "solo12", "--out", str(tmp_path / "solo12.toml"))
    assert proc.returncode == 0, proc.stderr
    assert "placeholders" in proc.stderr  # the URDF's effort="1000": said, not hidden
    described = robots.load(str(tmp_path / "solo12.toml"), "free")
    assert described.feet == builtin.feet and described.hip_frames == builtin.hip_frames
    assert described.trunk_frame == builtin.trunk_frame
    assert described.actuator_names == builtin.actuator_names
    nr = builtin.state_map.n_root_q
    assert np.array_equal(described.q_standing[nr:], builtin.q_standing[nr:])  # the SRDF's straight_standing
    # the trunk's height differs by the foot radii only (no collision sphere on solo's mesh feet: a guess)
    dz = described.q_standing[2] - builtin.q_standing[2]
    assert dz == pytest.approx(described.foot_radius_m - builtin.foot_radius_m, abs=1e-12)


def test_foot_offset_puts_the_sphere_centre_in_both_engines(tmp_path):
    """anymal_c's foot frames sit 2.25 cm below its collision spheres' centres: the description's
    offset moves the contact sphere in MuJoCo and the foot frame in Pinocchio alike."""
    urdf = resolve_urdf("anymal_c")
    described = describe(urdf, srdf_for(urdf))
    assert all(leg.foot_offset_m == (0.0, 0.0, 0.0225) for leg in described.legs.values())
    robot = robots.load(str(write_description(described, tmp_path / "anymal_c.toml")), "free")
    model, data = robot.model, robot.model.createData()
    q = robot.q_standing
    pin.framesForwardKinematics(model, data, q)
    d = mujoco.MjData(robot.mj_model)
    d.qpos[:], d.qvel[:] = robot.to_mujoco(q, np.zeros(robot.nv))
    mujoco.mj_kinematics(robot.mj_model, d)
    for foot, leg, fid in zip(robot.feet, described.legs.values(), robot.foot_frame_ids, strict=True):
        link = data.oMf[model.getFrameId(leg.foot_link, pin.FrameType.BODY)]
        assert np.linalg.norm(data.oMf[fid].translation - link.translation) == pytest.approx(0.0225, abs=1e-12)
        assert np.allclose(d.site(foot).xpos, data.oMf[fid].translation, atol=1e-12)
        assert np.allclose(d.geom(foot).xpos, data.oMf[fid].translation, atol=1e-12)


def _write_bad(go1_file, tmp_path, edit):
    _, path = go1_file
    text = path.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(text))
    return bad


@pytest.mark.parametrize(
    "edit,field",
    [
        (lambda t: t.replace('urdf = "erd:go1_description/urdf/go1.urdf"', 'urdf = "missing/go1.urdf"'), "urdf"),
        (lambda t: t.replace('foot = "FL_foot"', 'foot = "FL_toe"'), "legs.FL.foot"),
        (lambda t: t.replace('hip = "FR_thigh_joint"\n', ""), "legs.FR.hip"),
        (lambda t: t.replace('hip = "FR_thigh_joint"', 'hip = "FR_thigh"'), "legs.FR.hip"),
        (
            lambda t: t.replace("RL_calf_joint = { torque_n_m = 35.55", "RL_calf_joint = { torque_n_m = -1"),
            "actuation.joints.RL_calf_joint.torque_n_m",
        ),
        (lambda t: t.replace('trunk = "base"', 'trunk = "torso"'), "trunk"),
    ],
)
def test_bad_description_file_names_the_field(go1_file, tmp_path, edit, field):
    bad = _write_bad(go1_file, tmp_path, edit)
    with pytest.raises(RobotError, match=f"field {field}"):
        robots.load(str(bad))


def test_bad_description_file_is_one_line_at_the_command_line(go1_file, tmp_path):
    bad = _write_bad(go1_file, tmp_path, lambda t: t.replace('hip = "RL_thigh_joint"\n', ""))
    _one_line(_cli("robots", "--robot", str(bad)), "bad.toml", "legs.HL.hip", "missing")
    _one_line(_cli("robots", "--robot", str(tmp_path / "nothing.toml")), "nothing.toml", "not found")


def test_entry_point_robot_reaches_every_command(tmp_path):
    """A package that publishes a robot under the entry-point group cursorial.robots: --robot NAME
    finds it without the user importing anything."""
    (tmp_path / "my_robots.py").write_text(
        textwrap.dedent(
            """
            from dataclasses import replace
            import robots.solo12

            SOLO_TWIN = replace(robots.solo12.SOLO12, name="solo_twin", summary="solo12 under another name")
            """
        )
    )
    dist = tmp_path / "my_robots-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-robots\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[cursorial.robots]\nsolo_twin = my_robots:SOLO_TWIN\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(
        [sys.executable, "-m", "cursorial.cli", "robots", "--robot", "solo_twin", "--json"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    assert '"name": "solo_twin"' in proc.stdout and '"mass_kg": 2.5' in proc.stdout
    listed = subprocess.run(
        [sys.executable, "-m", "cursorial.cli", "robots", "--robot", "nope"], capture_output=True, text=True, env=env
    )
    _one_line(listed, "solo_twin", "solo12", ".toml")


@pytest.mark.slow  # 13 s: the template's warm-up and Newton on hyq
def test_template_periodic_without_an_orbit_fails_plainly(tmp_path):
    """hyq's bound at 1 m/s with a 0.58 m template leg: Newton stalls near 2e-6 (measured) -- one line
    with the residual and the iterations, exit 2, no folder."""
    urdf = resolve_urdf("hyq")
    path = write_description(describe(urdf, srdf_for(urdf)), tmp_path / "hyq.toml")
    path.write_text(path.read_text().replace("leg_rest_length_m = 0.5093", "leg_rest_length_m = 0.58"))
    out = tmp_path / "orbit"
    proc = _cli("template", "bound", "--periodic", "--robot", str(path), "--speed", "1", "--out", str(out))
    _one_line(proc, "residual", "iterations", "no orbit written")
    assert not out.exists()


def test_placeholder_limits_are_flagged_or_replaced():
    """solo12's URDF says effort="1000" velocity="1000" on every joint: describe flags them, or puts
    the user's numbers in their place, and leaves real URDF limits (go1's) alone."""
    urdf = resolve_urdf("solo12")
    flagged = describe(urdf, srdf_for(urdf))
    assert all("placeholder" in lim.note and lim.torque_n_m == 1000.0 for lim in flagged.limits.values())
    given = describe(urdf, srdf_for(urdf), placeholder_torque_n_m=2.7, placeholder_velocity_rad_s=50.0)
    assert {(lim.torque_n_m, lim.velocity_rad_s, lim.note) for lim in given.limits.values()} == {(2.7, 50.0, "")}
    go1 = resolve_urdf("go1")
    kept = describe(go1, srdf_for(go1), placeholder_torque_n_m=1.0)
    assert sorted({lim.torque_n_m for lim in kept.limits.values()}) == [23.7, 35.55]
