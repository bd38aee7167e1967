"""Root kinds: how the trunk is attached to the world, in Pinocchio's coordinates.

* :class:`PlanarRoot` ("planar") -- the trunk on rails in the sagittal plane:
  ``q = [x, z, pitch, joints]``, ``v = [xd, zd, pitch rate, joint rates]`` (Pinocchio's composite
  PX, PZ, RY; MuJoCo: slide x, slide z, hinge y). The rails hold y, roll and yaw.
* :class:`FreeRoot` ("free") -- a floating base: ``q = [p_world (3), quaternion (x, y, z, w), joints]``,
  ``v = [linear velocity in the trunk frame, angular velocity in the trunk frame, joint rates]``.

Pitch is the right-handed rotation about +y (world y points left): positive pitch is nose down.
A root kind knows its coordinates (which entry is the height, the forward position, the rotation)
and how each engine builds it; where MuJoCo's numbers differ from Pinocchio's (quaternion order,
the frame of the linear velocity) is :mod:`robots.conventions`. ``robot.root`` is the root's
name (what files and messages carry); ``robot.root_kind`` the object.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from robots.errors import RobotError, choices_message


def quat_to_matrix_xyzw(qx: float, qy: float, qz: float, qw: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion given as (x, y, z, w)."""
    return np.array(
        [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
            [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
            [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
        ]
    )


def _quat_mul(a, b) -> tuple[float, float, float, float]:
    """Hamilton product ``a b`` of quaternions given as (x, y, z, w) float sequences, in plain floats."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _quat_exp(w) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of the rotation by the vector ``w`` (a float sequence), in plain floats."""
    wx, wy, wz = w
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle < 1e-12:
        return (0.5 * wx, 0.5 * wy, 0.5 * wz, 1.0)
    s = math.sin(0.5 * angle) / angle
    return (s * wx, s * wy, s * wz, math.cos(0.5 * angle))


def quat_mul_xyzw(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a b`` of quaternions given as (x, y, z, w)."""
    return np.array(_quat_mul(np.asarray(a, dtype=float).tolist(), np.asarray(b, dtype=float).tolist()))


def quat_exp_xyzw(w: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of the rotation by the vector ``w`` (angle |w| about w / |w|)."""
    return np.array(_quat_exp(np.asarray(w, dtype=float).tolist()))


def pitch_matrix(pitch: float) -> np.ndarray:
    """Rotation by ``pitch`` about +y."""
    c, s = math.cos(pitch), math.sin(pitch)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class Root(ABC):
    """One root kind. Class constants say what it has; the methods read and write its coordinates
    in a Pinocchio configuration ``q`` and velocity ``v`` (the root's entries come first)."""

    #: the root's name in files, JSON and messages ("planar", "free")
    name: ClassVar[str]
    #: numbers of root coordinates in q and in v
    nq: ClassVar[int]
    nv: ClassVar[int]
    #: q index of the trunk's forward position x (world, m)
    forward_index: ClassVar[int] = 0
    #: q index of the trunk's height z (world, m)
    height_index: ClassVar[int]
    #: y, roll and yaw are free (False: the rails hold them)
    lateral_axes: ClassVar[bool]
    #: the trunk-frame axes the trunk rotates about (0 x, 1 y, 2 z); as many as its rotation rates
    rotation_axes: ClassVar[tuple[int, ...]]
    #: v entries of the trunk's angular velocity about ``rotation_axes`` (trunk frame, rad/s)
    angular_velocity: ClassVar[slice]
    #: q entries of the unit quaternion (x, y, z, w); None for a root without one
    quaternion: ClassVar[slice | None]
    #: q entries of the trunk's orientation (the quaternion, or the pitch on rails)
    orientation: ClassVar[slice]
    #: names of the MuJoCo joints of the root on the trunk body, in coordinate order
    mujoco_joints: ClassVar[tuple[str, ...]]

    def __str__(self) -> str:
        return self.name

    # -- reading a configuration --
    @abstractmethod
    def rotation(self, q: np.ndarray) -> np.ndarray:
        """Rotation of the trunk in the world (3x3)."""

    @abstractmethod
    def tilt(self, q: np.ndarray) -> tuple[float, float]:
        """(pitch, roll) of the trunk (rad): Z-Y-X Euler angles, roll about the trunk's x."""

    @abstractmethod
    def position(self, q: np.ndarray) -> tuple[float, float, float]:
        """World position (x, y, z) of the trunk frame's origin (m)."""

    @abstractmethod
    def world_velocity(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(linear, angular) velocity of the trunk frame in the world frame (m/s, rad/s; 3 each)."""

    @abstractmethod
    def rotation_between(self, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
        """Rotation from the trunk orientations of the rows of ``q_from`` to those of ``q_to``, as
        rotation vectors in the trunk frame about ``rotation_axes`` ((n, len(rotation_axes)), rad;
        free root: ``2 vec(q_from^-1 q_to)``, exact to first order in the angle)."""

    # -- writing one --
    @abstractmethod
    def set_pitch(self, q: np.ndarray, pitch: float) -> None:
        """In place: the trunk level except for ``pitch`` about +y (no roll, no yaw)."""

    @abstractmethod
    def set_sagittal_pose(self, q: np.ndarray, x: float, z: float, pitch: float) -> None:
        """In place: the trunk at forward position ``x``, height ``z`` (y = 0) and ``pitch``."""

    @abstractmethod
    def set_sagittal_velocity(self, q: np.ndarray, v: np.ndarray, vx: float, vz: float, pitch_rate: float) -> None:
        """In place: trunk velocity (world forward ``vx``, vertical ``vz``, m/s; ``pitch_rate``
        about +y, rad/s) and nothing else, at the configuration ``q`` (root entries of ``v``)."""

    @abstractmethod
    def rotate(self, q: np.ndarray, rotation: np.ndarray) -> None:
        """In place: the trunk orientation times the rotation by the vector ``rotation`` in the trunk
        frame (components about ``rotation_axes``, rad)."""

    @abstractmethod
    def normalize(self, q: np.ndarray) -> None:
        """In place: the orientation coordinates of ``q`` (one configuration or rows of them) back
        onto their manifold (unit quaternion); nothing for a root without a quaternion."""

    # -- building the root in each engine --
    @abstractmethod
    def pinocchio_joint(self):
        """The Pinocchio root joint model (for ``buildModelFromUrdf``)."""

    @abstractmethod
    def add_mujoco_joints(self, body) -> None:
        """Add the root's joints (:attr:`mujoco_joints`) to the trunk body of a ``mujoco.MjSpec``."""


@dataclass(frozen=True)
class PlanarRoot(Root):
    """The trunk on rails: x, z and pitch (Pinocchio PX, PZ, RY; MuJoCo slide, slide, hinge)."""

    name: ClassVar[str] = "planar"
    nq: ClassVar[int] = 3
    nv: ClassVar[int] = 3
    height_index: ClassVar[int] = 1
    lateral_axes: ClassVar[bool] = False
    rotation_axes: ClassVar[tuple[int, ...]] = (1,)
    angular_velocity: ClassVar[slice] = slice(2, 3)
    quaternion: ClassVar[slice | None] = None
    orientation: ClassVar[slice] = slice(2, 3)
    mujoco_joints: ClassVar[tuple[str, ...]] = ("root_x", "root_z", "root_pitch")

    def rotation(self, q: np.ndarray) -> np.ndarray:
        return pitch_matrix(q[2])

    def tilt(self, q: np.ndarray) -> tuple[float, float]:
        return float(q[2]), 0.0

    def position(self, q: np.ndarray) -> tuple[float, float, float]:
        return float(q[0]), 0.0, float(q[1])

    def world_velocity(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.array([v[0], 0.0, v[1]]), np.array([0.0, v[2], 0.0])

    def rotation_between(self, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
        return (np.asarray(q_to)[..., 2] - np.asarray(q_from)[..., 2])[..., None]

    def set_pitch(self, q: np.ndarray, pitch: float) -> None:
        q[2] = pitch

    def set_sagittal_pose(self, q: np.ndarray, x: float, z: float, pitch: float) -> None:
        q[0:3] = [x, z, pitch]

    def set_sagittal_velocity(self, q: np.ndarray, v: np.ndarray, vx: float, vz: float, pitch_rate: float) -> None:
        v[0], v[1], v[2] = vx, vz, pitch_rate

    def rotate(self, q: np.ndarray, rotation: np.ndarray) -> None:
        q[2] += rotation[0]

    def normalize(self, q: np.ndarray) -> None:
        pass  # x, z and pitch have no manifold to return to

    def pinocchio_joint(self):
        import pinocchio as pin

        joint = pin.JointModelComposite()
        joint.addJoint(pin.JointModelPX())
        joint.addJoint(pin.JointModelPZ())
        joint.addJoint(pin.JointModelRY())
        return joint

    def add_mujoco_joints(self, body) -> None:
        import mujoco

        axes = ((1, 0, 0), (0, 0, 1), (0, 1, 0))
        kinds = (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE)
        for name, axis, kind in zip(self.mujoco_joints, axes, kinds, strict=True):
            body.add_joint(name=name, type=kind, axis=list(axis))


@dataclass(frozen=True)
class FreeRoot(Root):
    """A floating base (Pinocchio free flyer, MuJoCo free joint)."""

    name: ClassVar[str] = "free"
    nq: ClassVar[int] = 7
    nv: ClassVar[int] = 6
    height_index: ClassVar[int] = 2
    lateral_axes: ClassVar[bool] = True
    rotation_axes: ClassVar[tuple[int, ...]] = (0, 1, 2)
    angular_velocity: ClassVar[slice] = slice(3, 6)
    quaternion: ClassVar[slice | None] = slice(3, 7)
    orientation: ClassVar[slice] = slice(3, 7)
    mujoco_joints: ClassVar[tuple[str, ...]] = ("root",)

    def rotation(self, q: np.ndarray) -> np.ndarray:
        return quat_to_matrix_xyzw(*q[3:7])

    def tilt(self, q: np.ndarray) -> tuple[float, float]:
        x, y, z, w = q[3:7].tolist()
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        return pitch, roll

    def position(self, q: np.ndarray) -> tuple[float, float, float]:
        return float(q[0]), float(q[1]), float(q[2])

    def world_velocity(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R = self.rotation(q)  # Pinocchio's free-flyer velocity is in the trunk frame
        return R @ v[0:3], R @ v[3:6]

    def rotation_between(self, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
        a, b = np.asarray(q_from), np.asarray(q_to)
        if a.ndim == 1 and b.ndim == 1:  # one pair (the controller's every tick): plain floats, a tenth of the time
            x, y, z, w = a[3:7].tolist()
            rx, ry, rz, _ = _quat_mul((-x, -y, -z, w), b[3:7].tolist())  # q_from^-1 q_to
            return np.array([2.0 * rx, 2.0 * ry, 2.0 * rz])
        x, y, z, w = a[..., 3], a[..., 4], a[..., 5], a[..., 6]
        mx, my, mz, mw = b[..., 3], b[..., 4], b[..., 5], b[..., 6]
        rx = w * mx - x * mw - y * mz + z * my
        ry = w * my + x * mz - y * mw - z * mx
        rz = w * mz - x * my + y * mx - z * mw
        return 2.0 * np.stack([rx, ry, rz], axis=-1)

    def set_pitch(self, q: np.ndarray, pitch: float) -> None:
        q[3:7] = [0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2)]

    def set_sagittal_pose(self, q: np.ndarray, x: float, z: float, pitch: float) -> None:
        q[0:3] = [x, 0.0, z]
        self.set_pitch(q, pitch)

    def set_sagittal_velocity(self, q: np.ndarray, v: np.ndarray, vx: float, vz: float, pitch_rate: float) -> None:
        R = self.rotation(q)
        v[0:3] = R.T @ np.array([vx, 0.0, vz])  # trunk frame
        v[3:6] = R.T @ np.array([0.0, pitch_rate, 0.0])

    def rotate(self, q: np.ndarray, rotation: np.ndarray) -> None:
        # the quaternion product in plain floats (the attitude filter's every tick: a tenth of numpy's time)
        x, y, z, w = _quat_mul(q[3:7].tolist(), _quat_exp(np.asarray(rotation, dtype=float).tolist()))
        n = math.sqrt(x * x + y * y + z * z + w * w)
        q[3:7] = (x / n, y / n, z / n, w / n)

    def normalize(self, q: np.ndarray) -> None:
        q[..., 3:7] /= np.linalg.norm(q[..., 3:7], axis=-1, keepdims=True)

    def pinocchio_joint(self):
        import pinocchio as pin

        return pin.JointModelFreeFlyer()

    def add_mujoco_joints(self, body) -> None:
        body.add_freejoint(name=self.mujoco_joints[0])


PLANAR = PlanarRoot()
FREE = FreeRoot()

#: every root kind, by name
ROOTS: dict[str, Root] = {r.name: r for r in (PLANAR, FREE)}


def get(name: str) -> Root:
    """The root kind called ``name`` (one of :data:`ROOTS`)."""
    if name not in ROOTS:
        raise RobotError(choices_message("root", name, ROOTS))
    return ROOTS[name]
