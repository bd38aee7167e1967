"""The periodic full-body gait OCP: reference stride, symbolic actuation, builder, IPOPT solve.

>>> import robots
>>> from ocp.problem import ProblemOptions, PeriodicGaitProblem, solve, template_reference
>>> from ocp.warmstart import template_guess
>>> robot = robots.load("pantograph", "planar")
>>> ref = template_reference(robot, "bound", 3.0)
>>> problem = PeriodicGaitProblem(robot, ref, ProblemOptions(nodes=40))
>>> solution = solve(problem, template_guess(problem))

:func:`build_gait` does the three steps for a gait name and a speed.
"""

from ocp.problem.builder import (
    INTEGRATOR,
    OBJECTIVE_WEIGHTS,
    OBJECTIVES,
    PERIODS,
    FixedBoundary,
    PeriodicGaitProblem,
    ProblemOptions,
)
from ocp.problem.objectives import CostWeights, Objective, objective
from ocp.problem.reference import (
    REFERENCE_SOURCES,
    TemplateReference,
    impulse_reference,
    reference_from_orbit,
    reference_from_orbit_export,
    template_reference,
)
from ocp.problem.solve import GaitSolution, SolveError, SolverSettings, compile_derivatives, solve

__all__ = [
    "INTEGRATOR",
    "OBJECTIVES",
    "OBJECTIVE_WEIGHTS",
    "PERIODS",
    "REFERENCE_SOURCES",
    "CostWeights",
    "FixedBoundary",
    "GaitSolution",
    "Objective",
    "PeriodicGaitProblem",
    "ProblemOptions",
    "SolveError",
    "SolverSettings",
    "compile_derivatives",
    "TemplateReference",
    "impulse_reference",
    "objective",
    "reference_from_orbit",
    "reference_from_orbit_export",
    "solve",
    "template_reference",
]
