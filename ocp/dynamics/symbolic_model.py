"""SX expressions of rigid-body kinematics and dynamics (the fast path for the OCP).

:class:`SymbolicModel` turns casadi symbols (or numbers) into SX expressions that can be embedded in
a larger problem and differentiated. Inputs are column vectors of the model's sizes: ``q`` (nq),
``v``/``a``/``dv`` (nv), with Pinocchio's conventions (free-flyer ``q = [p, quaternion (x, y, z, w)]``,
``v = [linear, angular]`` in the LOCAL frame; composite joints stack their sub-joints).

Algorithms (Featherstone, Rigid Body Dynamics Algorithms, ch. 5-6): recursive Newton-Euler in body
frames; the mass matrix by the composite-rigid-body algorithm in world coordinates. Each joint's
sine and cosine appear once per expression; graphs grow linearly with the tree.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp import OcpError
from ocp.dynamics.spatial import Force, Inertia, Motion, Transform, constant, cross
from ocp.dynamics.tree import KinematicTree


@dataclass(frozen=True)
class BodyKinematics:
    """Per-body results of a forward pass, in the body frame unless named otherwise.

    ``local`` is ``parent_M_body``, ``world`` is ``oMi``; ``velocity`` and ``acceleration`` are
    spatial (m/s, rad/s; m/s^2, rad/s^2) or ``None`` when not requested.
    """

    local: Transform
    world: Transform
    velocity: Motion | None
    acceleration: Motion | None


def _as_column(x: object, size: int, what: str) -> ca.SX:
    if isinstance(x, ca.MX):
        raise OcpError(
            f"{what} is a casadi.MX; the expression methods build SX graphs: "
            "call the casadi.Function wrappers of SymbolicDynamics with MX instead"
        )
    value = x if isinstance(x, ca.SX) else ca.SX(ca.DM(np.asarray(x, dtype=float).reshape(-1, 1)))
    if value.shape == (1, size):
        value = value.T
    if value.shape != (size, 1):
        raise OcpError(f"{what} must have shape ({size},) or ({size}, 1), got {value.shape}")
    return value


class SymbolicModel:
    """Expression builder over a :class:`KinematicTree`. Every method returns SX (3x1, 3x3, nv x 1 ...)."""

    #: How many recent forward passes are remembered (see :meth:`forward`).
    CACHE_SIZE = 8

    def __init__(self, tree: KinematicTree) -> None:
        self.tree = tree
        self.nq = tree.nq
        self.nv = tree.nv
        self._zero_v = ca.SX(self.nv, 1)
        self._cache: list[tuple[tuple[object, ...], list[BodyKinematics]]] = []

    # ------------------------------------------------------------------ forward kinematics
    def forward(
        self, q: ca.SX, v: ca.SX | None = None, a: ca.SX | None = None, gravity: bool = False
    ) -> list[BodyKinematics]:
        """Placements, and optionally velocities and accelerations, of every body.

        With ``gravity=True`` the root acceleration is ``-g`` (as in RNEA), so ``acceleration`` is
        then not the body's physical acceleration.

        Calls with the *same* SX objects (``is``) reuse the previous pass, so e.g. four
        ``frame_position(foot, q)`` calls on one symbol ``q`` share one kinematic tree in the graph.
        """
        key = (q, v, a, gravity)
        for cached_key, result in self._cache:
            if all(x is y for x, y in zip(cached_key, key, strict=True)):
                return result
        result = self._forward(q, v, a, gravity)
        self._cache = [*self._cache[-(self.CACHE_SIZE - 1) :], (key, result)]
        return result

    def _forward(self, q: ca.SX, v: ca.SX | None, a: ca.SX | None, gravity: bool) -> list[BodyKinematics]:
        q = _as_column(q, self.nq, "q")
        v = None if v is None else _as_column(v, self.nv, "v")
        a = None if a is None else _as_column(a, self.nv, "a")
        root_velocity = Motion.zero()
        if gravity:
            root_acceleration = Motion(
                constant(-self.tree.gravity_linear.reshape(3, 1)),
                constant(-self.tree.gravity_angular.reshape(3, 1)),
            )
        else:
            root_acceleration = Motion.zero()
        out: list[BodyKinematics] = []
        for body in self.tree.bodies:
            joint = body.joint
            q_j = q[joint.idx_q : joint.idx_q + joint.nq]
            local = Transform.from_numeric(body.placement_rotation, body.placement_translation).compose(
                joint.transform(q_j)
            )
            parent = out[body.parent] if body.parent >= 0 else None
            world = local if parent is None else parent.world.compose(local)
            velocity = acceleration = None
            if v is not None:
                v_parent = root_velocity if parent is None else parent.velocity
                joint_velocity = joint.velocity(v[joint.idx_v : joint.idx_v + joint.nv])
                velocity = local.act_inv_motion(v_parent) + joint_velocity
                if a is not None or gravity:
                    a_parent = root_acceleration if parent is None else parent.acceleration
                    acceleration = local.act_inv_motion(a_parent) + velocity.cross(joint_velocity)
                    if a is not None:
                        acceleration = acceleration + joint.velocity(a[joint.idx_v : joint.idx_v + joint.nv])
            out.append(BodyKinematics(local, world, velocity, acceleration))
        return out

    # ------------------------------------------------------------------ dynamics
    def rnea(self, q: ca.SX, v: ca.SX, a: ca.SX) -> ca.SX:
        """Generalised forces ``tau = M(q) a + h(q, v)`` (nv x 1; N or N m per dof), gravity included."""
        bodies = self.forward(q, v, a, gravity=True)
        forces: list[Force] = []
        for body, kin in zip(self.tree.bodies, bodies, strict=True):
            if body.is_massless:
                forces.append(Force.zero())
                continue
            inertia = Inertia.from_numeric(body.mass, body.com, body.inertia_com)
            momentum = inertia.apply(kin.velocity)
            forces.append(inertia.apply(kin.acceleration) + kin.velocity.cross_force(momentum))
        tau = [None] * self.nv
        for index in range(len(bodies) - 1, -1, -1):
            body = self.tree.bodies[index]
            joint = body.joint
            projected = joint.project(forces[index])
            for k in range(joint.nv):
                tau[joint.idx_v + k] = projected[k]
            if body.parent >= 0:
                forces[body.parent] = forces[body.parent] + bodies[index].local.act_force(forces[index])
        return ca.vertcat(*tau)

    def nonlinear_effects(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """``h(q, v)``: Coriolis, centrifugal and gravity generalised forces (nv x 1)."""
        return self.rnea(q, v, ca.SX(self.nv, 1))

    def generalized_gravity(self, q: ca.SX) -> ca.SX:
        """``g(q)``: gravity generalised forces (nv x 1)."""
        return self.rnea(q, ca.SX(self.nv, 1), ca.SX(self.nv, 1))

    def mass_matrix(self, q: ca.SX) -> ca.SX:
        """Joint-space inertia matrix ``M(q)`` (nv x nv, full and symmetric; kg, kg m, kg m^2)."""
        bodies = self.forward(q)
        composite: list[Inertia] = []
        for body, kin in zip(self.tree.bodies, bodies, strict=True):
            if body.is_massless:
                composite.append(Inertia.zero())
            else:
                composite.append(Inertia.from_numeric(body.mass, body.com, body.inertia_com).transformed(kin.world))
        for index in range(len(bodies) - 1, -1, -1):
            parent = self.tree.bodies[index].parent
            if parent >= 0:
                composite[parent] = composite[parent] + composite[index]
        columns = [body.joint.columns(kin.world) for body, kin in zip(self.tree.bodies, bodies, strict=True)]
        entries = ca.SX(self.nv, self.nv)
        for index, body in enumerate(self.tree.bodies):
            forces = [composite[index].apply(column) for column in columns[index]]
            for ancestor in self.tree.ancestors(index):
                joint = self.tree.bodies[ancestor].joint
                for i, force in enumerate(forces):
                    row = body.joint.idx_v + i
                    for j, column in enumerate(columns[ancestor]):
                        value = column.dot_force(force)
                        entries[row, joint.idx_v + j] = value
                        entries[joint.idx_v + j, row] = value
        return entries

    # ------------------------------------------------------------------ frames
    def frame_placement(self, name: str, q: ca.SX) -> Transform:
        """World placement ``oMf`` of a Pinocchio frame."""
        return self._frame_placement(name, self.forward(q))

    def _frame_placement(self, name: str, bodies: list[BodyKinematics]) -> Transform:
        frame = self.tree.frame(name)
        placement = Transform.from_numeric(frame.rotation, frame.translation)
        return placement if frame.body < 0 else bodies[frame.body].world.compose(placement)

    def frame_position(self, name: str, q: ca.SX) -> ca.SX:
        """Frame origin in the world frame (m, 3x1)."""
        return self.frame_placement(name, q).translation

    def frame_rotation(self, name: str, q: ca.SX) -> ca.SX:
        """Frame orientation ``oRf`` (3x3): columns are the frame axes in world coordinates."""
        return self.frame_placement(name, q).rotation

    def frame_jacobian(self, name: str, q: ca.SX) -> ca.SX:
        """Translational Jacobian in LOCAL_WORLD_ALIGNED axes (3 x nv): ``d p_world/dt = J v``."""
        bodies = self.forward(q)
        frame = self.tree.frame(name)
        point = self._frame_placement(name, bodies).translation
        jac = ca.SX(3, self.nv)
        if frame.body < 0:
            return jac
        for index in self.tree.ancestors(frame.body):
            joint = self.tree.bodies[index].joint
            for k, column in enumerate(joint.columns(bodies[index].world)):
                jac[:, joint.idx_v + k] = column.linear + cross(column.angular, point)
        return jac

    def _frame_motion(self, name: str, q: ca.SX, v: ca.SX) -> tuple[Transform, Motion, Motion]:
        bodies = self.forward(q, v, self._zero_v)
        frame = self.tree.frame(name)
        if frame.body < 0:
            return self._frame_placement(name, bodies), Motion.zero(), Motion.zero()
        placement = Transform.from_numeric(frame.rotation, frame.translation)
        kin = bodies[frame.body]
        return (
            kin.world.compose(placement),
            placement.act_inv_motion(kin.velocity),
            placement.act_inv_motion(kin.acceleration),
        )

    def frame_motion(self, name: str, q: ca.SX, v: ca.SX) -> tuple[Transform, Motion, Motion]:
        """(world placement, spatial velocity, spatial acceleration at a = 0), the motions in the
        frame's local axes (Pinocchio's LOCAL): the angular velocity in world axes is R w."""
        return self._frame_motion(name, q, v)

    def frame_velocity(self, name: str, q: ca.SX, v: ca.SX) -> ca.SX:
        """Velocity of the frame origin in world axes (m/s, 3x1), equal to ``J(q) v``."""
        world, velocity, _ = self._frame_motion(name, q, v)
        return ca.mtimes(world.rotation, velocity.linear)

    def frame_acceleration_drift(self, name: str, q: ca.SX, v: ca.SX) -> ca.SX:
        """``J̇ v`` (m/s^2, world axes): the classical acceleration of the frame origin at ``a = 0``,
        so that ``d²p/dt² = J a + J̇ v``."""
        world, velocity, acceleration = self._frame_motion(name, q, v)
        classical = acceleration.linear + cross(velocity.angular, velocity.linear)
        return ca.mtimes(world.rotation, classical)

    # ------------------------------------------------------------------ mass properties
    @property
    def total_mass(self) -> float:
        """Sum of the body masses (kg)."""
        return self.tree.total_mass

    def com(self, q: ca.SX) -> ca.SX:
        """Centre of mass in the world frame (m, 3x1)."""
        bodies = self.forward(q)
        total = ca.SX(3, 1)
        for body, kin in zip(self.tree.bodies, bodies, strict=True):
            if body.mass != 0.0:
                total = total + body.mass * kin.world.act_point(constant(body.com.reshape(3, 1)))
        return total / self.tree.total_mass

    # ------------------------------------------------------------------ configuration space
    def integrate(self, q: ca.SX, dv: ca.SX) -> ca.SX:
        """``q ⊕ dv`` (nq x 1), as ``pin.integrate``; ``dv = v dt`` for an explicit Euler step."""
        q = _as_column(q, self.nq, "q")
        dv = _as_column(dv, self.nv, "dv")
        return self._per_joint(
            q, lambda j: j.integrate(q[j.idx_q : j.idx_q + j.nq], dv[j.idx_v : j.idx_v + j.nv]), self.nq, "q"
        )

    def difference(self, q0: ca.SX, q1: ca.SX) -> ca.SX:
        """``q1 ⊖ q0`` (nv x 1), as ``pin.difference``: ``integrate(q0, difference(q0, q1)) = q1``."""
        q0 = _as_column(q0, self.nq, "q0")
        q1 = _as_column(q1, self.nq, "q1")
        return self._per_joint(
            q0,
            lambda j: j.difference(q0[j.idx_q : j.idx_q + j.nq], q1[j.idx_q : j.idx_q + j.nq]),
            self.nv,
            "v",
        )

    def _per_joint(self, like: ca.SX, fn, size: int, space: str) -> ca.SX:
        pieces: list[ca.SX | None] = [None] * size
        for body in self.tree.bodies:
            joint = body.joint
            start, length = (joint.idx_q, joint.nq) if space == "q" else (joint.idx_v, joint.nv)
            value = fn(joint)
            for k in range(length):
                pieces[start + k] = value[k]
        return ca.vertcat(*pieces)
