"""The controller falls back on bad numbers only: a non-finite state holds the last command and is
counted; a programming error (here a state of the wrong size) raises. A few ticks each: the
generated functions run in CasADi's virtual machine (no compiling)."""

import numpy as np
import pytest

from wbc.controller import WholeBodyController
from wbc.qp import WbcConfig
from wbc.sources.standing import StandingReference

VM = WbcConfig(backend="casadi-vm")


@pytest.mark.parametrize("bad", [np.nan, np.inf], ids=["nan", "inf"])
def test_a_non_finite_state_holds_the_last_command_and_is_counted(load_robot, bad):
    robot = load_robot("pantograph", "planar")
    ctrl = WholeBodyController(robot, StandingReference(robot), VM)
    q, v = robot.q_standing.copy(), np.zeros(robot.nv)
    ctrl.reset(0.0, q, v)
    u_good = ctrl.step(0.0, q, v, np.ones(4, bool)).copy()
    assert ctrl.failures == 0 and ctrl.ticks == 1
    q_bad = q.copy()
    q_bad[robot.state_map.n_root_q] = bad
    u = ctrl.step(0.001, q_bad, v, np.ones(4, bool))
    assert np.array_equal(u, u_good), "the safe command is the last good one"
    assert ctrl.failures == 1 and ctrl.held == 1 and ctrl.ticks == 1
    u = ctrl.step(0.002, q, v, np.ones(4, bool))  # and the next good tick is solved again
    assert ctrl.failures == 1 and ctrl.ticks == 2 and np.all(np.isfinite(u))


def test_a_state_of_the_wrong_size_is_a_bug_and_raises(load_robot):
    robot = load_robot("pantograph", "planar")
    ctrl = WholeBodyController(robot, StandingReference(robot), VM)
    q, v = robot.q_standing.copy(), np.zeros(robot.nv)
    ctrl.reset(0.0, q, v)
    with pytest.raises(ValueError):
        ctrl.step(0.0, q[:-1], v, np.ones(4, bool))
    assert ctrl.failures == 0 and ctrl.held == 0
