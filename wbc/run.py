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
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ocp import gaits
from robots.errors import choices_message
from robots.files import atomic_write_json, atomic_write_npz
from wbc import WbcError

if TYPE_CHECKING:
    from wbc.gait_mode import SpeedLoop

log = logging.getLogger("cursorial.sim")

#: the gaits a run can ask for (:mod:`ocp.gaits`; template mode takes those with a template)
GAITS = gaits.names()
CONTROLLERS = ("qp", "baseline")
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
    #: :mod:`wbc.disturbances` SPECs (``push:t=10,impulse=400``, ``latency:2``, ...) or their values
    disturbances: tuple = ()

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
        if self.video is not None:
            from wbc.report import check_video_writer

            check_video_writer(Path(self.video))
        parse_sim_profile(self.profile)
        self.parsed_disturbances()

    def parsed_disturbances(self) -> tuple:
        from wbc.disturbances import parse_all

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


def template_mode_config():
    """QP weights for template mode: the template's forces drive the trunk; the trunk task only
    holds what the planar template does not control (lateral position, roll, yaw). The posture task
    only acts on swing legs: on a stance leg its joint damping resists the leg's sweep under the
    trunk, which the QP can only give by bending the ground forces away from the template's (about
    100 N of braking per stance at 3 m/s).

    Without rails the lateral axes weigh 10: at 1 the yaw of the bound in place grew about 3x per
    half second (pitch, the trunk's intermediate principal axis, oscillates by 0.3-0.4 rad) and the
    robot fell at 5 s with 0.002 m/s velocity noise; at 10 y, roll and yaw stay within 0.002 m and
    rad, and the noise-free ``const:3`` run holds 3 m/s to 54 s."""
    from wbc.qp import WbcConfig
    from wbc.tasks import TrunkGains

    return WbcConfig(
        trunk=TrunkGains(weight=(0.0, 10.0, 0.0, 10.0, 0.0, 10.0)), posture_weight=0.01, posture_stance_weight=0.0
    )


def gait_mode_config():
    """QP weights for gait mode: the gait's trunk motion and forces are both references.

    With one leg pair in stance the planar trunk has three degrees of freedom (x, z, pitch) and the
    pair two: the trunk task cannot meet all three, and pitch errors (which the next flight turns into
    a late or early touch-down) matter more than a transient speed error. Pitch weighs 3, forward
    speed 0.1 (the phase clock and the force reference carry the speed).

    The posture task (the gait's joint angles, rates and accelerations) weighs 0.3: at 1.0 it
    overrode the trunk and swing tasks (the 3 m/s bound fell at 3.5 s; at 0.5 its speed decayed to
    zero in 8 s), at 0.1 and below the speed crept up (4.3 m/s after 10 s at 0.1, a fall at 0.03).

    Without rails the lateral axes (y, roll, yaw) weigh 10, as in template mode: at 1 the free-root
    3 m/s bound with 0.002 m/s velocity noise completed 20 s in 3 of 4 runs with 241-316 QP
    failures; at 10, 4 of 4 with 74-92."""
    from wbc.qp import WbcConfig
    from wbc.tasks import TrunkGains

    return WbcConfig(trunk=TrunkGains(weight=(0.1, 10.0, 1.0, 10.0, 3.0, 10.0)), force_weight=3.0, posture_weight=0.3)


#: how far gait mode lets a cylinder stroke beyond the gaits' own envelope (m)
GAIT_STROKE_MARGIN_M = 0.01


@dataclass(frozen=True)
class GaitModeSettings:
    """How gait mode closes the speed loop for one kind of gait: Raibert foot placement
    (:class:`wbc.gait_mode.SpeedLoop`), or a QP stroke range near the gait's own that keeps the feet
    in the plan's workspace (``stroke_margin_m``, see :func:`gait_stroke_range`; None: the
    actuators' full range)."""

    speed_loop: SpeedLoop | None = None
    stroke_margin_m: float | None = None


def gait_mode_settings(gait: str, robot) -> GaitModeSettings:
    """Gait mode's speed loop for ``gait`` on ``robot``: Raibert foot placement
    (:meth:`~wbc.gait_mode.SpeedLoop.for_leg`, gains in Froude units of the leg) with the actuators'
    full strokes on the roots the gait lists in ``GaitSpec.gait_mode.foot_placement_roots``, else no
    speed loop and the QP's stroke range near the gait's own (:func:`gait_stroke_range`). What was
    measured to choose this is in each gait's ``GaitModeHints.reasons`` (``ocp/gaits/``): the
    foot-placement loop works where the stance legs' sweep sets the speed (the planar bound)."""
    from wbc.gait_mode import SpeedLoop

    if robot.root in gaits.get(gait).gait_mode.foot_placement_roots:
        return GaitModeSettings(speed_loop=SpeedLoop.for_leg(robot.leg_rest_length_m), stroke_margin_m=None)
    return GaitModeSettings(speed_loop=None, stroke_margin_m=GAIT_STROKE_MARGIN_M)


def gait_source(robot, reference: str, profile, gait: str | None = None):
    """Gait-mode source from a gait file or a gait-library folder (its contact schedule from the
    files' meta); the run starts on the gait's first node (its state at phase 0), which a flying
    start at the gait's speed matches; with the stroke range its QP keeps the cylinders in
    (:func:`gait_stroke_range`, None: their own) by :func:`gait_mode_settings` of the file's gait."""
    from ocp import gaitfile
    from ocp.library import load_library
    from wbc.gait_mode import GaitMode, GaitTable

    path = Path(reference)
    if path.is_dir():
        lib = load_library(path)
        files = [lib.gait(s, robot, gait=gait) for s in lib.speeds]
    else:
        files = [gaitfile.load(path, robot, gait=gait)]
    tables = [GaitTable(robot, g) for g in files]
    speed = profile.speed if len(tables) > 1 else None
    settings = gait_mode_settings(str(files[0].meta["gait"]), robot)
    # a touch-down snaps the clock only when it is within 0.12 stride of the plan's (a foot that lands
    # later than that restarts its stance where it is, instead of rewinding the trunk reference)
    # a swinging leg's joints weigh 0.7 of a stance leg's in the posture task: at full weight the 3 m/s
    # OCP gallop fell within 3 s; lower, the bound runs faster than its gait (20 s runs: 3.8 m/s at 0.1,
    # 3.55 at 0.5, 3.32 at 0.7, against 3.0 at 1.0)
    source = GaitMode(robot, tables, speed, snap_window=0.12, posture_swing_scale=0.7, speed_loop=settings.speed_loop)
    first = min(tables, key=lambda tb: abs(tb.speed_m_s - profile.speed(0.0))).gait
    strokes = None if settings.stroke_margin_m is None else gait_stroke_range(robot, files, settings.stroke_margin_m)
    return source, first.q[0].copy(), first.v[0].copy(), strokes


def gait_stroke_range(robot, gaits, margin_m: float = GAIT_STROKE_MARGIN_M) -> tuple | None:
    """The fore-aft strokes the gaits use (min, max per horizontal cylinder over every node), widened
    by ``margin_m``: gait mode's QP keeps those cylinders there (the vertical ones keep their own
    range). Without a speed loop (:func:`gait_mode_settings`) a robot that falls behind its gait
    swings its feet ever further forward, lands them ahead of the plan and brakes (3 m/s bound,
    horizontal strokes allowed to +-0.14 m: the hind feet reached +0.135 m against the gait's
    +0.086 m and the run decayed to a stop in 7 s). A stroke range near the gait's own holds the feet
    in the plan's workspace; with the old +-0.10 m strokes the hardware did that by itself. The
    margin matters (3 m/s gaits, 20 s flying starts): 0.005 m let the bound fall at 1.7 s; 0.015 m
    let the free-root bound fall at 20.0 s and the gallop slow to 2.3 m/s; 0.01 m holds all three
    (bound 2.56, gallop 2.86, free-root bound 2.61 m/s).
    None for joint motors."""
    if not robot.actuation.has_strokes:
        return None
    import pinocchio as pin

    data = robot.model.createData()
    lo = np.full(robot.nu, np.inf)
    hi = np.full(robot.nu, -np.inf)
    for gait in gaits:
        for q in gait.q:
            pin.framesForwardKinematics(robot.model, data, q)
            s = robot.actuation.strokes(data)
            np.minimum(lo, s, out=lo)
            np.maximum(hi, s, out=hi)
    fore_aft = robot.actuation.fore_aft_units()
    lo = np.where(fore_aft, lo - margin_m, -np.inf)
    hi = np.where(fore_aft, hi + margin_m, np.inf)
    return lo, hi


def periodic_start(template, profile):
    """For a flying start at V > 0: the template's periodic orbit at V (its apex state and controller
    memory), so the robot starts in step instead of landing both leg pairs at once. None otherwise."""
    from ocp import OcpError
    from ocp.templates.periodic import find_orbit

    v = profile.initial_speed_m_s
    if v <= 0.0:
        return None
    try:
        return find_orbit(template, v)
    except OcpError as exc:
        log.warning("no periodic orbit of %s at %.2f m/s (%s); starting from a level apex", template.name, v, exc)
        return None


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
    from ocp.templates.robot import template_for_robot
    from wbc.disturbances import check_robot
    from wbc.sim import SimConfig, Simulation
    from wbc.template_mode import TemplateMode, flying_start

    request.validate()
    disturbances = request.parsed_disturbances()
    robot = robots.load(request.robot, request.root)
    check_robot(disturbances, robot)
    profile = parse_sim_profile(request.profile)
    duration = request.duration_s or (70.0 if profile.name == "paper" else 20.0)
    if request.reference == "template":
        template = template_for_robot(request.gait, robot, request.preset)
        orbit = periodic_start(template, profile)
        config = template_mode_config()
        source = TemplateMode(
            robot,
            template,
            profile.speed,
            start_memory=orbit.memory if orbit else None,
            swing_kd_1_s=config.swing_kd,
        )
        q0, v0 = flying_start(robot, template, profile.initial_speed_m_s, orbit)
    else:
        source, q0, v0, strokes = gait_source(robot, request.reference, profile, request.gait)
        config = replace(gait_mode_config(), stroke_range_m=strokes)
    if request.controller == "qp":
        from wbc.controller import WholeBodyController

        controller = WholeBodyController(robot, source, config)
    else:
        from wbc.baseline import BaselineController

        controller = BaselineController(robot, source)
    from wbc.plant import SensorModel

    sensors = SensorModel(velocity_noise=request.velocity_noise, seed=int(request.seed))
    sim_config = SimConfig(
        duration_s=duration,
        sensors=sensors,
        disturbances=disturbances,
        track_length_m=track_length_m(profile, duration),
    )
    sim = Simulation(robot, controller, sim_config)
    sim.set_state(q0, v0, np.zeros(robot.nu))
    return SimSetup(robot, controller, sim, profile, duration, source)


def run(request: SimRequest, out_dir: Path, progress=None) -> dict:
    """Run ``request`` and write its outputs into ``out_dir`` (created here, after the run)."""
    from wbc.report import VideoRecorder, plot, summarize

    out_dir = Path(out_dir)
    robot, controller, sim, profile, duration, source = build(request)
    recorder = None
    if request.video:
        recorder = VideoRecorder(robot)
        sim.observers.append(recorder)
    slog = sim.run(progress=progress)
    touchdowns = source.touchdown_times(0)
    summary = summarize(robot, slog, controller, profile, duration, touchdowns)
    summary.update(
        {
            "gait": request.gait,
            "profile": profile.name,
            "reference": request.reference,
            "controller": request.controller,
            "template_preset": request.preset,
            "velocity_noise": request.velocity_noise,
            "seed": int(request.seed),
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
        f"{request.robot} {request.root} {request.gait}, {request.controller}",
        profile.speed,
        source.leg_names,
    )
    if recorder is not None and recorder.frames:
        summary["video"] = str(recorder.save(Path(request.video)))
    atomic_write_json(out_dir / "summary.json", summary)
    return summary
