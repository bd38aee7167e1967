"""A task that uses existing terms is one class and a line in a list: a joint-centering task defined
here, added to a controller's task list, puts its rows into the generated QP (its Hessian and
gradient blocks are J^T W^2 J and -J^T W^2 b, computed by hand) and pulls the solution its way."""

import numpy as np
import pytest
from reference_terms import TickTerms

from wbc import WbcError
from wbc.controller import ReferenceSource, WholeBodyController
from wbc.qp import WbcConfig, build_parts
from wbc.reference import WbcReference
from wbc.tasks import TASKS, Residual, Task


class JointCentering(Task):
    """Every joint accelerates toward the middle of its range: a_j = kp (q_mid - q_j) - kd v_j,
    written over all accelerations (J = [0 I]) to exercise a task with a Jacobian."""

    kp, kd, weight = 60.0, 15.0, 20.0

    def __init__(self, layout, n_root_v: int, q_mid: np.ndarray) -> None:
        super().__init__(layout, layout.nv - n_root_v, layout.a)
        self.n_root_v, self.q_mid = n_root_v, q_mid

    @classmethod
    def from_setup(cls, setup):
        model, nr = setup.robot.model, setup.robot.state_map.n_root_q
        mid = 0.5 * (model.lowerPositionLimit[nr:] + model.upperPositionLimit[nr:])
        return cls(setup.layout, setup.robot.state_map.n_root_v, mid)

    def symbolic(self, T, R):
        import casadi as ca

        nj = self.rows
        J = ca.horzcat(ca.DM.zeros(nj, self.n_root_v), ca.DM.eye(nj))
        b = self.kp * (ca.DM(self.q_mid) - T.q[T.q.shape[0] - nj :]) - self.kd * T.v[self.n_root_v :]
        return Residual(J, b, ca.DM.ones(nj) * self.weight)


class Airborne(ReferenceSource):
    """Every foot in swing, held where it is; no posture target: only the swing feet and the trunk
    say what the joints do."""

    def __init__(self, robot, q) -> None:
        self.ref = WbcReference(contact=np.zeros(4, dtype=bool))
        self.ref.feet_position_m = robot.foot_positions(q).copy()
        self.ref.trunk_weight_scale = 0.0

    def reference(self, t, q, v, terms, contact):
        return self.ref


def _off_centre_state(robot, rng):
    q = robot.q_standing.copy()
    nr = robot.state_map.n_root_q
    q[nr:] += rng.normal(scale=0.1, size=robot.nq - nr)
    v = np.zeros(robot.nv)
    v[robot.state_map.n_root_v :] = rng.normal(scale=0.5, size=robot.nv - robot.state_map.n_root_v)
    return q, v


def test_a_task_defined_here_enters_the_generated_qp_and_pulls_the_solution_its_way(load_robot):
    robot = load_robot("pantograph", "planar")
    q, v = _off_centre_state(robot, np.random.default_rng(3))
    # a task of its own: no compiled library for it. The QP over [a, f_free] (the contacts kept),
    # whose first nv variables are the accelerations, so that the task's blocks can be read off
    vm = WbcConfig(backend="casadi-vm", eliminate_contacts=False)
    plain = WholeBodyController(robot, Airborne(robot, q), vm)
    centred = WholeBodyController(
        robot,
        Airborne(robot, q),
        WbcConfig(backend="casadi-vm", eliminate_contacts=False, tasks=(*TASKS, JointCentering)),
    )
    (task,) = [t for t in centred.qp.tasks if isinstance(t, JointCentering)]
    assert [type(t) for t in centred.qp.tasks] == [type(t) for t in plain.qp.tasks] + [JointCentering]
    contact = np.zeros(4, dtype=bool)
    u_plain = plain.step(0.0, q, v, contact)
    u_centred = centred.step(0.0, q, v, contact)
    assert plain.failures == 0 and centred.failures == 0

    # its rows, by hand: J = [0 I] over the accelerations (scale 1), b = kp (q_mid - q_j) - kd v_j
    nrv, nj, nv = robot.state_map.n_root_v, task.rows, robot.nv
    J = np.hstack([np.zeros((nj, nrv)), np.eye(nj)])
    b = task.kp * (task.q_mid - q[robot.state_map.n_root_q :]) - task.kd * v[nrv:]
    W2 = np.full(nj, task.weight**2)
    H0, g0 = plain.qp.problem[:2]
    H1, g1 = centred.qp.problem[:2]
    # the accelerations are the solver's first nv variables either way (eliminated actuators
    # included: x_hat = T z + t with T = I on a and t = 0 there), so the task adds only to that block
    dH, dg = H1 - H0, g1 - g0
    assert np.abs(dH[:nv, :nv] - J.T @ (W2[:, None] * J)).max() < 1e-9 * task.weight**2
    assert np.abs(dg[:nv] + J.T @ (W2 * b)).max() < 1e-9 * task.weight**2 * (1.0 + np.abs(b).max())
    assert np.abs(dH[nv:]).max() < 1e-9 and np.abs(dH[:, nv:]).max() < 1e-9 and np.abs(dg[nv:]).max() < 1e-9
    for a0, a1 in zip(plain.qp.problem[2:], centred.qp.problem[2:], strict=True):
        assert np.array_equal(a0, a1), "a cost task adds no constraint rows"
    # what the task's own symbolic form says at this tick is the same
    rows = task.evaluate(centred.qp.terms, centred.last_reference)
    assert np.allclose(rows.A, J) and np.allclose(rows.b, b) and np.allclose(rows.w**2, W2)

    # the solution moves its way: adding a weighted residual to a convex QP cannot increase that
    # residual at the optimum; here it drops by more than an order of magnitude
    a0, a1 = plain.last_solution.a, centred.last_solution.a
    r0, r1 = np.linalg.norm(J @ a0 - b), np.linalg.norm(J @ a1 - b)
    assert r0 > 10.0, "without the task the joints do not centre (or the test proves nothing)"
    assert r1 < 0.1 * r0, (r0, r1)
    assert not np.allclose(u_plain, u_centred)


def test_a_task_list_holding_something_else_is_one_line_naming_it():
    with pytest.raises(WbcError, match=r"tasks holds 'JointCentering', not a Task type \(see wbc.tasks.TASKS\)"):
        WbcConfig(tasks=(*TASKS, "JointCentering"))


def test_a_task_whose_rows_do_not_match_its_size_names_itself_and_the_shapes(load_robot):
    class Short(JointCentering):
        def symbolic(self, T, R):
            A, b, w = super().symbolic(T, R)
            return Residual(A, b[1:], w)

    robot = load_robot("pantograph", "planar")
    (task,) = build_parts(robot, WbcConfig(tasks=(Short,))).tasks
    terms = TickTerms(robot).update(robot.q_standing, np.zeros(robot.nv))
    nj = robot.nv - robot.state_map.n_root_v
    with pytest.raises(WbcError, match=rf"Short.symbolic gives b of shape \({nj - 1}, 1\); expected \({nj}, 1\)"):
        task.evaluate(terms, WbcReference())
