"""Gait files: round trip, and the loader rejects every kind of bad file with a clear message."""

import json
import os

import numpy as np
import pytest

from ocp import OcpError, gaitfile
from ocp.gaitfile import SCHEMA, Gait, GaitFileError


def _synthetic(robot, n=8) -> Gait:
    """A well-formed (not physical) gait of ``robot`` with n intervals."""
    period = 0.3
    contact = np.zeros((n, 4), dtype=bool)
    contact[: n // 2, :2] = True
    contact[n // 2 :, 2:] = True
    f = np.zeros((n, 4, 3))
    f[contact] = [10.0, 0.0, 300.0]
    meta = {
        "schema": SCHEMA,
        "robot": robot.name,
        "root": robot.root,
        "gait": "bound",
        "speed_m_s": 3.0,
        "period_s": period,
        "stride_length_m": 0.9,
        "feet": list(robot.feet),
        "actuators": list(robot.actuator_names),
        "integrator": "semi_implicit_euler",
        "solver": {"status": "Solve_Succeeded", "iterations": 1, "wall_s": 0.1},
    }
    q = np.tile(robot.q_standing, (n + 1, 1))
    return Gait(
        meta=meta,
        t=np.arange(n + 1) * period / n,
        q=q,
        v=np.zeros((n + 1, robot.nv)),
        a=np.zeros((n, robot.nv)),
        u=np.ones((n, robot.nu)),
        f=f,
        contact=contact,
    )


def _write_raw(path, gait: Gait, drop=None, **replace):
    arrays = {
        "meta": np.array(json.dumps(gait.meta)),
        "t": gait.t,
        "q": gait.q,
        "v": gait.v,
        "a": gait.a,
        "u": gait.u,
        "f": gait.f,
        "contact": gait.contact,
    }
    arrays.update(replace)
    if drop:
        arrays.pop(drop)
    np.savez(path, **arrays)
    return path


def test_round_trip_keeps_every_array_and_the_meta(load_robot, tmp_path):
    robot = load_robot("pantograph", "planar")
    gait = _synthetic(robot)
    path = gaitfile.save(gait, tmp_path / "sub" / "g.npz")
    back = gaitfile.load(path, robot)
    assert back.meta == gait.meta
    for name in gaitfile.ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(gait, name))
    assert back.contact.dtype == bool
    assert [p.name for p in path.parent.iterdir()] == ["g.npz"]  # no temporary left behind
    node = back.node(5)
    assert node["phase"] == pytest.approx(5 / 8) and node["contact"].tolist() == [False, False, True, True]
    # node 5 is the 2nd of 4 hind-stance intervals and the 2nd of 4 front-swing intervals
    np.testing.assert_allclose(node["leg_progress"], [0.25, 0.25, 0.25, 0.25])
    np.testing.assert_allclose(back.leg_progress(0), [0.0, 0.0, 0.0, 0.0])
    later = back.at_time(0.3 + 0.01)  # one stride later: x shifted by a stride length
    assert later["q"][0] == pytest.approx(gait.q[0, 0] + 0.9)


def test_file_has_no_pickles(load_robot, tmp_path):
    robot = load_robot("pantograph", "planar")
    path = gaitfile.save(_synthetic(robot), tmp_path / "g.npz")
    with np.load(path, allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)


@pytest.mark.parametrize(
    "mutation, message",
    [
        (lambda g: {"meta": np.array(json.dumps({**g.meta, "schema": "cursorial.gait/0"}))}, "schema"),
        (lambda g: {"q": np.full_like(g.q, np.nan)}, "NaN"),
        (lambda g: {"a": g.a[:-1]}, "shape"),
        (lambda g: {"f": g.f[:, :3]}, "shape"),
        (lambda g: {"contact": g.contact.astype(float)}, "bool"),
        (lambda g: {"t": g.t * 2.0}, "uniform grid"),
        (lambda g: {"f": np.where(g.contact[:, :, None], g.f, 1.0)}, "swing feet"),
        (lambda g: {"meta": np.array("not json")}, "JSON"),
        (lambda g: {"meta": np.array(json.dumps({**g.meta, "period_s": -1.0}))}, "period_s"),
    ],
)
def test_loader_rejects_bad_contents(load_robot, tmp_path, mutation, message):
    robot = load_robot("pantograph", "planar")
    gait = _synthetic(robot)
    path = _write_raw(tmp_path / "bad.npz", gait, **mutation(gait))
    with pytest.raises(GaitFileError, match=message):
        gaitfile.load(path)


@pytest.mark.parametrize("name", ["meta", "q", "u", "contact"])
def test_loader_rejects_missing_array(load_robot, tmp_path, name):
    robot = load_robot("pantograph", "planar")
    path = _write_raw(tmp_path / "bad.npz", _synthetic(robot), drop=name)
    with pytest.raises(GaitFileError, match=f"missing array '{name}'"):
        gaitfile.load(path)


def test_loader_rejects_other_robot_and_root(load_robot, tmp_path):
    panto = load_robot("pantograph", "planar")
    path = gaitfile.save(_synthetic(panto), tmp_path / "g.npz")
    with pytest.raises(GaitFileError, match="not of 'solo12'"):
        gaitfile.load(path, load_robot("solo12", "planar"))
    with pytest.raises(GaitFileError, match="root"):
        gaitfile.load(path, load_robot("pantograph", "free"))


def test_loader_rejects_pickles_garbage_and_absence(tmp_path):
    bad = tmp_path / "pickled.npz"
    np.savez(bad, meta=np.array([{"schema": SCHEMA}], dtype=object))
    with pytest.raises(GaitFileError):
        gaitfile.load(bad)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a zip file")
    with pytest.raises(GaitFileError, match="not a readable"):
        gaitfile.load(junk)
    with pytest.raises(GaitFileError, match="no such gait file"):
        gaitfile.load(tmp_path / "absent.npz")
    assert issubclass(GaitFileError, OcpError)


def test_loader_rejects_joints_outside_the_limits(load_robot, tmp_path):
    """A joint 2 rad past its limit is named with its node, value and limits; within the tolerance
    (what the independent check allows) the file loads. Without a robot there are no limits."""
    robot = load_robot("pantograph", "planar")
    gait = _synthetic(robot)
    model = robot.model
    j = model.getJointId("HL_knee")
    iq = model.joints[j].idx_q
    lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
    assert np.isfinite(hi) and lo < gait.q[0, iq] < hi
    q = gait.q.copy()
    q[5, iq] = hi + 2.0
    path = _write_raw(tmp_path / "past.npz", gait, q=q)
    with pytest.raises(
        GaitFileError, match=rf"joint HL_knee at node 5 is {hi + 2.0:.6g} rad, outside .*\[{lo:g}, {hi:g}\]"
    ):
        gaitfile.load(path, robot)
    assert gaitfile.load(path).q[5, iq] == hi + 2.0
    q[5, iq] = lo - 0.5 * gaitfile.JOINT_LIMIT_TOLERANCE
    gaitfile.load(_write_raw(tmp_path / "edge.npz", gait, q=q), robot)
    q[5, iq] = lo - 1e-4
    with pytest.raises(GaitFileError, match="joint HL_knee at node 5"):
        gaitfile.load(_write_raw(tmp_path / "below.npz", gait, q=q), robot)


def test_loader_checks_the_gait_kind(load_robot, tmp_path):
    robot = load_robot("pantograph", "planar")
    path = gaitfile.save(_synthetic(robot), tmp_path / "g.npz")
    assert gaitfile.load(path, robot, gait="bound").meta["gait"] == "bound"
    with pytest.raises(GaitFileError, match=rf"gait file {path} holds a bound, not a gallop"):
        gaitfile.load(path, robot, gait="gallop")


def test_speed_zero_and_solver_noise_around_it(load_robot, tmp_path):
    """0 m/s (in place) is a gait; |speed| within the tolerance is written and read as 0; a backward
    speed is not (the loader rejects it, and the writer refuses to write it)."""
    robot = load_robot("pantograph", "planar")
    base = _synthetic(robot)
    noise = gaitfile.SPEED_TOLERANCE_M_S / 10
    for speed in (0.0, -noise, noise):
        meta = {**base.meta, "speed_m_s": speed, "stride_length_m": speed * base.period_s}
        path = _write_raw(tmp_path / "raw.npz", base, meta=np.array(json.dumps(meta)))
        assert gaitfile.load(path, robot).speed_m_s == 0.0 and gaitfile.load(path).stride_length_m == 0.0
        g = Gait(meta, base.t, base.q, base.v, base.a, base.u, base.f, base.contact)
        with np.load(gaitfile.save(g, tmp_path / "saved.npz")) as data:
            assert json.loads(str(data["meta"]))["speed_m_s"] == 0.0
    backward = {**base.meta, "speed_m_s": -0.5, "stride_length_m": -0.15}
    path = _write_raw(tmp_path / "back.npz", base, meta=np.array(json.dumps(backward)))
    with pytest.raises(GaitFileError, match=r"speed_m_s must be a number >= 0 m/s.*-0\.5"):
        gaitfile.load(path)
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(GaitFileError, match="not writing an invalid gait"):
        gaitfile.save(Gait(backward, *[getattr(base, k) for k in gaitfile.ARRAYS]), tmp_path / "new" / "b.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no file, no folder


def test_save_checks_the_path_first(load_robot, tmp_path):
    robot = load_robot("pantograph", "planar")
    gait = _synthetic(robot)
    (tmp_path / "file.txt").write_text("")
    for path, message in (
        (tmp_path, "is a folder"),
        (tmp_path / "g.txt", "must end in .npz"),
        (tmp_path / "file.txt" / "g.npz", "is not a folder"),
    ):
        with pytest.raises(GaitFileError, match=message):
            gaitfile.save(gait, path)
    assert [p.name for p in tmp_path.iterdir()] == ["file.txt"]
    # the file is as readable as the umask allows, not mkstemp's 0600
    mask = os.umask(0o022)
    os.umask(mask)
    assert os.stat(gaitfile.save(gait, tmp_path / "g.npz")).st_mode & 0o777 == 0o666 & ~mask
