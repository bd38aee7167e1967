"""The contact schedule on a coarser grid (``ProblemOptions.schedule_nodes``): one problem at several node counts.

Each grid rounds the template's touch-downs and lift-offs to its own nodes, so a 40-node and an 80-node stride
stand on different stance times (the 3 m/s bound's front stance 13 of 40 intervals, 0.325 of the stride, and 24
of 80, 0.300); with the schedule on M intervals every node count M divides has the same ones. Cheap: the
stance tables of built problems, one smooth 40-node solve on a 20-interval schedule, bad values.
"""

import numpy as np
import pytest

from ocp import OcpError, gaitfile
from ocp.gait import build_problem, generate
from ocp.problem import ProblemOptions


def _stance_times(problem) -> np.ndarray:
    """(feet, 2): each foot's touch-down time and stance duration (s) on the problem's stance table."""
    c = problem.contact
    out = []
    for i in range(c.shape[1]):
        col = c[:, i]
        first = int(np.flatnonzero(col & ~np.roll(col, 1))[0])
        out.append((first * problem.dt, col.sum() * problem.dt))
    return np.array(out)


def test_schedule_nodes_give_every_grid_the_same_stance_times(load_robot):
    """The template orbit's 3 m/s bound. With ``schedule_nodes`` 40 the 80- and 120-node strides' stance tables are
    the 40-node table with each interval split in two and three (the same touch-down times and durations to
    rounding), where each grid's own rounding gives the 80-node stride stance times up to half a 40-node interval
    away (so the check can fail)."""
    robot = load_robot("pantograph", "planar")
    p40 = build_problem(robot, "bound", 3.0, reference="template", nodes=40)
    own80 = build_problem(robot, "bound", 3.0, reference="template", nodes=80)
    moved = np.abs(_stance_times(own80) - _stance_times(p40)).max()
    assert moved > 0.25 * p40.dt  # the grids' own roundings: different problems
    for n in (80, 120):
        p = build_problem(robot, "bound", 3.0, reference="template", nodes=n, schedule_nodes=40)
        assert np.array_equal(p.contact, np.repeat(p40.contact, n // 40, axis=0))
        assert np.allclose(_stance_times(p), _stance_times(p40), atol=1e-12)
        assert p.schedule.stance_table(40).tolist() == p40.contact.tolist()


def test_a_stride_on_a_coarser_schedule_solves_and_keeps_it_in_its_file(load_robot, tmp_path):
    """A smooth 40-node bound on a 20-interval schedule: its stance table is the 20-node one refined, it passes the
    independent check, and its file records the option and a schedule whose 40-node table is its own."""
    robot = load_robot("pantograph", "planar")
    result = generate(robot, "bound", 3.0, reference="impulse", nodes=40, schedule_nodes=20)
    coarse = build_problem(robot, "bound", 3.0, reference="impulse", nodes=20).contact
    assert np.array_equal(result.gait.contact, np.repeat(coarse, 2, axis=0))
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    path = gaitfile.save(result.gait, tmp_path / "b.npz")
    back = gaitfile.load(path, robot)
    assert back.meta["schedule_nodes"] == 20
    assert np.array_equal(back.schedule.stance_table(40), result.gait.contact)


def test_bad_schedule_nodes_are_one_line(tmp_path, capsys):
    for bad in (30, 7, 0, 40.5, "x", True, float("nan")):
        with pytest.raises(OcpError, match="schedule nodes"):
            ProblemOptions(nodes=80, schedule_nodes=bad)
    from cursorial.cli import main

    out = tmp_path / "g.npz"
    assert main(["gait", "bound", "--speed", "3", "--nodes", "80", "--schedule-nodes", "30", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'30'" in err and "dividing the nodes" in err and "40" in err
    assert not out.exists()


def test_schedule_nodes_are_refused_with_a_fixed_boundary(load_robot):
    """A transition's stride (a fixed boundary) has its own stance table: a coarser schedule grid is refused, by
    name, where the same options without the boundary build."""
    from ocp.problem.builder import FixedBoundary, PeriodicGaitProblem

    robot = load_robot("pantograph", "planar")
    p = build_problem(robot, "bound", 3.0, reference="template", nodes=40)
    q, v = robot.q_standing, np.zeros(robot.nv)
    boundary = FixedBoundary(q, v, q, v, p.contact, p.contact[-1], p.contact[:1])
    options = ProblemOptions(nodes=40, schedule_nodes=20)
    assert PeriodicGaitProblem(robot, p.reference, options).options.schedule_nodes == 20
    with pytest.raises(OcpError, match="schedule nodes apply to a periodic stride"):
        PeriodicGaitProblem(robot, p.reference, options, boundary)
    PeriodicGaitProblem(robot, p.reference, ProblemOptions(nodes=40), boundary)  # the boundary alone builds
