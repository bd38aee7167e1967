"""The whole robot as one rigid body: its composite (locked) inertia at a configuration.

What a single-rigid-body model of a legged robot needs (the trunk with the legs' mass lumped in,
:mod:`wbc.mpc.model`): the total mass, where the centre of mass sits in the trunk frame, and the
rotational inertia of every body about that centre, expressed in the trunk's axes. All of it comes
from the Pinocchio model (never hand-typed): each body's spatial inertia moved to the world and summed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.robot import Robot


@dataclass(frozen=True)
class CompositeInertia:
    """The robot locked at one configuration, as one rigid body."""

    mass_kg: float
    #: centre of mass in the trunk frame (m)
    com_in_trunk_m: np.ndarray
    #: rotational inertia about the centre of mass, in the trunk frame's axes (3 x 3, kg m^2)
    inertia_in_trunk_kg_m2: np.ndarray
    #: the same about the centre of mass in the world's axes at that configuration (3 x 3, kg m^2)
    inertia_in_world_kg_m2: np.ndarray
    #: centre of mass in the world at that configuration (m)
    com_in_world_m: np.ndarray


def composite_inertia(robot: Robot, q: np.ndarray | None = None) -> CompositeInertia:
    """The composite inertia of every body of ``robot`` at ``q`` (default: the standing pose)."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    q = robot.q_standing if q is None else np.asarray(q, dtype=float)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    total = pin.Inertia.Zero()
    for j in range(1, model.njoints):
        total += data.oMi[j].act(model.inertias[j])
    trunk = data.oMf[model.getFrameId(robot.trunk_frame, pin.FrameType.BODY)]
    R, p = trunk.rotation, trunk.translation
    com = np.array(total.lever)
    inertia_world = np.array(total.inertia)
    return CompositeInertia(
        mass_kg=float(total.mass),
        com_in_trunk_m=R.T @ (com - p),
        inertia_in_trunk_kg_m2=R.T @ inertia_world @ R,
        inertia_in_world_kg_m2=inertia_world,
        com_in_world_m=com,
    )
