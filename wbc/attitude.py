"""The trunk's orientation as the controller uses it: the IMU's orientation fused with its gyro.

An IMU's orientation reading carries white noise (``sim --disturb imu:ANG,GYRO``: ANG rad per axis
and tick); its angular velocity too, but integrated over a tick that noise is GYRO x dt, a
hundredth of ANG at the issue's 0.005 rad and 0.02 rad/s. :class:`AttitudeFilter` is the
complementary filter: each tick the last estimate is turned by the measured angular velocity
(the mean of this tick's and the last, trunk frame) and then moved towards the measured
orientation by ``dt / time_constant_s`` of the difference. For white noise of std ANG on the
orientation the estimate's error is ANG sqrt(a / (2 - a)), a = dt / tau (20 ms at 1 kHz: 0.16 ANG),
and the gyro's adds GYRO dt / sqrt(2 a); with exact sensing it follows the true orientation to
the integration's error (rate change over a tick, times dt, times tau / dt: 0.5 mrad at 50 rad/s^2
and 20 ms). Every root kind (:mod:`robots.roots`): the same arithmetic on its rotation axes.
"""

from __future__ import annotations

import math

import numpy as np

from robots.robot import Robot


class AttitudeFilter:
    """Complementary filter on the trunk orientation of ``robot``'s configurations (module docstring)."""

    def __init__(self, robot: Robot, time_constant_s: float) -> None:
        from wbc import WbcError

        if not (math.isfinite(time_constant_s) and time_constant_s > 0.0):
            raise WbcError(f"attitude filter time constant must be a number of seconds > 0, got {time_constant_s!r}")
        self.root = robot.root_kind
        self.time_constant_s = float(time_constant_s)
        self._orientation: np.ndarray | None = None  # the last estimate's orientation coordinates
        self._w = np.zeros(len(self.root.rotation_axes))  # the last measured angular velocity
        self._t = -math.inf

    def reset(self) -> None:
        """Forget the estimate: the next measurement is taken as it is."""
        self._orientation = None
        self._t = -math.inf

    def estimate(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The configuration ``q`` (measured at ``t``, s) with its trunk orientation estimated from this and
        the earlier measurements and their angular velocities ``v`` (a new array)."""
        root = self.root
        w = np.asarray(v, dtype=float)[root.angular_velocity]
        dt = t - self._t
        out = np.array(q, dtype=float)
        if self._orientation is not None and 0.0 < dt < self.time_constant_s:  # else the first tick, or a gap
            out[root.orientation] = self._orientation
            root.rotate(out, 0.5 * (w + self._w) * dt)  # the last estimate carried on by the gyro
            root.rotate(out, (dt / self.time_constant_s) * root.rotation_between(out, q))  # ... pulled to the measured
        orientation = out[root.orientation]
        if not math.isfinite(float(orientation.sum()) + float(w.sum())):
            self.reset()  # a non-finite reading: this tick is the controller's to handle, the next starts over
            return out
        self._orientation, self._w[:], self._t = orientation.copy(), w, t
        return out
