"""Gaits as data: one :class:`GaitSpec` per gait, one file per gait, found by name.

A gait is its contact schedule (per foot, robot order FL, FR, HL, HR: touch-down phase and duty
factor, :class:`ocp.schedule.ContactSchedule`), the stance timing law the OCP's impulse reference
uses when no template orbit is at hand (:class:`StanceTiming`), the OCP's node count, optionally a
spring-mass template (:class:`TemplateSpec`: the model builder and its ``paper`` / ``tuned`` gain
presets with their reasons) and what the whole-body controller's gait mode needs to know
(:class:`GaitModeHints`). The template's phase cycle (the state machine's states) is derived from
the schedule by :func:`phase_cycle`, so a gait's contact pattern is written once.

Every module of this package is a gait file that calls :func:`register` once; they are imported
when this package is. Adding a gait is a new file here, nothing else::

    # ocp/gaits/pace.py
    from ocp.gaits import GaitSpec, register
    from ocp.schedule import ContactSchedule

    SPEC = register(GaitSpec("pace", ContactSchedule("pace", (0.0, 0.5, 0.0, 0.5), (0.4,) * 4)))

:func:`get` (one-line error listing the valid names), :func:`names`, :func:`with_template`.
"""

from __future__ import annotations

import importlib
import math
import pkgutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from ocp import OcpError
from ocp.schedule import ContactSchedule
from robots.description import LEG_ORDER
from robots.errors import choices_message

if TYPE_CHECKING:
    from ocp.templates.params import Gains, Phase, TemplateModel

#: the gain presets every template has (``paper``: the paper's tables as printed; ``tuned``)
PRESETS = ("paper", "tuned")


@dataclass(frozen=True)
class StanceTiming:
    """The stride timing of a gait without a template orbit (the OCP's impulse reference).

    Stance time ``t_st = min(sweep_leg_lengths * l0 / v, max_stance_froude * sqrt(l0 / g))`` (the
    foot sweeps ``sweep_leg_lengths`` leg lengths under the hip, at most ``max_stance_froude``
    times the leg's pendulum time), period ``T = t_st / duty`` of the longest stance."""

    sweep_leg_lengths: float = 0.6
    max_stance_froude: float = 0.4

    def __post_init__(self) -> None:
        for name in ("sweep_leg_lengths", "max_stance_froude"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise OcpError(f"stance timing {name} must be a positive number, got {value!r}")

    def stance_time_s(self, speed_m_s: float, leg_length_m: float, gravity_m_s2: float = 9.81) -> float:
        sweep = self.sweep_leg_lengths * leg_length_m / max(abs(speed_m_s), 1e-6)
        return min(sweep, self.max_stance_froude * math.sqrt(leg_length_m / gravity_m_s2))


@dataclass(frozen=True)
class GaitModeHints:
    """What the whole-body controller's gait mode (:mod:`wbc.sources.gait`) needs to know of a gait.

    On the roots in ``foot_placement_roots`` gait mode holds the gait's speed with Raibert foot
    placement (``wbc.sources.gait.SpeedLoop``) and the actuators' full strokes; on every other root its
    QP keeps the fore-aft strokes near the gait's own (``wbc.sources.gait.gait_stroke_range``) and there is
    no speed loop. ``reasons``: what was measured to choose this."""

    foot_placement_roots: frozenset[str] = frozenset()
    reasons: str = ""


@dataclass(frozen=True)
class TemplatePreset:
    """One gain preset of a template: the gains of the paper's three loops, when the thrust acts,
    further builder keyword arguments (``extra``) and why each value differs from the paper's."""

    gains: Gains
    thrust_phase: str = "stance"
    extra: Mapping[str, object] = field(default_factory=dict)
    reasons: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class TemplateSpec:
    """A gait's spring-mass template: ``build(gains, thrust_phase, **preset.extra)`` returns the
    :class:`~ocp.templates.params.TemplateModel` (whose phase cycle is :func:`phase_cycle` of the
    gait's schedule); ``presets`` maps ``paper`` and ``tuned`` to their :class:`TemplatePreset`;
    ``notes``: how the paper's model is read (values it does not print)."""

    build: Callable[..., TemplateModel]
    presets: Mapping[str, TemplatePreset]
    notes: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class GaitSpec:
    """One gait (module docstring). ``schedule`` lists the feet in robot order FL, FR, HL, HR;
    ``nodes`` is the OCP's shooting intervals per stride; ``template`` None: the gait has no
    spring-mass template (its OCP starts from the impulse reference, template mode cannot run it)."""

    name: str
    schedule: ContactSchedule
    timing: StanceTiming = StanceTiming()
    nodes: int = 40
    template: TemplateSpec | None = None
    gait_mode: GaitModeHints = GaitModeHints()
    description: str = ""

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise OcpError(f"gait name must be a word (letters, digits, _), got {self.name!r}")
        if self.schedule.name != self.name:
            object.__setattr__(self, "schedule", replace(self.schedule, name=self.name))
        if self.schedule.n_feet != len(LEG_ORDER):
            raise OcpError(
                f"gait {self.name!r}: the schedule lists {self.schedule.n_feet} feet; a gait has {len(LEG_ORDER)} "
                f"({', '.join(LEG_ORDER)})"
            )
        if not (isinstance(self.nodes, int) and self.nodes >= 8):
            raise OcpError(f"gait {self.name!r}: nodes must be an integer >= 8, got {self.nodes!r}")
        if self.template is not None:
            missing = [p for p in PRESETS if p not in self.template.presets]
            if missing:
                raise OcpError(f"gait {self.name!r}: its template lacks the preset(s) {', '.join(missing)}")

    def period_s(self, speed_m_s: float, leg_length_m: float, gravity_m_s2: float = 9.81) -> float:
        """Stride period of the timing law (:class:`StanceTiming`) at ``speed_m_s`` for a leg."""
        return self.timing.stance_time_s(speed_m_s, leg_length_m, gravity_m_s2) / max(self.schedule.duty)

    def template_model(self, preset: str = "tuned") -> TemplateModel:
        """The gait's template with the gains of ``preset``; OcpError if the gait has none."""
        from ocp.templates.models import template_names

        if self.template is None:
            raise OcpError(f"no template for {self.name}; templates: {', '.join(template_names())}")
        if preset not in self.template.presets:
            raise OcpError(choices_message("preset", preset, sorted(self.template.presets)))
        p = self.template.presets[preset]
        model = self.template.build(p.gains, p.thrust_phase, **dict(p.extra))
        cycle = phase_cycle(self.schedule, model.robot_legs)
        if [ph.stance for ph in model.schedule] != [ph.stance for ph in cycle]:
            raise OcpError(
                f"gait {self.name!r}: the template's phase cycle {[sorted(ph.stance) for ph in model.schedule]} "
                f"is not the schedule's {[sorted(ph.stance) for ph in cycle]}; build it with phase_cycle"
            )
        return replace(model, name=self.name, preset=preset)


def phase_cycle(schedule: ContactSchedule, robot_legs: Mapping[str, tuple[str, ...]]) -> tuple[Phase, ...]:
    """The template's cycle of state-machine phases from the gait's contact schedule.

    ``robot_legs`` maps each template leg to the robot feet (``FL``, ``FR``, ``HL``, ``HR``) it stands
    for; those feet must share their touch-down and duty. The cycle starts at the stride's first
    touch-down; each phase is the set of template legs in stance between two successive events
    (touch-downs and lift-offs), and it must end in a flight (the periodic orbit's section is the
    apex of that flight)."""
    from ocp.templates.params import Phase

    order = {foot: i for i, foot in enumerate(LEG_ORDER)}
    timing = {}
    for leg, feet in robot_legs.items():
        unknown = [f for f in feet if f not in order]
        if not feet or unknown:
            raise OcpError(
                f"template leg {leg!r} stands for robot feet {list(feet)}; valid feet: {', '.join(LEG_ORDER)}"
            )
        pairs = {(schedule.touchdown[order[f]], schedule.duty[order[f]]) for f in feet}
        if len(pairs) != 1:
            raise OcpError(
                f"template leg {leg!r} stands for feet {list(feet)} with different touch-downs or duties in the "
                f"{schedule.name} schedule"
            )
        timing[leg] = pairs.pop()
    if not timing:
        raise OcpError(f"the {schedule.name} template maps no leg to a robot foot")
    start = min(td for td, _ in timing.values())
    events = sorted(
        {(td - start) % 1.0 for td, _ in timing.values()} | {(td + d - start) % 1.0 for td, d in timing.values()}
    )
    bounds = [*events, 1.0]
    legs = list(timing)
    phases: list[Phase] = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        mid = start + 0.5 * (a + b)
        stance = frozenset(leg for leg in legs if (mid - timing[leg][0]) % 1.0 < timing[leg][1])
        if phases and phases[-1].stance == stance:
            continue
        name = " + ".join(leg for leg in legs if leg in stance) + " stance" if stance else "flight"
        phases.append(Phase(name, stance))
    if len(phases) > 1 and phases[0].stance == phases[-1].stance:
        phases.pop()
    if phases[-1].stance:
        raise OcpError(f"the {schedule.name} schedule has no flight before its first touch-down; a template needs one")
    return tuple(phases)


# ---------------------------------------------------------------------------------------------- registry
_REGISTRY: dict[str, GaitSpec] = {}


def register(spec: GaitSpec) -> GaitSpec:
    """Add ``spec`` to the registry under ``spec.name`` (a different spec of the same name is an
    error); returns it."""
    if not isinstance(spec, GaitSpec):
        raise OcpError(f"register takes a GaitSpec, got {type(spec).__name__}")
    known = _REGISTRY.get(spec.name)
    if known is not None and known is not spec:
        raise OcpError(f"gait {spec.name!r} is registered already")
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Remove the gait ``name`` (e.g. one a test registered); unknown names are an error."""
    get(name)
    del _REGISTRY[name]


def get(name: str) -> GaitSpec:
    """The :class:`GaitSpec` called ``name``; OcpError listing the valid names otherwise."""
    if name not in _REGISTRY:
        raise OcpError(choices_message("gait", name, names()))
    return _REGISTRY[name]


def names() -> tuple[str, ...]:
    """Every registered gait, sorted."""
    return tuple(sorted(_REGISTRY))


def with_template() -> tuple[str, ...]:
    """The registered gaits that have a spring-mass template, sorted."""
    return tuple(n for n in names() if _REGISTRY[n].template is not None)


def _discover() -> None:
    """Import every module of this package (each is a gait file that registers its gait)."""
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        importlib.import_module(f"{__name__}.{info.name}")


_discover()
