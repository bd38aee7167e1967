"""What the QP is asked to do at one tick: contact state, reference forces, trunk and swing targets.

Both reference sources (template controllers, OCP gait files) produce a :class:`WbcReference`;
the QP does not know which one it came from. World frame, SI units, feet in the order FL, FR, HL, HR.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class WbcReference:
    #: which feet are in stance (bool, 4)
    contact: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))
    #: reference ground-reaction forces on the feet, world frame (4 x 3, N)
    forces_n: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    #: trunk position (m), orientation as a rotation matrix, velocities [lin; ang] world (m/s, rad/s)
    trunk_position_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    trunk_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    trunk_velocity: np.ndarray = field(default_factory=lambda: np.zeros(6))
    #: feed-forward trunk acceleration [lin; ang] world (m/s^2, rad/s^2)
    trunk_acceleration: np.ndarray = field(default_factory=lambda: np.zeros(6))
    #: swing-foot targets, world (4 x 3): position (m), velocity (m/s), acceleration (m/s^2)
    feet_position_m: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    feet_velocity: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    feet_acceleration: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    #: joint posture target (joint angles below the root, rad); None keeps the posture task off
    joint_positions: np.ndarray | None = None
    #: joint velocity and acceleration feed-forward of the posture task (rad/s, rad/s^2); None: zero
    joint_velocities: np.ndarray | None = None
    joint_accelerations: np.ndarray | None = None
    #: scales the trunk task this tick (0: off, e.g. in flight, where the trunk can only be steered
    #: by swinging the legs away from their plan)
    trunk_weight_scale: float = 1.0
    #: per-joint scale of the posture task's weight this tick (None: 1 for every joint)
    joint_weight_scale: np.ndarray | None = None
    #: yaw of the frame whose axes the trunk task's gains and weights are per (rad, about the world's
    #: z; the heading frame of a steered run, :mod:`wbc.sources.heading`; 0: the world's axes)
    trunk_heading_rad: float = 0.0

    def copy(self) -> WbcReference:
        return WbcReference(
            contact=self.contact.copy(),
            forces_n=self.forces_n.copy(),
            trunk_position_m=self.trunk_position_m.copy(),
            trunk_rotation=self.trunk_rotation.copy(),
            trunk_velocity=self.trunk_velocity.copy(),
            trunk_acceleration=self.trunk_acceleration.copy(),
            feet_position_m=self.feet_position_m.copy(),
            feet_velocity=self.feet_velocity.copy(),
            feet_acceleration=self.feet_acceleration.copy(),
            joint_positions=None if self.joint_positions is None else self.joint_positions.copy(),
            joint_velocities=None if self.joint_velocities is None else self.joint_velocities.copy(),
            joint_accelerations=None if self.joint_accelerations is None else self.joint_accelerations.copy(),
            trunk_weight_scale=self.trunk_weight_scale,
            joint_weight_scale=None if self.joint_weight_scale is None else self.joint_weight_scale.copy(),
            trunk_heading_rad=self.trunk_heading_rad,
        )
