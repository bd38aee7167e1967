"""Elementary joints in SX and their expansion from Pinocchio joint models.

A Pinocchio joint becomes one or more *elementary* joints: every joint is elementary except
``JointModelComposite``, which expands into its sub-joints chained through massless virtual bodies.
That expansion is exact (same kinematics, same dynamics, same ``q``/``v`` layout), because a
composite joint's ``q`` and ``v`` are the stacked ``q`` and ``v`` of its sub-joints, each velocity
in its sub-joint's own frame.

Each elementary joint knows, in the frame of its child body (Pinocchio's convention):

* ``transform(q)`` – the joint motion ``M_J(q)`` (child expressed in the joint's placement frame);
* ``velocity(v)`` – the joint twist ``S v`` (``S`` is constant in the child frame for every
  supported type, so the bias term ``c_J`` is zero);
* ``project(f)`` – the generalised force ``Sᵀ f`` of a wrench ``f`` on the child;
* ``columns(oMi)`` – the columns of ``S`` expressed in the world frame at the world origin;
* ``integrate(q, dv)`` / ``difference(q0, q1)`` – the joint's Lie-group maps.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from ocp import OcpError
from ocp.dynamics import lie_group
from ocp.dynamics.spatial import Force, Motion, Transform, axis_rotation, constant, cross, quaternion_matrix
from robots.errors import choices_message


@dataclass(frozen=True)
class ElementaryJoint(ABC):
    """A joint with a constant motion subspace in its child frame.

    ``idx_q``/``idx_v`` are the offsets of the joint in the model's ``q`` and ``v``.
    """

    idx_q: int
    idx_v: int

    nq = 0
    nv = 0

    @abstractmethod
    def transform(self, q: ca.SX) -> Transform:
        """``M_J(q)``; ``q`` is this joint's slice of the configuration."""

    @abstractmethod
    def velocity(self, v: ca.SX) -> Motion:
        """Joint twist ``S v`` in the child frame; ``v`` is this joint's slice of the velocity."""

    @abstractmethod
    def project(self, force: Force) -> ca.SX:
        """``Sᵀ f`` (nv x 1) for a wrench in the child frame."""

    @abstractmethod
    def columns(self, placement: Transform) -> list[Motion]:
        """Columns of ``S`` in world coordinates, given the child frame's world placement ``oMi``."""

    def integrate(self, q: ca.SX, dv: ca.SX) -> ca.SX:
        """Configuration reached from ``q`` moving along ``dv`` (vector-space joints: ``q + dv``)."""
        return q + dv

    def difference(self, q0: ca.SX, q1: ca.SX) -> ca.SX:
        """Tangent vector ``dv`` such that ``integrate(q0, dv) = q1``."""
        return q1 - q0


@dataclass(frozen=True)
class RevoluteJoint(ElementaryJoint):
    """Rotation by ``q`` (rad) about a constant unit ``axis``; velocity in rad/s."""

    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    nq = 1
    nv = 1

    def transform(self, q: ca.SX) -> Transform:
        return Transform(axis_rotation(np.array(self.axis), ca.cos(q[0]), ca.sin(q[0])), ca.SX(3, 1))

    def velocity(self, v: ca.SX) -> Motion:
        return Motion(ca.SX(3, 1), constant(np.reshape(self.axis, (3, 1))) * v[0])

    def project(self, force: Force) -> ca.SX:
        return _axis_dot(self.axis, force.angular)

    def columns(self, placement: Transform) -> list[Motion]:
        angular = ca.mtimes(placement.rotation, constant(np.reshape(self.axis, (3, 1))))
        return [Motion(cross(placement.translation, angular), angular)]


@dataclass(frozen=True)
class RevoluteUnboundedJoint(RevoluteJoint):
    """Continuous rotation about ``axis`` parametrised by ``q = (cos θ, sin θ)``; velocity in rad/s."""

    nq = 2
    nv = 1

    def transform(self, q: ca.SX) -> Transform:
        return Transform(axis_rotation(np.array(self.axis), q[0], q[1]), ca.SX(3, 1))

    def integrate(self, q: ca.SX, dv: ca.SX) -> ca.SX:
        c, s = ca.cos(dv[0]), ca.sin(dv[0])
        out = ca.vertcat(c * q[0] - s * q[1], s * q[0] + c * q[1])
        return lie_group.first_order_normalize(out)

    def difference(self, q0: ca.SX, q1: ca.SX) -> ca.SX:
        return ca.atan2(q0[0] * q1[1] - q0[1] * q1[0], q0[0] * q1[0] + q0[1] * q1[1])


@dataclass(frozen=True)
class PrismaticJoint(ElementaryJoint):
    """Translation by ``q`` (m) along a constant unit ``axis``; velocity in m/s."""

    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    nq = 1
    nv = 1

    def transform(self, q: ca.SX) -> Transform:
        return Transform(ca.SX.eye(3), constant(np.reshape(self.axis, (3, 1))) * q[0])

    def velocity(self, v: ca.SX) -> Motion:
        return Motion(constant(np.reshape(self.axis, (3, 1))) * v[0], ca.SX(3, 1))

    def project(self, force: Force) -> ca.SX:
        return _axis_dot(self.axis, force.linear)

    def columns(self, placement: Transform) -> list[Motion]:
        linear = ca.mtimes(placement.rotation, constant(np.reshape(self.axis, (3, 1))))
        return [Motion(linear, ca.SX(3, 1))]


@dataclass(frozen=True)
class FreeFlyerJoint(ElementaryJoint):
    """Free 6-DoF joint. ``q = [p (m, parent frame), quaternion (x, y, z, w)]``;
    ``v = [linear (m/s), angular (rad/s)]``, both in the child (LOCAL) frame."""

    nq = 7
    nv = 6

    def transform(self, q: ca.SX) -> Transform:
        return Transform(quaternion_matrix(q[3:7]), q[0:3])

    def velocity(self, v: ca.SX) -> Motion:
        return Motion(v[0:3], v[3:6])

    def project(self, force: Force) -> ca.SX:
        return ca.vertcat(force.linear, force.angular)

    def columns(self, placement: Transform) -> list[Motion]:
        rot, p = placement.rotation, placement.translation
        linear = [Motion(rot[:, k], ca.SX(3, 1)) for k in range(3)]
        angular = [Motion(cross(p, rot[:, k]), rot[:, k]) for k in range(3)]
        return linear + angular

    def integrate(self, q: ca.SX, dv: ca.SX) -> ca.SX:
        """``M(q) * exp6(dv)`` (SE(3) exponential), as ``pin.integrate``."""
        quaternion = q[3:7]
        translation = q[0:3] + ca.mtimes(
            quaternion_matrix(quaternion), lie_group.so3_left_jacobian_times(dv[3:6], dv[0:3])
        )
        rotated = lie_group.quaternion_product(quaternion, lie_group.quaternion_exp(dv[3:6]))
        return ca.vertcat(translation, lie_group.first_order_normalize(rotated))

    def difference(self, q0: ca.SX, q1: ca.SX) -> ca.SX:
        """``log6(M(q0)⁻¹ M(q1))``, as ``pin.difference``."""
        relative = lie_group.quaternion_product(lie_group.quaternion_conjugate(q0[3:7]), q1[3:7])
        omega = lie_group.quaternion_log(relative)
        translation = ca.mtimes(quaternion_matrix(q0[3:7]).T, q1[0:3] - q0[0:3])
        return ca.vertcat(lie_group.so3_left_jacobian_inverse_times(omega, translation), omega)


def _axis_dot(axis: tuple[float, float, float], x: ca.SX) -> ca.SX:
    total = ca.SX(0.0)
    for k in range(3):
        if axis[k] == 1.0:
            total = total + x[k]
        elif axis[k] != 0.0:
            total = total + axis[k] * x[k]
    return total


_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _unit(axis: np.ndarray) -> tuple[float, float, float]:
    """The axis of an unaligned joint, which Pinocchio uses as given: it must be a unit vector."""
    axis = np.asarray(axis, dtype=float).reshape(3)
    norm = float(np.linalg.norm(axis))
    if abs(norm - 1.0) > 1e-12:
        raise OcpError(f"joint axis {axis.tolist()} has norm {norm:.15g}; normalise it in the model (norm 1)")
    return (float(axis[0]), float(axis[1]), float(axis[2]))


JointFactory = Callable[[pin.JointModel, int, int], ElementaryJoint]

#: Pinocchio joint short names mapped to their elementary SX joint (composites are handled apart).
ELEMENTARY_JOINTS: dict[str, JointFactory] = {
    "JointModelFreeFlyer": lambda jm, iq, iv: FreeFlyerJoint(iq, iv),
    "JointModelRX": lambda jm, iq, iv: RevoluteJoint(iq, iv, _X),
    "JointModelRY": lambda jm, iq, iv: RevoluteJoint(iq, iv, _Y),
    "JointModelRZ": lambda jm, iq, iv: RevoluteJoint(iq, iv, _Z),
    "JointModelRevoluteUnaligned": lambda jm, iq, iv: RevoluteJoint(iq, iv, _unit(jm.extract().axis)),
    "JointModelRUBX": lambda jm, iq, iv: RevoluteUnboundedJoint(iq, iv, _X),
    "JointModelRUBY": lambda jm, iq, iv: RevoluteUnboundedJoint(iq, iv, _Y),
    "JointModelRUBZ": lambda jm, iq, iv: RevoluteUnboundedJoint(iq, iv, _Z),
    "JointModelPX": lambda jm, iq, iv: PrismaticJoint(iq, iv, _X),
    "JointModelPY": lambda jm, iq, iv: PrismaticJoint(iq, iv, _Y),
    "JointModelPZ": lambda jm, iq, iv: PrismaticJoint(iq, iv, _Z),
    "JointModelPrismaticUnaligned": lambda jm, iq, iv: PrismaticJoint(iq, iv, _unit(jm.extract().axis)),
}

COMPOSITE = "JointModelComposite"


def supported_joint_names() -> list[str]:
    """Every Pinocchio joint short name this package can turn into SX."""
    return sorted([*ELEMENTARY_JOINTS, COMPOSITE])


def expand_joint(joint_model: pin.JointModel, idx_q: int, idx_v: int) -> list[tuple[pin.SE3, ElementaryJoint]]:
    """Elementary joints of a Pinocchio joint, each with its placement relative to the previous one.

    The first placement is relative to the Pinocchio joint's own placement frame (identity for an
    elementary joint); composites recurse, so nested composites work too.
    """
    name = joint_model.shortname()
    if name == COMPOSITE:
        composite = joint_model.extract() if hasattr(joint_model, "extract") else joint_model
        out: list[tuple[pin.SE3, ElementaryJoint]] = []
        offset_q, offset_v = idx_q, idx_v
        for sub_model, sub_placement in zip(composite.joints, composite.jointPlacements, strict=True):
            sub = expand_joint(sub_model, offset_q, offset_v)
            sub[0] = (pin.SE3(sub_placement) * sub[0][0], sub[0][1])
            out.extend(sub)
            offset_q += sub_model.nq
            offset_v += sub_model.nv
        return out
    factory = ELEMENTARY_JOINTS.get(name)
    if factory is None:
        raise OcpError(choices_message("joint type", name, supported_joint_names()))
    joint = factory(joint_model, idx_q, idx_v)
    if (joint.nq, joint.nv) != (joint_model.nq, joint_model.nv):
        raise OcpError(
            f"joint type {name!r}: expected nq={joint.nq}, nv={joint.nv}, got nq={joint_model.nq}, nv={joint_model.nv}"
        )
    return [(pin.SE3.Identity(), joint)]
