"""What a quadruped's URDF (and SRDF) say about it: the facts a description file needs, derived.

:func:`describe` reads a URDF as both engines read it (inertias repaired, :mod:`robots.urdf`) and
finds:

* the trunk: the URDF's root link;
* the four legs: the subtrees of moving joints that start on the trunk (two joints or more);
* each leg's foot: the link at the end of its longest chain of moving joints (ties: the one
  farthest from the trunk), with its collision sphere's radius and centre when it has one;
* each leg's hip: its first joint whose axis is the trunk's lateral (y) axis (the pitch joint the
  template leg pivots on);
* their order FL, FR, HL, HR from the hips' positions in the trunk frame (x > 0 front, y > 0 left);
* the standing pose: of the SRDF's group states that set every leg joint, the one whose feet are
  closest under their hips; without an SRDF, a crouch with the feet under the hips at 3/4 of the
  straight legs' length;
* the leg rest length: the mean hip-to-foot-centre distance in the standing pose;
* per-joint limits: the URDF's effort and velocity.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robots.description import LEG_ORDER
from robots.errors import RobotError
from robots.urdf import read_urdf

#: a joint limit at or above these is a placeholder of the URDF, not the robot's (N m, rad/s)
PLACEHOLDER_EFFORT_N_M = 1000.0
PLACEHOLDER_VELOCITY_RAD_S = 1000.0
#: foot radius when the foot link has no collision sphere, relative to the leg rest length
DEFAULT_FOOT_RADIUS_PER_LEG = 1.0 / 15.0
#: crouch depth without an SRDF, relative to the straight legs' hip-to-foot length
CROUCH_DEPTH = 0.75


@dataclass(frozen=True)
class JointLimit:
    torque_n_m: float
    velocity_rad_s: float
    #: where the numbers come from (what the description file's comment says)
    note: str = ""


@dataclass(frozen=True)
class Leg:
    foot_link: str
    #: sphere centre in the foot link's frame (m)
    foot_offset_m: tuple[float, float, float]
    hip: str
    joints: tuple[str, ...]


@dataclass(frozen=True)
class Described:
    """Everything :func:`describe` derives; :mod:`robots.description_file` writes it."""

    name: str
    summary: str
    urdf: Path
    srdf: Path | None
    trunk: str
    mass_kg: float
    #: legs by LEG_ORDER name (FL, FR, HL, HR)
    legs: dict[str, Leg]
    foot_radius_m: float
    foot_radius_note: str
    leg_rest_length_m: float
    standing_state: str | None
    standing_note: str
    standing_joints: dict[str, float]
    trunk_box_m: tuple[float, float, float]
    trunk_box_note: str
    limits: dict[str, JointLimit] = field(default_factory=dict)
    #: what replaced the URDF's placeholder limits (the describe command's options), for the file's comment
    limits_note: str = ""


def describe(
    urdf: Path,
    srdf: Path | None = None,
    name: str | None = None,
    pose: str | None = None,
    placeholder_torque_n_m: float | None = None,
    placeholder_velocity_rad_s: float | None = None,
) -> Described:
    """Derive a quadruped's description from ``urdf`` (and ``srdf``; ``pose`` picks its group state).
    ``placeholder_torque_n_m`` / ``placeholder_velocity_rad_s`` replace the URDF's limits that look
    like placeholders (missing, or 1000 and more), when the user knows the real ones."""
    import pinocchio as pin

    text = read_urdf(urdf)
    try:
        model = pin.buildModelFromXML(text.text, pin.JointModelFreeFlyer())
    except (ValueError, RuntimeError) as exc:
        raise RobotError(f"{urdf}: malformed URDF ({str(exc).splitlines()[0] if str(exc) else exc})") from None
    data = model.createData()
    q0 = pin.neutral(model)
    pin.computeJointJacobians(model, data, q0)
    pin.framesForwardKinematics(model, data, q0)
    links = {link.get("name"): link for link in text.root.findall("link")}
    children = {j.find("parent").get("link") for j in text.root.findall("joint") if j.find("parent") is not None}
    child_links = {j.find("child").get("link") for j in text.root.findall("joint") if j.find("child") is not None}
    roots = [n for n in links if n not in child_links]
    if len(roots) != 1:
        raise RobotError(f"{urdf}: a robot has one root link (the trunk), this URDF has {roots}")
    trunk = roots[0]

    legs = _find_legs(model, data, urdf, links, children)
    standing_joints, state, standing_note = _standing(model, data, legs, srdf, pose, urdf)
    q = q0.copy()
    for jname, value in standing_joints.items():
        q[model.idx_qs[model.getJointId(jname)]] = value
    pin.framesForwardKinematics(model, data, q)
    lengths = []
    for leg in legs.values():
        foot = data.oMf[model.getFrameId(leg.foot_link, pin.FrameType.BODY)].act(np.array(leg.foot_offset_m))
        hip = data.oMf[model.getFrameId(leg.hip, pin.FrameType.JOINT)].translation
        lengths.append(float(np.linalg.norm(foot - hip)))
    rest = float(np.mean(lengths))

    radii = [_sphere(links[leg.foot_link])[0] for leg in legs.values()]
    if all(r is not None for r in radii):
        radius, radius_note = float(max(radii)), "the foot links' collision spheres"
    else:
        radius = round(DEFAULT_FOOT_RADIUS_PER_LEG * rest, 4)
        radius_note = f"no collision sphere on the feet: {DEFAULT_FOOT_RADIUS_PER_LEG:.3g} of the leg rest length"
    box, box_note = _trunk_box(model, data, links[trunk], legs)
    limits = _limits(text.root, legs, placeholder_torque_n_m, placeholder_velocity_rad_s)
    mass = float(pin.computeTotalMass(model))
    name = name or Path(urdf).stem
    n_joints = sum(len(leg.joints) for leg in legs.values())
    return Described(
        name=name,
        summary=f"{mass:.1f} kg quadruped from {Path(urdf).name}, {n_joints} torque-controlled joints",
        urdf=Path(urdf),
        srdf=None if srdf is None else Path(srdf),
        trunk=trunk,
        mass_kg=mass,
        legs=legs,
        foot_radius_m=radius,
        foot_radius_note=radius_note,
        leg_rest_length_m=round(rest, 4),
        standing_state=state,
        standing_note=standing_note,
        standing_joints=standing_joints,
        trunk_box_m=box,
        trunk_box_note=box_note,
        limits=limits,
        limits_note=", ".join(
            f"{what} {value:g} for the URDF's placeholders"
            for what, value in (("torque", placeholder_torque_n_m), ("velocity", placeholder_velocity_rad_s))
            if value is not None
        ),
    )


def _find_legs(model, data, urdf, links, children) -> dict[str, Leg]:
    import pinocchio as pin

    # pinocchio joint 1 is the free flyer on the trunk; a leg starts at a joint whose parent it is
    starts = [j for j in range(2, model.njoints) if model.parents[j] == 1]
    subtrees = {j: [k for k in range(2, model.njoints) if j in model.supports[k]] for j in starts}
    legs_found = [j for j in starts if len(subtrees[j]) >= 2]
    if len(legs_found) != len(LEG_ORDER):
        names = [model.names[j] for j in legs_found]
        raise RobotError(
            f"{urdf}: found {len(legs_found)} legs (chains of two or more joints on the trunk: {names}), "
            f"a quadruped has {len(LEG_ORDER)}"
        )
    legs = {}
    for start in legs_found:
        joints = set(subtrees[start])
        # foot: a leaf link on the deepest joint of the leg, the farthest from the leg's first joint
        leaves = [
            i
            for i, f in enumerate(model.frames)
            if f.type == pin.FrameType.BODY and f.parentJoint in joints and f.name not in children
        ]
        if not leaves:
            raise RobotError(f"{urdf}: the leg of joint {model.names[start]!r} ends in no link")
        origin = data.oMi[start].translation

        def depth(i, origin=origin):
            f = model.frames[i]
            return (len(model.supports[f.parentJoint]), np.linalg.norm(data.oMf[i].translation - origin))

        foot = model.frames[max(leaves, key=depth)]
        chain = [j for j in model.supports[foot.parentJoint] if j in joints]
        hip = None
        for j in chain:
            axis = pin.getJointJacobian(model, data, j, pin.WORLD)[3:, model.idx_vs[j]]
            if abs(axis[1]) > 0.9 * np.linalg.norm(axis) > 0:
                hip = j
                break
        if hip is None:
            raise RobotError(
                f"{urdf}: the leg of joint {model.names[start]!r} has no joint about the trunk's lateral (y) axis "
                "to be its hip; name one in the description file"
            )
        radius, centre = _sphere(links[foot.name])
        legs[model.names[start]] = (
            data.oMi[hip].translation.copy(),
            Leg(
                foot_link=foot.name,
                foot_offset_m=tuple(float(c) for c in centre) if radius is not None else (0.0, 0.0, 0.0),
                hip=model.names[hip],
                joints=tuple(model.names[j] for j in sorted(joints)),
            ),
        )
    named = {}
    for position, leg in legs.values():
        key = ("F" if position[0] > 0 else "H") + ("L" if position[1] > 0 else "R")
        if key in named:
            raise RobotError(
                f"{urdf}: two legs' hips sit on the {key} corner of the trunk ({named[key].hip}, {leg.hip}); "
                "name the legs in the description file"
            )
        named[key] = leg
    return {k: named[k] for k in LEG_ORDER}


def _sphere(link: ET.Element) -> tuple[float | None, tuple[float, float, float]]:
    """Radius and centre of the first collision sphere of ``link`` (None if it has none)."""
    for col in link.findall("collision"):
        geom = col.find("geometry")
        sphere = None if geom is None else geom.find("sphere")
        if sphere is not None:
            origin = col.find("origin")
            xyz = (0.0, 0.0, 0.0) if origin is None else tuple(float(v) for v in origin.get("xyz", "0 0 0").split())
            return float(sphere.get("radius")), xyz
    return None, (0.0, 0.0, 0.0)


def _read_states(srdf: Path) -> dict[str, dict[str, float]]:
    if not Path(srdf).is_file():
        raise RobotError(f"SRDF not found: {srdf}")
    try:
        root = ET.parse(srdf).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"{srdf}: malformed SRDF ({exc})") from None
    states = {}
    for gs in root.iter("group_state"):
        values = {}
        for j in gs.iter("joint"):
            try:
                values[j.get("name")] = float(j.get("value"))
            except (TypeError, ValueError):
                continue  # the root joint's 7 numbers
        states[gs.get("name")] = values
    return states


def srdf_state(srdf: Path, state: str, joints: tuple[str, ...]) -> dict[str, float]:
    """The angles ``state`` of ``srdf`` gives ``joints`` (one line naming what is missing)."""
    states = _read_states(srdf)
    if state not in states:
        raise RobotError(f"{srdf}: no group state {state!r}; valid choices: {', '.join(states) or 'none'}")
    missing = [j for j in joints if j not in states[state]]
    if missing:
        raise RobotError(f"{srdf}: group state {state!r} does not set joints {missing}")
    return {j: states[state][j] for j in joints}


def _under_hips(model, data, legs: dict[str, Leg], q) -> float:
    """Horizontal distance of the feet from under their hips (m, summed over the legs)."""
    import pinocchio as pin

    pin.framesForwardKinematics(model, data, q)
    total = 0.0
    for leg in legs.values():
        foot = data.oMf[model.getFrameId(leg.foot_link, pin.FrameType.BODY)].act(np.array(leg.foot_offset_m))
        hip = data.oMf[model.getFrameId(leg.hip, pin.FrameType.JOINT)].translation
        total += float(np.linalg.norm((foot - hip)[:2]))
    return total


def _standing(model, data, legs, srdf, pose, urdf) -> tuple[dict[str, float], str | None, str]:
    import pinocchio as pin

    joints = tuple(j for leg in legs.values() for j in leg.joints)
    if srdf is not None:
        states = _read_states(srdf)
        if pose is not None:
            return srdf_state(srdf, pose, joints), pose, f"the SRDF's group state {pose!r} (chosen)"
        usable = {n: s for n, s in states.items() if all(j in s for j in joints)}
        if usable:

            def offset(name):
                q = pin.neutral(model)
                for j in joints:
                    q[model.idx_qs[model.getJointId(j)]] = usable[name][j]
                return _under_hips(model, data, legs, q)

            best = min(usable, key=offset)
            note = f"the SRDF's group state {best!r}"
            if len(usable) > 1:
                note += f" (of {', '.join(usable)}: the one with the feet closest under the hips)"
            return {j: usable[best][j] for j in joints}, best, note
    elif pose is not None:
        raise RobotError(f"--pose {pose!r} needs an SRDF (--srdf)")
    return (
        _crouch(model, data, legs, joints),
        None,
        (f"a crouch: feet under the hips at {CROUCH_DEPTH:g} of the straight legs' length (no SRDF state); check it"),
    )


def _crouch(model, data, legs: dict[str, Leg], joints: tuple[str, ...]) -> dict[str, float]:
    """Joint angles putting every foot under its hip at CROUCH_DEPTH of the neutral leg length:
    damped least squares from the joints' nearest-to-zero values with each knee bent either way,
    keeping the solution with the most margin to the joint limits."""
    import pinocchio as pin

    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    q0 = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q0)
    result = {}
    for leg in legs.values():
        fid = model.getFrameId(leg.foot_link, pin.FrameType.BODY)
        hip = data.oMf[model.getFrameId(leg.hip, pin.FrameType.JOINT)].translation.copy()
        offset = np.array(leg.foot_offset_m)
        straight = np.linalg.norm(data.oMf[fid].act(offset) - hip)
        target = hip - np.array([0.0, 0.0, CROUCH_DEPTH * straight])
        ids = [model.getJointId(j) for j in leg.joints]
        qi = [model.idx_qs[j] for j in ids]
        vi = [model.idx_vs[j] for j in ids]
        best, best_score = None, -np.inf
        for sign in (-1.0, 1.0):
            q = q0.copy()
            q[qi] = np.clip(0.0, lo[qi], hi[qi])
            knees = [j for j in leg.joints[leg.joints.index(leg.hip) + 1 :]]
            for k in knees[:1]:
                i = model.idx_qs[model.getJointId(k)]
                q[i] = np.clip(sign * 0.6, lo[i], hi[i])
            for _ in range(100):
                pin.computeJointJacobians(model, data, q)
                pin.framesForwardKinematics(model, data, q)
                err = target - data.oMf[fid].act(offset)
                if np.linalg.norm(err) < 1e-10:
                    break
                jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
                point = data.oMf[fid].rotation @ offset
                jlin = jac[:3, vi] - np.cross(point, jac[3:, vi].T).T
                dq = jlin.T @ np.linalg.solve(jlin @ jlin.T + 1e-8 * np.eye(3), err)
                q[qi] = np.clip(q[qi] + dq, lo[qi], hi[qi])
            if np.linalg.norm(err) > 1e-6:
                continue
            span = np.where(np.isfinite(hi[qi] - lo[qi]), hi[qi] - lo[qi], 2 * np.pi)
            score = float(np.min(np.minimum(q[qi] - lo[qi], hi[qi] - q[qi]) / span))
            if score > best_score:
                best, best_score = q[qi].copy(), score
        if best is None:
            raise RobotError(
                f"the leg of {leg.hip!r} cannot put its foot under the hip at {CROUCH_DEPTH * straight:.3f} m; "
                "give the standing pose in the description file"
            )
        result.update({j: round(float(v), 6) for j, v in zip(leg.joints, best, strict=True)})
    return result


def _trunk_box(model, data, trunk_link: ET.Element, legs) -> tuple[tuple[float, float, float], str]:
    import pinocchio as pin

    boxes = []
    for col in trunk_link.findall("collision"):
        geom = col.find("geometry")
        box = None if geom is None else geom.find("box")
        if box is not None:
            boxes.append(tuple(float(v) for v in box.get("size").split()))
    boxes = [b for b in boxes if min(b) > 0.01]
    if boxes:
        return max(boxes, key=lambda b: b[0] * b[1] * b[2]), "the trunk link's collision box"
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    hips = np.array([data.oMf[model.getFrameId(leg.hip, pin.FrameType.JOINT)].translation for leg in legs.values()])
    length = float(np.ptp(hips[:, 0]))
    width = float(np.ptp(hips[:, 1]))
    return (round(1.2 * length, 3), round(width, 3), round(0.4 * width, 3)), "the hips' span (no collision box)"


def _limits(root: ET.Element, legs, torque: float | None, velocity: float | None) -> dict[str, JointLimit]:
    for value, what in ((torque, "torque limit (N m)"), (velocity, "velocity limit (rad/s)")):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise RobotError(f"placeholder {what} {value!r} must be a positive number")
    joints = {j.get("name"): j for j in root.findall("joint")}
    out = {}
    for leg in legs.values():
        for name in leg.joints:
            lim = joints[name].find("limit")
            effort = float(lim.get("effort", "0")) if lim is not None else 0.0
            speed = float(lim.get("velocity", "0")) if lim is not None else 0.0
            notes = []
            if not effort > 0 or effort >= PLACEHOLDER_EFFORT_N_M:
                if torque is None:
                    notes.append(f"URDF effort {effort:g} looks like a placeholder")
                else:
                    effort = float(torque)  # the user's number, said in the file's header comment
            if not speed > 0 or speed >= PLACEHOLDER_VELOCITY_RAD_S:
                if velocity is None:
                    notes.append(f"URDF velocity {speed:g} looks like a placeholder")
                else:
                    speed = float(velocity)
            out[name] = JointLimit(effort, speed, "; ".join(notes))
    return out
