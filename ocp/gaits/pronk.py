"""The pronk: all four feet together, then one flight. No spring-mass template: its OCP starts from
the impulse reference (:func:`ocp.problem.reference.impulse_reference`)."""

from __future__ import annotations

from ocp.gaits import GaitModeHints, GaitSpec, StanceTiming, register
from ocp.schedule import ContactSchedule

SPEC = register(
    GaitSpec(
        name="pronk",
        # feet in robot order FL, FR, HL, HR: every foot touches down at 0 and lifts off at 0.35
        schedule=ContactSchedule("pronk", touchdown=(0.0, 0.0, 0.0, 0.0), duty=(0.35, 0.35, 0.35, 0.35)),
        timing=StanceTiming(sweep_leg_lengths=0.6, max_stance_froude=0.4),
        nodes=40,
        gait_mode=GaitModeHints(
            foot_placement_roots=frozenset(),
            reasons=(
                "pantograph, 1 m/s pronk, 10 s flying starts, noise-free: on the planar root with foot placement "
                "(SpeedLoop.for_leg) it lost speed (0.80 m/s over the last 3 s, no fall, no QP failure); with "
                "the stroke range instead it completed at 0.94 m/s (no QP failure), as on the free root (0.94 "
                "m/s). Not tuned further"
            ),
        ),
        description="pronk: all four feet together, one flight",
    )
)
