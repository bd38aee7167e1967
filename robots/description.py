"""What the loader needs to know about a robot: a URDF plus this small description.

Adding a robot without code is writing a description file (TOML, :mod:`robots.description_file`;
``cursorial robots describe`` writes one from a URDF). In code it is writing one
:class:`RobotDescription` and passing it to :func:`robots.registry.register` (or publishing it under
the entry-point group ``cursorial.robots``) -- see ``robots/solo12.py`` for a robot from
example-robot-data (MuJoCo model built from the URDF) and ``robots/pantograph/description.py`` for
one with its own MJCF scene and hydraulic cylinders.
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
    #: foot frames in the order FL, FR, HL, HR (foot-sphere centres; Pinocchio body frames: URDF links,
    #: or frames the loader adds on ``foot_links``); MuJoCo sites of the same names
    feet: tuple[str, str, str, str]
    #: hip joints (URDF joint names: the leg pivots on the trunk), same order; MuJoCo sites of the
    #: same names at the joints' origins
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
    #: the links the foot spheres sit on, when a sphere centre is not a link's origin: the loader adds
    #: a body frame ``feet[i]`` on ``foot_links[i]`` at ``foot_offsets_m[i]`` (both engines)
    foot_links: tuple[str, str, str, str] | None = None
    #: sphere centre in its foot link's frame (m), per foot; with ``foot_links``
    foot_offsets_m: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        from robots.errors import RobotError

        for field_name in ("feet", "hips"):
            if len(getattr(self, field_name)) != len(LEG_ORDER):
                raise RobotError(
                    f"robot {self.name!r}: {field_name} must name {len(LEG_ORDER)} frames "
                    f"({', '.join(LEG_ORDER)}), not {len(getattr(self, field_name))}"
                )
        if (self.foot_links is None) != (self.foot_offsets_m is None):
            raise RobotError(f"robot {self.name!r}: foot_links and foot_offsets_m go together")
        if self.foot_links is not None:
            if len(self.foot_links) != len(LEG_ORDER) or len(self.foot_offsets_m) != len(LEG_ORDER):
                raise RobotError(f"robot {self.name!r}: foot_links and foot_offsets_m need one entry per leg")
            for foot, link, off in zip(self.feet, self.foot_links, self.foot_offsets_m, strict=True):
                if foot == link and any(off):
                    raise RobotError(
                        f"robot {self.name!r}: foot {foot!r} is its own link but has an offset {tuple(off)}; "
                        "name the sphere-centre frame differently"
                    )
        if not (self.foot_radius_m > 0 and self.leg_rest_length_m > 0):
            raise RobotError(
                f"robot {self.name!r}: foot_radius_m ({self.foot_radius_m!r}) and leg_rest_length_m "
                f"({self.leg_rest_length_m!r}) must be positive lengths in m"
            )
