"""One closed-loop run: robot + reference (template or gait file) + controller (QP or baseline) +
disturbances in the MuJoCo harness; writes ``log.npz``, ``summary.json``, ``plots.png`` and
optionally a video.

Everything a run needs is checked before anything runs or is written (:meth:`SimRequest.validate`
and :func:`build`): the gait, controller, profile, robot, reference file, disturbances, and the
video writer. The output folder is created only when the run has produced its results.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ocp import gaits
from robots.errors import choices_message
from robots.files import atomic_write_json, atomic_write_npz
from wbc import WbcError

log = logging.getLogger("cursorial.sim")

#: the gaits a run can ask for (:mod:`ocp.gaits`; template mode takes those with a template)
GAITS = gaits.names()


def _qp_controller(robot, source, config):
    from wbc.controller import WholeBodyController

    return WholeBodyController(robot, source, config)


def _baseline_controller(robot, source, config):
    """Per-leg impedance control without a QP (the source's QP weights do not apply)."""
    from wbc.baseline import BaselineController

    return BaselineController(robot, source)


def _mpc_controller(robot, source, config):
    """The centroidal MPC (:mod:`wbc.mpc`) planning the source's forces, above the whole-body QP,
    which tracks them with ``MpcSettings.qp_force_weight`` whatever the source's own; a gait source
    holds its speed by foot placement on every gait and root, with the actuators' full strokes
    (free-root 3 m/s bound, 10 s: 2.80 m/s, against 2.65 with the gait's stroke range); the source's
    references ride on the ground the feet sense (:mod:`wbc.sources.ground_relative`)."""
    from wbc.controller import WholeBodyController
    from wbc.sources.ground_relative import GroundRelative
    from wbc.sources.predictive import MpcSettings, PredictiveSource

    if source.use_foot_placement():  # foot placement's strokes and forward weight
        from wbc.sources.gait import gait_mode_config

        config = replace(config, stroke_range_m=None, trunk=gait_mode_config().trunk)
    settings = MpcSettings()
    reach = settings.late_reach_m_s(robot.leg_rest_length_m)
    if reach is not None:  # a late foot reaches for the ground faster (the gallop's hovering second foot)
        source.reach_late_feet(reach)
    if settings.straight_offset_m is not None:  # a straight run's lateral position free (the gallop's roll drift)
        source.free_straight_path(settings.straight_offset_m)
    if settings.stride_clock_snap_window is not None:  # the clock on the plan's cadence (the gallop's split pairs)
        source.snap_stride_clock_within(settings.stride_clock_snap_window)
    config = settings.qp_config(config)
    return WholeBodyController(robot, PredictiveSource(robot, GroundRelative(robot, source), settings), config)


#: the controllers a run can use: name -> (robot, source, QP config) -> controller
CONTROLLER_TYPES = {"qp": _qp_controller, "baseline": _baseline_controller, "mpc": _mpc_controller}
CONTROLLERS = tuple(CONTROLLER_TYPES)
#: the controllers that can steer (a trunk task that tracks the turned reference; the baseline has none)
STEERING_CONTROLLERS = ("qp", "mpc")
#: a steering command rises linearly from zero over this long (s; :class:`wbc.sources.heading.Steering`).
#: Free-root 3 m/s bound under the MPC, ``--yaw-rate 0.5``, seeds 0-3 with 0.01 m/s of velocity noise:
#: a step fell at 0.8-2.1 s, a 2 s ramp at 2.5-4.0 s (docs/mpc.md, "Turning")
STEERING_RAMP_S = 2.0
#: the longest run ``sim`` accepts (simulated s): the log is preallocated for the whole run
MAX_DURATION_S = 600.0


@dataclass(frozen=True)
class SimRequest:
    gait: str = "bound"
    robot: str = "pantograph"
    root: str = "planar"
    profile: str = "paper"
    reference: str = "template"  # or a gait file path
    controller: str = "qp"
    duration_s: float | None = None
    video: str | None = None
    preset: str = "tuned"
    #: white noise on the measured velocities (std, m/s or rad/s) and its seed: runs are chaotic,
    #: so controllers are compared over several seeds
    velocity_noise: float = 0.0
    seed: int = 0
    #: :mod:`wbc.sim.disturbances` SPECs (``push:t=10,impulse=400``, ``latency:2``, ...) or their values
    disturbances: tuple = ()
    #: steering (:mod:`wbc.sources.heading`), from when the speed set-point is first reached: yaw rate
    #: (rad/s, positive left) and lateral speed in the heading frame (m/s, positive left)
    yaw_rate_rad_s: float = 0.0
    lateral_speed_m_s: float = 0.0

    def validate(self) -> None:
        """Everything that can be checked without loading the robot; raises one-line errors."""
        if self.gait not in gaits.names():
            raise WbcError(choices_message("gait", self.gait, gaits.names()))
        if self.reference == "template" and gaits.get(self.gait).template is None:
            raise WbcError(
                f"no template for {self.gait}: template mode runs {', '.join(gaits.with_template())}; "
                f"give the {self.gait} a gait file or library (reference FILE or DIR)"
            )
        if self.controller not in CONTROLLERS:
            raise WbcError(choices_message("controller", self.controller, CONTROLLERS))
        if self.duration_s is not None and not (0 < self.duration_s <= MAX_DURATION_S):
            raise WbcError(f"duration must be a number of seconds in (0, {MAX_DURATION_S:g}], got {self.duration_s!r}")
        if not (self.velocity_noise >= 0.0 and np.isfinite(self.velocity_noise)):
            raise WbcError(f"velocity noise must be a standard deviation >= 0, got {self.velocity_noise!r}")
        if not (isinstance(self.seed, int | np.integer) and 0 <= self.seed < 2**63):
            raise WbcError(f"seed must be a whole number >= 0, got {self.seed!r}")
        self._validate_steering()
        if self.video is not None:
            from wbc.sim.report import check_video_writer

            check_video_writer(Path(self.video))
        parse_sim_profile(self.profile)
        self.parsed_disturbances()

    def _validate_steering(self) -> None:
        from robots.roots import ROOTS

        for name, value, unit in (
            ("yaw rate", self.yaw_rate_rad_s, "rad/s"),
            ("lateral speed", self.lateral_speed_m_s, "m/s"),
        ):
            if not (isinstance(value, int | float | np.floating) and np.isfinite(value)):
                raise WbcError(f"{name} must be a finite number of {unit}, got {value!r}")
        if not self.steering().active:
            return
        steerable = [name for name, root in ROOTS.items() if root.lateral_axes]
        root = ROOTS.get(self.root)
        if root is not None and not root.lateral_axes:
            raise WbcError(
                f"steering (yaw rate, lateral speed) needs a root with lateral axes: root {self.root!r} holds y, "
                f"roll and yaw; use root {', '.join(steerable)}"
            )
        if self.controller not in STEERING_CONTROLLERS:
            raise WbcError(
                f"controller {self.controller!r} cannot steer (it has no trunk task); steering runs with "
                f"controller {', '.join(STEERING_CONTROLLERS)}"
            )
        if self.reference == "template":
            raise WbcError(
                "template mode does not steer yet: steering runs in gait mode (reference: a gait file or library)"
            )

    def steering(self, start_s: float = 0.0):
        """The steering command (:class:`wbc.sources.heading.Steering`) from ``start_s`` on."""
        from wbc.sources.heading import Steering

        return Steering(float(self.yaw_rate_rad_s), float(self.lateral_speed_m_s), float(start_s), STEERING_RAMP_S)

    def parsed_disturbances(self) -> tuple:
        from wbc.sim.disturbances import parse_all

        return parse_all(self.disturbances)


def parse_sim_profile(text: str):
    """The templates' profiles (``paper``, ``const:V``: in place, then the paper's ramp to V) plus
    ``flying:V``: start at V m/s and hold it (short runs, gait-mode tracking)."""
    from ocp.templates.scenario import Profile, parse_profile

    if isinstance(text, str) and text.startswith("flying:"):
        try:
            v = float(text[7:])
        except ValueError:
            v = float("nan")
        if not (np.isfinite(v) and 0.0 <= v <= 20.0):
            raise WbcError(
                f"cannot parse speed profile {text!r}; accepted forms: paper, const:V, flying:V with 0 <= V <= 20"
            )
        return Profile(text, lambda t, v=v: v, v, 20.0, 0.0)
    return parse_profile(text)


class SimSetup(NamedTuple):
    """What :func:`build` makes (unpacks like the tuple it used to be)."""

    robot: object
    controller: object
    sim: object
    profile: object
    duration_s: float
    source: object


def track_length_m(profile, duration_s: float) -> float:
    """How far a run on ``profile`` can get (m): the terrain is built that far."""
    ts = np.linspace(0.0, duration_s, 201)
    v_max = max(abs(float(profile.speed(t))) for t in ts)
    return 1.3 * v_max * duration_s + 20.0


def build(request: SimRequest) -> SimSetup:
    """The robot, controller and simulation of a request, every input checked first."""
    import robots
    from wbc.sim.disturbances import check_robot
    from wbc.sim.harness import SimConfig, Simulation
    from wbc.sim.sensors import SensorModel

    request.validate()
    disturbances = request.parsed_disturbances()
    robot = robots.load(request.robot, request.root)
    check_robot(disturbances, robot)
    profile = parse_sim_profile(request.profile)
    duration = request.duration_s or (70.0 if profile.name == "paper" else 20.0)
    if request.reference == "template":
        from wbc.sources.template import template_source

        setup = template_source(robot, request.gait, request.preset, profile)
    else:
        from wbc.sources.gait import gait_source

        # steering from when the speed set-point is first reached (the end of the profile's ramp)
        steering = request.steering(profile.ramp_end_s)
        setup = gait_source(robot, request.reference, profile, request.gait, steering if steering.active else None)
    controller = CONTROLLER_TYPES[request.controller](robot, setup.source, setup.config)
    sim_config = SimConfig(
        duration_s=duration,
        sensors=SensorModel(velocity_noise=request.velocity_noise, seed=int(request.seed)),
        disturbances=disturbances,
        track_length_m=track_length_m(profile, duration),
    )
    sim = Simulation(robot, controller, sim_config)
    sim.set_state(setup.q0, setup.v0, np.zeros(robot.nu))
    return SimSetup(robot, controller, sim, profile, duration, setup.source)


def run(request: SimRequest, out_dir: Path, progress=None) -> dict:
    """Run ``request`` and write its outputs into ``out_dir`` (created here, after the run)."""
    from wbc.sim.report import VideoRecorder, plot, summarize

    out_dir = Path(out_dir)
    robot, controller, sim, profile, duration, source = build(request)
    recorder = None
    if request.video:
        recorder = VideoRecorder(robot)
        sim.observers.append(recorder)
    slog = sim.run(progress=progress)
    touchdowns = source.touchdown_times(0)
    # a gait sequence is judged against the set-point it played (each gait's speed, ramps across transitions)
    played = getattr(source, "setpoint_profile", None)
    summary = summarize(robot, slog, controller, played(profile) if played else profile, duration, touchdowns)
    sequence = getattr(source, "sequence_summary", None)
    if sequence is not None and sequence():
        summary["sequence"] = sequence()
    summary.update(
        {
            "gait": request.gait,
            "profile": profile.name,
            "reference": request.reference,
            "controller": request.controller,
            "template_preset": request.preset,
            "velocity_noise": request.velocity_noise,
            "seed": int(request.seed),
            "yaw_rate_command_rad_s": float(request.yaw_rate_rad_s),
            "lateral_speed_command_m_s": float(request.lateral_speed_m_s),
            "actuator_saturated_ticks": sim.plant.saturated_ticks,
            "disturbances": slog.disturbances,
        }
    )
    for d in slog.disturbances:
        log.info("disturbance %s: %s", d["spec"], json.dumps(d.get("felt", {}))[:400])
    out_dir.mkdir(parents=True, exist_ok=True)
    arrays = slog.arrays()
    atomic_write_npz(out_dir / "log.npz", arrays)
    plot(
        robot,
        slog,
        out_dir / "plots.png",
        f"{robot.name} {request.root} {request.gait}, {request.controller}",
        profile.speed,
        source.leg_names,
    )
    if recorder is not None and recorder.frames:
        summary["video"] = str(recorder.save(Path(request.video)))
    atomic_write_json(out_dir / "summary.json", summary)
    return summary
