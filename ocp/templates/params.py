"""Typed, frozen parameter dataclasses of the templates (units in the field names).

A template is data: a :class:`BodyParams`, a tuple of :class:`LegParams` (hip position in the body
frame, spring-damper leg), a tuple of :class:`LegGroup` (legs that share a touch-down angle, a thrust
and a pitch role), a cyclic contact schedule of :class:`Phase` (the state machine's states) and
:class:`ControlParams` (laws and gains). The four models of the paper differ only by these values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ocp import OcpError
from robots.errors import choices_message

from .conventions import GRAVITY_M_S2

#: how the touch-down angle is computed from the speed error
SPEED_LAWS = ("foot_offset", "neutral_angle")
#: how pitch is controlled
PITCH_MODES = ("hip_torque", "differential_thrust")
#: when the stance thrust acts
THRUST_PHASES = ("stance", "decompression")


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise OcpError(f"{name} must be a positive finite number, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise OcpError(f"{name} must be a non-negative finite number, got {value!r}")


@dataclass(frozen=True)
class BodyParams:
    """Rigid body in the sagittal plane (mass and pitch inertia about the centre of mass)."""

    mass_kg: float
    pitch_inertia_kg_m2: float
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        _positive("mass_kg", self.mass_kg)
        _positive("pitch_inertia_kg_m2", self.pitch_inertia_kg_m2)
        _positive("gravity_m_s2", self.gravity_m_s2)


@dataclass(frozen=True)
class LegParams:
    """A massless spring-damper-thrust leg hinged at a hip fixed in the body frame.

    ``splay_rad`` is added to its group's world touch-down angle (D-SLIP / gallop: leading leg
    ``-theta_g/2``, following leg ``+theta_g/2``). ``retraction_m`` is the paper's swing retraction
    ``Delta l``. The leg lifts off when its axial force reaches zero or its length reaches
    ``max_length_m``.
    """

    name: str
    hip_x_m: float
    hip_z_m: float
    stiffness_n_per_m: float
    damping_n_s_per_m: float
    rest_length_m: float
    max_length_m: float
    retraction_m: float = 0.0
    splay_rad: float = 0.0

    def __post_init__(self) -> None:
        _positive(f"leg {self.name}: stiffness_n_per_m", self.stiffness_n_per_m)
        _non_negative(f"leg {self.name}: damping_n_s_per_m", self.damping_n_s_per_m)
        _positive(f"leg {self.name}: rest_length_m", self.rest_length_m)
        _non_negative(f"leg {self.name}: retraction_m", self.retraction_m)
        if not self.max_length_m > self.rest_length_m:
            raise OcpError(
                f"leg {self.name}: max_length_m ({self.max_length_m!r}) must exceed rest_length_m "
                f"({self.rest_length_m!r})"
            )
        if self.retraction_m >= self.rest_length_m:
            raise OcpError(f"leg {self.name}: retraction_m {self.retraction_m!r} must be below rest length")


@dataclass(frozen=True)
class LegGroup:
    """Legs that share a touch-down angle, a thrust and a pitch role.

    ``pitch_sign`` is the sign with which the differential-thrust pitch force ``F_p`` enters the
    group's legs (front +1, hind -1, 0 for hip-torque pitch control). ``robot_legs`` maps a template
    leg to the real legs it stands for (bound: front virtual leg -> FL + FR, each carrying half).
    """

    name: str
    legs: tuple[str, ...]
    pitch_sign: int = 0


@dataclass(frozen=True)
class Phase:
    """One state of the event-driven state machine: its name and the legs in stance."""

    name: str
    stance: frozenset[str]


@dataclass(frozen=True)
class Gains:
    """The paper's three PID triples (``speed``, ``height``, ``pitch``) plus the height feed-forward.

    Units (this project's reading; the paper does not state them):

    * speed, ``foot_offset`` law: m of foot offset per m/s (kp, ki per stride, kd per stride);
      ``neutral_angle`` law: rad per m/s.
    * height: N of thrust per m of apex-height error (ki per stride); ``thrust_ff_n`` is F_cc.
    * pitch, ``hip_torque``: N m per rad (kp), N m per rad per stride (ki), N m s per rad (kd);
      ``differential_thrust``: N per rad (kp, ki per stride), N s per rad (kd).
    """

    speed_kp: float
    speed_ki: float
    speed_kd: float
    height_kp_n_per_m: float
    height_ki_n_per_m: float
    height_kd: float
    pitch_kp: float
    pitch_ki: float
    pitch_kd: float
    thrust_ff_n: float


@dataclass(frozen=True)
class ControlParams:
    """Control laws, set-points and timing of the controller (see :mod:`.controller`)."""

    gains: Gains
    speed_law: str
    pitch_mode: str
    apex_height_m: float
    pitch_setpoint_rad: float = 0.0
    #: hip torque only while at least this many legs of the group are in stance (D-SLIP: 2)
    torque_min_stance_legs: int = 1
    #: largest world touch-down angle (rad)
    max_touchdown_angle_rad: float = 0.75
    #: swing angle reaches its target after min(T_s, swing_fraction * last air time)
    swing_fraction: float = 0.8
    #: largest mean-to-peak foot speed of the swing (m/s, relative to the hip; None: no limit): the
    #: swing then lasts at least ``1.5 |a_td - a_keep| l0 / max_swing_foot_speed_m_s`` (the peak
    #: speed of the smooth-step angle profile), never beyond ``swing_fraction * last air time``.
    #: Massless template legs need no limit; a robot's legs do (actuator speed limits)
    max_swing_foot_speed_m_s: float | None = None
    #: anti-windup of the speed integral: ``|ki sum(v - v_d)|`` held below this many metres of foot
    #: offset (``foot_offset`` law) or radians (``neutral_angle``); None: unbounded (the paper)
    max_speed_integral: float | None = None
    #: differential-thrust pitch-rate gain (N s/rad) added to ``gains.pitch_kd`` on a robot (template
    #: mode) only: what the massless template's rocking needs none of (see ``TUNED_REASONS``)
    robot_pitch_kd: float = 0.0
    #: on a robot (template mode), brake swing feet that lift off lengthening so that they stop at
    #: the leg's ``max_length_m`` (see :mod:`wbc.sources.template`); massless template legs stop at once
    arrest_swing_extension: bool = False
    #: leg fully re-extended at extend_fraction * last air time
    extend_fraction: float = 0.75
    #: stance hip-torque pitch servo added to differential thrust (tuned quadruped presets; the
    #: paper's quadruped templates have none): tau = kp (pitch - pitch_d) + kd pitch_rate, N m
    hip_pitch_kp_nm_per_rad: float = 0.0
    hip_pitch_kd_nm_s_per_rad: float = 0.0
    #: when the stance thrust (height and differential-thrust pitch share) acts: the whole stance
    #: (the paper's formula) or only after the deepest compression (Raibert's decompression thrust)
    thrust_phase: str = "stance"
    #: a swing leg re-extends only once the state machine is in the state before its group's stance
    arm_by_schedule: bool = False
    #: thrust clamp (N), per group: min_thrust_n <= thrust <= max_thrust_n (negative: a shorter push)
    max_thrust_n: float = 3000.0
    min_thrust_n: float = -200.0

    def __post_init__(self) -> None:
        if self.speed_law not in SPEED_LAWS:
            raise OcpError(choices_message("speed law", self.speed_law, SPEED_LAWS))
        if self.pitch_mode not in PITCH_MODES:
            raise OcpError(choices_message("pitch mode", self.pitch_mode, PITCH_MODES))
        _positive("apex_height_m", self.apex_height_m)
        if self.max_swing_foot_speed_m_s is not None:
            _positive("max_swing_foot_speed_m_s", self.max_swing_foot_speed_m_s)
        if self.max_speed_integral is not None:
            _positive("max_speed_integral", self.max_speed_integral)
        if self.thrust_phase not in THRUST_PHASES:
            raise OcpError(choices_message("thrust phase", self.thrust_phase, THRUST_PHASES))


@dataclass(frozen=True)
class TemplateModel:
    """Everything the engine and the controller need: body, legs, groups, schedule, control."""

    name: str
    body: BodyParams
    legs: tuple[LegParams, ...]
    groups: tuple[LegGroup, ...]
    schedule: tuple[Phase, ...]
    control: ControlParams
    #: real robot legs (FL, FR, HL, HR) each template leg stands for, with the share of its force
    robot_legs: dict[str, tuple[str, ...]] = field(default_factory=dict)
    #: initial pitch (rad) of a start from rest (breaks the front/hind symmetry of a bound)
    initial_pitch_rad: float = 0.0
    #: initial pitch rate (rad/s) of a start from rest (sets the bound's pitch oscillation going)
    initial_pitch_rate_rad_s: float = 0.0
    preset: str = "tuned"
    notes: str = ""

    def __post_init__(self) -> None:
        names = [leg.name for leg in self.legs]
        if len(set(names)) != len(names):
            raise OcpError(f"template {self.name}: leg names must be unique, got {names}")
        grouped = [n for g in self.groups for n in g.legs]
        if sorted(grouped) != sorted(names):
            raise OcpError(f"template {self.name}: groups {grouped} must partition the legs {names}")
        for ph in self.schedule:
            unknown = set(ph.stance) - set(names)
            if unknown:
                raise OcpError(choices_message("leg", sorted(unknown)[0], names))

    def leg(self, name: str) -> LegParams:
        for leg in self.legs:
            if leg.name == name:
                return leg
        raise OcpError(choices_message("leg", name, [leg.name for leg in self.legs]))
