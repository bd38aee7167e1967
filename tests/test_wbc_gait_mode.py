"""Gait mode on the planar pantograph bound at 3 m/s: the QP follows the OCP stride in MuJoCo.

The stride is solved once (``ocp.gait.generate``, a few seconds) and followed for 2 s (~6.5 strides)
from its own first node. Before the paired-feet handling and the start-of-run swing bookkeeping, this
run fell at ~0.76 s with one foot of each planar pair carrying the whole pair's force."""

import numpy as np
import pytest

SPEED = 3.0
DURATION_S = 2.0


@pytest.fixture(scope="module")
def bound_run(gait_file):
    from wbc.sim.run import SimRequest, build

    path = gait_file("pantograph", "planar", "bound", SPEED)
    request = SimRequest(gait="bound", profile=f"flying:{SPEED:g}", reference=str(path), duration_s=DURATION_S)
    robot, ctrl, sim, profile, duration, source = build(request)
    slog = sim.run()
    return robot, source, slog, slog.arrays()


def test_gait_mode_bound_does_not_fall(bound_run):
    robot, source, slog, A = bound_run
    assert slog.status == "completed" and not slog.fell, slog.status
    strides = DURATION_S / source.tables[0].period_s
    for foot in (0, 2):  # front and hind pairs keep touching down, once per stride
        assert len(source.touchdown_times(foot)) >= int(strides) - 1


def test_gait_mode_bound_tracks_planned_vertical_forces(bound_run):
    robot, source, slog, A = bound_run
    table = source.tables[0]
    fz = A["foot_forces"][:, :, 2]
    plan = np.array([table.sample(p)["forces"][:, 2] for p in A["gait_phase"]])
    # over whole strides the mean vertical force is the weight, planned and measured alike: the total
    # vertical impulse must match the plan's to within 15 %
    total = fz.sum() / plan.sum()
    assert 0.85 < total < 1.15, total
    for pair in ([0, 1], [2, 3]):
        # each pair carries its planned share of that impulse to within 40 % (the trunk task moves
        # load between the front and hind stances to correct pitch: 1.19 and 0.73 when written)
        share = fz[:, pair].sum() / plan[:, pair].sum()
        assert 0.6 < share < 1.4, (pair, share)
        # the two feet of a planar pair share the load (without the pairing one foot carried it all:
        # imbalance 0.55 for the front pair); 10 % allows for touch-down ticks where one leads
        imbalance = np.abs(fz[:, pair[0]] - fz[:, pair[1]]).sum() / fz[:, pair].sum()
        assert imbalance < 0.1, (pair, imbalance)


def test_gait_table_foot_accelerations_are_the_derivative_of_foot_velocities(load_robot, bound_run):
    """The swing feed-forward: the tabulated foot accelerations (world, classical) are the time
    derivative of the tabulated world foot velocities (trunk velocity + foot velocity relative to it):
    over the swing nodes the finite difference agrees with them to within 15 % RMS (the gait's
    accelerations are per shooting interval, the difference a chord)."""
    robot, source, slog, A = bound_run
    tb = source.tables[0]
    dt = tb.period_s / tb.N
    v_world = tb.trunk_v[:, None, :3] + tb.feet_v_rel
    fd = (v_world[1:] - v_world[:-1]) / dt
    swing = ~tb.contact  # node k to k + 1 in swing
    err = (fd - tb.feet_a[:-1])[swing]
    scale = tb.feet_a[:-1][swing]
    assert np.sqrt((err**2).mean()) < 0.15 * np.sqrt((scale**2).mean())


def test_leg_joints_are_the_joints_that_move_each_foot(bound_run):
    """The posture task's swing scaling acts on a leg's own joints: perturbing a joint of foot i's
    list moves foot i, perturbing any other joint leaves it in place (finite differences), and on
    the pantograph the four lists partition the joints."""
    robot, source, slog, A = bound_run
    model, data = robot.model, robot.model.createData()
    nrq, nrv = robot.state_map.n_root_q, robot.state_map.n_root_v
    assert nrq == nrv  # planar root: joint q and v indices coincide below the root
    fids = [model.getFrameId(f) for f in robot.feet]

    def feet(q):
        robot.update_kinematics(q, data)
        return np.array([data.oMf[f].translation for f in fids])

    q0 = robot.q_standing.copy()
    p0 = feet(q0)
    nj = model.nv - nrv
    for j in range(nj):
        q = q0.copy()
        q[nrq + j] += 1e-4
        moved = np.linalg.norm(feet(q) - p0, axis=1) > 1e-9
        listed = np.array([j in source._leg_joints[i] for i in range(len(fids))])
        assert np.array_equal(moved, listed), (j, moved, listed)
    joints = np.sort(np.concatenate(source._leg_joints))
    assert np.array_equal(joints, np.arange(nj))


def test_gait_mode_keeps_the_fore_aft_strokes_near_the_gaits_own(load_robot, solved_gait):
    """The stroke range gait mode's QP enforces contains every stroke of the gait, is at most the
    margin wider than the gait's fore-aft envelope, leaves the vertical units their own range, and
    reaches the QP's stroke constraint."""
    import pinocchio as pin

    from wbc.qp import WbcConfig, WholeBodyQP
    from wbc.sources.gait import GAIT_STROKE_MARGIN_M, gait_stroke_range

    robot = load_robot("pantograph", "planar")
    gait = solved_gait("pantograph", "planar", "bound", 3.0, "impulse").gait
    lo, hi = gait_stroke_range(robot, [gait])
    tr = robot.actuation.transmission
    data = robot.model.createData()
    strokes = []
    for q in gait.q:
        pin.framesForwardKinematics(robot.model, data, q)
        strokes.append(tr.strokes(data))
    strokes = np.array(strokes)
    h = np.array([u.unit == "h" for u in tr.units])
    assert np.allclose(lo[h], strokes.min(axis=0)[h] - GAIT_STROKE_MARGIN_M)
    assert np.allclose(hi[h], strokes.max(axis=0)[h] + GAIT_STROKE_MARGIN_M)
    assert np.all(np.isinf(lo[~h])) and np.all(np.isinf(hi[~h]))
    assert np.all(hi[h] < tr.stroke_max_m[h])  # narrower than the hardware's here
    # the QP's parts, not its numbers: the generated functions run in CasADi's virtual machine
    # (compiled, the library would be keyed by this solve's strokes, new in every run)
    qp = WholeBodyQP(robot, WbcConfig(stroke_range_m=(lo, hi), backend="casadi-vm"))
    (limits,) = [c for c in qp.inequalities if type(c).__name__ == "StrokeLimits"]
    assert np.allclose(limits.s_max[h], hi[h]) and np.allclose(limits.s_max[~h], tr.stroke_max_m[~h])


def test_gait_mode_bound_holds_its_gaits_speed(bound_run):
    """The foot-placement speed loop (``gait_mode_settings``: planar bound): over the last 1.5 s the
    trunk runs at the gait's 3 m/s to within 0.1 m/s (without the loop it sagged to 2.6 m/s within
    a second)."""
    robot, source, slog, A = bound_run
    assert source.speed_loop is not None
    t, vx = A["t"], A["v"][:, 0]
    mean = vx[t >= 0.5].mean()
    assert abs(mean - SPEED) < 0.1, mean


def test_speed_loop_moves_only_swing_feet_fore_aft_by_the_raibert_offset(load_robot, solved_gait):
    """At the gait's first node with the trunk 0.5 m/s too fast, the loop moves each swing foot's
    target forward by kp e times its swing progress (at most ``max_offset_m``), and leaves stance
    feet and every other coordinate alone."""
    from reference_terms import TickTerms

    from wbc.sources.gait import GaitMode, GaitTable, SpeedLoop

    robot = load_robot("pantograph", "planar")
    gait = solved_gait("pantograph", "planar", "bound", SPEED, "impulse").gait
    table = GaitTable(robot, gait)
    terms = TickTerms(robot)
    q, v = gait.q[0].copy(), gait.v[0].copy()
    v[0] += 0.5
    terms.update(q, v)
    loop = SpeedLoop(kp_s=0.4, ki=0.0)
    refs = []
    for speed_loop in (None, loop):
        src = GaitMode(robot, [table], speed_loop=speed_loop)
        contact = table.contact[0].copy()
        src.reference(0.0, q, v, terms, contact)
        ref = src.reference(0.01, q, v, terms, contact)  # one step into the stride
        refs.append((src, ref.feet_position_m.copy(), ref.contact.copy()))
    (plain, p0, c0), (looped, p1, c1) = refs
    assert np.array_equal(c0, c1)
    e = float(terms.vcom[0]) - SPEED
    assert e > 0.4
    d = p1 - p0
    assert np.allclose(d[:, 1:], 0.0) and np.allclose(d[c1], 0.0)
    swing = np.flatnonzero(~c1)
    assert swing.size > 0
    for i in swing:
        span = (table.touchdown_phase[i] - looped.swing_since[i]) % 1.0
        done = (looped.phase - looped.swing_since[i]) % 1.0
        expected = min(loop.kp_s * e, loop.max_offset_m) * min(done / span, 1.0)
        assert d[i, 0] == pytest.approx(expected, abs=1e-12), i
    assert np.any(d[swing, 0] > 0.0), "fast: the swing feet land further forward"


def test_the_mpc_controller_tracks_its_forces_at_one_weight_for_every_source(gait_file):
    """Under ``--controller mpc`` the QP weighs the plan's forces by ``MpcSettings.qp_force_weight``
    (per newton, over m g), whatever the source's own QP weight: gait mode's 3 left the free-root
    bound's plan unmet (docs/mpc.md); with the QP alone gait mode keeps its own."""
    from wbc.sim.run import SimRequest, build
    from wbc.sources.predictive import MpcSettings
    from wbc.tasks.contact_force import ContactForceTask

    path = str(gait_file("pantograph", "planar", "bound", SPEED))
    weights = {}
    for controller in ("qp", "mpc"):
        setup = build(SimRequest(gait="bound", profile="flying:3", reference=path, controller=controller))
        qp = setup.controller.qp
        (task,) = [t for t in qp.tasks if isinstance(t, ContactForceTask)]
        weights[controller] = task.weight * qp.setup.weight_n
    from wbc.sources.gait import gait_mode_config

    assert weights["qp"] == pytest.approx(gait_mode_config().force_weight)
    assert weights["mpc"] == pytest.approx(MpcSettings().qp_force_weight)
    assert MpcSettings().qp_force_weight != gait_mode_config().force_weight


def test_the_trunk_task_holds_the_speed_where_no_foot_placement_does(gait_file):
    """Gait mode's QP weighs the trunk's forward speed by ``STROKE_RANGE_FORWARD_WEIGHT`` on the gaits
    without foot placement (the planar gallop: the stroke range's) and by gait mode's 0.1 on those with it
    (the planar bound), relative to the same pitch weight; under the MPC every gait places its feet and
    the forward weight is foot placement's again."""
    from wbc.sim.run import SimRequest, build
    from wbc.sources.gait import STROKE_RANGE_FORWARD_WEIGHT, gait_mode_config
    from wbc.tasks.trunk import TrunkTask

    def forward_over_pitch(gait, controller):
        path = str(gait_file("pantograph", "planar", gait, SPEED))
        setup = build(SimRequest(gait=gait, profile="flying:3", reference=path, controller=controller))
        (task,) = [t for t in setup.controller.qp.tasks if isinstance(t, TrunkTask)]
        return task.w0[0] / task.w0[4]

    pitch = gait_mode_config().trunk.weight[4]
    assert STROKE_RANGE_FORWARD_WEIGHT > gait_mode_config().trunk.weight[0]
    assert forward_over_pitch("gallop", "qp") == pytest.approx(STROKE_RANGE_FORWARD_WEIGHT / pitch)
    assert forward_over_pitch("bound", "qp") == pytest.approx(gait_mode_config().trunk.weight[0] / pitch)
    assert forward_over_pitch("gallop", "mpc") == pytest.approx(gait_mode_config().trunk.weight[0] / pitch)
