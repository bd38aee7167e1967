"""One hybrid-dynamics engine for every template (SLIP, D-SLIP, bound, gallop are data).

Body: planar rigid body (mass, pitch inertia), state ``(x, z, pitch, vx, vz, pitch_rate)`` with the
conventions of :mod:`..conventions`. Legs: massless; in swing a leg follows its commanded pose
exactly (ideal servo); in stance its foot is a pin on the ground (no slip) and it pushes the body at
the hip with ``F u + (tau / l) n`` plus the couple ``-tau`` (virtual work, see :mod:`..conventions`),
``F = k (l0 - l) - c dl + thrust_n`` (spring-damper continuous, thrust and torque held).

Integration: the controller runs at a fixed period ``dt`` (1 ms, zero-order hold) and at every event.
Between ticks, flight is integrated in closed form (ballistic), stance with one RK4 step over the
remaining interval. Events are located on that same step map: the step length ``h`` to an event is
the root of ``g(step(s, h))`` found by the Illinois method to ``1e-13`` s, so touch-down (foot height
``= 0`` falling) and lift-off (axial force ``= 0`` or leg at its maximum length) are exact to
integrator precision, not to the tick. A leg that touches down shorter than its rest length (not yet
re-extended) starts its stance with that length as the spring's rest length (no energy appears from
a pre-loaded spring). A swing foot that a new command places below the ground in
its late swing (``LegCommand.expect_contact``) touches down at once, at the ground point along the
commanded leg direction (then quantised to the tick; rare, see the ``on-grid`` count in tests). Between ticks
a swing leg holds its commanded *world* angle (the body-relative command converted with the pitch of
the tick), so a pitching body does not sweep the foot through the ground between two ticks.

The pieces:

* :mod:`.state` -- the state, the legs' constants and contacts, the one measurement of a leg;
* :mod:`.stepper` -- the step map (ballistic flight, RK4 stance, generated per stance set);
* :mod:`.events` -- touch-down, lift-off, deepest compression and the apex section, and their roots;
* :mod:`.log` -- the 1 kHz log;
* :mod:`.loop` -- :class:`TemplateEngine` and its tick loop, which ties them together.
"""

from .loop import SimResult, TemplateEngine
from .state import State

__all__ = ["SimResult", "State", "TemplateEngine"]
