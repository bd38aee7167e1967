"""The paper's four templates as data, and the ``paper`` / ``tuned`` presets.

``build(name, preset)`` returns a :class:`~.params.TemplateModel`. Every template is a body, legs
(hips in the body frame), leg groups and a contact schedule; nothing here is code per gait. The
SLIP and D-SLIP prototypes live here; a quadruped gait's template lives in its gait file
(:mod:`ocp.gaits`: ``bound.py``, ``gallop.py``, with their gain tables and the reasons of their
tuned values), its phase cycle derived from the gait's contact schedule.

Values the paper does not print (pitch inertia, hip positions, apex set-points) follow
``pantograph-model.md``: the quadruped templates use the pantograph's 75 kg, ``I_yy`` 6.0 kg m^2 and
hips at x = +-0.35 m; the 50 kg SLIP / D-SLIP prototypes a 1.7 kg m^2 pitch inertia (a 0.6 x 0.2 m
slab). See :data:`PRESET_NOTES` and :data:`TUNED_REASONS` for the reason of every tuned change
(the gait-specific ones are in each gait's ``TemplatePreset.reasons``).
"""

from __future__ import annotations

import math
from dataclasses import replace

from ocp import OcpError
from robots.errors import choices_message

from .params import BodyParams, ControlParams, Gains, LegGroup, LegParams, Phase, TemplateModel

THETA_G_RAD = math.pi / 18  # lead-follow leg angle (Tables 2, 4)
#: the templates that are not a quadruped gait (the paper's SLIP and D-SLIP prototypes)
PROTOTYPES = ("slip", "dslip")
PRESETS = ("paper", "tuned")

# Tables 1-2 as printed: (speed kp, ki, kd), (height kp, ki, kd), (pitch kp, ki, kd), F_cc (N); the
# bound's and gallop's Tables 3-4 are in ocp/gaits/bound.py and gallop.py
_PAPER_GAINS = {
    "slip": Gains(1.1, 0.0, 0.2, 10.0, 60.0, 0.0, 50.0, 40.0, 0.0, 140.0),
    "dslip": Gains(1.5, 0.05, 0.0, 60.0, 120.0, 0.0, 70.0, 200.0, 5.0, 300.0),
}

_TUNED_GAINS = {
    "slip": Gains(0.05, 0.01, 0.0, 1000.0, 300.0, 0.0, 200.0, 0.0, 20.0, 100.0),
    "dslip": Gains(0.05, 0.03, 0.0, 2000.0, 600.0, 0.0, 200.0, 0.0, 20.0, 150.0),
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
        "since are in wbc.sources.template and the README)"
    ),
}

#: why each tuned gain differs from Tables 1-4 (same laws, same thrust timing); what only one gait's
#: template changes is in that gait's tuned preset (``ocp.gaits.get(name).template.presets["tuned"].reasons``)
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
    "thrust_ff_n": (
        "F_cc 100/150/300/300 N instead of 140/300/500/500 N: the feed-forward only has to cover the leg "
        "dampers' loss, the integral supplies the rest"
    ),
}

#: model readings that apply to both presets (a gait's own: its ``TemplateSpec.notes``)
MODEL_NOTES = {
    "pitch inertia": "6.0 kg m^2 for the 75 kg quadruped templates (pantograph trunk), 1.7 for SLIP/D-SLIP",
    "apex set-points": "0.70 m (SLIP, D-SLIP), 0.64 m (bound, gallop) for the 0.6 m leg",
    "stance time": "first estimate pi sqrt(m/k_group) (half the printed 2 pi sqrt(m/k)), then the last stance",
}


def body(mass: float, inertia: float) -> BodyParams:
    """A template body of ``mass`` kg and pitch inertia ``inertia`` kg m^2."""
    return BodyParams(mass_kg=mass, pitch_inertia_kg_m2=inertia)


def leg(name, hip_x, k, c, retract=0.06, splay=0.0, l0=0.6, lmax=0.68, hip_z=0.0) -> LegParams:
    """A template leg: hip at ``hip_x`` m, ``k`` N/m, ``c`` N s/m (rest 0.6 m, at most 0.68 m)."""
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
        body=body(50.0, 1.7),
        legs=(leg("leg", 0.0, 15000.0, 15.0, retract=0.05),),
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
        body=body(50.0, 1.7),
        legs=(
            leg("lead", 0.0, 15000.0, 15.0, retract=0.05, splay=-THETA_G_RAD / 2),
            leg("follow", 0.0, 15000.0, 15.0, retract=0.05, splay=+THETA_G_RAD / 2),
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


_BUILDERS = {"slip": _slip, "dslip": _dslip}
_GAINS = {"paper": _PAPER_GAINS, "tuned": _TUNED_GAINS}
#: the paper applies its thrust over the stance (so does the tuned preset)
_THRUST_PHASE = {"paper": "stance", "tuned": "stance"}


def template_names() -> tuple[str, ...]:
    """Every template :func:`build` knows: the prototypes, then the gaits that have one (:mod:`ocp.gaits`)."""
    from ocp import gaits

    return PROTOTYPES + gaits.with_template()


def build(name: str, preset: str = "tuned") -> TemplateModel:
    """The template ``name`` (one of :func:`template_names`) with the gains of ``preset``."""
    from ocp import gaits

    if preset not in PRESETS:
        raise OcpError(choices_message("preset", preset, PRESETS))
    if name in _BUILDERS:
        model = _BUILDERS[name](_GAINS[preset][name], _THRUST_PHASE[preset])
        return replace(model, preset=preset)
    if name not in gaits.names() or gaits.get(name).template is None:
        what = f"no template for {name}" if name in gaits.names() else f"unknown template {name!r}"
        raise OcpError(f"{what}; valid choices: {', '.join(template_names())}")
    return gaits.get(name).template_model(preset)


def with_body(
    model: TemplateModel, body: BodyParams, hip_x_m: dict[str, float] | None = None, rest_length_m: float | None = None
) -> TemplateModel:
    """``model`` with another body (e.g. :func:`~.robot.body_from_robot`), hips and leg length."""
    legs = []
    for lp in model.legs:
        changes = {}
        if hip_x_m and lp.name in hip_x_m:
            changes["hip_x_m"] = hip_x_m[lp.name]
        if rest_length_m is not None:
            changes["rest_length_m"] = rest_length_m
            changes["max_length_m"] = rest_length_m + (lp.max_length_m - lp.rest_length_m)
        legs.append(replace(lp, **changes))
    return replace(model, body=body, legs=tuple(legs))
