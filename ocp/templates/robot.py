"""Template parameters from a loaded robot (so the orbit handed to the OCP describes that robot)."""

from __future__ import annotations

import numpy as np

from ocp import OcpError

from .params import BodyParams


def body_from_robot(robot) -> BodyParams:
    """Total mass and pitch inertia about the centre of mass of ``robot`` at ``robot.q_standing``.

    Uses ``robot.model`` (a ``pinocchio.Model``): the mass from ``computeTotalMass``, the inertia from
    the centroidal composite rigid-body inertia (``ccrba``), whose angular block is the whole robot's
    inertia about its centre of mass in world-aligned axes; its (y, y) entry is the pitch inertia.
    """
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    q = np.asarray(robot.q_standing, dtype=float)
    mass = float(pin.computeTotalMass(model))
    pin.centerOfMass(model, data, q)
    v = np.zeros(model.nv)
    pin.ccrba(model, data, q, v)
    iyy = float(data.Ig.inertia[1, 1])
    if not (mass > 0 and iyy > 0):
        raise OcpError(f"robot gives mass {mass!r} kg and pitch inertia {iyy!r} kg m^2; both must be positive")
    return BodyParams(mass_kg=mass, pitch_inertia_kg_m2=iyy)


def hips_from_robot(robot) -> dict[str, float]:
    """Hip x positions (m) relative to the centre of mass, in the trunk frame, keyed FL, FR, HL, HR."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    q = np.asarray(robot.q_standing, dtype=float)
    com = pin.centerOfMass(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    out = {}
    for name, frame in zip(("FL", "FR", "HL", "HR"), robot.hip_frames, strict=True):
        fid = model.getFrameId(frame)
        if fid >= model.nframes:
            raise OcpError(f"robot has no hip frame {frame!r}")
        out[name] = float(data.oMf[fid].translation[0] - com[0])
    return out


def template_for_robot(name: str, robot, preset: str = "tuned"):
    """Template ``name`` with the body, hip positions and leg rest length of ``robot``."""
    from .models import build, with_body

    model = build(name, preset)
    hips = hips_from_robot(robot)
    front = 0.5 * (hips["FL"] + hips["FR"])
    hind = 0.5 * (hips["HL"] + hips["HR"])
    hip_x = {}
    for leg in model.legs:
        if leg.hip_x_m > 0:
            hip_x[leg.name] = front
        elif leg.hip_x_m < 0:
            hip_x[leg.name] = hind
    return with_body(model, body_from_robot(robot), hip_x, float(robot.leg_rest_length_m))
