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


def generator_modules() -> tuple:
    """The modules whose source decides the generated dynamics expressions: a cache of code compiled
    from them (the WBC's tick terms, the OCP's derivatives) hashes their source into its key."""
    import ocp.dynamics.joints
    import ocp.dynamics.lie_group
    import ocp.dynamics.spatial
    import ocp.dynamics.symbolic_model
    import ocp.dynamics.tree

    return (
        ocp.dynamics.joints,
        ocp.dynamics.lie_group,
        ocp.dynamics.spatial,
        ocp.dynamics.symbolic_model,
        ocp.dynamics.tree,
    )


__all__ = ["KinematicTree", "SymbolicDynamics", "SymbolicModel", "generator_modules", "supported_joint_names"]
