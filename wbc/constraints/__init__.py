"""Constraints of the whole-body QP, one file each (see :mod:`wbc.constraints.base`).

:data:`CONSTRAINTS` is the list a QP builds its constraints from (``WbcConfig.constraints``), in
this order (equalities and inequalities each keep it).
"""

from wbc.constraints.actuator_forces import ActuatorForces
from wbc.constraints.base import INF, Constraint, Equality, EqualityRows, Inequality, InequalityRows
from wbc.constraints.contact_state import ContactState
from wbc.constraints.dynamics import Dynamics
from wbc.constraints.friction_pyramid import FrictionPyramid
from wbc.constraints.stroke_limits import StrokeLimits

CONSTRAINTS: tuple[type[Constraint], ...] = (Dynamics, ContactState, FrictionPyramid, ActuatorForces, StrokeLimits)

__all__ = [
    "CONSTRAINTS",
    "INF",
    "ActuatorForces",
    "Constraint",
    "ContactState",
    "Dynamics",
    "Equality",
    "EqualityRows",
    "FrictionPyramid",
    "Inequality",
    "InequalityRows",
    "StrokeLimits",
]
