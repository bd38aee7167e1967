"""The one parameter source of the pantograph quadruped.

Every number of the URDF, the MJCF and the hydraulics comes from here; ``generate.py`` writes the
description files from these dataclasses and a test checks that regenerating changes nothing.
The reasons for the numbers are in ``README.md`` beside this file.

Geometry (per leg, sagittal plane of the trunk): hip pivot O on the trunk, thigh O->K and shank K->F
as a serial hip-pitch + knee-pitch chain. The pantograph's parallelogram makes O, the input point A
and the foot F collinear with F - O = n (A - O): the two cylinders move A along the trunk x axis
(horizontal unit) and along -z (vertical unit), so their strokes are s = (p_F - p_O) / n in the
trunk frame (x component, and minus the z component).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from robots.description import LEG_ORDER
from robots.hydraulics import CylinderSpec

LEGS = LEG_ORDER


@dataclass(frozen=True)
class TrunkParams:
    mass_kg: float = 69.0
    size_m: tuple[float, float, float] = (0.95, 0.40, 0.20)
    inertia_kg_m2: tuple[float, float, float] = (1.2, 6.0, 6.2)  # Ixx, Iyy, Izz about the trunk centre


@dataclass(frozen=True)
class LegParams:
    thigh_length_m: float = 0.35
    shank_length_m: float = 0.35
    thigh_mass_kg: float = 0.9
    shank_mass_kg: float = 0.6  # shank + foot, with the parallelogram's short links lumped in
    thigh_com_from_hip_m: float = 0.175
    shank_com_from_knee_m: float = 0.20  # foot mass pulls the shank's CoM toward the foot
    link_radius_m: float = 0.02  # for the (small) axial inertia of the links
    magnification: float = 3.0  # n: F - O = n (A - O)
    foot_radius_m: float = 0.025
    friction: float = 0.8
    rest_length_m: float = 0.60  # hip-to-foot-centre length of the template leg
    max_length_m: float = 0.68
    hip_range_rad: tuple[float, float] = (-1.2, 2.2)
    knee_range_rad: tuple[float, float] = (-2.8, -0.1)  # knee bent backward: q_knee < 0


@dataclass(frozen=True)
class PantographParams:
    trunk: TrunkParams = field(default_factory=TrunkParams)
    leg: LegParams = field(default_factory=LegParams)
    hip_x_m: float = 0.35
    hip_y_m: float = 0.20
    hip_z_m: float = 0.0
    cylinder: CylinderSpec = field(default_factory=CylinderSpec)
    #: nominal standing hip-to-foot-centre length (mid vertical stroke is 0.53 m)
    standing_leg_length_m: float = 0.58
    #: MuJoCo physics step and contact settings (stable at 0.5 ms)
    timestep_s: float = 0.0005
    contact_solref: tuple[float, float] = (0.004, 1.0)
    contact_solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)

    def hip_position(self, leg: str) -> tuple[float, float, float]:
        """Hip pivot O of ``leg`` in the trunk frame (m)."""
        sx = 1.0 if leg[0] == "F" else -1.0
        sy = 1.0 if leg[1] == "L" else -1.0
        return (sx * self.hip_x_m, sy * self.hip_y_m, self.hip_z_m)

    @property
    def total_mass_kg(self) -> float:
        return self.trunk.mass_kg + 4 * (self.leg.thigh_mass_kg + self.leg.shank_mass_kg)

    def leg_joint_angles(self, length_m: float, angle_rad: float = 0.0) -> tuple[float, float]:
        """(hip, knee) angles that put the foot at hip-to-foot length ``length_m`` with the leg axis
        rotated by ``angle_rad`` about +y from straight down (knee bent backward)."""
        l1, l2 = self.leg.thigh_length_m, self.leg.shank_length_m
        c = (length_m**2 - l1**2 - l2**2) / (2 * l1 * l2)
        if not -1.0 < c < 1.0:
            raise ValueError(f"leg length {length_m} m outside ({abs(l1 - l2)}, {l1 + l2}) m")
        knee = -math.acos(c)
        # angle of the hip->foot line relative to the thigh
        offset = math.atan2(l2 * math.sin(knee), l1 + l2 * math.cos(knee))
        return angle_rad - offset, knee


PARAMS = PantographParams()
