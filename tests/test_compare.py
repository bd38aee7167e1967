"""The comparison pipeline: resampling, stride detection, the impulse law on the OCP gait."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from cursorial import compare as C


# -- resampling and averaging (closed form) ---------------------------------------------------------
def test_cell_average_is_exact_for_piecewise_constant_signals():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, 1.0, 50))
    t[0], t[-1] = 0.0, 1.0
    y = rng.normal(size=(50, 2))
    means = C.cell_average(t, y, 0.1, 0.9, cells=7)
    # the integral over [0.1, 0.9] of the zero-order hold, by brute force on a fine grid
    fine = np.linspace(0.1, 0.9, 800_001)
    k = np.searchsorted(t, fine, side="right") - 1
    exact = y[k[:-1]].mean(axis=0) * 0.8
    assert np.allclose(means.sum(axis=0) * 0.8 / 7, exact, rtol=1e-4, atol=1e-5)


def test_strides_of_different_periods_average_to_the_phase_profile():
    """Synthetic periodic run: strides of 0.28-0.34 s, foot down for the first 30 % of each stride,
    signal sin(2 pi phase). Stride detection finds the touch-downs and the phase-grid average equals
    the closed-form cell means of sin(2 pi phase), whatever each stride's period."""
    periods = np.array([0.30, 0.28, 0.34, 0.31, 0.29, 0.33, 0.30, 0.32])
    starts = np.concatenate([[0.2], 0.2 + np.cumsum(periods)])
    dt = 1e-3
    t = np.arange(0.0, starts[-1] + 0.05, dt)
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(periods) - 1)
    tm = t + 0.5 * dt  # hold the value at the middle of each tick: ZOH = midpoint rule
    phase = np.where(t >= starts[0], (tm - starts[k]) / periods[k], 0.0)
    contact = (t >= starts[0]) & (phase < 0.3) & (t < starts[-1])
    y = np.sin(2 * np.pi * phase)
    windows = C.stride_windows(t, contact, settle_s=0.5, strides=5)
    # touch-downs at starts[0..7] (settling drops starts[0] and [1]): the last 5 complete strides
    assert len(windows) == 5
    assert np.allclose([b - a for a, b in windows], periods[2:7], atol=1.5 * dt)
    cells = 50
    avg = np.mean([C.cell_average(t, y, a, b, cells) for a, b in windows], axis=0)
    e = np.linspace(0.0, 1.0, cells + 1)
    closed = -(np.cos(2 * np.pi * e[1:]) - np.cos(2 * np.pi * e[:-1])) / (2 * np.pi * np.diff(e))
    assert np.abs(avg - closed).max() < 0.02
    stance = np.mean([C.cell_average(t, contact.astype(float), a, b, cells) for a, b in windows], axis=0)
    assert C.intervals(stance > 0.5) == [(0, 15)]  # 30 % of 50 cells, starting at phase 0


def test_touchdowns_ignore_contact_chatter():
    t = np.arange(0.0, 1.0, 1e-3)
    c = (t % 0.25) < 0.08
    c[(t > 0.252) & (t < 0.255)] = False  # a bounce 2 ms after the second touch-down
    td = C.touchdowns(t, c)
    assert np.allclose(td, [0.25, 0.5, 0.75], atol=1e-3)


def test_circular_intervals():
    m = np.array([1, 1, 0, 0, 1, 0, 1], dtype=bool)
    assert C.intervals(m) == [(4, 1), (6, 3)]
    assert C.intervals(np.ones(4, bool)) == [(0, 4)]
    assert C.intervals(np.zeros(4, bool)) == []
    chatter = np.array([0, 1, 0, 0, 0, 0, 1, 1, 1, 1, 0, 1, 1, 1, 0, 0, 0, 0], dtype=bool)
    assert C.intervals(C.debounce(chatter, 3)) == [(6, 8)]  # lone cell dropped, 1-cell gap filled


# -- deviations: a constant height offset is not a difference of motion ----------------------------
def _stride(source, cells=200, dz_m=0.0, shape=1.0):
    """A synthetic bound-like stride: CoM height 0.6 m + 5 mm sin(2 pi phase) (scaled by ``shape``)
    + ``dz_m``; front feet down for the first 30 %, hind feet from 50 to 80 %."""
    phase = (np.arange(cells) + 0.5) / cells
    stance = np.zeros((cells, 4))
    stance[phase < 0.3, :2] = 1.0
    stance[(phase >= 0.5) & (phase < 0.8), 2:] = 1.0
    forces = np.zeros((cells, 4, 3))
    forces[:, :, 2] = stance * 1200.0
    return C.StrideProfile(
        source=source,
        period_s=0.28,
        stride_length_m=0.84,
        mass_kg=75.0,
        feet=("FL_foot", "FR_foot", "HL_foot", "HR_foot"),
        phase=phase,
        com_z_m=0.6 + dz_m + shape * 0.005 * np.sin(2 * np.pi * phase),
        pitch_rad=0.1 * np.sin(2 * np.pi * phase),
        vx_m_s=3.0 + 0.05 * np.cos(2 * np.pi * phase),
        forces_n=forces,
        stance=stance,
    )


def test_a_constant_height_offset_is_no_shape_deviation_and_the_headline_says_so():
    """The template's point mass rides 26 mm above the full body's CoM: the same motion offset by a
    constant. Its shape deviation is zero and the offset is reported in metres; the deviation
    with the means included is offset / range, and the headline must not quote that one."""
    from cursorial.report import summary_screen

    ref, other = _stride("template"), _stride("ocp", dz_m=-0.026)
    d = C.deviation(ref, other)
    assert d["com_height_shape"] == pytest.approx(0.0, abs=1e-12)
    assert d["com_height_mean_offset_m"] == pytest.approx(-0.026, abs=1e-12)
    assert d["com_height_with_mean_offset"] == pytest.approx(0.026 / np.ptp(ref.com_z_m), rel=1e-9)
    assert d["com_height_with_mean_offset"] > 2.5  # the misleading figure: 26 mm over a 10 mm range

    run = C.GaitRun("bound", 3.0)
    run.result = C.comparison([ref, other])
    h = C.headline(run)
    assert h["template_vs_ocp_com_height_shape"] == 0.0
    assert h["template_vs_ocp_com_height_mean_offset_m"] == pytest.approx(-0.026)
    assert not any(k.endswith("_com_height") for k in h)
    line = next(x for x in summary_screen([run], Path("out"), 1.0).splitlines() if "template vs ocp" in x)
    assert "CoM height 0.0 (means removed; mean offset -0.026 m)" in line, line


def test_height_deviation_splits_into_shape_and_offset():
    """RMS(a - b)^2 = var(a - b) + mean(a - b)^2, so over the same range: with_offset^2 =
    shape^2 + (offset / range)^2, and the shape deviation of a scaled copy is |1 - scale| times
    the RMS of the reference's own oscillation over its range (1 / (2 sqrt 2) for a sine)."""
    ref, other = _stride("a"), _stride("b", dz_m=0.01, shape=1.5)
    d = C.deviation(ref, other)
    rng = np.ptp(ref.com_z_m)
    assert d["com_height_with_mean_offset"] ** 2 == pytest.approx(
        d["com_height_shape"] ** 2 + (d["com_height_mean_offset_m"] / rng) ** 2, rel=1e-9
    )
    assert d["com_height_shape"] == pytest.approx(0.5 * 0.005 / np.sqrt(2) / rng, rel=1e-9)


# -- the OCP gait and the template orbit (real components) ------------------------------------------
@pytest.fixture(scope="module")
def bound(load_robot, gait_file):
    """Planar pantograph bound at 3 m/s: the template orbit and the OCP gait (the session's gait file)."""
    from ocp import gaitfile
    from ocp.templates import periodic
    from ocp.templates.robot import template_for_robot

    robot = load_robot("pantograph", "planar")
    gait = gaitfile.load(gait_file("pantograph", "planar", "bound", 3.0), robot)
    orbit = periodic.find_orbit(template_for_robot("bound", robot, "tuned"), 3.0)
    return robot, gait, orbit


def test_ocp_vertical_impulse_equals_weight_times_period(bound):
    """A periodic stride returns to the same vertical momentum, so the ground's vertical impulse
    equals m g T; the OCP's dynamics hold exactly, so within 2 % (in practice far less)."""
    robot, gait, _ = bound
    m = C.metrics(C.profile_from_gait(gait, robot))
    assert m["mass_kg"] == pytest.approx(75.0, rel=1e-6)
    assert m["weight_impulse_n_s"] == pytest.approx(75.0 * 9.81 * gait.period_s)
    assert abs(m["vertical_impulse_ratio"] - 1.0) < 0.02
    # the phase grid is aligned on the FL touch-down and the stride's own numbers come through
    assert m["stance"]["FL"]["touchdown_phase"][0] == 0.0
    assert m["period_s"] == pytest.approx(gait.period_s)
    assert m["mean_speed_m_s"] == pytest.approx(3.0, rel=1e-6)
    # the grid's impulse is the node-wise sum (the grid does not change integrals)
    direct = float(gait.f[:, :, 2].sum() * gait.dt)
    assert m["vertical_impulse_n_s"] == pytest.approx(direct, rel=1e-9)


def test_template_and_ocp_profiles_agree_where_the_ocp_tracks_the_template(bound):
    """The OCP is built on the template's stride: same period and length, the same footfall
    pattern, vertical forces within 15 % of the template's peak (RMS), and the template's own
    impulse law holds."""
    robot, gait, orbit = bound
    pt, po = C.profile_from_orbit(orbit, robot.feet), C.profile_from_gait(gait, robot)
    res = C.comparison([pt, po])
    d = res["deviations"]["template vs ocp"]
    assert abs(d["relative"]["period"]) < 1e-6
    assert d["stance_mismatch_fraction"] < 0.05
    assert d["vertical_force_mean"] < 0.15
    assert abs(res["metrics"]["template"]["vertical_impulse_ratio"] - 1.0) < 0.02


def test_report_links_point_at_written_files(bound, tmp_path):
    from cursorial.report import write_report

    robot, gait, orbit = bound
    run = C.GaitRun("bound", 3.0)
    run.orbit, run.ocp_gait = orbit, gait
    C.compare_step(run, tmp_path)
    path = write_report(tmp_path, [run], "test")
    links = re.findall(r"\]\(([^)]+)\)", path.read_text())
    assert any(x.endswith(".png") for x in links)
    for link in links:
        assert (tmp_path / link).is_file(), link
    assert (tmp_path / "compare.json").is_file()


def test_compare_closed_loop_under_the_mpc_carries_the_weight(bound, gait_file, tmp_path):
    """``compare --controller mpc``: the closed loop tracks the OCP gait with the MPC planning its
    forces (a plan every 20 ms), and over its steady strides the measured vertical impulse is the
    weight times the period (as the OCP's is), within 3 %."""
    robot, gait, orbit = bound
    run = C.GaitRun("bound", 3.0, controller="mpc")
    run.orbit, run.ocp_gait = orbit, gait
    run.files["gait"] = gait_file("pantograph", "planar", "bound", 3.0)
    C.sim_step(run, tmp_path, duration_s=3.0)
    s = run.sim_summary
    assert s["status"] == "completed" and s["controller"] == "mpc", run.status
    assert s["mpc_failures"] == 0 and abs(s["mpc_plans"] - 150) <= 2
    assert "controller mpc" in run.status["closed loop"]
    C.compare_step(run, tmp_path)
    assert run.result["closed_loop_controller"] == "mpc"
    assert run.result["metrics"]["closed loop"]["vertical_impulse_ratio"] == pytest.approx(1.0, abs=0.03)


# -- the closed loop adapter on a short real run ------------------------------------------------------
def test_closed_loop_strides_match_the_state_machine_touchdowns():
    """4 s of the template-mode bound at 1 m/s in MuJoCo: strides found from the measured FL contact
    start where the controller's state machine saw the front legs touch down (two independent
    detections), and the averaged profile has the stride's structure (front then hind stance)."""
    import robots
    from wbc.sim.run import SimRequest, build

    robot, ctrl, sim, profile, duration, source = build(SimRequest(gait="bound", profile="flying:1", duration_s=4.0))
    slog = sim.run()
    log = slog.arrays()
    end = slog.fall_time_s if slog.fell else float(log["t"][-1])
    windows = C.stride_windows(log["t"], log["contact"][:, 0], settle_s=0.5, strides=20, end_s=end)
    assert len(windows) >= 2, (slog.status, windows)
    front = source.touchdown_times(0)  # template leg 0 = the front pair
    for a, _ in windows:
        assert min(abs(a - x) for x in front) < 0.01
    p = C.profile_from_log(log, robots.load("pantograph", "planar"), settle_s=0.5, strides=20)
    assert p.strides_averaged == len(windows)
    assert p.period_s == pytest.approx(np.mean([b - a for a, b in windows]))
    runs = C.intervals(p.stance[:, 0] > 0.5)
    assert any(s == 0 and c >= 10 for s, c in runs), runs  # FL stance starts the stride
    assert math.isfinite(C.metrics(p)["vertical_impulse_ratio"])
