"""Gaits as data (``ocp.gaits``): the registry, schedules written once, the new gaits end to end.

A gait is one :class:`~ocp.gaits.GaitSpec`: these tests check that the template's phase cycle is the
schedule's, that the pronk and the trot (one file each, no template) solve into gaits that pass the
independent check with the schedule they were given, that the gait file carries that schedule, and
that a gait defined here, in a test module, reaches the OCP builder and the controller's phase
machine with no other edit."""

from __future__ import annotations

import numpy as np
import pytest

from ocp import OcpError, gaitfile, gaits
from ocp.gaits import GaitSpec, phase_cycle
from ocp.schedule import ContactSchedule
from robots.errors import CursorialError


def test_registry_lists_every_gait_and_rejects_unknown_names_in_one_line():
    assert {"bound", "gallop", "pronk", "trot"} <= set(gaits.names())
    assert gaits.with_template() == ("bound", "gallop")
    with pytest.raises(OcpError) as err:
        gaits.get("canter")
    msg = str(err.value)
    assert "\n" not in msg and "'canter'" in msg and "bound, gallop, pronk, trot" in msg


def test_phase_cycles_are_the_papers_state_machines():
    """Derived from the schedules, the cycles are the ones the paper's controllers were written for."""
    bound = gaits.get("bound").template_model()
    assert [set(p.stance) for p in bound.schedule] == [{"front"}, set(), {"hind"}, set()]
    gallop = gaits.get("gallop").template_model()
    assert [set(p.stance) for p in gallop.schedule] == [
        {"FR"},
        {"FR", "FL"},
        {"FL"},
        set(),
        {"HL"},
        {"HL", "HR"},
        {"HR"},
        set(),
    ]


def test_phase_cycle_follows_the_schedule_and_needs_a_flight():
    # a schedule starting mid-stride: the cycle starts at the first touch-down, and stances that wrap
    # across the stride boundary are one phase
    s = ContactSchedule("x", touchdown=(0.9, 0.9, 0.4, 0.4), duty=(0.3, 0.3, 0.3, 0.3))
    cycle = phase_cycle(s, {"front": ("FL", "FR"), "hind": ("HL", "HR")})
    assert [set(p.stance) for p in cycle] == [{"hind"}, set(), {"front"}, set()]
    # overlapping stances (duty 0.6 on two pairs half a stride apart): no flight, no template
    with pytest.raises(OcpError, match="no flight"):
        phase_cycle(ContactSchedule("y", (0.0, 0.0, 0.5, 0.5), (0.6,) * 4), {"f": ("FL", "FR"), "h": ("HL", "HR")})
    with pytest.raises(OcpError, match="different touch-downs"):
        phase_cycle(gaits.get("trot").schedule, {"front": ("FL", "FR"), "hind": ("HL", "HR")})


def test_a_gait_without_template_says_so(load_robot):
    from ocp.gait import build_problem
    from ocp.templates import models

    with pytest.raises(OcpError, match="no template for trot; valid choices: slip, dslip, bound, gallop"):
        models.build("trot")
    with pytest.raises(OcpError, match="no template for pronk"):
        gaits.get("pronk").template_model()
    robot = load_robot("pantograph", "planar")
    with pytest.raises(OcpError, match="no template for trot"):
        build_problem(robot, "trot", 1.0, reference="template")
    # in place a gait without a template takes the impulse reference's stride in place
    in_place = build_problem(robot, "trot", 0.0)
    assert in_place.reference.source == "impulse" and in_place.speed_m_s == 0.0
    assert "in place" in in_place.reference.description


@pytest.fixture(scope="module")
def pronk_planar(load_robot):
    from ocp.gait import generate

    robot = load_robot("pantograph", "planar")
    return robot, generate(robot, "pronk", 1.0)


def test_pronk_solves_on_the_impulse_reference_and_passes_the_check(pronk_planar):
    robot, result = pronk_planar
    assert result.solution.status == "Solve_Succeeded"
    meta = result.gait.meta
    assert meta["reference"] == "impulse" and "no template for pronk" in meta["reference_note"]
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    # all four feet in stance together, on the pronk's schedule
    c = result.gait.contact
    assert (c == c[:, :1]).all()
    np.testing.assert_array_equal(c, gaits.get("pronk").schedule.stance_table(result.gait.n_nodes))


def test_the_schedule_round_trips_through_the_gait_file(pronk_planar, tmp_path):
    robot, result = pronk_planar
    path = gaitfile.save(result.gait, tmp_path / "pronk.npz")
    back = gaitfile.load(path, robot, gait="pronk")
    assert back.schedule == result.problem.schedule
    np.testing.assert_array_equal(back.schedule.stance_table(back.n_nodes), back.contact)
    # a file whose meta schedule is not its contact table is refused
    bad = dict(back.meta, schedule={"touchdown": [0.5, 0.5, 0.5, 0.5], "duty": [0.35] * 4})
    with pytest.raises(gaitfile.GaitFileError, match="not the stance table of the meta schedule"):
        gaitfile.save(gaitfile.Gait(bad, back.t, back.q, back.v, back.a, back.u, back.f, back.contact), path)


def test_the_phase_machine_reads_the_schedule_of_the_file(pronk_planar):
    from wbc.sources.gait import GaitTable

    robot, result = pronk_planar
    table = GaitTable(robot, result.gait)
    n = result.gait.n_nodes
    # the planned touch-down and lift-off phases are the schedule's, on the node grid
    sched = result.gait.schedule
    np.testing.assert_allclose(table.touchdown_phase, np.ceil(np.asarray(sched.touchdown) * n - 0.5) / n)
    lift = (np.asarray(sched.touchdown) + np.asarray(sched.duty)) % 1.0
    np.testing.assert_allclose(table.liftoff_phase, np.ceil(lift * n - 0.5) / n)
    assert table.partners == [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]


@pytest.mark.parametrize("root", ["planar", pytest.param("free", marks=pytest.mark.slow)])
def test_trot_solves_with_its_diagonal_pairs(load_robot, root):
    from ocp.gait import generate

    robot = load_robot("pantograph", root)
    result = generate(robot, "trot", 1.0)
    assert result.solution.status == "Solve_Succeeded"
    assert result.gait.meta["reference"] == "impulse"
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    c = result.gait.contact
    fl, fr, hl, hr = c.T
    assert (fl == hr).all() and (fr == hl).all() and not (fl & fr).any()
    # each diagonal pair carries the weight over the stride (half the vertical impulse each, 5 %)
    fz = result.gait.f[:, :, 2]
    pair_a, pair_b = fz[:, [0, 3]].sum(), fz[:, [1, 2]].sum()
    assert pair_a / pair_b == pytest.approx(1.0, rel=0.05)


# ---------------------------------------------------------------------------------------------- registry
@pytest.fixture
def pace():
    """A gait defined here: the pace (lateral pairs FL + HL, then FR + HR), registered for one test."""
    spec = gaits.register(
        GaitSpec(
            "pace_test", ContactSchedule("pace_test", (0.0, 0.5, 0.0, 0.5), (0.4,) * 4), nodes=16, description="test"
        )
    )
    yield spec
    gaits.unregister(spec.name)
    assert "pace_test" not in gaits.names()


def test_a_gait_registered_in_a_test_reaches_the_ocp_and_the_phase_machine(pace, load_robot):
    from ocp.gait import build_problem, generate
    from wbc.sim.run import SimRequest
    from wbc.sources.gait import GaitTable, gait_mode_settings

    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "pace_test", 1.0)
    assert problem.N == 16 and problem.reference.source == "impulse"
    np.testing.assert_array_equal(problem.contact, pace.schedule.stance_table(16))
    result = generate(robot, "pace_test", 1.0)
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
    assert result.gait.meta["gait"] == "pace_test" and result.gait.schedule == pace.schedule
    table = GaitTable(robot, result.gait)
    np.testing.assert_allclose(table.touchdown_phase, [0.0, 0.5, 0.0, 0.5])
    assert table.partners == [[2], [3], [0], [1]]
    settings = gait_mode_settings("pace_test", robot)
    assert settings.speed_loop is None and settings.stroke_margin_m is not None
    SimRequest(gait="pace_test", reference="a.npz").validate()
    with pytest.raises(CursorialError, match="no template for pace_test"):
        SimRequest(gait="pace_test").validate()
