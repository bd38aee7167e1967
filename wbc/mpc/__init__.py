"""A centroidal model-predictive layer above the 1 kHz whole-body QP.

Every 10-20 ms it plans the stance feet's ground forces over a horizon of at least one stride with a
single-rigid-body model of the robot (:mod:`wbc.mpc.model`); the first step's forces and trunk
accelerations become the whole-body QP's force and trunk references.

* :mod:`wbc.mpc.model` -- the single rigid body (mass and composite inertia from Pinocchio), its
  dynamics, their linearisation about the reference and the zero-order-hold discretisation;
* :mod:`wbc.mpc.actuators` -- the actuators' limits as per-foot force rows at the leg's configuration;
* :mod:`wbc.mpc.horizon` -- the contact plan, the weights (one dimensionless set, Froude units) and the
  horizon problem, an inspectable object before it is solved;
* :mod:`wbc.mpc.condensed` -- the problem condensed onto the forces (a dense QP);
* :mod:`wbc.mpc.solver` -- the QP back ends behind one interface, warm-started;
* :mod:`wbc.mpc.bench` -- ``cursorial bench mpc``: an update's cost per back end along a closed loop.

One update (what :func:`wbc.mpc.bench.closed_loop` does every step)::

    model = RigidBodyModel.from_robot(robot)                 # once
    solver = make_solver()                                   # once: keeps its warm start
    x0 = model.state_from_robot(robot, q, v)
    plan = ContactPlan.from_schedule(schedule, phase, period_s, dt_s, steps, contact_points)
    problem = build_horizon(model, plan, x0, reference, nominal_forces, legs=LegForceMap.at_state(robot, q, v))
    solution = solver.solve(problem, previous_solution, shift=1)
    solution.first_forces_n, solution.first_accelerations()  # the whole-body QP's force and trunk references
"""

from wbc.mpc.actuators import LegForceMap
from wbc.mpc.horizon import ContactPlan, ForceLimits, HorizonProblem, MpcWeights, build_horizon
from wbc.mpc.model import Axes, RigidBodyModel
from wbc.mpc.solver import BACKENDS, MpcSolution, MpcSolver, make_solver

__all__ = [
    "BACKENDS",
    "Axes",
    "ContactPlan",
    "ForceLimits",
    "HorizonProblem",
    "LegForceMap",
    "MpcSolution",
    "MpcSolver",
    "MpcWeights",
    "RigidBodyModel",
    "build_horizon",
    "make_solver",
]
