"""``robots.load(name, root)``: Pinocchio model from the URDF, MuJoCo model from the MJCF scene (or
from the URDF), actuation, standing pose, and the state map between the two engines."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from robots import roots
from robots.conventions import StateMap
from robots.description import RobotDescription
from robots.errors import RobotError
from robots.registry import get
from robots.robot import Robot
from robots.urdf import read_urdf


def load(name: str, root: str = "planar") -> Robot:
    """Load robot ``name`` with ``root`` "planar" or "free". ``name`` is a registered robot (see
    :func:`robots.available`), one registered by another package under the entry-point group
    ``cursorial.robots``, or the path of a robot description file (``.toml``,
    :mod:`robots.description_file`)."""
    kind = roots.get(root)
    desc = get(name)

    model = pin_model_for(desc, root)
    actuation = desc.actuation(model)
    mj_model = compile_spec(mj_spec_for(desc, root, actuation), desc)
    state_map = StateMap(model, mj_model, kind)
    _check_actuators(desc, actuation, mj_model)
    robot = Robot(
        description=desc,
        root=root,
        model=model,
        mj_model=mj_model,
        state_map=state_map,
        actuation=actuation,
        q_standing=np.zeros(model.nq),
        data=model.createData(),
    )
    robot.q_standing = standing_configuration(robot)
    return robot


def pin_model_for(desc: RobotDescription, root: str):
    """Pinocchio model of ``desc`` with the root joint of ``root``: the URDF (inertias repaired,
    :mod:`robots.urdf`), the foot-centre frames the description adds, every named frame checked."""
    model = pin_model(desc.urdf(), root)
    _add_foot_frames(model, desc)
    check_frames(desc, model)
    return model


def _add_foot_frames(model, desc: RobotDescription) -> None:
    """A body frame per foot whose sphere centre is offset from its link (``foot_links``)."""
    import pinocchio as pin

    if desc.foot_links is None:
        return
    for foot, link, offset in zip(desc.feet, desc.foot_links, desc.foot_offsets_m, strict=True):
        if foot == link:
            continue
        if not model.existFrame(link, pin.FrameType.BODY):
            raise RobotError(f"robot {desc.name!r}: foot link {link!r} is not a link of {desc.urdf()}")
        if model.existFrame(foot):
            raise RobotError(f"robot {desc.name!r}: foot-centre frame {foot!r} clashes with a frame of the URDF")
        parent = model.getFrameId(link, pin.FrameType.BODY)
        frame = model.frames[parent]
        placement = frame.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
        model.addBodyFrame(foot, frame.parentJoint, placement, parent)


#: the Pinocchio frame type each name of a description must have, by description field
FRAME_TYPES = {"trunk": "BODY", "feet": "BODY", "hips": "JOINT"}


def check_frames(desc: RobotDescription, model) -> None:
    """Every frame the description names exists with its type (trunk and feet: links; hips:
    joints), one line naming the field otherwise; a name that the URDF gives to a link and a joint
    is one line too if the two frames differ where the stack uses them (the symbolic model finds
    frames by name)."""
    import pinocchio as pin

    named = {"trunk": (desc.trunk,), "feet": desc.feet, "hips": desc.hips}
    for field_name, names in named.items():
        ftype = getattr(pin.FrameType, FRAME_TYPES[field_name])
        what = "link" if FRAME_TYPES[field_name] == "BODY" else "joint"
        for name in names:
            if not model.existFrame(name, ftype):
                other = " (a frame of that name exists, not a " + what + ")" if model.existFrame(name) else ""
                raise RobotError(
                    f"robot {desc.name!r}: {field_name} names {name!r}, not a {what} of {desc.urdf()}{other}"
                )
    _check_name_clashes(desc, model, named)


def _check_name_clashes(desc: RobotDescription, model, named: dict[str, tuple[str, ...]]) -> None:
    import pinocchio as pin

    counts: dict[str, list[int]] = {}
    for i, frame in enumerate(model.frames):
        counts.setdefault(frame.name, []).append(i)
    clashes = [(f, n) for f, names in named.items() for n in names if len(counts.get(n, ())) > 1]
    if not clashes:
        return
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(2):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-1.0, 1.0, model.nv))
        pin.framesForwardKinematics(model, data, q)
        for field_name, name in clashes:
            ids = counts[name]
            typed = model.getFrameId(name, getattr(pin.FrameType, FRAME_TYPES[field_name]))
            for i in ids:
                # hips are points (translation); the trunk and feet are used with their axes too
                a, b = data.oMf[i], data.oMf[typed]
                far = np.linalg.norm(a.translation - b.translation) > 1e-9
                if field_name != "hips":
                    far = far or np.linalg.norm(a.rotation - b.rotation) > 1e-9
                if far:
                    raise RobotError(
                        f"robot {desc.name!r}: {field_name} name {name!r} is both a link and a joint of "
                        f"{desc.urdf()} at different places; rename one of them in the URDF"
                    )


def _check_file(path: Path) -> Path:
    if not Path(path).is_file():
        raise RobotError(f"robot description file not found: {path}")
    return Path(path)


def pin_model(urdf: Path, root: str):
    """Pinocchio model of ``urdf`` (inertias repaired, :func:`robots.urdf.read_urdf`) with the
    root joint of ``root`` (:mod:`robots.roots`)."""
    import pinocchio as pin

    joint = roots.get(root).pinocchio_joint()
    text = read_urdf(urdf)
    try:
        return pin.buildModelFromXML(text.text, joint)
    except (ValueError, RuntimeError) as exc:
        raise RobotError(f"{urdf}: malformed URDF ({str(exc).splitlines()[0] if str(exc) else exc})") from None


def mj_model_for(desc: RobotDescription, root: str):
    """Compiled MuJoCo model (scene with floor) with the requested root joints."""
    return compile_spec(mj_spec_for(desc, root), desc)


def compile_spec(spec, desc: RobotDescription):
    """Compile a scene spec of ``desc`` (:func:`mj_spec_for`, possibly edited: terrain, payloads)."""
    import mujoco

    try:
        return spec.compile()
    except (ValueError, mujoco.FatalError) as exc:
        source = desc.mjcf_scene() if desc.mjcf_scene is not None else desc.urdf()
        raise RobotError(f"{source}: MuJoCo cannot compile the model ({exc})") from None


def mj_spec_for(desc: RobotDescription, root: str, actuation=None):
    """The MuJoCo scene of ``desc`` as an editable ``mujoco.MjSpec`` (not compiled), root joints set:
    what :func:`mj_model_for` compiles, and what the harness edits for a plant that differs from the
    controller's model (terrain, payloads). A scene built from the URDF has one motor per joint of
    ``actuation`` (built from the description when None) with that joint's torque limits."""
    import mujoco

    if desc.mjcf_scene is not None:
        path = _check_file(desc.mjcf_scene())
        _check_mjcf_tree(path)
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except (ET.ParseError, ValueError, mujoco.FatalError) as exc:
            raise RobotError(f"{path}: malformed MJCF ({exc})") from None
    else:
        if actuation is None:
            actuation = desc.actuation(pin_model_for(desc, root))
        spec = _spec_from_urdf(desc, desc.urdf(), actuation)
    _set_root(spec, desc.trunk, root)
    return spec


def _check_mjcf_tree(path: Path) -> None:
    """Parse an MJCF file and every file it includes, so that an error names the file at fault."""
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise RobotError(f"{path}: malformed MJCF ({exc})") from None
    for inc in tree.getroot().iter("include"):
        child = path.parent / inc.get("file", "")
        if not child.is_file():
            raise RobotError(f"{path}: included file not found: {child}")
        _check_mjcf_tree(child)


def _set_root(spec, trunk: str, root: str) -> None:
    kind = roots.get(root)
    body = spec.body(trunk)
    if body is None:
        raise RobotError(f"MuJoCo model has no trunk body {trunk!r}")
    for joint in list(body.joints):
        spec.delete(joint)
    # root coordinates are absolute: the trunk body sits at the world origin when they are zero
    body.pos = [0.0, 0.0, 0.0]
    body.quat = [1.0, 0.0, 0.0, 0.0]
    for key in list(spec.keys):  # keyframes are for the file's own root; rebuilt by the loader's user
        spec.delete(key)
    kind.add_mujoco_joints(body)


def _spec_from_urdf(desc: RobotDescription, urdf: Path, actuation):
    """MuJoCo spec from a URDF (inertias repaired as for Pinocchio, :mod:`robots.urdf`): meshes
    dropped, Pinocchio's inertias kept, foot spheres, a trunk box, hip and foot sites, one motor per
    joint of ``actuation`` in its order and with its limits, floor and light."""
    import mujoco

    robot_el = ET.fromstring(read_urdf(urdf).text)
    for link in robot_el.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    mj = ET.SubElement(robot_el, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        fusestatic="false",
        inertiafromgeom="false",
        balanceinertia="false",
        discardvisual="true",
        strippath="true",
    )
    try:
        spec = mujoco.MjSpec.from_string(ET.tostring(robot_el, encoding="unicode"))
    except (ValueError, mujoco.FatalError) as exc:
        raise RobotError(f"{urdf}: MuJoCo cannot read the URDF ({exc})") from None
    spec.option.timestep = desc.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    trunk = spec.body(desc.trunk)
    if trunk is None:
        raise RobotError(f"{urdf}: no link {desc.trunk!r}")
    trunk.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.5 * s for s in desc.trunk_box_m], rgba=[0.7, 0.45, 0.2, 1])
    links = desc.feet if desc.foot_links is None else desc.foot_links
    offsets = desc.foot_offsets_m or ((0.0, 0.0, 0.0),) * len(desc.feet)
    for name, link, offset in zip(desc.feet, links, offsets, strict=True):
        body = spec.body(link)
        if body is None:
            raise RobotError(f"{urdf}: no foot link {link!r}")
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[desc.foot_radius_m, 0, 0],
            pos=list(offset),
            friction=[desc.friction, 0.005, 0.0001],
            condim=3,
            solref=list(desc.contact_solref),
            rgba=[0.1, 0.1, 0.1, 1],
        )
        body.add_site(name=name, pos=list(offset), size=[0.005, 0, 0])
    for name in desc.hips:
        joint = spec.joint(name)
        if joint is None:
            raise RobotError(f"{urdf}: no hip joint {name!r}")
        joint.parent.add_site(name=name, pos=list(joint.pos), size=[0.005, 0, 0])
    # motors in the actuation's order (checked against it in the loader), each with its joint's limits
    lim = actuation.limits
    for name, lo, hi in zip(actuation.names, lim.force_min, lim.force_max, strict=True):
        if spec.joint(name) is None:
            raise RobotError(f"{urdf}: actuated joint {name!r} is not a joint MuJoCo reads from the URDF")
        spec.add_actuator(
            name=name,
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrlrange=[float(lo), float(hi)],
            ctrllimited=True,
        )
    world = spec.worldbody
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        friction=[desc.friction, 0.005, 0.0001],
        solref=list(desc.contact_solref),
    )
    world.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    return spec


def _check_actuators(desc: RobotDescription, actuation, mj_model) -> None:
    names = tuple(mj_model.actuator(i).name for i in range(mj_model.nu))
    if names != tuple(actuation.names):
        raise RobotError(
            f"robot {desc.name!r}: MuJoCo actuators {names} differ from the description's {tuple(actuation.names)}"
        )


def standing_configuration(robot: Robot) -> np.ndarray:
    """Standing pose: the description's joint angles, trunk level, feet resting on the floor."""
    import pinocchio as pin

    model = robot.model
    q = pin.neutral(model)
    for name, value in robot.description.standing_joints(model).items():
        if not model.existJointName(name):
            raise RobotError(f"robot {robot.name!r}: the standing pose names joint {name!r}, not in the model")
        q[model.idx_qs[model.getJointId(name)]] = value
    feet = robot.foot_positions(q)
    lift = robot.foot_radius_m - feet[:, 2].min()
    q[robot.root_kind.height_index] += lift
    return q
