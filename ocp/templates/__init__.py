"""Planar spring-mass templates of the paper (SLIP, D-SLIP, bound three-bar, rotary-gallop five-bar).

* :mod:`.conventions` -- frames and signs (pitch about +y, nose down positive).
* :mod:`.params`, :mod:`.models` -- the templates as data, presets ``paper`` and ``tuned``.
* :mod:`.controller` -- the paper's controllers and event-driven state machines on a measured state
  (reused by the whole-body controller).
* :mod:`.engine` -- the one hybrid-dynamics engine (exact touch-down / lift-off events).
* :mod:`.scenario` -- speed profiles, the Section-4 runs, summaries and plots.
* :mod:`.periodic` -- periodic strides by Newton on the stride map, Floquet multipliers, OCP export.
* :mod:`.slip` -- the classic point-mass SLIP apex map.
"""

from .controller import (
    BOTTOM,
    LIFTOFF,
    TOUCHDOWN,
    LegCommand,
    LegMeasurement,
    MeasuredState,
    PhaseEvent,
    TemplateController,
)
from .conventions import body_point, leg_angle_body, leg_angle_world
from .engine import SimResult, TemplateEngine
from .models import PRESETS, build, template_names
from .params import BodyParams, ControlParams, Gains, LegGroup, LegParams, Phase, TemplateModel

__all__ = [
    "BOTTOM",
    "LIFTOFF",
    "TOUCHDOWN",
    "BodyParams",
    "ControlParams",
    "Gains",
    "LegCommand",
    "LegGroup",
    "LegMeasurement",
    "LegParams",
    "MeasuredState",
    "PRESETS",
    "Phase",
    "PhaseEvent",
    "SimResult",
    "TemplateController",
    "TemplateEngine",
    "TemplateModel",
    "body_point",
    "build",
    "template_names",
    "leg_angle_body",
    "leg_angle_world",
]
