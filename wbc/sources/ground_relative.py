"""A source's references on the sensed ground: :class:`GroundRelative` wraps any reference source
whose references assume the level ground z = 0 (gait mode's gait file, template mode's template) and
puts them on the ground the feet have found (:class:`wbc.ground.GroundEstimate`, fitted to the
measured touch-downs):

* the trunk's reference height is the source's height above the estimated ground under the trunk,
  its vertical velocity the ground's rise under the trunk's reference velocity, and its reference
  pitch lies along the ground's slope in the direction it heads;
* the swing feet's targets (and so their touch-downs) are their heights above the ground under
  them (a source whose targets hang from the measured hips, ``feet_targets_from_hips``, keeps its
  own);
* over the MPC's horizon the same for the trunk's trajectory, and the stances to come push on the
  estimated ground (the stance feet now push where they stand).

A source that judges the feet's heights itself (gait mode's partner feet, within a few mm of the
floor) is handed the plane as its ``ground``. Gravity stays the world's. One rule for every source,
gait, root and robot: the wrapper reads only the references and the measured contacts.
"""

from __future__ import annotations

import math

import numpy as np

from robots.robot import Robot
from wbc.controller import ReferenceSource
from wbc.ground import GroundEstimate, GroundPlane, GroundSettings
from wbc.reference import WbcReference
from wbc.ticklog import writer_of


def tilt_about_left(yaw_rad: float, pitch_rad: float) -> np.ndarray:
    """The rotation (3 x 3) by ``pitch_rad`` about the horizontal axis left of the heading
    ``yaw_rad`` (positive: nose down, as the Z-Y-X pitch)."""
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    lx, ly = -math.sin(yaw_rad), math.cos(yaw_rad)
    K = np.array([[0.0, 0.0, ly], [0.0, 0.0, -lx], [-ly, lx, 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def pitch_along_many(plane: GroundPlane, yaw_rad: np.ndarray) -> np.ndarray:
    """:meth:`GroundPlane.pitch_along` of each heading of ``yaw_rad``."""
    yaw = np.asarray(yaw_rad, dtype=float)
    return -np.arctan(plane.slope_x * np.cos(yaw) + plane.slope_y * np.sin(yaw))


def on_ground_footholds(footholds_m: np.ndarray, stance: np.ndarray, contact_now: np.ndarray, plane: GroundPlane):
    """``footholds_m`` (steps, n_feet, 3) with every stance to come put on ``plane``: a foot in
    stance now keeps its (measured) point until it lifts off."""
    out = footholds_m.copy()
    # a foot down now: its stance from step 0 until it first lifts off is not to come
    to_come = stance & ~(np.logical_and.accumulate(stance, axis=0) & contact_now[None])
    out[..., 2] = np.where(to_come, plane.height(out), out[..., 2])
    return out


class GroundRelative(ReferenceSource):
    """``inner``'s references on the estimated ground (module docstring)."""

    def __init__(self, robot: Robot, inner: ReferenceSource, settings: GroundSettings | None = None) -> None:
        self.robot = robot
        self.inner = inner
        self.estimate = GroundEstimate(len(robot.feet), settings)
        self._contact = np.ones(len(robot.feet), dtype=bool)  # a run starting in stance is no touch-down
        self._trunk_xy = np.zeros(2)

    def __getattr__(self, name: str):  # horizon's helpers, period_s, touchdown_times, ... are the source's
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.inner.reset(t, q, v)
        self.estimate.reset()
        self._contact[:] = True

    def summary(self, duration_s: float) -> dict:
        return self.inner.summary(duration_s)

    def use_foot_placement(self) -> bool:
        return self.inner.use_foot_placement()

    def log_writer(self, log):
        """The source's per-tick values, then the estimated ground's height under the trunk and
        its slopes (``ground_m``: height, dz/dx, dz/dy)."""
        inner = writer_of(self.inner, log)
        ground = log.channel("ground_m", (3,))

        def write(n: int) -> None:
            if inner is not None:
                inner(n)
            p = self.estimate.plane
            ground[n] = (float(p.height(self._trunk_xy)), p.slope_x, p.slope_y)

        return write

    def sense(self, t: float, terms, contact: np.ndarray) -> GroundPlane:
        """Take this tick's touch-downs (measured contact rising) into the estimate; the plane now."""
        rising = np.asarray(contact, dtype=bool) & ~self._contact
        if rising.any():
            feet = np.asarray(terms.p_feet, dtype=float)
            for i in np.flatnonzero(rising):
                point = feet[i].copy()
                point[2] -= self.robot.foot_radius_m
                self.estimate.touchdown(int(i), point)
        self._contact[:] = contact
        return self.estimate.advance(t)

    def reference(self, t: float, q: np.ndarray, v: np.ndarray, terms, contact: np.ndarray) -> WbcReference:
        plane = self.sense(t, terms, contact)
        if hasattr(self.inner, "ground"):  # a source that judges the feet's heights itself
            self.inner.ground = plane
        ref = self.inner.reference(t, q, v, terms, contact).copy()
        return self.on_ground(ref, plane)

    def on_ground(self, ref: WbcReference, plane: GroundPlane) -> WbcReference:
        """``ref`` (changed in place: :meth:`reference` hands it a copy of the source's) with its trunk
        and feet on ``plane`` (module docstring)."""
        p, vel = ref.trunk_position_m, ref.trunk_velocity
        self._trunk_xy[:] = p[:2]
        p[2] += float(plane.height(p))
        vel[2] += float(plane.rate(vel[:3]))
        R = np.asarray(ref.trunk_rotation, dtype=float)
        yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
        pitch = plane.pitch_along(yaw)
        if pitch != 0.0:
            ref.trunk_rotation = tilt_about_left(yaw, pitch) @ R
        if getattr(self.inner, "feet_targets_from_hips", False):  # already on what the trunk rides on
            return ref
        ref.feet_position_m[:, 2] += plane.height(ref.feet_position_m)
        ref.feet_velocity[:, 2] += plane.rate(ref.feet_velocity)
        return ref

    def horizon(self, t: float, terms, ref: WbcReference, dt_s: float, steps: int, com_offset_m: np.ndarray):
        """The source's horizon (:class:`wbc.sources.predictive.Horizon`) on the estimated ground."""
        hz = self.inner.horizon(t, terms, ref, dt_s, steps, com_offset_m)
        plane = self.estimate.plane
        com = hz.com_m.copy()
        com[:, 2] += plane.height(com)
        com_v = hz.com_velocity_m_s.copy()
        com_v[:, 2] += plane.rate(com_v)
        euler = hz.euler_rad.copy()
        euler[:, 1] += pitch_along_many(plane, euler[:, 2])
        footholds = on_ground_footholds(hz.footholds_m, hz.stance, ref.contact, plane)
        return hz._replace(footholds_m=footholds, com_m=com, euler_rad=euler, com_velocity_m_s=com_v)
