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
* :mod:`wbc.mpc.solver` -- the QP back ends behind one interface, warm-started.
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
