"""The running trot: diagonal pairs FL + HR, then FR + HL, a short flight after each. No spring-mass
template: its OCP starts from the impulse reference (:func:`ocp.problem.reference.impulse_reference`).

On the planar root (rails: no roll, no yaw, no lateral motion) a diagonal pair is one front and one
hind foot in the sagittal plane, so the rails carry the roll moment a real trot balances by itself;
the free root is the trot's own."""

from __future__ import annotations

from ocp.gaits import GaitModeHints, GaitSpec, StanceTiming, register
from ocp.schedule import ContactSchedule

SPEC = register(
    GaitSpec(
        name="trot",
        # feet in robot order FL, FR, HL, HR: FL and HR at 0, FR and HL half a stride later
        schedule=ContactSchedule("trot", touchdown=(0.0, 0.5, 0.5, 0.0), duty=(0.4, 0.4, 0.4, 0.4)),
        timing=StanceTiming(sweep_leg_lengths=0.6, max_stance_froude=0.4),
        nodes=40,
        gait_mode=GaitModeHints(
            foot_placement_roots=frozenset(),
            reasons=(
                "the default (no speed loop, the stroke range near the gait's own), not tuned for the trot. "
                "Pantograph, 10 s flying starts, noise-free: free root 1 m/s completed at 0.92 m/s (2 QP failures), "
                "2 m/s lost speed (1.38 m/s, 4); planar 1 m/s completed at 0.98 m/s, 2 m/s lost speed (1.62 m/s, "
                "262 QP failures, pitch to 0.45 rad)"
            ),
        ),
        description="running trot: diagonal pairs FL + HR and FR + HL, a flight after each",
    )
)
