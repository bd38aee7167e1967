"""The ground under the robot as the robot senses it: a plane fitted to the feet's last touch-downs.

No controller is told the terrain. What a legged robot can sense of it is where its feet stop when
they touch down: the touch-down points (the foot centres one radius lower, world frame) of each
foot's latest touch-down are fitted by a plane ``z = h + s_x x + s_y y`` (least squares, the slopes
pulled towards level by a small ridge so that feet along a line, or one foot alone, give a level
plane through them), and the estimate follows each new fit with a first-order lag (MIT Cheetah 3's
ground-plane estimate does the same with its feet's contact positions). Before any touch-down the
estimate is the reference's own ground, the level plane z = 0.

:class:`wbc.sources.ground_relative.GroundRelative` expresses a source's references relative to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GroundPlane:
    """The plane ``z = height_m + slope[0] x + slope[1] y`` (world frame, m; slopes dz/dx, dz/dy)."""

    height_m: float = 0.0
    slope_x: float = 0.0
    slope_y: float = 0.0

    def height(self, xy: np.ndarray) -> np.ndarray:
        """The ground's height (m) under points ``xy`` (..., >= 2; only x and y are read)."""
        xy = np.asarray(xy, dtype=float)
        return self.height_m + self.slope_x * xy[..., 0] + self.slope_y * xy[..., 1]

    def rate(self, v_xy: np.ndarray) -> np.ndarray:
        """How fast the ground under a point moving at ``v_xy`` (..., >= 2, m/s) rises (m/s)."""
        v = np.asarray(v_xy, dtype=float)
        return self.slope_x * v[..., 0] + self.slope_y * v[..., 1]

    def pitch_along(self, heading_rad: float) -> float:
        """The trunk pitch (rad, Z-Y-X convention: positive nose down) that lies along the plane
        heading ``heading_rad`` (yaw about the world's z): ``-atan`` of the slope along it."""
        return -math.atan(self.slope_x * math.cos(heading_rad) + self.slope_y * math.sin(heading_rad))


def fit_plane(points_m: np.ndarray, ridge_m2: float = 0.01) -> GroundPlane:
    """The least-squares plane through ``points_m`` (n x 3, world, m; n >= 1): minimises
    ``sum (z_i - h - s . (p_i - c))^2 + ridge |s|^2`` with ``c`` the points' mean (x, y), in closed
    form: ``h`` the mean height, ``s = (D^T D + ridge I)^-1 D^T (z - h)`` with ``D`` the centred
    (x, y). ``ridge_m2`` (m^2, per point) keeps the slopes level where the points do not span the
    plane (feet along one line, a single foot)."""
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    if p.shape[0] == 0:
        return GroundPlane()
    c = p[:, :2].mean(axis=0)
    h = float(p[:, 2].mean())
    d = p[:, :2] - c
    A = d.T @ d + ridge_m2 * p.shape[0] * np.eye(2)
    s = np.linalg.solve(A, d.T @ (p[:, 2] - h))
    return GroundPlane(h - float(s @ c), float(s[0]), float(s[1]))


@dataclass(frozen=True)
class GroundSettings:
    """How the ground estimate follows the touch-downs."""

    #: the lag of the estimate's height, at the touch-downs' centroid, behind each new fit (s): a
    #: step's height is taken up over about this long
    height_time_constant_s: float = 0.05
    #: the lag of its slopes (s; pivoting about the touch-downs' centroid). Longer than the height's:
    #: a step the front feet have reached and the hind feet not yet fits as a slope for a stride, and
    #: that slope, carried ahead to the trunk and the feet's next touch-downs, would put them above
    #: the step (free-root 3 m/s bound, 2 cm step up: 6.6 cm under the trunk with one time constant
    #: of 0.05 s)
    slope_time_constant_s: float = 0.3
    #: the fit's pull of the slopes towards level (m^2 per point, :func:`fit_plane`): against a
    #: foot spread of 0.1-0.3 m it biases a slope by 1-10 %
    ridge_m2: float = 0.001


def _lag(dt_s: float, tau_s: float) -> float:
    """The fraction of the way to its target a first-order lag of ``tau_s`` goes in ``dt_s``."""
    return 1.0 if tau_s <= 0.0 else 1.0 - math.exp(-dt_s / tau_s)


class GroundEstimate:
    """The filtered plane through the feet's latest touch-downs (module docstring)."""

    def __init__(self, n_feet: int, settings: GroundSettings | None = None) -> None:
        self.settings = settings or GroundSettings()
        self.n_feet = n_feet
        self.reset()

    def reset(self) -> None:
        """Back to the reference's ground (z = 0, level), no touch-down seen."""
        self.touchdowns_m = np.zeros((self.n_feet, 3))
        self.seen = np.zeros(self.n_feet, dtype=bool)
        self._fit = GroundPlane()
        self._centroid = np.zeros(2)
        self._t: float | None = None
        self.plane = GroundPlane()

    def touchdown(self, foot: int, point_m: np.ndarray) -> None:
        """Foot ``foot`` touched down at ``point_m`` (its contact point, world): refit."""
        self.touchdowns_m[foot] = point_m
        self.seen[foot] = True
        points = self.touchdowns_m[self.seen]
        self._fit = fit_plane(points, self.settings.ridge_m2)
        self._centroid = points[:, :2].mean(axis=0)

    def advance(self, t: float) -> GroundPlane:
        """The estimate at time ``t`` (s): its slopes and its height at the last fit's centroid
        follow that fit with their first-order lags."""
        if self._t is None:
            self._t = t
        dt = max(0.0, t - self._t)
        self._t = t
        s, p, c = self.settings, self.plane, self._centroid
        a_h, a_s = _lag(dt, s.height_time_constant_s), _lag(dt, s.slope_time_constant_s)
        z = float(p.height(c))
        z += a_h * (float(self._fit.height(c)) - z)
        sx = p.slope_x + a_s * (self._fit.slope_x - p.slope_x)
        sy = p.slope_y + a_s * (self._fit.slope_y - p.slope_y)
        self.plane = GroundPlane(z - sx * float(c[0]) - sy * float(c[1]), sx, sy)
        return self.plane
