"""The actuator plant between a controller's command and MuJoCo's ``ctrl``.

Hydraulic cylinders: the force-velocity envelope at the measured rod speed clips the command, then
MuJoCo's first-order actuator dynamics (``filterexact``, 5 ms) is the force lag. Joint motors: the
command is clipped to the torque limits. Optional sensor noise and latency live here too, so that
controllers see what a real robot would measure.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from robots.robot import Robot


@dataclass(frozen=True)
class SensorModel:
    """White noise on the measured state and a latency in control ticks."""

    position_noise: float = 0.0  # rad or m (std)
    velocity_noise: float = 0.0  # rad/s or m/s (std)
    latency_ticks: int = 0
    seed: int = 0


class Plant:
    def __init__(self, robot: Robot, sensors: SensorModel | None = None) -> None:
        self.robot = robot
        self.sensors = sensors or SensorModel()
        self._rng = np.random.default_rng(self.sensors.seed)
        self._queue: deque = deque()
        self.saturated_ticks = 0

    def clip(self, command: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The command MuJoCo receives: clipped to what the actuators can deliver right now, the
        bounds evaluated at the current actuator rates (``Robot.actuation.bounds_at_rates``: the
        force-velocity envelope for cylinders)."""
        out = np.minimum(np.maximum(command, lo), hi)
        if (out != command).any():
            self.saturated_ticks += 1
        return out

    def measure(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the controller sees: noisy and/or delayed state (exact when the model is ideal)."""
        s = self.sensors
        if s.position_noise or s.velocity_noise:
            q = q.copy()
            v = v + self._rng.normal(scale=s.velocity_noise, size=v.shape)
            nr = self.robot.state_map.n_root_q
            q[nr:] += self._rng.normal(scale=s.position_noise, size=q.size - nr)
        if s.latency_ticks <= 0:
            return q, v
        self._queue.append((q.copy(), v.copy()))
        if len(self._queue) <= s.latency_ticks:
            return self._queue[0]
        return self._queue.popleft()
