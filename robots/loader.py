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


def load(name: str, root: str = "planar") -> Robot:
    """Load robot ``name`` (see :func:`robots.available`) with ``root`` "planar" or "free"."""
    kind = roots.get(root)
    desc = get(name)

    model = pin_model(desc.urdf(), root)
    mj_model = mj_model_for(desc, root)
    state_map = StateMap(model, mj_model, kind)
    actuation = desc.actuation(model)
    _check_actuators(desc, actuation, mj_model)
    for frame in (*desc.feet, *desc.hips, desc.trunk):
        if not model.existFrame(frame):
            raise RobotError(f"{desc.urdf()}: frame {frame!r} named by the description of {name!r} is missing")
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


def _check_file(path: Path) -> Path:
    if not Path(path).is_file():
        raise RobotError(f"robot description file not found: {path}")
    return Path(path)


def pin_model(urdf: Path, root: str):
    """Pinocchio model of ``urdf`` with the root joint of ``root`` (:mod:`robots.roots`)."""
    import pinocchio as pin

    joint = roots.get(root).pinocchio_joint()
    urdf = _check_file(urdf)
    try:
        ET.parse(urdf)
        return pin.buildModelFromUrdf(str(urdf), joint)
    except (ET.ParseError, ValueError, RuntimeError) as exc:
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


def mj_spec_for(desc: RobotDescription, root: str):
    """The MuJoCo scene of ``desc`` as an editable ``mujoco.MjSpec`` (not compiled), root joints set:
    what :func:`mj_model_for` compiles, and what the harness edits for a plant that differs from the
    controller's model (terrain, payloads)."""
    import mujoco

    if desc.mjcf_scene is not None:
        path = _check_file(desc.mjcf_scene())
        _check_mjcf_tree(path)
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except (ET.ParseError, ValueError, mujoco.FatalError) as exc:
            raise RobotError(f"{path}: malformed MJCF ({exc})") from None
    else:
        spec = _spec_from_urdf(desc, _check_file(desc.urdf()))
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


def _spec_from_urdf(desc: RobotDescription, urdf: Path):
    """MuJoCo spec from a URDF: meshes dropped, Pinocchio's inertias kept, foot spheres, a trunk box,
    hip and foot sites, one motor per actuated joint, floor and light."""
    import mujoco

    try:
        tree = ET.parse(urdf)
    except ET.ParseError as exc:
        raise RobotError(f"{urdf}: malformed URDF ({exc})") from None
    robot_el = tree.getroot()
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
    for name in desc.feet:
        body = spec.body(name)
        if body is None:
            raise RobotError(f"{urdf}: no foot link {name!r}")
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[desc.foot_radius_m, 0, 0],
            friction=[desc.friction, 0.005, 0.0001],
            condim=3,
            solref=list(desc.contact_solref),
            rgba=[0.1, 0.1, 0.1, 1],
        )
        body.add_site(name=name, size=[0.005, 0, 0])
    for name in desc.hips:
        joint = spec.joint(name)
        if joint is None:
            raise RobotError(f"{urdf}: no hip joint {name!r}")
        joint.parent.add_site(name=name, pos=list(joint.pos), size=[0.005, 0, 0])
    # the actuation object is not built yet (it needs the Pinocchio model); motors on the joints
    # the description actuates are added by name here and checked against it in the loader
    for joint in spec.joints:
        if desc.mj_motor_ctrl_limit is not None:
            lim = desc.mj_motor_ctrl_limit
            spec.add_actuator(
                name=joint.name,
                target=joint.name,
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                ctrlrange=[-lim, lim],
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
            raise RobotError(f"standing pose names joint {name!r}, not in the model")
        q[model.idx_qs[model.getJointId(name)]] = value
    feet = robot.foot_positions(q)
    lift = robot.foot_radius_m - feet[:, 2].min()
    q[robot.root_kind.height_index] += lift
    return q
