"""The rotary gallop: FR, FL, HL, HR (leading then following leg of each pair), two flights
(He et al. 2024, Table 4's template).

Template: the five-bar model, a body with four legs, the leading and following leg of each pair
splayed by theta_g. Phase cycle (from the schedule): FR, FR + FL, FL, flight, HL, HL + HR, HR, flight.
"""

from __future__ import annotations

from ocp.gaits import GaitModeHints, GaitSpec, StanceTiming, TemplatePreset, TemplateSpec, phase_cycle, register
from ocp.schedule import ContactSchedule
from ocp.templates.models import THETA_G_RAD, body, leg
from ocp.templates.params import ControlParams, Gains, LegGroup, TemplateModel

#: feet in robot order FL, FR, HL, HR: FR leads the front pair, HL the hind pair
SCHEDULE = ContactSchedule("gallop", touchdown=(0.1, 0.0, 0.5, 0.6), duty=(0.3, 0.3, 0.3, 0.3))
#: every template leg is one robot foot
ROBOT_LEGS = {"FR": ("FR",), "FL": ("FL",), "HL": ("HL",), "HR": ("HR",)}


def template(
    g: Gains, thrust: str, stiffness: float = 10000.0, arrest: bool = False, robot_pitch_kd: float = 0.0
) -> TemplateModel:
    """The five-bar gallop template with gains ``g`` (see :class:`~ocp.gaits.TemplateSpec`)."""
    h = THETA_G_RAD / 2
    k = stiffness
    return TemplateModel(
        name="gallop",
        body=body(75.0, 6.0),
        legs=(
            leg("FR", 0.35, k, 15.0, splay=-h),
            leg("FL", 0.35, k, 15.0, splay=+h),
            leg("HL", -0.35, k, 15.0, splay=-h),
            leg("HR", -0.35, k, 15.0, splay=+h),
        ),
        groups=(LegGroup("front", ("FR", "FL"), +1), LegGroup("hind", ("HL", "HR"), -1)),
        schedule=phase_cycle(SCHEDULE, ROBOT_LEGS),
        control=ControlParams(
            gains=g,
            speed_law="neutral_angle",
            pitch_mode="differential_thrust",
            apex_height_m=0.64,
            thrust_phase=thrust,
            arrest_swing_extension=arrest,
            robot_pitch_kd=robot_pitch_kd,
        ),
        robot_legs=ROBOT_LEGS,
        initial_pitch_rad=0.05,
        notes="rotary gallop, five-bar model; footfalls FR, FL, HL, HR",
    )


# Table 4 as printed: (speed kp, ki, kd), (height kp, ki, kd), (pitch kp, ki, kd), F_cc (N)
PAPER = TemplatePreset(Gains(2.5, 0.01, 0.2, 2.0, 4.0, 0.0, 0.5, 1.5, 0.0, 500.0))
TUNED = TemplatePreset(
    Gains(0.1, 0.02, 0.0, 3000.0, 1000.0, 0.0, 2000.0, 500.0, 0.0, 300.0),
    extra={"stiffness": 15000.0, "arrest": True, "robot_pitch_kd": 75.0},
    reasons={
        "gains": "the shared reasons of ocp.templates.models.TUNED_REASONS (speed, height, pitch, thrust_ff_n)",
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
    },
)

SPEC = register(
    GaitSpec(
        name="gallop",
        schedule=SCHEDULE,
        timing=StanceTiming(sweep_leg_lengths=0.6, max_stance_froude=0.4),
        nodes=48,
        template=TemplateSpec(
            build=template,
            presets={"paper": PAPER, "tuned": TUNED},
            notes={
                "legs": (
                    "each of the four legs has Table 4's 10 kN/m (tuned: 15 kN/m, see the tuned preset's reasons) "
                    "and 15 N s/m; a pair in stance adds up"
                )
            },
        ),
        gait_mode=GaitModeHints(
            foot_placement_roots=frozenset(),
            reasons=(
                "measured on the planar pantograph, 20 s flying starts at 3 m/s: foot placement ran at 2.2-2.6 m/s "
                "with full strokes and fell or overshot (3.3 m/s) with stroke ranges; the stroke range alone runs "
                "at 2.86 m/s. The gallop's four staggered stances need more than a fore-aft foothold shift. "
                "Session 9 (docs/gaits.md, 'Least-energy gaits in gait mode, session 9'): with the stroke range the "
                "trunk task's forward weight is 2 (wbc.sources.gait.STROKE_RANGE_FORWARD_WEIGHT; 0.1 before): the "
                "smooth gallop 4 of 4 at 2.98-2.99 m/s (2.83-2.86 before), the least-energy gallop 5 of 6 for 20 s "
                "(none before). Foot placement with full strokes ran the least-energy gallop 6 of 6 but the smooth "
                "one 2 of 4 within 0.3 m/s (2.47-2.86)"
            ),
        ),
        description="rotary gallop: FR, FL, HL, HR footfalls, two flights",
    )
)
