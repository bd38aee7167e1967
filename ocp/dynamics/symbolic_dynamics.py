"""casadi.Function wrappers of the SX dynamics of one Pinocchio model.

Build once, evaluate many times::

    dyn = SymbolicDynamics(model)             # reads the tree; the Functions are built on first use
    tau = dyn.rnea(q, v, a)                   # numbers -> DM, SX/MX symbols -> expressions
    J = dyn.frame_jacobian("FL_FOOT")(q)      # per-frame Functions are built on first use, cached

``dyn.expressions`` (a :class:`SymbolicModel`) gives the same quantities as raw SX expressions,
for inlining into an SX problem. Calling a Function with MX symbols embeds one call node instead.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from functools import cached_property

import casadi as ca
import pinocchio as pin

from ocp.dynamics.symbolic_model import SymbolicModel
from ocp.dynamics.tree import KinematicTree


def _function_name(frame: str, kind: str) -> str:
    """A valid casadi Function name (letters, digits, single underscores) for a frame quantity."""
    cleaned = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", frame)).strip("_")
    return f"frame_{cleaned}_{kind}" if cleaned else f"frame_{kind}"


class SymbolicDynamics:
    """SX dynamics of a ``pinocchio.Model`` as casadi Functions (inputs/outputs are column vectors).

    Attributes (casadi.Function, each built on first use and kept):

    * ``rnea(q[nq], v[nv], a[nv]) -> tau[nv]``: inverse dynamics, gravity from ``model.gravity``;
    * ``mass_matrix(q) -> M[nv x nv]`` (full, symmetric);
    * ``nonlinear_effects(q, v) -> h[nv]``; ``generalized_gravity(q) -> g[nv]``;
    * ``com(q) -> c[3]`` (m, world); ``integrate(q, dv) -> q[nq]``; ``difference(q0, q1) -> dv[nv]``.

    Per frame (methods returning a cached casadi.Function): ``frame_position(name)(q) -> p[3]``,
    ``frame_rotation(name)(q) -> R[3x3]``, ``frame_jacobian(name)(q) -> J[3 x nv]``
    (LOCAL_WORLD_ALIGNED, ``ṗ = J v``), ``frame_velocity(name)(q, v) -> ṗ[3]`` and
    ``frame_acceleration_drift(name)(q, v) -> J̇v[3]``.
    """

    #: built instances by the model's serialisation (:meth:`of`), at most :data:`_CACHE_SIZE`
    _built: dict[str, SymbolicDynamics] = {}
    _CACHE_SIZE = 8

    @classmethod
    def of(cls, model: pin.Model) -> SymbolicDynamics:
        """The instance of ``model`` built once per process and shared (keyed by the model's content, so
        a changed model builds its own); its tree and symbols are cheap, its Functions built on first use."""
        import hashlib

        key = hashlib.sha256(model.saveToString().encode()).hexdigest()
        if key not in cls._built:
            if len(cls._built) >= cls._CACHE_SIZE:
                cls._built.pop(next(iter(cls._built)))
            cls._built[key] = cls(model)
        return cls._built[key]

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.tree = KinematicTree.from_model(model)
        self.expressions = SymbolicModel(self.tree)
        self.nq = model.nq
        self.nv = model.nv
        self.total_mass: float = self.tree.total_mass
        """Sum of the body masses (kg)."""
        self._q = ca.SX.sym("q", self.nq)
        self._q1 = ca.SX.sym("q1", self.nq)
        self._v = ca.SX.sym("v", self.nv)
        self._a = ca.SX.sym("a", self.nv)
        self._frame_functions: dict[tuple[str, str], ca.Function] = {}

    # the whole-model Functions are built on first use: each is a full pass of the symbolic RNEA (about
    # 0.2 s of CPU for solo12), and an OCP needs none of them (it inlines ``expressions``)
    @cached_property
    def rnea(self) -> ca.Function:
        q, v, a = self._q, self._v, self._a
        return ca.Function("rnea", [q, v, a], [self.expressions.rnea(q, v, a)], ["q", "v", "a"], ["tau"])

    @cached_property
    def mass_matrix(self) -> ca.Function:
        q = self._q
        return ca.Function("mass_matrix", [q], [self.expressions.mass_matrix(q)], ["q"], ["M"])

    @cached_property
    def nonlinear_effects(self) -> ca.Function:
        q, v = self._q, self._v
        return ca.Function("nonlinear_effects", [q, v], [self.expressions.nonlinear_effects(q, v)], ["q", "v"], ["h"])

    @cached_property
    def generalized_gravity(self) -> ca.Function:
        q = self._q
        return ca.Function("generalized_gravity", [q], [self.expressions.generalized_gravity(q)], ["q"], ["g"])

    @cached_property
    def com(self) -> ca.Function:
        q = self._q
        return ca.Function("com", [q], [self.expressions.com(q)], ["q"], ["com"])

    @cached_property
    def integrate(self) -> ca.Function:
        q, v = self._q, self._v
        return ca.Function("integrate", [q, v], [self.expressions.integrate(q, v)], ["q", "dv"], ["q_next"])

    @cached_property
    def difference(self) -> ca.Function:
        q, q1 = self._q, self._q1
        return ca.Function("difference", [q, q1], [self.expressions.difference(q, q1)], ["q0", "q1"], ["dv"])

    @property
    def frame_names(self) -> list[str]:
        """Names of the model's frames, in model order."""
        return list(self.tree.frames)

    def _frame_function(self, kind: str, name: str, build: Callable[[], ca.Function]) -> ca.Function:
        key = (kind, name)
        if key not in self._frame_functions:
            self.tree.frame(name)  # raises with the valid names
            self._frame_functions[key] = build()
        return self._frame_functions[key]

    def frame_position(self, name: str) -> ca.Function:
        """``(q) -> p`` frame origin in the world (m)."""
        q = self._q
        return self._frame_function(
            "position",
            name,
            lambda: ca.Function(
                _function_name(name, "position"), [q], [self.expressions.frame_position(name, q)], ["q"], ["p"]
            ),
        )

    def frame_rotation(self, name: str) -> ca.Function:
        """``(q) -> oRf`` (3x3)."""
        q = self._q
        return self._frame_function(
            "rotation",
            name,
            lambda: ca.Function(
                _function_name(name, "rotation"), [q], [self.expressions.frame_rotation(name, q)], ["q"], ["R"]
            ),
        )

    def frame_jacobian(self, name: str) -> ca.Function:
        """``(q) -> J`` (3 x nv), translational, LOCAL_WORLD_ALIGNED: ``ṗ = J v``."""
        q = self._q
        return self._frame_function(
            "jacobian",
            name,
            lambda: ca.Function(
                _function_name(name, "jacobian"), [q], [self.expressions.frame_jacobian(name, q)], ["q"], ["J"]
            ),
        )

    def frame_velocity(self, name: str) -> ca.Function:
        """``(q, v) -> ṗ`` (m/s, world axes)."""
        q, v = self._q, self._v
        return self._frame_function(
            "velocity",
            name,
            lambda: ca.Function(
                _function_name(name, "velocity"),
                [q, v],
                [self.expressions.frame_velocity(name, q, v)],
                ["q", "v"],
                ["p_dot"],
            ),
        )

    def frame_acceleration_drift(self, name: str) -> ca.Function:
        """``(q, v) -> J̇ v`` (m/s^2, world axes), so ``p̈ = J a + J̇ v``."""
        q, v = self._q, self._v
        return self._frame_function(
            "drift",
            name,
            lambda: ca.Function(
                _function_name(name, "drift"),
                [q, v],
                [self.expressions.frame_acceleration_drift(name, q, v)],
                ["q", "v"],
                ["Jdot_v"],
            ),
        )
