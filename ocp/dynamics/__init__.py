"""Symbolic (CasADi SX) rigid-body dynamics read from a ``pinocchio.Model``.

The PyPI wheels of Pinocchio have no ``pinocchio.casadi``; this package provides the quantities the
offline OCP needs — RNEA, mass matrix, frame kinematics, centre of mass, ``integrate`` /
``difference`` — with Pinocchio's conventions, tested against Pinocchio.

* :class:`SymbolicDynamics` — build once from a model; casadi.Function attributes.
* :class:`SymbolicModel` — the same as SX expressions (``SymbolicDynamics.expressions``).
* :class:`KinematicTree` — the numeric tree both are built from.
"""

from ocp.dynamics.joints import supported_joint_names
from ocp.dynamics.symbolic_dynamics import SymbolicDynamics
from ocp.dynamics.symbolic_model import SymbolicModel
from ocp.dynamics.tree import KinematicTree

__all__ = ["KinematicTree", "SymbolicDynamics", "SymbolicModel", "supported_joint_names"]
