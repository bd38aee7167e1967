"""Gait mode is not specific to one robot or root: the same controller follows an OCP bound on
solo12 (joint torques, 2.7 N m knees) and on the pantograph without rails (free root).

Each case solves its stride (``ocp.gait.generate``, a few seconds), follows it for 3 s from the
gait's own first node in MuJoCo, and checks physics, not only that it ran: no fall, every foot
keeps touching down once per stride, over whole strides the measured vertical impulse is the
weight's (the mean vertical ground force over a periodic run equals m g), and the commands stay
inside the actuator limits."""

import numpy as np
import pytest

DURATION_S = 3.0
CASES = [("solo12", "planar", 1.0), ("pantograph", "free", 3.0)]


@pytest.fixture(scope="module", params=CASES, ids=[f"{n}-{r}-{v:g}" for n, r, v in CASES])
def run(request, gait_file):
    from wbc.sim.run import SimRequest, build

    name, root, speed = request.param
    path = gait_file(name, root, "bound", speed)
    req = SimRequest(
        gait="bound", robot=name, root=root, profile=f"flying:{speed:g}", reference=str(path), duration_s=DURATION_S
    )
    robot, ctrl, sim, profile, duration, source = build(req)
    slog = sim.run()
    return robot, ctrl, source, slog, slog.arrays()


def test_bound_runs_without_falling_and_keeps_its_stride(run):
    robot, ctrl, source, slog, A = run
    assert slog.status == "completed" and not slog.fell, slog.status
    period = source.tables[0].period_s
    for foot in range(len(robot.feet)):
        assert len(source.touchdown_times(foot)) >= int(DURATION_S / period) - 2, foot


def test_vertical_impulse_over_whole_strides_is_the_weight(run):
    robot, ctrl, source, slog, A = run
    t, fz = A["t"], A["foot_forces"][:, :, 2].sum(axis=1)
    td = np.array(source.touchdown_times(0))
    td = td[td > 0.5]  # after the start transient
    assert td.size >= 3
    window = (t >= td[0]) & (t < td[-1])
    impulse = fz[window].sum() * (t[1] - t[0])
    weight = robot.mass_kg * 9.81 * (td[-1] - td[0])
    assert abs(impulse / weight - 1.0) < 0.05, impulse / weight


def test_commands_stay_inside_the_actuator_limits(run):
    robot, ctrl, source, slog, A = run
    lim = robot.limits
    u = A["u"]
    tol = 1e-6 * np.abs(lim.force_max).max()
    assert np.all(u <= lim.force_max + tol) and np.all(u >= lim.force_min - tol)


def test_generated_function_buffers_are_aligned():
    """Every buffer a generated function writes, and so every view ProxSuite reads, starts at the
    same offset from a 64-byte boundary in every run."""
    from wbc.compiled_terms import ALIGN_BYTES, aligned_zeros, flat_views

    for n in (1, 3, 17, 1000):
        a = aligned_zeros(n)
        assert a.shape == (n,) and a.ctypes.data % ALIGN_BYTES == 0 and not a.any()
    out, views = flat_views([(3, 3), (5,), (2, 4, 3)])
    assert out.ctypes.data % ALIGN_BYTES == 0
    assert [v.ctypes.data - out.ctypes.data for v in views] == [0, 72, 112]
