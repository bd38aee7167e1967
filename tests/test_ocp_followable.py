"""What keeps a least-energy plan followable (``ProblemOptions.skim_time_s``, ``ground_force_rise_s``,
``stroke_margin``, ``trunk_height_band_m``, ``joint_acceleration_bound_rad_s2``, ``touchdown_descent_m_s``,
``foot_force_bound_mg``).

Cheap: solved smooth 3 m/s bounds (impulse reference, a few IPOPT iterations each) with each bound
binding; the feet's velocities and the ground forces recomputed from the gait file with Pinocchio;
bad values are one-line errors.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from ocp import OcpError, gaitfile
from ocp.gait import generate
from ocp.problem import ProblemOptions
from ocp.problem.builder import SKIM_SPEED_FROUDE


def _feet_motion(robot, gait):
    """(N+1, feet) heights above the ground and (N+1, feet, 3) world velocities of the feet."""
    model, data = robot.model, robot.model.createData()
    fids = [model.getFrameId(f, pin.FrameType.BODY) for f in robot.feet]
    h = np.zeros((gait.n_nodes + 1, len(fids)))
    vel = np.zeros((gait.n_nodes + 1, len(fids), 3))
    for k in range(gait.n_nodes + 1):
        pin.forwardKinematics(model, data, gait.q[k], gait.v[k])
        pin.updateFramePlacements(model, data)
        for i, fid in enumerate(fids):
            h[k, i] = data.oMf[fid].translation[2] - robot.foot_radius_m
            vel[k, i] = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    return h, vel


def test_skim_time_slows_a_swing_foot_near_the_ground(load_robot, solved_gait):
    """``skim_time_s`` T: at every swing node each velocity component of a foot is at most h / T + v0
    (h its height above the ground); the free smooth bound breaks that (its feet land at 0.5 m/s
    within a millimetre of the ground), the bounded one meets it, with the bound reached, and passes
    the independent check."""
    robot = load_robot("pantograph", "planar")
    t_skim = 0.01
    v0 = SKIM_SPEED_FROUDE * math.sqrt(9.81 * robot.leg_rest_length_m)

    def excess(gait):
        h, vel = _feet_motion(robot, gait)
        c = gait.contact.astype(bool)
        swing = ~(c | np.roll(c, 1, axis=0))  # nodes 0..N-1 neither in stance nor just landed
        room = h[:-1] / t_skim + v0
        comps = np.abs(vel[:-1][:, :, [0, 2]])
        return (comps - room[:, :, None])[swing]

    free = solved_gait("pantograph", "planar", "bound", 3.0, "impulse")
    assert excess(free.gait).max() > 0.1  # m/s over the bound: it binds
    result = generate(robot, "bound", 3.0, reference="impulse", skim_time_s=t_skim)
    over = excess(result.gait)
    assert over.max() <= 1e-3
    assert over.max() > -1e-2  # reached somewhere
    assert result.gait.meta["skim_time_s"] == t_skim
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    for bad in (0.0, -1.0, float("nan"), "x", True):
        with pytest.raises(OcpError, match="skim time"):
            ProblemOptions(skim_time_s=bad)


def test_ground_force_rise_ramps_each_stance_from_and_to_zero(load_robot, solved_gait):
    """``ground_force_rise_s`` T: each ground force component changes by at most m g dt / T between
    neighbouring nodes (cyclic), so a stance's first and last forces are at most that (its neighbours
    in swing carry none); the free smooth bound steps 0.44 m g in a node, the bounded one meets the
    bound, reaches it, still carries the weight over the stride and passes the independent check."""
    robot = load_robot("pantograph", "planar")
    t_rise = 0.03
    free = solved_gait("pantograph", "planar", "bound", 3.0, "impulse")
    result = generate(robot, "bound", 3.0, reference="impulse", ground_force_rise_s=t_rise)
    g = result.gait
    mg = robot.mass_kg * 9.81
    limit = mg * g.dt / t_rise

    def steps(gait):
        f = np.asarray(gait.f)
        return np.abs(np.vstack([f[1:], f[:1]]) - f)

    assert steps(free.gait).max() > 1.5 * limit
    s = steps(g)
    assert s.max() <= limit * (1 + 1e-6) and s.max() == pytest.approx(limit, rel=1e-3)
    c = g.contact.astype(bool)
    for i in range(c.shape[1]):
        first = np.flatnonzero(c[:, i] & ~np.roll(c[:, i], 1))
        last = np.flatnonzero(c[:, i] & ~np.roll(c[:, i], -1))
        assert np.all(np.abs(g.f[first, i, 2]) <= limit * (1 + 1e-6))
        assert np.all(np.abs(g.f[last, i, 2]) <= limit * (1 + 1e-6))
    impulse = float(np.sum(g.f[:, :, 2]) * g.dt)
    assert impulse == pytest.approx(mg * g.period_s, rel=0.02)
    assert g.meta["ground_force_rise_s"] == t_rise
    assert gaitfile.failures(gaitfile.check(g, robot)) == {}
    with pytest.raises(OcpError, match="force rise time"):
        ProblemOptions(ground_force_rise_s=0.0)


def test_stroke_margin_keeps_the_cylinders_off_their_end_stops(load_robot, solved_gait):
    """``stroke_margin`` f: every node's strokes (recomputed with Pinocchio) lie within the robot's
    range shrunk by f of it at each end; the free smooth bound's fore-aft strokes reach 0.086 m, beyond
    the 0.3 margin's 0.056 m, the bounded one stays inside with the bound reached, and passes the
    independent check (which checks the robot's own range); bad margins are one line."""
    robot = load_robot("pantograph", "planar")
    lim = robot.actuation.limits
    lo, hi = np.asarray(lim.stroke_min_m), np.asarray(lim.stroke_max_m)
    f = 0.3
    keep_lo, keep_hi = lo + f * (hi - lo), hi - f * (hi - lo)
    data = robot.model.createData()

    def strokes(gait):
        out = []
        for q in gait.q:
            pin.framesForwardKinematics(robot.model, data, q)
            out.append(robot.actuation.strokes(data))
        return np.array(out)

    free = strokes(solved_gait("pantograph", "planar", "bound", 3.0, "impulse").gait)
    assert np.any(free > keep_hi + 0.02)
    result = generate(robot, "bound", 3.0, reference="impulse", stroke_margin=f)
    s = strokes(result.gait)
    assert np.all(s >= keep_lo - 1e-6) and np.all(s <= keep_hi + 1e-6)
    assert np.max(s - keep_hi) > -1e-4  # reached
    assert result.gait.meta["stroke_margin"] == f
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    for bad in (-0.1, 0.5, float("nan"), "x", True):
        with pytest.raises(OcpError, match="stroke margin"):
            ProblemOptions(stroke_margin=bad)


def test_trunk_height_band_holds_the_trunk_near_the_reference_height(load_robot, solved_gait):
    """``trunk_height_band_m`` D: at every node the trunk's height (recomputed with Pinocchio) is within D
    of the reference stride's; the free smooth bound sits up to 5 mm below it, the 3 mm band holds it
    there with the bound reached, and the gait passes the independent check; bad bands are one line."""
    robot = load_robot("pantograph", "planar")
    data = robot.model.createData()
    trunk = robot.model.getFrameId(robot.trunk_frame)
    band = 0.003

    def deviation(result):
        z = []
        for q in result.gait.q[:-1]:
            pin.framesForwardKinematics(robot.model, data, q)
            z.append(data.oMf[trunk].translation[2])
        return np.array(z) - result.problem.ref_body[:, 1]

    free = deviation(solved_gait("pantograph", "planar", "bound", 3.0, "impulse"))
    assert np.max(np.abs(free)) > band + 0.001
    result = generate(robot, "bound", 3.0, reference="impulse", trunk_height_band_m=band)
    dev = deviation(result)
    assert np.max(np.abs(dev)) <= band + 1e-6
    assert np.max(np.abs(dev)) > band - 1e-4  # reached
    assert result.gait.meta["trunk_height_band_m"] == band
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    for bad in (0.0, -0.1, float("nan"), "x", True):
        with pytest.raises(OcpError, match="trunk height band"):
            ProblemOptions(trunk_height_band_m=bad)


def test_joint_acceleration_weight_smooths_the_swing(load_robot, solved_gait):
    """``joint_acceleration_weight`` W replaces the objective's joint-acceleration weight (the gait meta
    records the weights): ten times the smooth objective's 1e-3 gives a plan whose joint accelerations
    (the gait file's ``a``, the integrator's) have a smaller mean square, on a gait that passes the
    independent check; bad weights are one line."""
    robot = load_robot("pantograph", "planar")
    joints = slice(robot.state_map.n_root_v, None)
    base = solved_gait("pantograph", "planar", "bound", 3.0, "impulse")
    result = generate(robot, "bound", 3.0, reference="impulse", joint_acceleration_weight=1e-2)
    assert result.gait.meta["cost"]["weights"]["joint_acceleration"] == 1e-2
    assert base.gait.meta["cost"]["weights"]["joint_acceleration"] == 1e-3

    def mean_square(gait):
        return float(np.mean(np.asarray(gait.a)[:, joints] ** 2))

    assert mean_square(result.gait) < 0.9 * mean_square(base.gait)
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    for bad in (-1e-3, float("nan"), "x", True):
        with pytest.raises(OcpError, match="joint-acceleration weight"):
            generate(robot, "bound", 3.0, reference="impulse", joint_acceleration_weight=bad)


def test_bad_followability_options_on_the_command_line_are_one_line(tmp_path, capsys):
    from cursorial.cli import main

    out = tmp_path / "g.npz"
    for option, value, valid in (
        ("--stroke-margin", "0.5", "0 <= F < 0.5"),
        ("--ground-force-rise", "0", "T > 0"),
        ("--skim-time", "-1", "T > 0"),
        ("--trunk-height-band", "0", "D > 0 m"),
        ("--joint-acceleration-weight", "-1", "W >= 0"),
        ("--touchdown-descent", "1:0.5", "0 <= LO < HI"),
        ("--touchdown-descent", "fast", "0 <= LO < HI"),
        ("--foot-force-bound", "0", "B > 0"),
    ):
        assert main(["gait", "bound", "--speed", "3", option, value, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"'{value}'" in err and valid in err and not out.exists()


def test_joint_acceleration_bound_caps_every_joints_acceleration(load_robot, solved_gait):
    """``joint_acceleration_bound_rad_s2`` A: every joint's acceleration, read from the velocities
    ((v_k+1 - v_k) / dt, the integrator's), is at most A at every node; the free smooth bound exceeds
    0.3 krad/s^2, the bounded one meets the bound, reaches it, leaves the trunk's accelerations free
    and passes the independent check; the cost keeps only the objective's terms."""
    robot = load_robot("pantograph", "planar")
    bound = 300.0
    nrv = robot.state_map.n_root_v

    def joint_acc(gait):
        v = np.asarray(gait.v)
        return np.abs(np.diff(v, axis=0) / gait.dt)[:, nrv:]

    free = solved_gait("pantograph", "planar", "bound", 3.0, "impulse")
    assert joint_acc(free.gait).max() > 1.1 * bound  # it binds
    result = generate(robot, "bound", 3.0, reference="impulse", joint_acceleration_bound_rad_s2=bound)
    acc = joint_acc(result.gait)
    assert acc.max() <= bound * (1.0 + 1e-6)
    assert acc.max() > 0.99 * bound  # reached
    assert result.gait.meta["joint_acceleration_bound_rad_s2"] == bound
    assert set(result.gait.meta["cost"]["terms"]) == set(free.gait.meta["cost"]["terms"])
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    for bad in (0.0, -1.0, float("nan"), "x", True):
        with pytest.raises(OcpError, match="joint-acceleration bound"):
            ProblemOptions(joint_acceleration_bound_rad_s2=bad)


def test_touchdown_descent_lands_each_foot_moving_straight_down(load_robot, solved_gait):
    """``touchdown_descent_m_s`` (lo, hi): at each touch-down node the foot's velocity (recomputed with
    Pinocchio from the gait file's q, v) points straight down at lo to hi m/s, and over the second half
    of the swing before it the foot is at least ``min(h, lo tau)`` above the ground (``tau`` the time to
    touch-down, ``h`` the apex clearance). The free smooth bound lands at rest (soft touch-down) and
    comes below the approach line; the bounded one (free, it would land at 0.6-0.7 m/s) meets both with
    the lower speed reached, carries the weight and passes the independent check."""
    robot = load_robot("pantograph", "planar")
    lo, hi = 0.8, 1.5

    def approach(result):
        """(touch-down vertical velocities, touch-down horizontal speeds, height over the approach line)"""
        g = result.gait
        h, vel = _feet_motion(robot, g)
        c = g.contact.astype(bool)
        before = np.roll(c, 1, axis=0)
        grounded = c | before
        n, dt = g.n_nodes, g.dt
        vz, vx, over = [], [], []
        for i in range(c.shape[1]):
            for k in np.flatnonzero(c[:, i] & ~before[:, i]):
                vz.append(vel[k, i, 2])
                vx.append(abs(vel[k, i, 0]))
                swing = []
                for j in range(1, n):
                    if grounded[(k - j) % n, i]:
                        break
                    swing.append((k - j) % n)
                for j, m in enumerate(swing[: (len(swing) + 1) // 2], start=1):
                    over.append(h[m, i] - min(result.problem.clearance_m, lo * j * dt))
        return np.array(vz), np.array(vx), np.array(over)

    vz0, _, over0 = approach(solved_gait("pantograph", "planar", "bound", 3.0, "impulse"))
    assert np.all(np.abs(vz0) < 1e-6)  # at rest: the soft touch-down
    assert over0.min() < -1e-3  # below the approach line somewhere: it binds
    result = generate(robot, "bound", 3.0, reference="impulse", touchdown_descent_m_s=(lo, hi))
    vz, vx, over = approach(result)
    assert np.all(vz <= -lo + 1e-6) and np.all(vz >= -hi - 1e-6)
    assert np.all(vx <= 1e-6)
    assert over.min() >= -1e-6
    assert np.min(np.abs(vz + lo)) < 1e-4  # reached
    g = result.gait
    mg = robot.mass_kg * 9.81
    assert float(np.sum(g.f[:, :, 2]) * g.dt) == pytest.approx(mg * g.period_s, rel=0.02)
    assert g.meta["touchdown_descent_m_s"] == [lo, hi]
    assert gaitfile.failures(gaitfile.check(g, robot)) == {}
    for bad in ((0.5, 0.5), (-0.1, 1.0), (0.1, float("nan")), "1", "a:b", True):
        with pytest.raises(OcpError, match="touch-down descent"):
            ProblemOptions(touchdown_descent_m_s=bad)


def test_foot_force_bound_caps_each_foots_normal_force(load_robot, solved_gait):
    """``foot_force_bound_mg`` B: every foot's normal force is at most B m g at every node; the free
    smooth bound peaks at 1.14 m g, the one bounded at 1.0 m g meets the bound with it reached, still
    carries the weight over the stride (vertical impulse m g T) and passes the independent check."""
    robot = load_robot("pantograph", "planar")
    mg = robot.mass_kg * 9.81
    bound = 1.0
    free = solved_gait("pantograph", "planar", "bound", 3.0, "impulse").gait
    assert np.max(free.f[:, :, 2]) > 1.1 * bound * mg
    result = generate(robot, "bound", 3.0, reference="impulse", foot_force_bound_mg=bound)
    g = result.gait
    assert np.max(g.f[:, :, 2]) <= bound * mg * (1 + 1e-6)
    assert np.max(g.f[:, :, 2]) > 0.999 * bound * mg  # reached
    assert float(np.sum(g.f[:, :, 2]) * g.dt) == pytest.approx(mg * g.period_s, rel=0.02)
    assert g.meta["foot_force_bound_mg"] == bound
    assert gaitfile.failures(gaitfile.check(g, robot)) == {}
    for bad in (0.0, -1.0, float("nan"), "x", True):
        with pytest.raises(OcpError, match="foot force bound"):
            ProblemOptions(foot_force_bound_mg=bad)
