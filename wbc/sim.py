"""The MuJoCo simulation harness: 0.5 ms physics, 1 kHz control, the actuator plant in between.

A run never dies on a bad controller tick (the controller falls back); a diverging simulation
(NaN state, MuJoCo instability) stops with a clear message, and the log up to that point is kept.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from robots.robot import Robot
from wbc.contacts import FootContacts
from wbc.plant import Plant, SensorModel

log = logging.getLogger("cursorial.sim")


def _mujoco_warning(message: str) -> None:
    log.warning("MuJoCo: %s", message.strip())


def route_mujoco_warnings(mujoco) -> None:
    """Send MuJoCo's warnings (NaN controls, instabilities) to this module's log instead of letting
    MuJoCo append them to a ``MUJOCO_LOG.TXT`` in the working directory. Process-wide, idempotent."""
    if mujoco.get_mju_user_warning() is not _mujoco_warning:
        mujoco.set_mju_user_warning(_mujoco_warning)


@dataclass(frozen=True)
class SimConfig:
    duration_s: float = 10.0
    control_dt_s: float = 0.001
    sensors: SensorModel = field(default_factory=SensorModel)
    #: the run counts as a fall when the trunk gets this low (fraction of standing height) ...
    fall_height_fraction: float = 0.5
    #: ... or tilts this far (rad, pitch or roll)
    fall_tilt_rad: float = 1.2
    log_every_ticks: int = 1


@dataclass
class SimLog:
    """Arrays per logged tick (world frame, SI units); ``status`` says how the run ended."""

    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    v: list = field(default_factory=list)
    u_cmd: list = field(default_factory=list)
    u: list = field(default_factory=list)
    contact: list = field(default_factory=list)
    foot_forces: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    status: str = "running"
    fell: bool = False
    fall_time_s: float | None = None
    wall_s: float = 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(getattr(self, k)) for k in ("t", "q", "v", "u_cmd", "u", "contact", "foot_forces")}
        for k, val in self.extra.items():
            out[k] = np.asarray(val)
        return out


def trunk_tilt(robot: Robot, q: np.ndarray) -> tuple[float, float]:
    """(pitch, roll) of the trunk (rad)."""
    if robot.root == "planar":
        return float(q[2]), 0.0
    x, y, z, w = q[3:7].tolist()
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    return pitch, roll


class Simulation:
    """``controller`` offers ``reset(t, q, v, u0)``, ``step(t, q, v, contact) -> u`` and ``terms`` (its
    :class:`~wbc.context.TickTerms` of the tick, whose actuator envelope the plant applies)."""

    def __init__(self, robot: Robot, controller, config: SimConfig | None = None, observers=()) -> None:
        import mujoco

        route_mujoco_warnings(mujoco)
        self._mujoco = mujoco
        self.robot = robot
        self.controller = controller
        self.config = config or SimConfig()
        self.m = robot.mj_model
        self.d = mujoco.MjData(self.m)
        self.plant = Plant(robot, self.config.sensors)
        self.contacts = FootContacts(robot)
        self.observers = list(observers)  # callables (sim, t) run every tick, e.g. a video recorder
        self.substeps = max(1, round(self.config.control_dt_s / self.m.opt.timestep))
        self.perturbations: list = []  # (t_start, t_end, body, world force (3,)) pushes

    def set_state(self, q: np.ndarray, v: np.ndarray, u0: np.ndarray | None = None) -> None:
        mujoco = self._mujoco
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[:], self.d.qvel[:] = self.robot.to_mujoco(q, v)
        if u0 is not None and self.m.na:
            self.d.act[:] = u0
        mujoco.mj_forward(self.m, self.d)

    def push(self, t_start: float, duration_s: float, force_n, body: str | None = None) -> None:
        self.perturbations.append((t_start, t_start + duration_s, body or self.robot.trunk_frame, np.asarray(force_n)))

    def run(self, progress=None) -> SimLog:
        mujoco, m, d, robot, cfg = self._mujoco, self.m, self.d, self.robot, self.config
        slog = SimLog()
        n_ticks = int(round(cfg.duration_s / cfg.control_dt_s))
        z_stand = robot.q_standing[1 if robot.root == "planar" else 2]
        zi = 1 if robot.root == "planar" else 2
        q, v = robot.from_mujoco(d.qpos, d.qvel)
        self.controller.reset(d.time, q, v, u0=d.act.copy() if m.na else None)
        t_wall = time.perf_counter()
        for k in range(n_ticks):
            t = d.time
            q, v = robot.from_mujoco(d.qpos, d.qvel)
            if not math.isfinite(float(q.sum() + v.sum())):  # a NaN or inf anywhere shows in the sum
                slog.status = f"diverged: non-finite state at t={t:.4f} s"
                log.error("simulation %s; keeping the log so far", slog.status)
                break
            contact, forces = self.contacts.measure(m, d)
            qm, vm = self.plant.measure(q, v)
            u_cmd = self.controller.step(t, qm, vm, contact)
            terms = self.controller.terms  # the actuator envelope at this state, computed by the controller
            u = self.plant.clip(u_cmd, terms.force_lo, terms.force_hi)
            d.ctrl[:] = u
            self._apply_pushes(t)
            if k % cfg.log_every_ticks == 0:
                slog.t.append(t)
                slog.q.append(q)
                slog.v.append(v)
                slog.u_cmd.append(np.array(u_cmd))
                slog.u.append(d.actuator_force.copy())
                slog.contact.append(contact.copy())
                slog.foot_forces.append(forces.copy())
                info = getattr(self.controller, "tick_info", None)
                if info is not None:
                    for key, val in info().items():
                        slog.extra.setdefault(key, []).append(val)
            for obs in self.observers:
                obs(self, t)
            mujoco.mj_step(m, d, nstep=self.substeps)
            if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
                slog.status = f"diverged: MuJoCo reported bad accelerations at t={d.time:.4f} s"
                log.error("simulation %s; keeping the log so far", slog.status)
                break
            pitch, roll = trunk_tilt(robot, q)
            if q[zi] < cfg.fall_height_fraction * z_stand or max(abs(pitch), abs(roll)) > cfg.fall_tilt_rad:
                slog.fell = True
                slog.fall_time_s = float(t)
                slog.status = f"fell at t={t:.3f} s"
                break
            if progress is not None:
                progress(k, n_ticks, t)
        else:
            slog.status = "completed"
        slog.wall_s = time.perf_counter() - t_wall
        return slog

    def _apply_pushes(self, t: float) -> None:
        if not self.perturbations:
            return
        self.d.xfrc_applied[:] = 0.0
        for t0, t1, body, f in self.perturbations:
            if t0 <= t < t1:
                bid = self.m.body(body).id
                self.d.xfrc_applied[bid, :3] += f
