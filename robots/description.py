"""What the loader needs to know about a robot: a URDF plus this small description.

Adding a robot is writing one :class:`RobotDescription` and passing it to
:func:`robots.registry.register` -- see ``robots/solo12.py`` for a robot from example-robot-data
(MuJoCo model built from the URDF) and ``robots/pantograph/description.py`` for one with its own
MJCF scene and hydraulic cylinders.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from robots.actuation import Actuation

#: the legs (front/hind, left/right) in the order of every per-foot array: feet, hips, forces, contacts
LEG_ORDER = ("FL", "FR", "HL", "HR")


@dataclass(frozen=True)
class RobotDescription:
    name: str
    summary: str
    #: locates the URDF (Pinocchio; also the MuJoCo model when ``mjcf_scene`` is None)
    urdf: Callable[[], Path]
    #: the trunk: URDF root link (Pinocchio frame and MuJoCo body of the same name)
    trunk: str
    #: foot frames in the order FL, FR, HL, HR (foot-sphere centres); MuJoCo sites of the same names
    feet: tuple[str, str, str, str]
    #: hip frames (leg pivots on the trunk), same order; MuJoCo sites of the same names
    hips: tuple[str, str, str, str]
    foot_radius_m: float
    #: hip-to-foot-centre length of the template leg
    leg_rest_length_m: float
    #: model -> {joint name: angle (rad)} of the standing pose (the loader puts the feet on the floor)
    standing_joints: Callable[[object], dict[str, float]]
    #: model -> actuation (a ``robots.actuation.Actuation``: JointTorqueActuation or CylinderActuation)
    actuation: Callable[[object], Actuation]
    #: MJCF scene with floor (robot body tree with a free joint on the trunk); None: built from the URDF
    mjcf_scene: Callable[[], Path] | None = None
    #: for MJCF built from the URDF: trunk collision box (full sizes, m)
    trunk_box_m: tuple[float, float, float] = (0.3, 0.2, 0.08)
    friction: float = 0.8
    timestep_s: float = 0.0005
    contact_solref: tuple[float, float] = (0.004, 1.0)
    #: actuator naming for MuJoCo built from the URDF: one motor per actuated joint
    mj_motor_ctrl_limit: float | None = None
