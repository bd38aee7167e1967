"""Description files, loader errors and the ``robots`` CLI."""

import json
import shutil
import subprocess
import sys
from dataclasses import replace

import mujoco
import numpy as np
import pytest

import robots
from robots.pantograph import generate
from robots.pantograph.params import PARAMS
from robots.registry import _DESCRIPTIONS


def test_regenerating_the_pantograph_changes_nothing():
    for name, text in generate.render().items():
        assert (generate.HERE / name).read_text() == text, f"{name} is stale: run python -m robots.pantograph.generate"


def test_pantograph_numbers_match_the_parameter_source(load_robot):
    robot = load_robot("pantograph", "free")
    assert robot.mass_kg == pytest.approx(75.0, abs=1e-12)
    hips = robot.update_kinematics(robot.q_standing).oMf
    base = robot.q_standing[:3]
    for leg, frame in zip(("FL", "FR", "HL", "HR"), robot.hip_frames, strict=True):
        p = hips[robot.model.getFrameId(frame)].translation - base
        assert np.allclose(p, PARAMS.hip_position(leg))
    feet = robot.foot_positions(robot.q_standing)
    assert np.allclose(feet[:, 2], PARAMS.leg.foot_radius_m)
    assert np.allclose(
        np.linalg.norm(feet - [hips[robot.model.getFrameId(h)].translation for h in robot.hip_frames], axis=1),
        PARAMS.standing_leg_length_m,
    )
    cyl = PARAMS.cylinder
    assert cyl.push_force_n == pytest.approx(10308, rel=1e-3) and cyl.pull_force_n == pytest.approx(7075, rel=1e-3)


def test_unknown_robot_lists_the_available_ones():
    with pytest.raises(robots.RobotError, match="pantograph, solo12"):
        robots.load("nope")


def test_unknown_root_lists_the_choices():
    with pytest.raises(robots.RobotError, match="planar, free"):
        robots.load("pantograph", root="rails")


@pytest.fixture
def fake_robot(tmp_path):
    """A copy of the pantograph description pointing at files in tmp_path."""
    desc = _DESCRIPTIONS["pantograph"]
    for name in generate.FILES:
        shutil.copy(generate.HERE / name, tmp_path / name)
    fake = replace(
        desc,
        name="fake",
        urdf=lambda: tmp_path / "pantograph.urdf",
        mjcf_scene=lambda: tmp_path / "scene.xml",
    )
    _DESCRIPTIONS["fake"] = fake
    yield tmp_path
    del _DESCRIPTIONS["fake"]


def test_missing_description_file_names_it(fake_robot):
    (fake_robot / "pantograph.urdf").unlink()
    with pytest.raises(robots.RobotError, match="pantograph.urdf"):
        robots.load("fake")


@pytest.mark.parametrize("victim", ["pantograph.urdf", "scene.xml", "pantograph.xml"])
def test_malformed_description_file_names_it(fake_robot, victim):
    path = fake_robot / victim
    path.write_text(path.read_text()[:-40])
    with pytest.raises(robots.RobotError, match=victim):
        robots.load("fake")


def test_scenes_step_without_warnings(load_robot):
    for name in robots.available():
        for root in ("planar", "free"):
            robot = load_robot(name, root)
            m = robot.mj_model
            d = mujoco.MjData(m)
            d.qpos[:], d.qvel[:] = robot.to_mujoco(robot.q_standing, np.zeros(robot.nv))
            mujoco.mj_step(m, d, nstep=200)
            assert not any(w.number for w in d.warning), (name, root)


def test_cli_robots_lists_mass_dof_actuators():
    out = subprocess.run(
        [sys.executable, "-m", "cursorial.cli", "robots", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    rows = json.loads(out.stdout)
    by = {(r["name"], r["root"]): r for r in rows}
    assert by[("pantograph", "planar")]["mass_kg"] == pytest.approx(75.0)
    assert by[("pantograph", "free")]["nv"] == 14 and by[("pantograph", "free")]["actuators"] == 8
    assert by[("solo12", "free")]["actuators"] == 12


def test_cli_bad_robot_is_one_line():
    out = subprocess.run(
        [sys.executable, "-m", "cursorial.cli", "robots", "--robot", "nope"], capture_output=True, text=True
    )
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "pantograph" in out.stderr and "Traceback" not in out.stderr
