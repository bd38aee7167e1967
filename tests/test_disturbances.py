"""Disturbances are what they say (wbc.sim.disturbances): pushes deliver their impulse, payloads change the
plant and not the controller, latencies delay by exactly their ticks, terrain lies where its spec
says, actuator changes follow their closed forms; bad SPECs are one line before anything runs."""

import json
import math

import mujoco
import numpy as np
import pytest
from cli_run import cursorial

from wbc.controller import ConstantCommand
from wbc.sim import PushDriver, SimConfig, Simulation
from wbc.sim import disturbances as D

EXAMPLES = [
    "push:t=10,impulse=400",
    "push:t=1,impulse=10,0,5,duration=0.05,phase=0.5",
    "mass:0.2",
    "mass:-0.1,t=3",
    "com:0.05",
    "com:0.05,0.02,t=1",
    "step:x=5,height=-0.02",
    "slope:5",
    "slope:-3,x=4",
    "rough:amplitude=0.02",
    "rough:amplitude=0.02,wavelength=1,seed=3,x=2",
    "friction:0.3",
    "latency:3",
    "imu:0.01,0.1",
    "encoder:0.002",
    "contact-delay:4,t=2",
    "lag:1.5",
    "force-gain:-0.2",
    "supply:0.6",
]


def test_every_family_has_an_example_and_its_spec_reads_back():
    assert {D.parse(s).FAMILY for s in EXAMPLES} == set(D.FAMILIES)
    for text in EXAMPLES:
        d = D.parse(text)
        assert D.parse(d.spec()) == d, (text, d.spec())
        assert d.spec() == text
        json.dumps(d.describe())  # summary.json can hold it


@pytest.mark.parametrize(
    "text, words",
    [
        ("nope:1", ["nope", "push", "supply"]),
        ("push:t=1,impulse=5,foo=2", ["foo", "valid keys: t, impulse, duration, phase"]),
        ("push:t=1,impulse=5,duration=-0.1", ["-0.1", "duration"]),
        ("push:t=1", ["missing impulse", "push:t=T,impulse=IX"]),
        ("push:t=nan,impulse=5", ["nan", "finite"]),
        ("mass:inf", ["inf", "finite"]),
        ("mass:-1.5", ["-1.5", "> -1"]),
        ("latency:1.5", ["1.5", "whole number"]),
        ("imu:0.01", ["missing GYRO"]),
        ("friction:0", ["MU must be > 0"]),
        ("com:1,2,3", ["unexpected value '3'"]),
        ("rough:amplitude=0.1,seed=2.5", ["seed", "whole number"]),
        ("step:height=0.1", ["missing x"]),
        ("mass", ["FAMILY:VALUES"]),
    ],
)
def test_a_bad_spec_is_one_line_naming_the_bad_part(text, words):
    with pytest.raises(D.DisturbanceError) as err:
        D.parse(text)
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_conflicting_and_inapplicable_disturbances(load_robot):
    with pytest.raises(D.DisturbanceError, match="at most one terrain"):
        D.parse_all(["step:x=1,height=0.1", "slope:3"])
    with pytest.raises(D.DisturbanceError, match="given twice"):
        D.parse_all(["mass:0.1", "mass:0.2"])
    assert len(D.parse_all(["push:t=1,impulse=5", "push:t=2,impulse=-5"])) == 2
    planar, solo = load_robot("pantograph", "planar"), load_robot("solo12", "free")
    with pytest.raises(D.DisturbanceError, match="sideways"):
        D.check_robot(D.parse_all(["push:t=1,impulse=0,5"]), planar)
    with pytest.raises(D.DisturbanceError, match="hydraulic cylinders"):
        D.check_robot(D.parse_all(["supply:0.5"]), solo)
    with pytest.raises(D.DisturbanceError, match="hydraulic cylinders"):
        D.check_robot(D.parse_all(["lag:2"]), solo)


@pytest.mark.parametrize(
    "spec, word",
    [
        ("wind:3", "wind"),
        ("push:t=1,impulse=5,bogus=1", "bogus"),
        ("push:t=1,impulse=5,duration=-1", "-1"),
        ("latency:nan", "nan"),
        ("supply:0.5", None),
    ],
)
def test_sim_rejects_a_bad_disturbance_before_anything_runs(tmp_path, spec, word):
    out = tmp_path / "run"
    args = ["sim", "bound", "--profile", "flying:3", "--disturb", spec, "--out", str(out)]
    if word is None:  # a family that does not fit the robot: solo12 has joint motors
        args += ["--robot", "solo12"]
    proc = cursorial(*args)
    assert proc.returncode == 2, proc.stderr
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("cursorial: error:"), proc.stderr
    assert word is None or word in lines[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------------------------
# the plant feels what the spec says
# ----------------------------------------------------------------------------------------------


def _in_flight(robot, height=1.5, v=None):
    q = robot.q_standing.copy()
    q[1 if robot.root == "planar" else 2] += height
    return q, np.zeros(robot.nv) if v is None else v


@pytest.mark.parametrize("root, impulse", [("planar", (60.0, 0.0, 25.0)), ("free", (50.0, -20.0, 30.0))])
def test_push_in_flight_changes_the_momentum_by_the_impulse(load_robot, root, impulse):
    """Controller off, robot in flight: the whole robot's momentum change over the push window,
    less gravity's impulse, is the commanded impulse (within 2 %; measured ~1e-5)."""
    robot = load_robot("pantograph", root)
    spec = "push:t=0.05,impulse=" + ",".join(f"{x:g}" for x in impulse) + ",duration=0.08"
    sim = Simulation(robot, ConstantCommand(robot), SimConfig(duration_s=0.25, disturbances=D.parse_all([spec])))
    rng = np.random.default_rng(1)
    sim.set_state(*_in_flight(robot, v=0.3 * rng.normal(size=robot.nv)))
    slog = sim.run()
    felt = slog.disturbances[0]["felt"]
    assert felt["applied"] and abs(felt["start_s"] - 0.05) < 1e-9 and felt["window_s"] == pytest.approx(0.08)
    assert felt["ground_impulse_n_s"] == [0.0, 0.0, 0.0], "the robot must be in flight"
    J = np.array(impulse)
    dp = np.array(felt["momentum_change_n_s"])
    gravity = np.array([0.0, 0.0, -sim.total_mass_kg() * 9.81 * 0.08])
    assert np.linalg.norm(dp - gravity - J) <= 0.02 * np.linalg.norm(J)
    assert np.linalg.norm(np.array(felt["felt_impulse_n_s"]) - J) <= 0.02 * np.linalg.norm(J)
    # and the same from the logged state: the CoM velocity of the whole robot jumps by J / M
    A = slog.arrays()
    import pinocchio as pin

    data = robot.model.createData()

    def vcom(k):  # world-frame CoM velocity (Pinocchio's, from the logged state)
        pin.centerOfMass(robot.model, data, A["q"][k], A["v"][k])
        return data.vcom[0].copy()

    dv = vcom(130) - vcom(50)  # the ticks before and after the 80 ms window
    expected = J / robot.mass_kg + np.array([0.0, 0.0, -9.81 * 0.08])
    if root == "planar":
        expected[1] = dv[1] = 0.0
    assert np.linalg.norm(dv - expected) < 0.02 * np.linalg.norm(J / robot.mass_kg)


def test_phase_push_starts_at_the_stride_phase(load_robot):
    """A push with ``phase=P`` starts at the first stride phase P after T, the stride measured between
    the first foot's touch-downs (contact chatter shorter than 30 ms does not count as one)."""
    robot = load_robot("pantograph", "planar")
    push = D.parse("push:t=0.45,impulse=10,phase=0.5")
    sim = Simulation(robot, ConstantCommand(robot), SimConfig(duration_s=1.0, disturbances=(push,)))
    sim.set_state(*_in_flight(robot))
    driver = PushDriver(push, sim)
    dt = 0.001
    started = None
    for k in range(1000):
        t = k * dt
        in_stance = any(td <= t < td + 0.1 for td in (0.1, 0.4, 0.7))
        chatter = any(td + 0.003 <= t < td + 0.005 for td in (0.1, 0.4, 0.7))  # a bounce at impact
        contact = np.array([in_stance and not chatter, False, False, False])
        driver.tick(k, t, contact, np.zeros((4, 3)))
        if started is None and driver.start_k is not None:
            started = t
    # touch-downs at 0.1, 0.4, 0.7 s (period 0.3 s): after 0.45 s, phase 0.5 comes at 0.4 + 0.15 = 0.55 s
    assert started == pytest.approx(0.55, abs=1.5 * dt)
    assert driver.phase_at_start == pytest.approx(0.5, abs=0.01)


def test_payload_changes_the_plant_and_not_the_controller(load_robot):
    """``mass:F`` makes the plant's trunk heavier from its onset; the controller's Pinocchio model
    keeps its mass. A push in flight after the onset changes the CoM velocity by J / M_plant."""
    robot = load_robot("pantograph", "free")
    model_mass = robot.mass_kg
    trunk = robot.mj_model.body(robot.trunk_frame).id
    trunk_mass = float(robot.mj_model.body_mass[trunk])
    dists = D.parse_all(["mass:0.5,t=0.02", "com:0.1,0.05,t=0.02", "push:t=0.05,impulse=80,0,0,duration=0.05"])
    sim = Simulation(robot, ConstantCommand(robot), SimConfig(duration_s=0.15, disturbances=dists))
    sim.set_state(*_in_flight(robot))
    slog = sim.run()
    assert sim.total_mass_kg() == pytest.approx(model_mass + 0.5 * trunk_mass, rel=1e-12)
    assert robot.mass_kg == pytest.approx(model_mass, rel=1e-15), "the controller's model must not change"
    assert float(robot.mj_model.body_mass[trunk]) == trunk_mass, "the robot's own MuJoCo model must not change"
    mass, com, push = (d["felt"] for d in slog.disturbances)
    assert mass["plant_total_mass_kg"] == pytest.approx(model_mass + 0.5 * trunk_mass)
    assert mass["controller_model_mass_kg"] == pytest.approx(model_mass)
    before, after = com["trunk_com_in_trunk_frame_m"]
    assert np.allclose(np.subtract(after, before), [0.1, 0.05, 0.0], atol=1e-12)
    assert np.allclose(com["controller_model_trunk_com_m"], before, atol=1e-12)
    # the plant's momentum grew by the impulse with the heavier trunk's mass in it
    assert abs(push["felt_impulse_n_s"][0] - 80.0) < 0.02 * 80.0
    dv = (push["momentum_change_n_s"][0]) / sim.total_mass_kg()
    assert dv == pytest.approx(80.0 / sim.total_mass_kg(), rel=0.02)
    assert abs(dv - 80.0 / model_mass) > 0.1 * 80.0 / model_mass, "the test must tell the two masses apart"


def test_latency_and_contact_delay_shift_the_measurements_by_exactly_their_ticks(load_robot):
    robot = load_robot("pantograph", "planar")
    dists = D.parse_all(["latency:3,t=0.02", "contact-delay:2,t=0.02"])
    sim = Simulation(robot, ConstantCommand(robot), SimConfig(duration_s=0.4, disturbances=dists))
    sim.set_state(*_in_flight(robot, height=0.05))  # drops onto the floor: contacts change
    slog = sim.run()
    A = slog.arrays()
    k_on = int(np.argmax(A["t"] >= 0.02 - 1e-9))
    assert k_on == 20
    k = np.arange(k_on + 5, len(A["t"]))
    assert np.array_equal(A["q_measured"][k], A["q"][k - 3]) and np.array_equal(A["v_measured"][k], A["v"][k - 3])
    assert np.array_equal(A["contact_measured"][k], A["contact"][k - 5])
    assert A["contact"][k].any() and not A["contact"][k].all(), "contacts must change for the test to mean anything"
    before = np.arange(0, k_on)
    assert np.array_equal(A["q_measured"][before], A["q"][before]), "no delay before the onset"
    lat, cd = (d["felt"] for d in slog.disturbances)
    assert lat["measured_delay_ticks"] == 3 and lat["max_abs_mismatch"] == 0.0
    assert cd["measured_delay_ticks"] == 5 and cd["max_abs_mismatch"] == 0.0  # latency + contact delay


@pytest.mark.parametrize("root", ["planar", "free"])
def test_sensor_noise_has_the_spec_standard_deviation(load_robot, root):
    robot = load_robot("pantograph", root)
    dists = D.parse_all(["imu:0.01,0.1", "encoder:0.002"])
    sim = Simulation(robot, ConstantCommand(robot), SimConfig(duration_s=0.6, disturbances=dists))
    sim.set_state(*_in_flight(robot))
    slog = sim.run()
    imu, enc = (d["felt"] for d in slog.disturbances)
    assert imu["orientation_noise_std_rad"] == pytest.approx(0.01, rel=0.08)
    assert imu["gyro_noise_std_rad_s"] == pytest.approx(0.1, rel=0.08)
    assert enc["joint_noise_std_rad"] == pytest.approx(0.002, rel=0.08)
    A = slog.arrays()
    nr = robot.state_map.n_root_q
    assert np.array_equal(A["q_measured"][:, :2], A["q"][:, :2]), "positions are not noisy"
    assert np.abs(A["q_measured"][:, nr:] - A["q"][:, nr:]).max() > 0


TERRAINS = [
    ("planar", "step:x=2,height=0.08"),
    ("planar", "step:x=2,height=-0.06"),
    ("planar", "slope:8"),
    ("planar", "slope:-6,x=1.5"),
    ("free", "rough:amplitude=0.04,wavelength=0.6,seed=2,x=0.5"),
]


@pytest.mark.parametrize("root, spec", TERRAINS)
def test_terrain_lies_where_its_spec_says(load_robot, root, spec):
    """Rays cast down onto the plant's scene meet the ground at the spec's height(x, y); a robot
    dropped onto it with the controller off lands each foot on that height."""
    robot = load_robot("pantograph", root)
    terrain = D.parse(spec)
    sim = Simulation(
        robot, ConstantCommand(robot), SimConfig(duration_s=0.5, disturbances=(terrain,), track_length_m=30)
    )
    m, d = sim.m, sim.d
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(0)
    y_half = 0.2 if root == "planar" else 1.5
    geom = np.zeros(1, np.int32)
    for _ in range(200):
        x, y = rng.uniform(1.0, 25.0), rng.uniform(-y_half, y_half)
        dist = mujoco.mj_ray(m, d, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom)
        tol = 1e-9 if terrain.FAMILY != "rough" else 1e-3  # the height field is sampled every <= 2 cm
        assert abs((5.0 - dist) - terrain.height(x, y)) < tol, (x, y, 5.0 - dist, terrain.height(x, y))
    # the drop: place the trunk over the terrain's interesting part, feet 5 cm above its highest point
    xs = {"step": terrain.x_m if terrain.FAMILY == "step" else 0.0}.get(terrain.FAMILY, 3.0)
    q = robot.q_standing.copy()
    q[0] = xs + (0.1 if terrain.FAMILY == "step" else 0.0)  # step: the front feet above the step
    feet = robot.foot_positions(q)
    top = max(terrain.height(p[0], p[1]) for p in feet)
    q[1 if root == "planar" else 2] += top + 0.05
    sim.set_state(q, np.zeros(robot.nv), np.zeros(robot.nu))
    slog = sim.run()
    felt = slog.disturbances[0]["felt"]
    first = {}
    for td in felt["touchdowns"]:
        first.setdefault(td["foot"], td)
    assert len(first) == 4, felt["touchdowns"]
    heights = [td["terrain_z_m"] for td in first.values()]
    for td in first.values():
        assert abs(td["foot_bottom_z_m"] - td["terrain_z_m"]) < 0.004, td  # the contact's soft penetration
    assert max(heights) - min(heights) > 0.01, "the feet must land at different heights for the test to mean anything"


def test_actuator_lag_gain_and_supply_follow_their_closed_forms(load_robot):
    """Controller off, a constant command, robot in flight: the delivered force rises as
    u (1 - exp(-t / (SCALE tau))) times (1 + F); a lower supply caps it at F_s times the stall force."""
    robot = load_robot("pantograph", "planar")
    tr = robot.actuation.transmission
    tau = robot.actuation.force_lag_s
    u = np.full(robot.nu, 300.0)
    dists = D.parse_all(["lag:2,t=0.01", "force-gain:-0.3,t=0.01"])
    sim = Simulation(robot, ConstantCommand(robot, u), SimConfig(duration_s=0.05, disturbances=dists))
    q, v = _in_flight(robot)
    sim.set_state(q, v, np.zeros(robot.nu))
    slog = sim.run()
    A = slog.arrays()
    # u: MuJoCo's actuator force as its last physics step computed it, from the activation h earlier
    t, f, h = A["t"], A["u"], sim.m.opt.timestep
    k = np.flatnonzero(t > 0.0105)
    # the filter ran 10 ticks with tau, then with 2 tau; forces after the onset carry the gain 0.7
    act10 = u * (1.0 - math.exp(-0.01 / tau))
    expected = 0.7 * (u - (u - act10) * np.exp(-(t[k, None] - h - 0.01) / (2.0 * tau)))
    assert np.allclose(f[k], expected, rtol=1e-9, atol=1e-6)
    lag, gain = (d["felt"] for d in slog.disturbances)
    assert lag["time_constant_s"] == [[tau] * robot.nu, [2.0 * tau] * robot.nu]
    assert gain["delivered_over_commanded"] == pytest.approx(0.7, rel=1e-9)
    # supply: the envelope's stall forces scale with F, its no-load rod speed with sqrt(F)
    sim2 = Simulation(
        robot,
        ConstantCommand(robot, np.full(robot.nu, 2.0 * tr.force_max_n[0])),
        SimConfig(duration_s=0.1, disturbances=D.parse_all(["supply:0.36"])),
    )
    sim2.set_state(q, v, np.zeros(robot.nu))
    lo, hi = sim2.plant.envelope(np.zeros(robot.nu))
    assert np.allclose(hi, tr.force_max_n) and np.allclose(lo, tr.force_min_n), "nominal before the onset"
    slog2 = sim2.run()
    lo, hi = sim2.plant.envelope(np.zeros(robot.nu))
    assert np.allclose(hi, 0.36 * tr.force_max_n) and np.allclose(lo, 0.36 * tr.force_min_n)
    lo, hi = sim2.plant.envelope(0.6 * tr.rod_speed_max_m_s)  # sqrt(0.36) of the no-load speed: no push left
    assert np.allclose(hi, 0.0, atol=1e-9)
    U = slog2.arrays()["u"]
    assert U.max() <= 0.36 * tr.force_max_n[0] * (1 + 1e-9)
    assert slog2.disturbances[0]["felt"]["ticks_clipped_by_the_lower_supply"] > 50


def test_low_friction_caps_the_stance_forces_at_the_new_cone(load_robot):
    """``friction:0.1`` from 0.1 s: the standing robot (its controller believing in 0.8) pushed
    forward by 0.3 of its weight slides; its feet's tangential forces reach 0.1 of the normal ones
    and never exceed it."""
    from conftest import standing_config

    from wbc.controller import WholeBodyController
    from wbc.sources.standing import StandingReference

    robot = load_robot("pantograph", "planar")
    ctrl = WholeBodyController(robot, StandingReference(robot), standing_config())
    weight = robot.mass_kg * 9.81
    dists = D.parse_all(["friction:0.1,t=0.1", f"push:t=0.15,impulse={0.3 * weight * 0.3:g},duration=0.3"])
    sim = Simulation(robot, ctrl, SimConfig(duration_s=0.5, disturbances=dists))
    from robots.statics import static_actuator_forces

    u0, _ = static_actuator_forces(robot, robot.q_standing)
    sim.set_state(robot.q_standing, np.zeros(robot.nv), u0)
    slog = sim.run()
    felt = slog.disturbances[0]["felt"]
    assert felt["mu"] == [0.8, 0.1]
    assert 0.095 <= felt["max_tangential_over_normal"] <= 0.1 * 1.01, felt
    assert felt["stance_ticks_at_the_cone"] > 20, felt
    x = slog.arrays()["q"][:, 0]
    assert x[-1] - x[0] > 0.01, "the robot must slide"


def test_lost_speed_verdict_is_the_last_three_seconds_mean():
    from wbc.sim.report import speed_verdict

    class R:
        leg_rest_length_m = 0.6

    t = np.arange(0.0, 10.0, 0.001)
    on = speed_verdict(R, t, np.where(t < 6.9, -2.0, 2.85), lambda s: 3.0)
    assert not on["lost_speed"] and on["final_mean_speed_m_s"] == pytest.approx(2.85)
    off = speed_verdict(R, t, np.where(t < 6.9, 3.0, 2.65), lambda s: 3.0)
    assert off["lost_speed"] and off["final_window_s"][0] == pytest.approx(7.0, abs=0.002)
    in_place = speed_verdict(R, t, np.full(t.shape, 0.1), lambda s: 0.0)
    assert not in_place["lost_speed"] and in_place["speed_tolerance_m_s"] == pytest.approx(0.05 * math.sqrt(9.81 * 0.6))


def test_sim_push_acceptance_falls_and_says_what_the_plant_felt(tmp_path):
    """`cursorial sim bound --profile flying:2.5 --disturb push:t=10,impulse=400`: the instrument can
    fail a controller (the run falls, exit 1) and the summary says what the trunk felt. (2.5 m/s:
    the noise-free 3 m/s start is chaotic and can fall before the push, docs/bench.md.)"""
    out = tmp_path / "push"
    proc = cursorial(
        "sim",
        "bound",
        "--profile",
        "flying:2.5",
        "--disturb",
        "push:t=10,impulse=400",
        "--duration",
        "13",
        "--out",
        str(out),
    )
    assert proc.returncode == 1, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("fell") and summary["fell"]
    felt = summary["disturbances"][0]["felt"]
    assert felt["applied"] and felt["start_s"] == pytest.approx(10.0, abs=1e-6)
    assert abs(felt["felt_impulse_n_s"][0] - 400.0) < 0.02 * 400.0
    assert "disturbance push:t=10,impulse=400" in proc.stderr
