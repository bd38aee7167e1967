"""The whole-body controller in MuJoCo: push recovery, a short bound, failure handling."""

import numpy as np
import pytest
from conftest import standing_config

from robots.statics import static_actuator_forces
from wbc.controller import WholeBodyController
from wbc.sim import SimConfig, Simulation
from wbc.sources.standing import StandingReference

STAND = standing_config()


@pytest.mark.parametrize("name,root", [("pantograph", "planar"), ("pantograph", "free"), ("solo12", "free")])
def test_standing_robot_rejects_a_push(load_robot, name, root):
    robot = load_robot(name, root)
    ctrl = WholeBodyController(robot, StandingReference(robot), STAND)
    sim = Simulation(robot, ctrl, SimConfig(duration_s=2.5))
    u0, _ = static_actuator_forces(robot, robot.q_standing)
    sim.set_state(robot.q_standing, np.zeros(robot.nv), u0)
    weight = robot.mass_kg * 9.81
    sim.push(0.5, 0.1, [0.2 * weight, 0.0, 0.0])  # 20 % of the weight for 0.1 s, forward
    slog = sim.run()
    A = slog.arrays()
    x = A["q"][:, 0] - robot.q_standing[0]
    during = (A["t"] > 0.5) & (A["t"] < 0.8)
    assert slog.status == "completed" and ctrl.failures == 0
    assert x[during].max() > 1e-3, "the push must move the robot (or the test proves nothing)"
    assert abs(x[-1]) < 0.25 * x.max() and abs(x[-1]) < 5e-3, (
        f"did not return: final {x[-1]:.4f} m, peak {x.max():.4f} m"
    )
    feet_moved = np.abs(A["q"][-1] - A["q"][0])[robot.state_map.n_root_q :].max()
    assert feet_moved < 0.05
    assert np.abs(A["foot_forces"][-1, :, 2].sum() - weight) < 0.02 * weight


def test_bad_state_falls_back_and_counts(load_robot):
    robot = load_robot("pantograph", "planar")
    ctrl = WholeBodyController(robot, StandingReference(robot), STAND)
    q, v = robot.q_standing.copy(), np.zeros(robot.nv)
    ctrl.reset(0.0, q, v)
    u_good = ctrl.step(0.0, q, v, np.ones(4, bool))
    assert ctrl.failures == 0
    v_bad = v.copy()
    v_bad[0] = np.nan
    u = ctrl.step(0.001, q, v_bad, np.ones(4, bool))
    assert ctrl.failures == 1 and np.allclose(u, u_good), "the safe command is the last good one"


@pytest.mark.parametrize("compiled_tick", [True, False])
def test_diverging_simulation_stops_with_a_message_and_keeps_the_log(
    load_robot, tmp_path, monkeypatch, caplog, compiled_tick
):
    robot = load_robot("pantograph", "planar")
    monkeypatch.chdir(tmp_path)

    class Unbounded:  # an envelope that lets everything through: MuJoCo must blow up
        force_lo = np.full(robot.nu, -np.inf)
        force_hi = np.full(robot.nu, np.inf)

    class Wild:
        terms = Unbounded()
        failures = 0

        def reset(self, *a, **k):
            pass

        def step(self, t, q, v, contact):
            return np.full(robot.nu, 1e12)

    sim = Simulation(robot, Wild(), SimConfig(duration_s=1.0, compiled_tick=compiled_tick))
    sim.m.actuator_ctrllimited[:] = 0
    sim.set_state(robot.q_standing, np.zeros(robot.nv))
    slog = sim.run()
    sim.m.actuator_ctrllimited[:] = 1
    assert slog.status.startswith(("diverged", "fell")), slog.status
    assert len(slog.t) >= 1
    # MuJoCo's own warning (huge controls) goes to the log, not to a MUJOCO_LOG.TXT in the working directory
    assert any(r.name == "cursorial.sim" and "MuJoCo:" in r.getMessage() for r in caplog.records)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_short_planar_bound_in_template_mode():
    """4 s of the pantograph bound from rest (the paper's start: jumping in place): the template's
    state machine cycles through its four states on the full body, the QP rarely needs its
    fallbacks, the robot stays in place, and the ground forces follow the reference."""
    from wbc.sim.run import SimRequest, build

    robot, ctrl, sim, profile, duration, source = build(SimRequest(gait="bound", profile="paper", duration_s=4.0))
    slog = sim.run()
    assert slog.status == "completed", slog.status
    A = slog.arrays()
    # the QP may fail on a few ticks (ProxSuite stalls near contact switches); the fallbacks cover them
    assert ctrl.failures <= 0.01 * len(A["t"]), ctrl.failures
    states = set(A["template_state"].tolist())
    assert {1, 2, 3, 4} <= states, states
    touchdowns = [e for e in source.events_log if e.kind == "touchdown"]
    assert len(touchdowns) >= 8
    x = A["q"][:, 0]
    assert np.abs(x - x[0]).max() < 0.5, "set-point 0 m/s: the robot bounds in place"
    # force tracking in mid-stance (away from impacts and lift-off): the delivered (lagged) ground
    # forces follow the template's within 25 % of the weight
    st = A["qp_contact"] & A["contact"]
    ref, meas = A["template_forces_n"][:, :, 2], A["foot_forces"][:, :, 2]
    mid = st & (ref > 0.3 * robot.mass_kg * 9.81 / 2)
    err = np.abs(meas - ref)[mid]
    assert mid.sum() > 100 and np.median(err) < 0.25 * robot.mass_kg * 9.81 / 2


def test_sim_request_noise_reaches_the_plant_and_is_seeded():
    """``cursorial sim --velocity-noise S --seed N``: the plant measures v plus white noise of std S
    from seed N (same seed, same noise; the sample std matches S)."""
    from wbc.sim.run import SimRequest, build

    req = SimRequest(gait="bound", profile="paper", duration_s=0.01, velocity_noise=0.05, seed=7)
    draws = []
    for _ in range(2):
        robot, ctrl, sim, *_ = build(req)
        assert sim.plant.sensors.velocity_noise == 0.05 and sim.plant.sensors.seed == 7
        v = np.zeros(robot.nv)
        draws.append(np.array([sim.plant.measure(robot.q_standing, v)[1] for _ in range(400)]))
    assert np.array_equal(draws[0], draws[1])
    assert abs(draws[0].std() - 0.05) < 0.005
