"""Registers the pantograph quadruped (hydraulic cylinders, its own URDF and MJCF scene)."""

from __future__ import annotations

from pathlib import Path

from robots.actuation import CylinderActuation
from robots.description import RobotDescription
from robots.hydraulics import CylinderUnit
from robots.pantograph.params import LEGS, PARAMS
from robots.registry import register

HERE = Path(__file__).resolve().parent

UNITS = tuple(
    CylinderUnit(name=f"{leg}_{unit}", leg=leg, unit=unit, hip_frame=f"{leg}_hip", foot_frame=f"{leg}_foot")
    for leg in LEGS
    for unit in ("h", "v")
)


def _standing(model) -> dict[str, float]:
    hip, knee = PARAMS.leg_joint_angles(PARAMS.standing_leg_length_m, 0.0)
    out = {}
    for leg in LEGS:
        out[f"{leg}_hip"] = hip
        out[f"{leg}_knee"] = knee
    return out


def _actuation(model) -> CylinderActuation:
    return CylinderActuation(model, UNITS, PARAMS.cylinder, PARAMS.leg.magnification, trunk_frame="trunk")


PANTOGRAPH = register(
    RobotDescription(
        name="pantograph",
        summary="75 kg hydraulic quadruped, pantograph legs (n=3), 2 cylinders per leg (the paper's robot)",
        urdf=lambda: HERE / "pantograph.urdf",
        mjcf_scene=lambda: HERE / "scene.xml",
        trunk="trunk",
        feet=tuple(f"{leg}_foot" for leg in LEGS),
        hips=tuple(f"{leg}_hip" for leg in LEGS),
        foot_radius_m=PARAMS.leg.foot_radius_m,
        leg_rest_length_m=PARAMS.leg.rest_length_m,
        standing_joints=_standing,
        actuation=_actuation,
        friction=PARAMS.leg.friction,
        timestep_s=PARAMS.timestep_s,
        contact_solref=PARAMS.contact_solref,
    )
)
