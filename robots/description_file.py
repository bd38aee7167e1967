"""Robot description files (TOML): a user's robot without code.

``cursorial robots describe --urdf FILE|ERD-NAME --out ROBOT.toml`` writes one with everything
derivable filled in and commented (:mod:`robots.describe`); ``--robot ROBOT.toml`` in every command
loads it into a :class:`~robots.description.RobotDescription`. The fields::

    name, summary
    urdf          path relative to the file, or "erd:<path under example-robot-data's robots folder>"
                  or "erd:<name>" (robots.erd.resolve_urdf)
    srdf          optional, the same forms
    trunk         the URDF's root link
    foot_radius_m, leg_rest_length_m, trunk_box_m, friction, timestep_s
    [standing]    srdf_state = "<group state of the SRDF>" and/or joints = {joint = angle (rad)}
                  (joints override the state's angles)
    [legs.FL] ... [legs.HR]
                  foot = link (or a fixed joint: its child link), foot_offset_m = [x, y, z] (the
                  sphere centre in the foot link's frame), hip = joint (the leg's pivot)
    [actuation]   kind = "joint_torque"
    [actuation.joints]
                  <joint> = {torque_n_m = ..., velocity_rad_s = ...} in actuator order; a missing
                  number is the URDF's effort or velocity

A wrong file is one line naming the file and the field (:class:`~robots.errors.RobotError`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from robots.description import LEG_ORDER, RobotDescription
from robots.errors import RobotError

#: what a description file may hold at its top level
TOP_LEVEL = (
    "name",
    "summary",
    "urdf",
    "srdf",
    "trunk",
    "foot_radius_m",
    "leg_rest_length_m",
    "trunk_box_m",
    "friction",
    "timestep_s",
    "standing",
    "legs",
    "actuation",
)
ACTUATION_KINDS = ("joint_torque",)
SUFFIX = ".toml"


class _Fields:
    """Field access with one-line errors naming the file and the field."""

    def __init__(self, path: Path):
        self.path = path

    def error(self, field_name: str, message: str) -> RobotError:
        return RobotError(f"{self.path}: field {field_name}: {message}")

    def get(self, table: dict, key: str, kind, field_name: str, default=...):
        if key not in table:
            if default is ...:
                raise self.error(field_name, "missing")
            return default
        value = table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind):
            raise self.error(field_name, f"{value!r} is not a {getattr(kind, '__name__', kind)}")
        return value

    def number(self, table: dict, key: str, field_name: str, default=..., positive: bool = True) -> float:
        value = self.get(table, key, float, field_name, default)
        if value is not None and not (math.isfinite(value) and (value > 0 or not positive)):
            raise self.error(field_name, f"{value!r} must be a positive finite number")
        return value

    def vector(self, table: dict, key: str, field_name: str, n: int, default=...) -> tuple[float, ...]:
        value = self.get(table, key, list, field_name, default)
        if value is None or isinstance(value, tuple):
            return value
        if len(value) != n or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            raise self.error(field_name, f"{value!r} must be {n} numbers")
        return tuple(float(v) for v in value)


def resolve_file(reference: str, base: Path, kind: str) -> Path:
    """A file a description names: ``erd:...`` in example-robot-data, else a path relative to
    ``base`` (the description file's folder)."""
    from robots.erd import erd_root, resolve_urdf

    if reference.startswith("erd:"):
        rest = reference[4:]
        if kind == "urdf":
            return resolve_urdf(rest)
        return erd_root() / rest
    path = Path(reference)
    return path if path.is_absolute() else base / path


def load_description(path: str | Path) -> RobotDescription:
    """The :class:`RobotDescription` of the description file at ``path``."""
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"robot description file not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RobotError(f"{path}: malformed TOML ({exc})") from None
    f = _Fields(path)
    unknown = [k for k in data if k not in TOP_LEVEL]
    if unknown:
        raise f.error(unknown[0], f"unknown; valid fields: {', '.join(TOP_LEVEL)}")
    base = path.resolve().parent
    name = f.get(data, "name", str, "name", path.stem)
    urdf = resolve_file(f.get(data, "urdf", str, "urdf"), base, "urdf")
    if not urdf.is_file():
        raise f.error("urdf", f"file not found: {urdf}")
    srdf_ref = f.get(data, "srdf", str, "srdf", None)
    srdf = None if srdf_ref is None else resolve_file(srdf_ref, base, "srdf")
    if srdf is not None and not srdf.is_file():
        raise f.error("srdf", f"file not found: {srdf}")

    urdf_root = _urdf_root(urdf)
    links = {link.get("name") for link in urdf_root.findall("link")}
    joints = {j.get("name"): j for j in urdf_root.findall("joint")}
    moving = {n for n, j in joints.items() if j.get("type") not in ("fixed", None)}
    trunk = f.get(data, "trunk", str, "trunk")
    if trunk not in links:
        raise f.error("trunk", f"{trunk!r} is not a link of {urdf.name}")

    legs = f.get(data, "legs", dict, "legs")
    extra = [k for k in legs if k not in LEG_ORDER]
    if extra:
        raise f.error(f"legs.{extra[0]}", f"unknown leg; valid legs: {', '.join(LEG_ORDER)}")
    feet, foot_links, offsets, hips = [], [], [], []
    for leg in LEG_ORDER:
        table = f.get(legs, leg, dict, f"legs.{leg}")
        foot = f.get(table, "foot", str, f"legs.{leg}.foot")
        if foot in joints and joints[foot].get("type") == "fixed" and foot not in links:
            foot = joints[foot].find("child").get("link")
        if foot not in links:
            raise f.error(f"legs.{leg}.foot", f"{foot!r} is not a link (or fixed joint) of {urdf.name}")
        offset = f.vector(table, "foot_offset_m", f"legs.{leg}.foot_offset_m", 3, (0.0, 0.0, 0.0))
        hip = f.get(table, "hip", str, f"legs.{leg}.hip")
        if hip not in moving:
            raise f.error(f"legs.{leg}.hip", f"{hip!r} is not a moving joint of {urdf.name}")
        unknown = [k for k in table if k not in ("foot", "foot_offset_m", "hip")]
        if unknown:
            raise f.error(f"legs.{leg}.{unknown[0]}", "unknown; valid fields: foot, foot_offset_m, hip")
        feet.append(foot if not any(offset) else f"{foot}_sphere")
        foot_links.append(foot)
        offsets.append(offset)
        hips.append(hip)

    actuation = f.get(data, "actuation", dict, "actuation")
    kind = f.get(actuation, "kind", str, "actuation.kind", "joint_torque")
    if kind not in ACTUATION_KINDS:
        raise f.error("actuation.kind", f"{kind!r}; description files support: {', '.join(ACTUATION_KINDS)}")
    act_joints = f.get(actuation, "joints", dict, "actuation.joints")
    if not act_joints:
        raise f.error("actuation.joints", "names no joint")
    names, torques, speeds = [], [], []
    for jname, spec in act_joints.items():
        field_name = f"actuation.joints.{jname}"
        if jname not in moving:
            raise f.error(field_name, f"{jname!r} is not a moving joint of {urdf.name}")
        if not isinstance(spec, dict):
            raise f.error(field_name, "must be a table {torque_n_m = ..., velocity_rad_s = ...}")
        lim = joints[jname].find("limit")
        urdf_effort = float(lim.get("effort", "0")) if lim is not None else 0.0
        urdf_velocity = float(lim.get("velocity", "0")) if lim is not None else 0.0
        torque = f.number(spec, "torque_n_m", f"{field_name}.torque_n_m", urdf_effort or ...)
        speed = f.number(spec, "velocity_rad_s", f"{field_name}.velocity_rad_s", urdf_velocity or ...)
        names.append(jname)
        torques.append(torque)
        speeds.append(speed)

    standing = f.get(data, "standing", dict, "standing", {})
    state = f.get(standing, "srdf_state", str, "standing.srdf_state", None)
    angles = f.get(standing, "joints", dict, "standing.joints", {})
    for jname, value in angles.items():
        if jname not in moving:
            raise f.error(f"standing.joints.{jname}", f"{jname!r} is not a moving joint of {urdf.name}")
        if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
            raise f.error(f"standing.joints.{jname}", f"{value!r} is not an angle (rad)")
    if state is not None and srdf is None:
        raise f.error("standing.srdf_state", "needs an srdf")
    if state is not None:
        from robots.describe import srdf_state

        pose = srdf_state(srdf, state, tuple(names))
    else:
        pose = {}
    pose.update({k: float(v) for k, v in angles.items()})

    torques_t, speeds_t, names_t = tuple(torques), tuple(speeds), tuple(names)

    def _actuation(model):
        from robots.actuation import JointTorqueActuation

        return JointTorqueActuation(model, names_t, torques_t, speeds_t)

    has_offsets = any(any(o) for o in offsets)
    return RobotDescription(
        name=name,
        summary=f.get(data, "summary", str, "summary", f"robot described by {path.name}"),
        urdf=lambda: urdf,
        trunk=trunk,
        feet=tuple(feet),
        hips=tuple(hips),
        foot_radius_m=f.number(data, "foot_radius_m", "foot_radius_m"),
        leg_rest_length_m=f.number(data, "leg_rest_length_m", "leg_rest_length_m"),
        standing_joints=lambda model: dict(pose),
        actuation=_actuation,
        trunk_box_m=f.vector(data, "trunk_box_m", "trunk_box_m", 3, (0.3, 0.2, 0.08)),
        friction=f.number(data, "friction", "friction", 0.8),
        timestep_s=f.number(data, "timestep_s", "timestep_s", 0.0005),
        foot_links=tuple(foot_links) if has_offsets else None,
        foot_offsets_m=tuple(offsets) if has_offsets else None,
    )


def _urdf_root(urdf: Path) -> ET.Element:
    try:
        return ET.parse(urdf).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"{urdf}: malformed URDF ({exc})") from None


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _num(x: float) -> str:
    return repr(float(round(x, 6)))


def _file_reference(path: Path, out: Path) -> str:
    from robots.erd import erd_reference

    ref = erd_reference(path)
    if ref is not None:
        return ref
    import os

    return Path(os.path.relpath(Path(path).resolve(), Path(out).resolve().parent)).as_posix()


def write_description(described, out: str | Path) -> Path:
    """Write ``described`` (:class:`robots.describe.Described`) as a commented description file."""
    from robots.files import atomic_write_text

    out = Path(out)
    d = described
    sources = d.urdf.name + (f" and {d.srdf.name}" if d.srdf else "")
    lines = [
        f"# Robot description of {d.name} for cursorial, written by `cursorial robots describe`.",
        f"# Every value below was derived from {sources}; the comments say how.",
        "# Edit freely: `--robot THIS_FILE` in every command reads it.",
        "",
        f"name = {_toml_str(d.name)}",
        f"summary = {_toml_str(d.summary)}",
        "# a path relative to this file, or erd:<path under example-robot-data's robots folder>",
        f"urdf = {_toml_str(_file_reference(d.urdf, out))}",
    ]
    if d.srdf is not None:
        lines.append(f"srdf = {_toml_str(_file_reference(d.srdf, out))}")
    lines += [
        f"# the URDF's root link (the root joint goes on it); total mass {d.mass_kg:.3f} kg",
        f"trunk = {_toml_str(d.trunk)}",
        f"# m, from {d.foot_radius_note}",
        f"foot_radius_m = {_num(d.foot_radius_m)}",
        "# m, the template leg: mean hip-to-foot-centre distance in the standing pose",
        f"leg_rest_length_m = {_num(d.leg_rest_length_m)}",
        f"# m, full sizes of the trunk's collision box in MuJoCo, from {d.trunk_box_note}",
        f"trunk_box_m = [{', '.join(_num(x) for x in d.trunk_box_m)}]",
        "# Coulomb friction of feet and floor",
        "friction = 0.8",
        "",
        "[standing]",
        f"# {d.standing_note}",
    ]
    if d.standing_state is not None:
        lines.append(f"srdf_state = {_toml_str(d.standing_state)}")
        lines.append("# joint angles (rad) here override the state's")
        lines.append("joints = {}")
    else:
        lines.append("# joint angles (rad)")
        pose = ", ".join(f"{j} = {_num(v)}" for j, v in d.standing_joints.items())
        lines.append(f"joints = {{ {pose} }}")
    lines.append("")
    lines.append("# The legs in the order FL, FR, HL, HR (front/hind, left/right: from the hips' positions in the")
    lines.append("# trunk frame). foot: the link at the end of the leg's longest joint chain; foot_offset_m: the")
    lines.append("# sphere centre in the foot link's frame (its collision sphere's origin); hip: the leg's first")
    lines.append("# joint about the trunk's lateral axis (the template leg's pivot).")
    for key, leg in d.legs.items():
        lines += [
            f"[legs.{key}]",
            f"foot = {_toml_str(leg.foot_link)}",
            f"foot_offset_m = [{', '.join(_num(x) for x in leg.foot_offset_m)}]",
            f"hip = {_toml_str(leg.hip)}",
            f"# joints of this leg: {', '.join(leg.joints)}",
            "",
        ]
    lines += [
        "[actuation]",
        'kind = "joint_torque"',
        "",
        "# One motor per joint, in this order: torque limit (N m) and speed limit (rad/s), from the URDF's",
        "# effort and velocity (a number left out is the URDF's).",
    ]
    if d.limits_note:
        lines.append(f"# Given to describe: {d.limits_note}.")
    lines += [
        "[actuation.joints]",
    ]
    for jname, lim in d.limits.items():
        line = f"{jname} = {{ torque_n_m = {_num(lim.torque_n_m)}, velocity_rad_s = {_num(lim.velocity_rad_s)} }}"
        if lim.note:
            line += f"  # {lim.note}: set the real limit"
        lines.append(line)
    text = "\n".join(lines) + "\n"
    tomllib.loads(text)  # what we write, we can read
    return atomic_write_text(out, text, parents=True)
