"""Numeric description of a Pinocchio model as a tree of elementary bodies.

:class:`KinematicTree` is read once from a ``pinocchio.Model``; it holds only numbers and
:mod:`ocp.dynamics.joints` objects, no SX. Composite joints become chains of massless virtual bodies;
the last body of each Pinocchio joint carries that joint's inertia.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ocp import OcpError
from ocp.dynamics.joints import ElementaryJoint, expand_joint
from robots.errors import choices_message


@dataclass(frozen=True)
class TreeBody:
    """One elementary body.

    ``parent`` indexes :attr:`KinematicTree.bodies` (``-1`` = world / universe); ``placement_*`` is
    the joint placement in the parent body frame (rotation, translation in m); ``mass`` (kg),
    ``com`` (m, body frame) and ``inertia_com`` (kg m^2 about the com, body axes) are zero for
    virtual bodies; ``pin_joint`` is the Pinocchio joint this body belongs to.
    """

    parent: int
    placement_rotation: np.ndarray
    placement_translation: np.ndarray
    joint: ElementaryJoint
    mass: float
    com: np.ndarray
    inertia_com: np.ndarray
    pin_joint: int

    @property
    def is_massless(self) -> bool:
        return self.mass == 0.0 and not np.any(self.inertia_com)


@dataclass(frozen=True)
class FrameInfo:
    """A Pinocchio frame: the body it is fixed to and its placement in that body (rotation, m)."""

    name: str
    body: int
    rotation: np.ndarray
    translation: np.ndarray


@dataclass(frozen=True)
class KinematicTree:
    """Bodies in topological order, plus frames, gravity (m/s^2, world) and the model sizes."""

    bodies: tuple[TreeBody, ...]
    frames: dict[str, FrameInfo]
    joint_body: dict[int, int]
    gravity_linear: np.ndarray
    gravity_angular: np.ndarray
    nq: int
    nv: int
    total_mass: float

    @staticmethod
    def from_model(model: pin.Model) -> KinematicTree:
        """Read a Pinocchio model; raises :class:`ocp.OcpError` on an unsupported joint type."""
        bodies: list[TreeBody] = []
        joint_body: dict[int, int] = {}
        for joint_id in range(1, model.njoints):
            joint_model = model.joints[joint_id]
            elementary = expand_joint(joint_model, joint_model.idx_q, joint_model.idx_v)
            parent_id = model.parents[joint_id]
            parent = joint_body[parent_id] if parent_id > 0 else -1
            inertia = model.inertias[joint_id]
            for k, (placement, joint) in enumerate(elementary):
                if k == 0:
                    placement = model.jointPlacements[joint_id] * placement
                last = k == len(elementary) - 1
                bodies.append(
                    TreeBody(
                        parent=parent,
                        placement_rotation=np.array(placement.rotation),
                        placement_translation=np.array(placement.translation),
                        joint=joint,
                        mass=float(inertia.mass) if last else 0.0,
                        com=np.array(inertia.lever) if last else np.zeros(3),
                        inertia_com=np.array(inertia.inertia) if last else np.zeros((3, 3)),
                        pin_joint=joint_id,
                    )
                )
                parent = len(bodies) - 1
            joint_body[joint_id] = len(bodies) - 1
        frames: dict[str, FrameInfo] = {}
        for frame in model.frames:
            if frame.name in frames:
                continue  # pin.Model.getFrameId returns the first frame of a name
            body = joint_body[frame.parentJoint] if frame.parentJoint > 0 else -1
            frames[frame.name] = FrameInfo(
                frame.name, body, np.array(frame.placement.rotation), np.array(frame.placement.translation)
            )
        total = float(sum(model.inertias[i].mass for i in range(1, model.njoints)))
        return KinematicTree(
            bodies=tuple(bodies),
            frames=frames,
            joint_body=joint_body,
            gravity_linear=np.array(model.gravity.linear),
            gravity_angular=np.array(model.gravity.angular),
            nq=model.nq,
            nv=model.nv,
            total_mass=total,
        )

    def frame(self, name: str) -> FrameInfo:
        """The frame called ``name``; the error lists the valid names."""
        try:
            return self.frames[name]
        except KeyError:
            raise OcpError(choices_message("frame", name, self.frames)) from None

    def ancestors(self, body: int) -> list[int]:
        """``body`` and every body on its path to the world, leaf first."""
        chain = []
        while body >= 0:
            chain.append(body)
            body = self.bodies[body].parent
        return chain
