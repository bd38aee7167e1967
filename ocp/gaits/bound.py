"""The double-flight bound: front pair, flight, hind pair, flight (He et al. 2024, Table 3's template).

Template: the three-bar model, a body with a front and a hind virtual leg (each a pair of real legs
in parallel). Phase cycle (from the schedule): front stance, flight, hind stance, flight.
"""

from __future__ import annotations

from ocp.gaits import GaitModeHints, GaitSpec, StanceTiming, TemplatePreset, TemplateSpec, phase_cycle, register
from ocp.schedule import ContactSchedule
from ocp.templates.models import body, leg
from ocp.templates.params import ControlParams, Gains, LegGroup, TemplateModel

#: feet in robot order FL, FR, HL, HR: the front pair at 0, the hind pair half a stride later
SCHEDULE = ContactSchedule("bound", touchdown=(0.0, 0.0, 0.5, 0.5), duty=(0.35, 0.35, 0.35, 0.35))
#: the template's virtual legs and the robot feet each stands for (each carries half)
ROBOT_LEGS = {"front": ("FL", "FR"), "hind": ("HL", "HR")}


def template(g: Gains, thrust: str, speed_integral: float | None = None) -> TemplateModel:
    """The three-bar bound template with gains ``g`` (see :class:`~ocp.gaits.TemplateSpec`)."""
    return TemplateModel(
        name="bound",
        body=body(75.0, 6.0),
        # a virtual leg is a pair of real legs in parallel: twice Table 3's stiffness and damper
        legs=(leg("front", 0.35, 30000.0, 60.0), leg("hind", -0.35, 30000.0, 60.0)),
        groups=(LegGroup("front", ("front",), +1), LegGroup("hind", ("hind",), -1)),
        schedule=phase_cycle(SCHEDULE, ROBOT_LEGS),
        control=ControlParams(
            gains=g,
            speed_law="foot_offset",
            pitch_mode="differential_thrust",
            apex_height_m=0.64,
            thrust_phase=thrust,
            max_speed_integral=speed_integral,
        ),
        robot_legs=ROBOT_LEGS,
        initial_pitch_rad=0.05,
        notes="double-flight bound, three-bar model: body and front/hind virtual legs",
    )


# Table 3 as printed: (speed kp, ki, kd), (height kp, ki, kd), (pitch kp, ki, kd), F_cc (N)
PAPER = TemplatePreset(Gains(4.0, 0.3, 0.0, 0.35, 0.8, 0.0, 0.2, 1.5, 0.0, 500.0))
TUNED = TemplatePreset(
    Gains(0.025, 0.005, 0.0, 3000.0, 1000.0, 0.0, 2000.0, 500.0, 0.0, 300.0),
    # the speed integral bounded to 10 cm of foot offset: on the full robot the bound's speed saturates
    # below the set-point near 5 m/s (the cylinders' rod speed) and an unbounded integral then lands the
    # feet behind the hips until the bound collapses (8 cm held the full robot near 4.65 m/s, 16 cm fell)
    extra={"speed_integral": 0.10},
    reasons={
        "gains": "the shared reasons of ocp.templates.models.TUNED_REASONS (speed, height, pitch, thrust_ff_n)",
        "max_speed_integral": (
            "bound only: the speed integral's share of the foot offset is held within 10 cm (anti-windup; the "
            "paper has none). The template never reaches it; on the full robot, whose speed saturates below "
            "the set-point, it keeps the feet from landing ever further behind the hips"
        ),
    },
)

SPEC = register(
    GaitSpec(
        name="bound",
        schedule=SCHEDULE,
        timing=StanceTiming(sweep_leg_lengths=0.6, max_stance_froude=0.4),
        nodes=40,
        template=TemplateSpec(
            build=template,
            presets={"paper": PAPER, "tuned": TUNED},
            notes={"virtual legs": "a virtual leg is a pair of real legs in parallel: 2 x 15 kN/m and 2 x 30 N s/m"},
        ),
        gait_mode=GaitModeHints(
            foot_placement_roots=frozenset({"planar"}),
            reasons=(
                "measured on the pantograph, 20 s flying starts at 3 m/s, velocity_noise 0.002 m/s, 4 seeds. "
                "Planar: foot placement (SpeedLoop.for_leg: kp 0.4 s, ki 2), full strokes: 4 of 4 complete at "
                "3.00 m/s (stride RMS error 0.012-0.019 m/s, no QP failure); the stroke range without the loop: "
                "4 of 4 at 2.48-2.53 m/s (RMS 0.47-0.53, 15-26 QP failures). solo12's planar 1 m/s bound (6 s): "
                "1.00 m/s with the loop, 0.80 without. Free root (lateral axes weighing 10, "
                "wbc.sources.gait.gait_mode_config): foot placement with full strokes completes 3 of 3 noisy runs at "
                "2.45-2.62 m/s (49-77 QP failures; it saturates at -0.15 m), the stroke range alone 4 of 4 at "
                "2.50-2.57 m/s (74-92). With the lateral axes at 1 foot placement fell in 4 of 4 (4-10 s). The "
                "loop works where the stance legs' sweep sets the speed; the free root's lateral modes need "
                "more than a fore-aft foothold shift"
            ),
        ),
        description="double-flight bound: front pair, flight, hind pair, flight",
    )
)
