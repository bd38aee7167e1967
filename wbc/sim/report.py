"""Summary metrics, paper-style plots (Figures 12 and 14) and offscreen video of a simulation run."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from robots.description import LEG_ORDER
from robots.files import atomic_path
from robots.robot import Robot
from wbc.sim.harness import SimLog, trunk_tilt


def world_forward_speed(robot: Robot, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Trunk forward speed in the world frame (m/s) along a logged trajectory."""
    i = robot.state_map.v_idx[0]
    return np.array([robot.state_map.to_mujoco(q, v)[1][i] for q, v in zip(Q, V, strict=True)])


def heading_velocity(robot: Robot, Q: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, lateral, yaw) of the trunk along a logged trajectory: its horizontal velocity along
    and across its heading (the trunk's yaw; m/s, lateral positive to the left) and the yaw itself (rad,
    wrapped). The forward speed of a turning run is along where the trunk points, as its set-point is;
    on rails the yaw is 0 and the forward speed the world's."""
    rk = robot.root_kind
    vx = world_forward_speed(robot, Q, V)
    vy = np.array([rk.world_velocity(q, v)[0][1] for q, v in zip(Q, V, strict=True)])
    R = [rk.rotation(q) for q in Q]
    yaw = np.array([math.atan2(float(r[1, 0]), float(r[0, 0])) for r in R])
    c, s = np.cos(yaw), np.sin(yaw)
    return c * vx + s * vy, c * vy - s * vx, yaw


def heading_distance(robot: Robot, Q: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Distance run along the trunk's heading (m): the forward position's increments along the
    mid-sample yaw, from the first sample's x (on rails: x itself)."""
    P = np.array([robot.root_kind.position(q) for q in Q])
    if not len(P):
        return np.zeros(0)
    dp = np.diff(P[:, :2], axis=0)
    mid = yaw[:-1] + 0.5 * np.angle(np.exp(1j * (yaw[1:] - yaw[:-1])))
    steps = dp[:, 0] * np.cos(mid) + dp[:, 1] * np.sin(mid)
    return P[0, 0] + np.concatenate([[0.0], np.cumsum(steps)])


def hold_window(profile, duration_s: float) -> tuple[float, float]:
    """``paper`` on the full body: from 5 s after the ramp ends (55 s) to the end of the run (70 s);
    other profiles: their own hold window (after the ramp)."""
    if profile.name == "paper":
        return (55.0, duration_s) if duration_s >= 60.0 else (0.8 * duration_s, duration_s)
    return profile.hold_window(duration_s)


#: a run whose mean forward speed over its last ``SPEED_WINDOW_S`` is further than ``SPEED_TOLERANCE``
#: of the set-point from it has "lost speed" (and at least ``SPEED_FLOOR_FROUDE`` sqrt(g l0): in place)
SPEED_WINDOW_S = 3.0
SPEED_TOLERANCE = 0.10
SPEED_FLOOR_FROUDE = 0.05


def speed_verdict(robot: Robot, t: np.ndarray, vx: np.ndarray, speed_fn, window_s: float = SPEED_WINDOW_S) -> dict:
    """Mean forward speed over the last ``window_s`` of a run against the set-point's mean there."""
    if not t.size:
        return {"lost_speed": False}
    w = t >= t[-1] - window_s
    mean = float(vx[w].mean())
    setpoint = float(np.mean([speed_fn(s) for s in t[w][:: max(1, int(w.sum()) // 100)]]))
    tol = max(SPEED_TOLERANCE * abs(setpoint), SPEED_FLOOR_FROUDE * math.sqrt(9.81 * robot.leg_rest_length_m))
    return {
        "lost_speed": abs(mean - setpoint) > tol,
        "final_mean_speed_m_s": mean,
        "final_setpoint_m_s": setpoint,
        "final_window_s": [float(t[w][0]), float(t[-1])],
        "speed_tolerance_m_s": tol,
    }


def summarize(robot: Robot, slog: SimLog, controller, profile, duration_s: float, touchdown_times: list[float]) -> dict:
    """The run's numbers. ``status`` is the harness's (``completed``, ``fell at ...``, ``diverged ...``,
    ``interrupted ...``), except that a completed run that ends more than 10 % off its set-point (mean
    over the last 3 s; :func:`speed_verdict`) is ``lost speed: ...``."""
    A = slog.arrays()
    t = A["t"]
    out: dict = {
        "robot": robot.name,
        "root": robot.root,
        "status": slog.status,
        "fell": bool(slog.fell or slog.status.startswith("diverged")),
        "sim_time_s": float(t[-1]) if t.size else 0.0,
        "wall_s": round(slog.wall_s, 3),
    }
    t0, t1 = hold_window(profile, duration_s)
    speed_fn = profile.speed
    out["hold_window_s"] = [t0, t1]
    forward, lateral, yaw = heading_velocity(robot, A["q"], A["v"]) if t.size else (np.zeros(0),) * 3
    x = heading_distance(robot, A["q"], yaw)
    # stride-averaged speed (along the heading) between successive touch-downs of the first leg
    errs = []
    td = [s for s in touchdown_times if t0 <= s <= t1]
    if len(td) >= 2:
        xs = np.interp(td, t, x)
        for a, b, xa, xb in zip(td[:-1], td[1:], xs[:-1], xs[1:], strict=True):
            errs.append((xb - xa) / (b - a) - 0.5 * (speed_fn(a) + speed_fn(b)))
    out["strides_in_hold_window"] = len(errs)
    reached = out["sim_time_s"] >= t1 - 0.01
    out["speed_rms_error_m_s"] = float(math.sqrt(np.mean(np.square(errs)))) if errs and reached else None
    if t.size:
        pitch = np.array([trunk_tilt(robot, q)[0] for q in A["q"]])
        out["max_abs_pitch_rad"] = float(np.abs(pitch).max())
        w = (t >= t0) & (t <= t1)
        out["max_abs_pitch_hold_rad"] = float(np.abs(pitch[w]).max()) if w.any() else None
        u = A["u"]
        lim = robot.limits
        ratio = np.where(u >= 0, u / lim.force_max, u / lim.force_min)
        out["max_actuator_force_ratio"] = float(ratio.max())
        # forward and lateral: along and across the trunk's heading (world x and y when it runs straight)
        out["mean_speed_hold_m_s"] = float(forward[w].mean()) if w.any() else None
        rk = robot.root_kind
        ang = np.array([rk.world_velocity(q, v)[1] for q, v in zip(A["q"], A["v"], strict=True)])
        roll = np.array([rk.tilt(q)[1] for q in A["q"]])
        out["max_abs_roll_rad"] = float(np.abs(roll).max())
        out["mean_yaw_rate_hold_rad_s"] = float(ang[w, 2].mean()) if w.any() else None
        out["mean_lateral_speed_hold_m_s"] = float(lateral[w].mean()) if w.any() else None
        verdict = speed_verdict(robot, t, forward, speed_fn)
        out.update(verdict)
        if slog.status == "completed" and verdict["lost_speed"]:
            out["status"] = (
                f"lost speed: {verdict['final_mean_speed_m_s']:.2f} m/s over the last {SPEED_WINDOW_S:g} s "
                f"against {verdict['final_setpoint_m_s']:.2f} m/s"
            )
    source = getattr(controller, "source", None)
    if source is not None:
        out.update(source.summary(out["sim_time_s"]))
    out["qp_failures"] = int(getattr(controller, "failures", 0))
    out["qp_soft_fallbacks"] = int(getattr(controller, "soft_fallbacks", 0))
    out["qp_moving_soft"] = int(getattr(controller, "moving_soft", 0))
    out["qp_iterate_fallbacks"] = int(getattr(controller, "iterate_fallbacks", 0))
    out["qp_held_last_command"] = int(getattr(controller, "held", 0))
    times = controller.times.summary() if hasattr(controller, "times") else {}
    total = times.get("total_us", {"median": None, "p99": None})
    out["controller_step_us"] = {k: (round(v, 1) if v is not None else None) for k, v in total.items()}
    out["controller_breakdown_us"] = {k: {kk: round(vv, 1) for kk, vv in v.items()} for k, v in times.items()}
    out["real_time_factor"] = round(out["sim_time_s"] / slog.wall_s, 3) if slog.wall_s > 0 else None
    return out


def disturbance_onsets(reports: list[dict]) -> list[tuple[float, str]]:
    """(time, spec) of every disturbance that acted: a push's start, a timed change's onset, the
    first touch-down on terrain."""
    out = []
    for d in reports:
        felt = d.get("felt") or {}
        t = felt.get("start_s") if d["family"] == "push" else d.get("applied_at_s")
        if d["family"] in ("step", "slope", "rough"):
            x0 = d.get("x_m", 0.0)
            t = min((td["t_s"] for td in felt.get("touchdowns", []) if td["x_m"] >= x0), default=None)
        if t is not None:
            out.append((float(t), d["spec"]))
    return out


def plot(robot: Robot, slog: SimLog, path: Path, title: str, speed_fn=None, leg_names=None) -> None:
    """Speed (with set-point), trunk height, pitch, leg lengths, ground forces and phases against time;
    dotted lines where disturbances began."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    A = slog.arrays()
    t = A["t"]
    if not t.size:
        return
    zi = robot.root_kind.height_index
    pitch = np.array([trunk_tilt(robot, q)[0] for q in A["q"]])
    vx = heading_velocity(robot, A["q"], A["v"])[0]
    fig, ax = plt.subplots(6, 1, figsize=(10, 13), sharex=True)
    ax[0].plot(t, vx, lw=0.6, label="trunk forward speed (along its heading)")
    if speed_fn is not None:
        ax[0].plot(t, [speed_fn(s) for s in t], "k--", lw=1.0, label="set-point")
    ax[0].set_ylabel("speed [m/s]")
    ax[0].legend(loc="upper left", fontsize=8)
    ax[1].plot(t, A["q"][:, zi], lw=0.6)
    ax[1].set_ylabel("trunk height [m]")
    ax[2].plot(t, pitch, lw=0.6)
    ax[2].set_ylabel("pitch about +y [rad]\n(nose-down +)")
    if "leg_length_m" in A:
        L = A["leg_length_m"]
        for j in range(L.shape[1]):
            ax[3].plot(t, L[:, j], lw=0.6, label=(leg_names[j] if leg_names else f"leg {j}"))
        ax[3].legend(loc="upper left", fontsize=8, ncol=4)
    ax[3].set_ylabel("leg length [m]")
    F = A["foot_forces"]
    for i, foot in enumerate(LEG_ORDER):
        ax[4].plot(t, F[:, i, 2], lw=0.6, label=f"{foot} vertical")
    ax[4].set_ylabel("ground force [N]")
    ax[4].legend(loc="upper left", fontsize=8, ncol=4)
    C = A["contact"]
    for i in range(C.shape[1]):
        on = C[:, i].astype(bool)
        ax[5].fill_between(t, i + 0.1, i + 0.9, where=on, step="post", lw=0)
    ax[5].set_yticks([0.5, 1.5, 2.5, 3.5], list(LEG_ORDER))
    ax[5].set_ylabel("stance")
    ax[5].set_xlabel("time [s]")
    onsets = disturbance_onsets(slog.disturbances)
    for a in ax:
        a.grid(alpha=0.3)
        for t_on, _ in onsets:
            a.axvline(t_on, color="tab:red", ls=":", lw=1.0)
    for t_on, spec in onsets:
        ax[0].annotate(
            spec,
            (t_on, 1.0),
            xycoords=("data", "axes fraction"),
            fontsize=7,
            color="tab:red",
            rotation=90,
            va="top",
            ha="right",
        )
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def check_video_writer(path: Path) -> None:
    """Before a run: the video's format is known and its encoder is installed (one line otherwise)."""
    from wbc import WbcError

    suffix = Path(path).suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise WbcError(f"video file {str(path)!r} must end in .mp4 or .gif")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg

            imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError) as exc:
            raise WbcError(
                f"cannot write {Path(path).name}: MP4 needs imageio-ffmpeg and its ffmpeg ({exc}); or give a .gif file"
            ) from None
    folder = Path(path).parent
    if folder.exists() and not (folder.is_dir() and os.access(folder, os.W_OK)):
        raise WbcError(f"cannot write video {str(path)!r}: {str(folder)!r} is not a writable folder")


class VideoRecorder:
    """Observer for :class:`wbc.sim.Simulation` that renders offscreen (``MUJOCO_GL=egl``) at ``fps``;
    it renders the simulation's own model (the plant: terrain included)."""

    def __init__(self, robot: Robot, fps: int = 30, width: int = 640, height: int = 360) -> None:
        import mujoco

        self._mujoco = mujoco
        self.robot = robot
        self.fps = fps
        self.size = (height, width)
        self.renderer = None
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.distance = 3.5 * robot.leg_rest_length_m / 0.6
        self.camera.azimuth = 90.0
        self.camera.elevation = -12.0
        self.frames: list[np.ndarray] = []
        self._next = 0.0

    def __call__(self, sim, t: float) -> None:
        if self.renderer is None:
            self.renderer = self._mujoco.Renderer(sim.m, *self.size)
            self.camera.trackbodyid = sim.m.body(self.robot.trunk_frame).id
        if t + 1e-9 >= self._next:
            self.renderer.update_scene(sim.d, self.camera)
            self.frames.append(self.renderer.render().copy())
            self._next += 1.0 / self.fps

    def save(self, path: Path) -> Path:
        path = Path(path)
        if path.suffix.lower() == ".gif":
            from PIL import Image

            imgs = [Image.fromarray(f) for f in self.frames]
            with atomic_path(path) as tmp:
                imgs[0].save(tmp, save_all=True, append_images=imgs[1:], duration=int(1000 / self.fps), loop=0)
            return path
        try:
            import imageio_ffmpeg
        except ImportError:
            from wbc import WbcError

            raise WbcError(
                f"cannot write {path.name}: MP4 needs imageio-ffmpeg (pip install imageio-ffmpeg); or give a .gif file"
            ) from None
        h, w = self.frames[0].shape[:2]
        with atomic_path(path) as tmp:
            writer = imageio_ffmpeg.write_frames(str(tmp), (w, h), fps=self.fps, macro_block_size=1)
            writer.send(None)
            for f in self.frames:
                writer.send(np.ascontiguousarray(f))
            writer.close()
        return path
