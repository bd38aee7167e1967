"""The paper's four templates as data, and the ``paper`` / ``tuned`` presets.

``build(name, preset)`` returns a :class:`~.params.TemplateModel`. Every template is a body, legs
(hips in the body frame), leg groups and a contact schedule; nothing here is code per gait.

Values the paper does not print (pitch inertia, hip positions, apex set-points) follow
``pantograph-model.md``: the quadruped templates use the pantograph's 75 kg, ``I_yy`` 6.0 kg m^2 and
hips at x = +-0.35 m; the 50 kg SLIP / D-SLIP prototypes a 1.7 kg m^2 pitch inertia (a 0.6 x 0.2 m
slab). See :data:`PRESET_NOTES` for the reason of every tuned change.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ocp import OcpError
from robots.errors import choices_message

from .params import BodyParams, ControlParams, Gains, LegGroup, LegParams, Phase, TemplateModel

THETA_G_RAD = math.pi / 18  # lead-follow leg angle (Tables 2, 4)
TEMPLATES = ("slip", "dslip", "bound", "gallop")
PRESETS = ("paper", "tuned")

# Tables 1-4 as printed: (speed kp, ki, kd), (height kp, ki, kd), (pitch kp, ki, kd), F_cc (N)
_PAPER_GAINS = {
    "slip": Gains(1.1, 0.0, 0.2, 10.0, 60.0, 0.0, 50.0, 40.0, 0.0, 140.0),
    "dslip": Gains(1.5, 0.05, 0.0, 60.0, 120.0, 0.0, 70.0, 200.0, 5.0, 300.0),
    "bound": Gains(4.0, 0.3, 0.0, 0.35, 0.8, 0.0, 0.2, 1.5, 0.0, 500.0),
    "gallop": Gains(2.5, 0.01, 0.2, 2.0, 4.0, 0.0, 0.5, 1.5, 0.0, 500.0),
}

_TUNED_GAINS = {
    "slip": Gains(0.05, 0.01, 0.0, 1000.0, 300.0, 0.0, 200.0, 0.0, 20.0, 100.0),
    "dslip": Gains(0.05, 0.03, 0.0, 2000.0, 600.0, 0.0, 200.0, 0.0, 20.0, 150.0),
    "bound": Gains(0.025, 0.005, 0.0, 3000.0, 1000.0, 0.0, 2000.0, 500.0, 0.0, 300.0),
    "gallop": Gains(0.1, 0.02, 0.0, 3000.0, 1000.0, 0.0, 2000.0, 500.0, 0.0, 300.0),
}

PRESET_NOTES = {
    "paper": (
        "Tables 1-4 as printed, read in SI units (speed gain in m of foot offset, or rad, per m/s; height "
        "gain in N per m of apex error; pitch gain in N m (hip torque) or N (differential thrust) per "
        "rad), with the physically derived signs of the controller module. Under these units every "
        "template falls within seconds: the gains were tuned for the paper's (unstated) units."
    ),
    "tuned": (
        "the paper's laws and structure, retuned gains; see TUNED_REASONS (its full-robot run counts were "
        "measured before the robot's stance springs rested at the commanded touch-down length; the counts "
        "since are in wbc.template_mode and the README)"
    ),
}

#: why each tuned gain differs from Tables 1-4 (same laws, same thrust timing)
TUNED_REASONS = {
    "speed_kp": (
        "paper 1.1-4 m (or rad) per m/s asks for a foot offset of metres per m/s of error on a 0.6 m leg "
        "and saturates the touch-down angle at once; 0.05 m (rad) per m/s is a Raibert-size gain (gallop: 0.1 rad "
        "per m/s, see speed_ki). Bound: 0.025 m per m/s, with its speed integral held within 10 cm: on the full "
        "robot in template mode (paper profile, runs with 0.002 m/s velocity noise) the bound then reaches "
        "4.8-4.9 m/s at the 5 m/s set-point and holds it to 70 s in 10 of 12 runs, where 0.05 and 8 cm "
        "saturated near 4.65 m/s (4 of 4 runs); the template alone tracks the paper profile with an RMS of "
        "0.07 m/s instead of 0.05"
    ),
    "speed_ki, speed_kd": (
        "ki 0.01 (SLIP), 0.03 (D-SLIP), 0.005 (bound) per stride on the stride-averaged speed "
        "error removes the steady error without the period-2 speed oscillation larger values start; "
        "kd set to 0 (it only amplified the stride-to-stride speed ripple). Gallop: kp 0.1 rad per m/s, ki 0.02 "
        "per stride: the template tracks the paper profile as well (RMS 0.008 m/s instead of 0.010) and the full "
        "robot, whose neutral angle is biased by what the massless template legs do not have (foot impacts, leg "
        "inertia), lags the 0.125 m/s^2 ramp by 0.1-0.15 m/s instead of 0.3-0.6 m/s over 12-30 s"
    ),
    "height_kp_n_per_m, height_ki_n_per_m": (
        "a thrust held over the whole stance does net work of only about F^2/k per stance, so centimetres "
        "of apex error need thousands of N per m: 1000/300 (SLIP), 2000/600 (D-SLIP), 3000/1000 (bound, "
        "gallop); the printed 0.35-60 N/m leave the apex uncontrolled"
    ),
    "pitch": (
        "SLIP/D-SLIP hip torque: PD 200 N m/rad, 20 N m s/rad (the printed ki 40-200 per stride winds up "
        "and the 0-5 damping lets the pitch ring); bound/gallop differential thrust: 2000 N/rad and "
        "500 N/rad per stride (0.2-0.5 N/rad cannot move a 6 kg m^2 body)"
    ),
    "max_speed_integral": (
        "bound only: the speed integral's share of the foot offset is held within 10 cm (anti-windup; the "
        "paper has none). The template never reaches it; on the full robot, whose speed saturates below "
        "the set-point, it keeps the feet from landing ever further behind the hips"
    ),
    "gallop leg stiffness": (
        "15 kN/m per leg instead of Table 4's 10 kN/m (the bound's real legs have Table 3's 15 kN/m). On the "
        "full robot a stance foot sweeps back under its hip by about v T_s; at 4-5 m/s the 10 kN/m legs' "
        "stance (0.085-0.1 s) took the leading hind foot to the rear end of its fore-aft stroke (-0.13 of "
        "+-0.14 m) and had it lift off lengthening fast onto the straight-knee singularity, where the "
        "gallop fell (44-47 s of the paper profile, 6 of 6 noisy runs). 15 kN/m shortens the stance to "
        "0.06-0.07 s at 5 m/s: 49-51 s with 10 kN/m's template-mode settings (6 runs); 12.5 kN/m gave "
        "47-48 s; 17.5-20 kN/m drifted to a pronk near 3 m/s (the front-hind phase lag decayed, 33-40 s)"
    ),
    "arrest_swing_extension": (
        "gallop only: on the full robot a foot that lifts off far behind its hip lengthens at 2.5-3 m/s (at "
        "4-5 m/s) and the swing task's damping let it run on to 0.70 m, the straight knee, where the leg "
        "can no longer be shortened; braking it to stop at max_length_m (0.68 m) held the runs' largest "
        "post-lift-off length at 0.68-0.69 m. Gallop, paper profile, noisy runs: 10 kN/m legs 47-49 s "
        "instead of 44-47 s; 15 kN/m legs 49-63 s (12 runs, median 51.5 s) instead of 49-51 s; stopping "
        "the feet 1 cm beyond max_length_m (template mode's arrest_overrun_m) 54-64 s (median 57 s). Asking "
        "for the whole stopping deceleration instead of what the damping leaves drifted the 15 kN/m "
        "gallop to a pronk (33-38 s). Off for the bound: with it 1 of 6 runs held 70 s instead of 6 of 6 "
        "(2 of 6 stopping at 0.69 m); it ran on to 5.1-5.8 m/s past its 5 m/s set-point, its speed gains "
        "and integral bound having been tuned on legs this run-on slowed"
    ),
    "robot_pitch_kd": (
        "gallop only, on the robot only: 75 N s/rad of differential-thrust pitch-rate damping. With the "
        "15 kN/m legs and the arrest the robot's gallop reached 5 m/s and then its pitch rocking grew from "
        "stride to stride (0.27 -> 0.6 rad, stride 0.28 -> 0.42 s) until a hind pair missed its stance "
        "(53-64 s, 0 of 15 noisy runs held 70 s). Paper profile, noisy runs held to 70 s: 25 N s/rad 1 of "
        "3, 50 N s/rad 4 of 9, 75 N s/rad 9 of 9 (speed RMS 0.02-0.04 m/s over 55-70 s); 150 N s/rad fell "
        "at 17-38 s. The template alone needs its rocking undamped: with 50 N s/rad it falls at 4.8 s"
    ),
    "thrust_ff_n": (
        "F_cc 100/150/300/300 N instead of 140/300/500/500 N: the feed-forward only has to cover the leg "
        "dampers' loss, the integral supplies the rest"
    ),
}

#: model readings that apply to both presets
MODEL_NOTES = {
    "bound virtual legs": "a virtual leg is a pair of real legs in parallel: 2 x 15 kN/m and 2 x 30 N s/m",
    "gallop legs": (
        "each of the four legs has Table 4's 10 kN/m (tuned: 15 kN/m, see TUNED_REASONS) and 15 N s/m; a "
        "pair in stance adds up"
    ),
    "pitch inertia": "6.0 kg m^2 for the 75 kg quadruped templates (pantograph trunk), 1.7 for SLIP/D-SLIP",
    "apex set-points": "0.70 m (SLIP, D-SLIP), 0.64 m (bound, gallop) for the 0.6 m leg",
    "stance time": "first estimate pi sqrt(m/k_group) (half the printed 2 pi sqrt(m/k)), then the last stance",
}


def _body(mass: float, inertia: float) -> BodyParams:
    return BodyParams(mass_kg=mass, pitch_inertia_kg_m2=inertia)


def _leg(name, hip_x, k, c, retract=0.06, splay=0.0, l0=0.6, lmax=0.68, hip_z=0.0) -> LegParams:
    return LegParams(
        name=name,
        hip_x_m=hip_x,
        hip_z_m=hip_z,
        stiffness_n_per_m=k,
        damping_n_s_per_m=c,
        rest_length_m=l0,
        max_length_m=lmax,
        retraction_m=retract,
        splay_rad=splay,
    )


def _phases(*items: tuple[str, tuple[str, ...]]) -> tuple[Phase, ...]:
    return tuple(Phase(name, frozenset(st)) for name, st in items)


def _slip(g: Gains, thrust: str) -> TemplateModel:
    return TemplateModel(
        name="slip",
        body=_body(50.0, 1.7),
        legs=(_leg("leg", 0.0, 15000.0, 15.0, retract=0.05),),
        groups=(LegGroup("leg", ("leg",)),),
        schedule=_phases(("stance", ("leg",)), ("flight", ())),
        control=ControlParams(
            gains=g, speed_law="foot_offset", pitch_mode="hip_torque", apex_height_m=0.70, thrust_phase=thrust
        ),
        notes="SLIP prototype: body that pitches, one leg at the centre of mass with hip torque",
    )


def _dslip(g: Gains, thrust: str) -> TemplateModel:
    return TemplateModel(
        name="dslip",
        body=_body(50.0, 1.7),
        legs=(
            _leg("lead", 0.0, 15000.0, 15.0, retract=0.05, splay=-THETA_G_RAD / 2),
            _leg("follow", 0.0, 15000.0, 15.0, retract=0.05, splay=+THETA_G_RAD / 2),
        ),
        groups=(LegGroup("pair", ("lead", "follow")),),
        schedule=_phases(
            ("leading stance", ("lead",)),
            ("both legs", ("lead", "follow")),
            ("following stance", ("follow",)),
            ("flight", ()),
        ),
        control=ControlParams(
            gains=g,
            speed_law="neutral_angle",
            pitch_mode="hip_torque",
            apex_height_m=0.70,
            torque_min_stance_legs=2,
            thrust_phase=thrust,
        ),
        notes="D-SLIP prototype: leading and following legs at one hip, splayed by theta_g",
    )


def _bound(g: Gains, thrust: str, speed_integral: float | None = None) -> TemplateModel:
    return TemplateModel(
        name="bound",
        body=_body(75.0, 6.0),
        # a virtual leg is a pair of real legs in parallel: twice Table 3's stiffness and damper
        legs=(_leg("front", 0.35, 30000.0, 60.0), _leg("hind", -0.35, 30000.0, 60.0)),
        groups=(LegGroup("front", ("front",), +1), LegGroup("hind", ("hind",), -1)),
        schedule=_phases(
            ("front stance", ("front",)),
            ("gathered flight", ()),
            ("hind stance", ("hind",)),
            ("extended flight", ()),
        ),
        control=ControlParams(
            gains=g,
            speed_law="foot_offset",
            pitch_mode="differential_thrust",
            apex_height_m=0.64,
            thrust_phase=thrust,
            max_speed_integral=speed_integral,
        ),
        robot_legs={"front": ("FL", "FR"), "hind": ("HL", "HR")},
        initial_pitch_rad=0.05,
        notes="double-flight bound, three-bar model: body and front/hind virtual legs",
    )


def _gallop(
    g: Gains, thrust: str, stiffness: float = 10000.0, arrest: bool = False, robot_pitch_kd: float = 0.0
) -> TemplateModel:
    h = THETA_G_RAD / 2
    k = stiffness
    return TemplateModel(
        name="gallop",
        body=_body(75.0, 6.0),
        legs=(
            _leg("FR", 0.35, k, 15.0, splay=-h),
            _leg("FL", 0.35, k, 15.0, splay=+h),
            _leg("HL", -0.35, k, 15.0, splay=-h),
            _leg("HR", -0.35, k, 15.0, splay=+h),
        ),
        groups=(LegGroup("front", ("FR", "FL"), +1), LegGroup("hind", ("HL", "HR"), -1)),
        schedule=_phases(
            ("front leading", ("FR",)),
            ("both front", ("FR", "FL")),
            ("front following", ("FL",)),
            ("gathered flight", ()),
            ("hind leading", ("HL",)),
            ("both hind", ("HL", "HR")),
            ("hind following", ("HR",)),
            ("extended flight", ()),
        ),
        control=ControlParams(
            gains=g,
            speed_law="neutral_angle",
            pitch_mode="differential_thrust",
            apex_height_m=0.64,
            thrust_phase=thrust,
            arrest_swing_extension=arrest,
            robot_pitch_kd=robot_pitch_kd,
        ),
        robot_legs={"FR": ("FR",), "FL": ("FL",), "HL": ("HL",), "HR": ("HR",)},
        initial_pitch_rad=0.05,
        notes="rotary gallop, five-bar model; footfalls FR, FL, HL, HR",
    )


_BUILDERS = {"slip": _slip, "dslip": _dslip, "bound": _bound, "gallop": _gallop}
_GAINS = {"paper": _PAPER_GAINS, "tuned": _TUNED_GAINS}
#: the paper applies its thrust over the stance; the tuned preset only after the deepest compression
_THRUST_PHASE = {"paper": "stance", "tuned": "stance"}
#: further preset data per (template, preset). The tuned bound bounds its speed integral to 10 cm of
#: foot offset: on the full robot the bound's speed saturates below the set-point near 5 m/s (the
#: cylinders' rod speed) and an unbounded integral then lands the feet behind the hips until the bound
#: collapses (8 cm held the full robot near 4.65 m/s, 16 cm fell)
_EXTRA: dict[tuple[str, str], dict] = {
    ("bound", "tuned"): {"speed_integral": 0.10},
    # see TUNED_REASONS["gallop leg stiffness"], ["arrest_swing_extension"] and ["robot_pitch_kd"]
    ("gallop", "tuned"): {"stiffness": 15000.0, "arrest": True, "robot_pitch_kd": 75.0},
}


def build(name: str, preset: str = "tuned") -> TemplateModel:
    """The template ``name`` (one of :data:`TEMPLATES`) with the gains of ``preset``."""
    if name not in _BUILDERS:
        raise OcpError(choices_message("template", name, TEMPLATES))
    if preset not in _GAINS:
        raise OcpError(choices_message("preset", preset, PRESETS))
    extra = _EXTRA.get((name, preset), {})
    model = _BUILDERS[name](_GAINS[preset][name], _THRUST_PHASE[preset], **extra)
    return replace(model, preset=preset)


def with_body(
    model: TemplateModel, body: BodyParams, hip_x_m: dict[str, float] | None = None, rest_length_m: float | None = None
) -> TemplateModel:
    """``model`` with another body (e.g. :func:`~.robot.body_from_robot`), hips and leg length."""
    legs = []
    for leg in model.legs:
        changes = {}
        if hip_x_m and leg.name in hip_x_m:
            changes["hip_x_m"] = hip_x_m[leg.name]
        if rest_length_m is not None:
            changes["rest_length_m"] = rest_length_m
            changes["max_length_m"] = rest_length_m + (leg.max_length_m - leg.rest_length_m)
        legs.append(replace(leg, **changes))
    return replace(model, body=body, legs=tuple(legs))
