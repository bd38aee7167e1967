"""What the gait OCP's cost is for: the one registry of objectives (:data:`OBJECTIVES`).

Each :class:`Objective` names its weights (:class:`CostWeights`), the actuator power it costs per
distance travelled (a model of :data:`ocp.problem.actuation.POWER_MODELS`, None for none) and how the
power of an interval is read (:data:`POWER_READINGS`):

* ``chord``: the actuator's exact travel over the interval, ``s(q_k+1) - s(q_k)`` (a cylinder's
  stroke change; a joint's ``dt v_k+1``), times the interval's command ``u_k``: the work of ``u_k``
  along the integrator's path, which no grid can make cheaper than it is;
* ``chords`` (the ``energy`` objective's): the mean of the positive powers of ``u_k`` on the two chords
  around node ``k``: the one ahead (as ``chord``) and the one behind, from ``q_k-1 = integrate(q_k, -dt v_k)``
  to ``q_k`` (the travel ``v_k`` moved the actuator along; exact for semi-implicit Euler). That integrator
  applies ``u_k`` as an impulse ``dt u_k`` at ``t_k``, between the interval ``v_k`` moves and the one
  ``v_k+1`` moves; the impulse's work is ``dt u_k`` times the mean of the rod speeds before and after
  (for a constant effective mass exactly the kinetic energy it gives), so this reading's net work closes
  the stride's energy balance (docs/gaits.md: -0.2 J per stride on the smooth bound, where the one-sided
  readings net +44 J). The mean of the positive parts is never below the positive part of the mean: the
  reading cannot be cheated by a sign change within a node. Its two halves are the gait's two rod-speed
  readings; they differ by ``dt u_k`` times the rod's speed change, a first-order term of the grid;
* ``larger-chord``: the larger of the two chords' positive powers (the mean plus half their difference);
* ``larger``: the larger of the rod-speed readings ``J(q_k) v_k`` and ``J(q_k) v_k+1`` (the first
  energy objective's; kept to compare, docs/gaits.md).

The costed power is divided by ``m g v`` (a cost of transport: work or supply energy per weight and
distance) and averaged over the nodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ocp import OcpError
from ocp.problem.actuation import POWER_MODELS
from robots.errors import choices_message

#: how an interval's power is read (module docstring); the default is ``chord``
POWER_READINGS = ("chord", "larger", "chords", "larger-chord")
#: the readings that also read the chord behind a node (semi-implicit Euler only)
BACKWARD_CHORD_READINGS = ("chords", "larger-chord")


def _checked(value, ok, what: str, valid: str) -> float:
    """``value`` as a float satisfying ``ok``, else :class:`OcpError` naming it and the valid range."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, bool) or not (math.isfinite(x) and ok(x)):
        raise OcpError(f"{what} {value!r} is invalid; valid: {valid}")
    return x


def check_limit_margin(value) -> float:
    """``value`` as a limit margin, a fraction in (0, 1] of the actuators' bounds (:class:`OcpError` naming it)."""
    return _checked(
        value,
        lambda m: 0.0 < m <= 1.0,
        "limit margin",
        "a fraction 0 < F <= 1 of each actuator's force bound (e.g. 0.8)",
    )


def check_stroke_margin(value) -> float:
    """``value`` as a stroke margin, a fraction in [0, 0.5) of the stroke range (:class:`OcpError` naming it)."""
    return _checked(
        value,
        lambda f: 0.0 <= f < 0.5,
        "stroke margin",
        "a fraction 0 <= F < 0.5 of each cylinder's stroke range (e.g. 0.2)",
    )


def check_force_rise(value) -> float:
    """``value`` as a force rise time, seconds > 0 (:class:`OcpError` naming it)."""
    return _checked(value, lambda t: t > 0.0, "force rise time", "a time T > 0 s (e.g. 0.05)")


def check_trunk_height_band(value) -> float:
    """``value`` as a trunk height band, metres > 0 (:class:`OcpError` naming it)."""
    return _checked(value, lambda d: d > 0.0, "trunk height band", "a height D > 0 m (e.g. 0.05)")


def check_acceleration_weight(value) -> float:
    """``value`` as a joint-acceleration weight, a number >= 0 per (g / l0)^2 (:class:`OcpError` naming it)."""
    return _checked(value, lambda w: w >= 0.0, "joint-acceleration weight", "a weight W >= 0 (e.g. 1e-4)")


def check_joint_acceleration_bound(value) -> float:
    """``value`` as a joint-acceleration bound, rad/s^2 > 0 (:class:`OcpError` naming it)."""
    return _checked(value, lambda a: a > 0.0, "joint-acceleration bound", "an acceleration A > 0 rad/s^2 (e.g. 600)")


def check_skim_time(value) -> float:
    """``value`` as a skim time, seconds > 0 (:class:`OcpError` naming it)."""
    return _checked(value, lambda t: t > 0.0, "skim time", "a time T > 0 s (e.g. 0.01)")


def check_touchdown_descent(value) -> tuple[float, float]:
    """``value`` (``"LO:HI"`` or a pair) as a touch-down descent, the downward speed range (m/s) of a foot at
    its touch-down node, 0 <= LO < HI (:class:`OcpError` naming it)."""
    valid = "LO:HI m/s with 0 <= LO < HI (e.g. 0.3:1)"
    try:
        parts = value.split(":") if isinstance(value, str) else list(value)
        lo, hi = (float(x) for x in parts)
    except (TypeError, ValueError):
        lo, hi = math.nan, math.nan
    if isinstance(value, bool) or not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise OcpError(f"touch-down descent {value!r} is invalid; valid: {valid}")
    return lo, hi


def check_impact_weight(value) -> float:
    """``value`` as the ground dissipation's weight, >= 0 (:class:`OcpError` naming it)."""
    return _checked(value, lambda w: w >= 0.0, "impact weight", "a weight W >= 0 (e.g. 1: costed like the work)")


def check_supply_cp_weight(value) -> float:
    """``value`` as the constant-pressure supply's weight beside another power, >= 0 (:class:`OcpError` naming it)."""
    return _checked(
        value,
        lambda w: w >= 0.0,
        "supply-cp weight",
        "a weight W >= 0 (e.g. 0.05: a joule of supply costs as 0.05 J of work)",
    )


def check_schedule_nodes(value, nodes: int) -> int:
    """``value`` as a schedule grid, an integer M >= 8 dividing the problem's ``nodes`` N (:class:`OcpError`
    naming it and the valid ones)."""
    try:
        m = int(float(value)) if float(value) == int(float(value)) else None
    except (TypeError, ValueError, OverflowError):
        m = None
    if isinstance(value, bool) or m is None or m < 8 or nodes % m:
        divisors = [d for d in range(8, nodes + 1) if nodes % d == 0]
        raise OcpError(
            f"schedule nodes {value!r} is invalid for {nodes} nodes; valid: an integer M >= 8 dividing the nodes ("
            + ", ".join(str(d) for d in divisors)
            + ")"
        )
    return m


def check_foot_force_bound(value) -> float:
    """``value`` as a foot force bound, a multiple B > 0 of the body's weight (:class:`OcpError` naming it)."""
    return _checked(
        value, lambda b: b > 0.0, "foot force bound", "a multiple B > 0 of the body's weight m g (e.g. 2.5)"
    )


@dataclass(frozen=True)
class CostWeights:
    """Weights of the cost terms (each term is dimensionless, see the builder's docstring)."""

    effort_force: float = 0.1
    effort_power: float = 1.0
    body_x: float = 0.1  # per (0.05 m)^2
    body_z: float = 1.0  # per (0.05 m)^2
    pitch: float = 1.0  # per (0.1 rad)^2
    force: float = 1.0  # per (m g)^2
    lateral: float = 10.0  # free root: y per (0.05 m)^2, roll and yaw per (0.1 rad)^2
    joint_acceleration: float = 1e-3  # per (g / l0)^2
    positive_work: float = 0.0  # per unit cost of transport of the objective's power (/ (m g distance))
    #: per unit cost of transport of the energy the ground dissipates at the feet (/ (m g distance)): the
    #: touch-downs' impacts (``PeriodicGaitProblem._ground_dissipation``); energy objectives only
    ground_dissipation: float = 0.0
    #: per unit cost of transport of the constant-pressure supply on the chord (``F_stall |ds| / dt``, the
    #: ``supply-cp`` objective's power), beside an objective costing another power (``energy``, ``supply-ls``):
    #: a weighted sum of the two (``PeriodicGaitProblem._check_supply_cp``; measured in docs/gaits.md)
    constant_pressure_supply: float = 0.0


@dataclass(frozen=True)
class Objective:
    """One objective: its name (the CLI's), a line of help, weights, costed power and its reading."""

    name: str
    summary: str
    weights: CostWeights
    #: the power costed per distance (:data:`~ocp.problem.actuation.POWER_MODELS`); None: none
    power: str | None = None
    #: how an interval's power is read (:data:`POWER_READINGS`)
    reading: str = "chord"
    #: the configuration integrator (:data:`ocp.problem.builder.INTEGRATORS`)
    integrator: str = "semi_implicit_euler"
    #: the fraction of each actuator's force (torque) bound and force-velocity envelope the OCP may use
    #: (:attr:`ocp.problem.ProblemOptions.limit_margin`; measured in docs/gaits.md, "Limit margin")
    limit_margin: float = 1.0
    #: the fraction of each cylinder's stroke range the OCP keeps free at each end
    #: (:attr:`ocp.problem.ProblemOptions.stroke_margin`; measured in docs/gaits.md, "Followable")
    stroke_margin: float = 0.0

    def __post_init__(self) -> None:
        if self.power is not None and self.power not in POWER_MODELS:
            raise OcpError(choices_message("power model", self.power, POWER_MODELS))
        if self.reading not in POWER_READINGS:
            raise OcpError(choices_message("power reading", self.reading, POWER_READINGS))
        check_limit_margin(self.limit_margin)
        check_stroke_margin(self.stroke_margin)

    @property
    def term(self) -> str:
        """The power term's name in the cost breakdown."""
        return "positive_work" if self.power == "positive" else f"supply_{self.power}"


#: the least-energy objectives' regularisers: a joint-acceleration term and a force effort, small
#: enough to stay under a tenth of the optimum (measured in docs/gaits.md); no tracking of the template
_LEAST = CostWeights(
    effort_force=1e-3,
    effort_power=0.0,
    body_x=0.0,
    body_z=0.0,
    pitch=0.0,
    force=0.0,
    joint_acceleration=3e-6,
    positive_work=1.0,
)

#: the ``energy`` objective's: its ``chords`` reading costs less than the chord ahead, so at 3e-6 the
#: joint-acceleration term was 11-12 % of the bound's optimum; at 2e-6 9.4 % (40 nodes) and 10.0 % (80)
_ENERGY = replace(_LEAST, joint_acceleration=2e-6)

#: every objective, by name: the one list (the CLI's choices, the builder's cost, the gait file's meta)
OBJECTIVES: dict[str, Objective] = {
    o.name: o
    for o in (
        Objective(
            "smooth",
            "track the template, least joint acceleration (default)",
            CostWeights(),
        ),
        Objective("energy", "least positive actuator work per distance", _ENERGY, power="positive", reading="chords"),
        Objective(
            "supply-cp",
            "least constant-pressure supply energy per distance (stall force x |rod speed|; motors: "
            "positive work + Joule losses)",
            _LEAST,
            power="constant_pressure",
        ),
        Objective(
            "supply-ls",
            "least load-sensing supply energy per distance (|force x rod speed|; motors: positive work + Joule losses)",
            _LEAST,
            power="load_sensing",
        ),
    )
}


def objective(name: str) -> Objective:
    """The objective called ``name`` (:class:`OcpError` naming it and the valid ones)."""
    if name not in OBJECTIVES:
        raise OcpError(choices_message("objective", name, tuple(OBJECTIVES)))
    return OBJECTIVES[name]
