"""The periodic full-body gait OCP, built and inspectable before it is solved.

:class:`PeriodicGaitProblem` is one builder for every gait and robot: the contact schedule (which
feet are in stance over each interval) is data, taken from the reference stride; the actuation comes
from :mod:`ocp.problem.actuation` by actuation kind.

Transcription (multiple shooting, inverse-dynamics form), nodes ``k = 0..N`` with ``dt = T / N``:

* variables: ``q_k, v_k`` (``k = 0..N``), ``u_k, f_k`` (``k = 0..N-1``; ``f_k`` the world-frame
  ground reactions on the feet, feet x 3); the accelerations are not variables: ``a_k = (v_{k+1} -
  v_k) / dt``, an expression inside the node (the integrator's velocity row solved for ``a_k``: the
  same feasible set and optimum with nv x N fewer variables and rows, docs/bench.md);
* dynamics at every node: ``rnea(q_k, v_k, a_k) = B(q_k) u_k + sum_i J_i(q_k)^T f_k,i``
  (``J_i`` the translational foot Jacobian in world-aligned axes);
* integrator :data:`INTEGRATOR` (semi-implicit Euler on the manifold): ``v_{k+1} = v_k + dt a_k`` (by
  the definition of ``a_k``), ``q_{k+1} = integrate(q_k, dt v_{k+1})``;
* a foot in stance over interval ``k`` is on the ground (sphere centre at the foot radius) at nodes
  ``k`` and ``k+1`` and does not move in x, y between them; its force lies in the friction pyramid
  ``|f_x|, |f_y| <= mu' f_z`` (``mu' = mu`` when ``f_y`` is fixed at zero by a planar root, ``mu/sqrt 2``
  otherwise, inside the cone); a swing foot carries no force and clears ``r + h sin^2(pi s)`` at
  swing progress ``s`` (``s = 1`` one node before touch-down, where it only stays above the ground:
  semi-implicit Euler and the soft touch-down hold it within a millimetre of it); with
  ``soft_touchdown`` a foot's velocity ``J v`` is zero at its touch-down node (no impacts in the model);
* actuator force bounds, the actuation kind's path constraints (strokes, rod speeds, force-velocity
  envelope; joint speeds), both at ``limit_margin`` times the robot's, joint position and speed limits
  of the model; a path constraint on single velocity components (a joint motor's speed limit) is a bound
  on ``v_k``, ``k < N``, not a row;
* with ``force_rise_s`` T: ``|u_k+1 - u_k| <= F dt / T`` between neighbouring nodes (F the margined
  force bound; cyclic when periodic);
* with ``share_pairs``: equal forces on feet whose stance intervals are the same (a bound's pairs, a
  trot's diagonals) over those intervals;
* with ``touchdown_descent_m_s`` (lo, hi): a foot arrives at its touch-down node moving straight down at
  lo to hi m/s (horizontal velocity zero; the node's ground impulse stops it, in place of the soft
  touch-down's zero velocity), and over the second half of the swing before it stays above ``min(h, lo
  tau)``, ``tau`` the reference's time to that node: a swing that comes down onto the ground, not along it;
* with ``foot_force_bound_mg`` B: each foot's normal force at most B m g at every node;
* with ``schedule_nodes`` M (dividing N): the stance table is the schedule's on M intervals, each split
  into N / M (the same touch-down and lift-off times at every N that M divides);
* boundary conditions, by the ``boundary`` argument: periodic (None, the default): ``q_N = q_0``
  shifted by the stride length along x (the free root's quaternion by its vector part, its norm fixed
  at node 0), ``v_N = v_0``; with ``x_0 = 0`` this makes the mean speed the target; a free root also
  starts with ``y = 0`` and no roll or yaw. Fixed (a :class:`FixedBoundary`, e.g. a transition between
  two gaits, :mod:`ocp.transition`): node 0's state is the given one (bounds; ``x_0 = 0``), node N's is
  the given final state up to its x (the free root's quaternion by its vector part), the stance table is
  the boundary's (any number of stances per foot) and the contact before node 0 and after node N are
  the boundary's too (touch-down and clearance profile at the ends).

Cost (mean over the nodes), by :attr:`ProblemOptions.objective`:

* ``"smooth"`` (the default, :data:`OBJECTIVE_WEIGHTS`): actuator effort (hydraulic-power proxy for
  cylinders) + weighted tracking of the reference's trunk x, z, pitch and foot forces + a small
  joint-acceleration term; free roots also penalise lateral position, roll and yaw;
* ``"energy"``, ``"supply-cp"``, ``"supply-ls"`` (:mod:`ocp.problem.objectives`): an actuator power per
  distance, averaged over the nodes and divided by ``m g v`` (a cost of transport): the positive work
  ``max(0, u_i sdot_i)``, a constant-pressure supply's ``F_stall,i |sdot_i|`` or a load-sensing one's
  ``|u_i sdot_i|`` (joint motors: positive work plus Joule losses for either supply;
  :meth:`~ocp.problem.actuation.CylinderSX.cost_power`), ``max`` and ``|.|`` smoothed
  (:data:`POWER_SMOOTHING`). The interval's rate is the objective's reading
  (:data:`ocp.problem.objectives.POWER_READINGS`): ``chord``, each
  actuator's exact travel ``s(q_k+1) - s(q_k)`` over ``dt`` (:meth:`~ocp.problem.actuation.CylinderSX.displacements`),
  ``chords``, the mean of that and of the chord behind node ``k`` (from ``integrate(q_k, -dt v_k)`` to
  ``q_k``: the work of the node's impulse; semi-implicit Euler only), ``larger-chord`` the larger of the
  two, or ``larger``, the larger of the readings at ``v_k`` and ``v_k+1``. Plus a small joint-acceleration
  and force regulariser and, for free roots, the lateral term. ``v`` is the target speed, at least
  :data:`IN_PLACE_SPEED_FROUDE` ``sqrt(g l0)`` (a gait in place is costed per that distance).

Period (:attr:`ProblemOptions.period`): ``"fixed"`` at the reference's, or ``"free"``: ``dt`` is a
decision variable within :attr:`ProblemOptions.period_bounds` times the reference's (the contact
schedule's phase fractions stay fixed: the stance table is on the nodes), the stride length
``speed x N dt`` in the periodicity constraint.

Decision variables are scaled (forces by ``m g``, cylinder forces by their push force) so IPOPT sees
numbers of order one; :meth:`PeriodicGaitProblem.unpack` returns SI units (and the accelerations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp import OcpError
from ocp.dynamics import SymbolicDynamics
from ocp.problem import build_cache
from ocp.problem.actuation import smooth_max, smooth_positive, symbolic_actuation
from ocp.problem.objectives import (
    BACKWARD_CHORD_READINGS,
    CostWeights,
    check_foot_force_bound,
    check_force_rise,
    check_joint_acceleration_bound,
    check_limit_margin,
    check_schedule_nodes,
    check_skim_time,
    check_stroke_margin,
    check_touchdown_descent,
    check_trunk_height_band,
    objective,
)
from ocp.problem.objectives import OBJECTIVES as OBJECTIVE_REGISTRY
from ocp.problem.reference import TemplateReference
from ocp.schedule import ContactSchedule
from robots.errors import choices_message

#: the configuration integrators (:attr:`ProblemOptions.integrator`): ``semi_implicit_euler``
#: ``q_k+1 = integrate(q_k, dt v_k+1)`` (the default), ``trapezoidal`` ``q_k+1 = integrate(q_k, dt (v_k +
#: v_k+1) / 2)``: with the velocity linear over the interval the actuators' travel is ``J dt (v_k + v_k+1) / 2``,
#: whose work ``u_k . J dt (v_k + v_k+1) / 2`` is the kinetic energy the interval's forces give (the
#: semi-implicit Euler step's work along its path is not: it loses ``u J a dt^2 / 2`` per interval)
INTEGRATORS = ("semi_implicit_euler", "trapezoidal")
INTEGRATOR = INTEGRATORS[0]


#: the objectives (:attr:`ProblemOptions.objective`; their registry :data:`ocp.problem.objectives.OBJECTIVES`)
#: and the period modes (:attr:`ProblemOptions.period`)
OBJECTIVES = tuple(OBJECTIVE_REGISTRY)
PERIODS = ("fixed", "free")
#: smoothing of max(P, 0) and |P| in the least-energy objectives, in units of the body's power m g sqrt(g l0)
#: (the smooth ``(P + sqrt(P^2 + eps^2)) / 2`` is at most eps/2 above max(P, 0) per actuator and node)
POWER_SMOOTHING = 3e-3
#: the least-energy objectives' speed floor in Froude units sqrt(g l0): a gait in place is costed per that distance
IN_PLACE_SPEED_FROUDE = 0.1
#: each objective's weights
OBJECTIVE_WEIGHTS = {name: o.weights for name, o in OBJECTIVE_REGISTRY.items()}
#: the speed (each velocity component, Froude units sqrt(g l0)) a swing foot may have at the ground
#: under ``skim_time_s``
SKIM_SPEED_FROUDE = 0.1


@dataclass(frozen=True)
class ProblemOptions:
    """Discretisation and modelling choices of the OCP."""

    nodes: int = 40
    clearance_leg_lengths: float = 0.08  # swing apex clearance, in leg rest lengths
    #: a foot touches down at zero velocity (no impact: the model has none)
    soft_touchdown: bool = True
    #: what the cost says the gait is for (:data:`OBJECTIVES`; module docstring)
    objective: str = "smooth"
    #: the cost's weights; None: the objective's (:data:`OBJECTIVE_WEIGHTS`)
    weights: CostWeights | None = None
    #: "fixed" (the reference's stride period) or "free" (a decision variable, :data:`PERIODS`)
    period: str = "fixed"
    #: a free period's bounds, in multiples of the reference's period (lower < upper, lower > 0)
    period_bounds: tuple[float, float] = (0.5, 2.0)
    #: the configuration integrator (:data:`INTEGRATORS`); None: the objective's
    integrator: str | None = None
    #: the fraction (0, 1] of each actuator's force (torque) bound and force-velocity envelope the OCP
    #: may use, headroom for the closed loop (:mod:`ocp.problem.actuation`); None: the objective's
    limit_margin: float | None = None
    #: feet in stance on the same intervals (a bound's pair) carry equal forces (:attr:`shared_pairs`)
    share_pairs: bool = False
    #: the shortest time (s) in which an actuator's command may sweep its (margined) force bound:
    #: ``|u_k+1 - u_k| <= F dt / force_rise_s`` between neighbouring nodes; None: no limit
    force_rise_s: float | None = None
    #: a swing foot near the ground moves slowly: at every swing node each component of its velocity
    #: relative to the ground is at most ``h / skim_time_s + v0`` in size (``h`` its height above the
    #: ground, ``v0`` :data:`SKIM_SPEED_FROUDE` ``sqrt(g l0)``); None: no bound
    skim_time_s: float | None = None
    #: the shortest time (s) in which a foot's ground force may change by the body's weight m g:
    #: ``|f_k+1 - f_k| <= m g dt / ground_force_rise_s`` per component between neighbouring nodes (cyclic
    #: when periodic), a swing's zero included: a stance's force rises from and falls to zero; None: no limit
    ground_force_rise_s: float | None = None
    #: the fraction [0, 0.5) of each cylinder's stroke range the OCP keeps free at each end
    #: (:mod:`ocp.problem.actuation`): travel left to the closed loop; None: the objective's
    stroke_margin: float | None = None
    #: at every node the trunk's height is within this many metres of the reference stride's (the height
    #: the smooth objective tracks): a least-energy plan may not crouch onto its cylinders' end stops;
    #: None: no bound
    trunk_height_band_m: float | None = None
    #: every joint's acceleration (root excluded; (v_k+1 - v_k) / dt) is at most this in size on every
    #: interval (rad/s^2, rows of the node): a physical limit of the actuators' rate of change (a bound,
    #: not a cost term: the cost stays the objective's); None: no bound
    joint_acceleration_bound_rad_s2: float | None = None
    #: (lo, hi) m/s: a foot's velocity at its touch-down node points straight down at lo to hi m/s (the soft
    #: touch-down's horizontal zero kept, its vertical zero replaced), and a swing foot stays above
    #: ``min(h, lo tau)`` over the second half of its swing (``tau`` the reference's time to touch-down, ``h`` the
    #: apex clearance): :meth:`PeriodicGaitProblem._touchdown_approach`; None: the soft touch-down
    touchdown_descent_m_s: tuple[float, float] | None = None
    #: each foot's normal ground force is at most this many times the body's weight m g at every node
    #: (:meth:`PeriodicGaitProblem._foot_force_limits`); None: no bound but friction
    foot_force_bound_mg: float | None = None
    #: the contact schedule's touch-downs and lift-offs on a grid of this many intervals (an M dividing
    #: ``nodes``): the stance table of M intervals, each split into ``nodes / M``, so problems at every node
    #: count M divides have the same stance times (a grid-convergence check refines one problem; each grid's
    #: own rounding moves a stance by up to half an interval: docs/gaits.md, session 12); None: ``nodes``
    schedule_nodes: int | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.nodes, int) and self.nodes >= 8):
            raise OcpError(f"nodes must be an integer >= 8, got {self.nodes!r}")
        if not (math.isfinite(self.clearance_leg_lengths) and self.clearance_leg_lengths >= 0):
            raise OcpError(f"clearance_leg_lengths must be >= 0, got {self.clearance_leg_lengths!r}")
        objective(self.objective)  # an unknown one: OcpError naming it and the valid ones
        if self.period not in PERIODS:
            raise OcpError(choices_message("period", self.period, PERIODS))
        try:
            lo, hi = (float(x) for x in self.period_bounds)
        except (TypeError, ValueError):
            lo, hi = math.nan, math.nan
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise OcpError(
                f"period bounds {self.period_bounds!r} are empty or invalid; valid: 0 < lower < upper, in multiples "
                "of the template's period (e.g. 0.5:2)"
            )
        object.__setattr__(self, "period_bounds", (lo, hi))
        if self.weights is None:
            object.__setattr__(self, "weights", objective(self.objective).weights)
        if self.integrator is None:
            object.__setattr__(self, "integrator", objective(self.objective).integrator)
        if self.integrator not in INTEGRATORS:
            raise OcpError(choices_message("integrator", self.integrator, INTEGRATORS))
        if self.force_rise_s is not None:
            object.__setattr__(self, "force_rise_s", check_force_rise(self.force_rise_s))
        if self.skim_time_s is not None:
            object.__setattr__(self, "skim_time_s", check_skim_time(self.skim_time_s))
        if self.ground_force_rise_s is not None:
            object.__setattr__(self, "ground_force_rise_s", check_force_rise(self.ground_force_rise_s))
        if self.trunk_height_band_m is not None:
            object.__setattr__(self, "trunk_height_band_m", check_trunk_height_band(self.trunk_height_band_m))
        if self.joint_acceleration_bound_rad_s2 is not None:
            object.__setattr__(
                self,
                "joint_acceleration_bound_rad_s2",
                check_joint_acceleration_bound(self.joint_acceleration_bound_rad_s2),
            )
        if self.touchdown_descent_m_s is not None:
            object.__setattr__(self, "touchdown_descent_m_s", check_touchdown_descent(self.touchdown_descent_m_s))
        if self.foot_force_bound_mg is not None:
            object.__setattr__(self, "foot_force_bound_mg", check_foot_force_bound(self.foot_force_bound_mg))
        if self.schedule_nodes is not None:
            object.__setattr__(self, "schedule_nodes", check_schedule_nodes(self.schedule_nodes, self.nodes))
        if self.stroke_margin is None:
            object.__setattr__(self, "stroke_margin", objective(self.objective).stroke_margin)
        object.__setattr__(self, "stroke_margin", check_stroke_margin(self.stroke_margin))
        if self.limit_margin is None:
            object.__setattr__(self, "limit_margin", objective(self.objective).limit_margin)
        object.__setattr__(self, "limit_margin", check_limit_margin(self.limit_margin))


def _synchronous_pairs(contact: np.ndarray) -> tuple[tuple[int, int], ...]:
    """(i, j), i < j: feet whose stance columns are equal and not always in stance or always in
    flight (each foot paired with the first foot of its group)."""
    c = np.asarray(contact, dtype=bool)
    out = []
    for j in range(c.shape[1]):
        if c[:, j].all() or not c[:, j].any():
            continue
        first = next(i for i in range(j + 1) if np.array_equal(c[:, i], c[:, j]))
        if first < j:
            out.append((first, j))
    return tuple(out)


@dataclass(frozen=True)
class FixedBoundary:
    """Non-periodic boundary conditions of the OCP (module docstring): node 0's state ``q_initial``,
    ``v_initial`` (SI, x = 0), node N's ``q_final``, ``v_final`` (x free: ``q_final[0]`` is ignored),
    the stance table ``contact`` (N, feet) over the N intervals, and the stance over the interval
    before node 0 (``contact_before``, feet) and the ``contact_after`` rows (M, feet) of what follows
    node N (both: what the clearance profile and the touch-down at node 0 see)."""

    q_initial: np.ndarray
    v_initial: np.ndarray
    q_final: np.ndarray
    v_final: np.ndarray
    contact: np.ndarray
    contact_before: np.ndarray
    contact_after: np.ndarray

    def __post_init__(self) -> None:
        c = np.asarray(self.contact, dtype=bool)
        if c.ndim != 2 or c.shape[0] < 8:
            raise OcpError(f"a fixed boundary's stance table must have shape (N >= 8, feet), got {c.shape}")
        before = np.atleast_2d(np.asarray(self.contact_before, dtype=bool))
        after = np.atleast_2d(np.asarray(self.contact_after, dtype=bool))
        if before.shape[1] != c.shape[1] or after.shape[1] != c.shape[1]:
            raise OcpError(
                f"a fixed boundary's contact before/after list {before.shape[1]}/{after.shape[1]} feet, "
                f"its stance table {c.shape[1]}"
            )
        object.__setattr__(self, "contact", c)
        object.__setattr__(self, "contact_before", before)
        object.__setattr__(self, "contact_after", after)
        for name in ("q_initial", "v_initial", "q_final", "v_final"):
            value = np.asarray(getattr(self, name), dtype=float).ravel()
            if not np.all(np.isfinite(value)):
                raise OcpError(f"a fixed boundary's {name} must be finite")
            object.__setattr__(self, name, value)

    def key(self) -> tuple:
        """What the built NLP depends on (its structure key): the final state and the table's size."""
        return ("fixed", self.contact.shape, tuple(np.round(np.r_[self.q_final[1:], self.v_final], 12)))


@dataclass
class _Block:
    name: str
    start: int
    size: int


class PeriodicGaitProblem:
    """The NLP of one periodic stride of ``robot`` following ``reference`` (module docstring).

    Inspect before solving: :meth:`counts`, ``contact`` (N, feet), ``lbw/ubw/lbg/ubg``,
    :meth:`residuals` of any point; :func:`ocp.problem.solve` solves it.
    """

    def __init__(
        self,
        robot,
        reference: TemplateReference,
        options: ProblemOptions | None = None,
        boundary: FixedBoundary | None = None,
    ) -> None:
        self.robot = robot
        self.reference = reference
        self.options = options or ProblemOptions()
        opts = self.options
        #: None: periodic; else the fixed initial and final states and the stance table (module docstring)
        self.boundary = boundary
        if boundary is not None:
            if opts.period != "fixed":
                raise OcpError("a fixed boundary (transition) needs period 'fixed'")
            if boundary.contact.shape[0] != opts.nodes:
                raise OcpError(
                    f"the boundary's stance table has {boundary.contact.shape[0]} intervals, nodes {opts.nodes}"
                )
            if opts.schedule_nodes is not None:
                raise OcpError("schedule nodes apply to a periodic stride; a fixed boundary has its own stance table")
            if boundary.q_initial.size != robot.nq or boundary.q_final.size != robot.nq:
                raise OcpError(f"the boundary's states have nq {boundary.q_initial.size}, robot {robot.nq}")
        self._dyn = self._act = None  # built on first use (:attr:`dyn`, :attr:`act`): a cached build needs neither
        self.feet = tuple(robot.feet)
        if reference.n_feet != len(self.feet):
            raise OcpError(f"reference has {reference.n_feet} feet, robot {robot.name!r} has {len(self.feet)}")
        self.N = n = opts.nodes
        #: the reference's period and interval (a free period's solved values: :meth:`timing`)
        self.period_s = reference.period_s
        self.dt = reference.period_s / n
        self.free_period = opts.period == "free"
        self.trapezoidal = opts.integrator == "trapezoidal"
        #: the objective (:class:`ocp.problem.objectives.Objective`); ``energy``: it costs a power per distance
        self.objective_spec = objective(opts.objective)
        self.energy = self.objective_spec.power is not None
        if self.energy and self.trapezoidal and self.objective_spec.reading in BACKWARD_CHORD_READINGS:
            raise OcpError(
                f"power reading {self.objective_spec.reading!r} needs the semi-implicit Euler integrator (it reads "
                f"the chord behind node k from q_k and v_k); integrator {opts.integrator!r} takes the readings "
                "chord, larger"
            )
        self._check_ground_dissipation()
        self._check_supply_cp()
        self.stride_length_m = reference.stride_length_m
        self.speed_m_s = reference.speed_m_s
        if boundary is None:
            self.schedule = reference.schedule()
            if opts.schedule_nodes is not None:  # the schedule on the coarser grid: its stance table, refined
                coarse = self.schedule.stance_table(opts.schedule_nodes)
                self.schedule = ContactSchedule.from_stance_table(self.schedule.name, coarse)
            self.contact = self.schedule.stance_table(n)
        else:  # a transition's schedule is its own (ocp.transition); its stance table is the boundary's
            self.schedule = None
            self.contact = boundary.contact.copy()
            if self.contact.shape[1] != len(self.feet):
                raise OcpError(f"the boundary's stance table has {self.contact.shape[1]} feet, robot {len(self.feet)}")
        self.t = np.arange(n + 1) * self.dt
        self.nq, self.nv, self.nf = robot.nq, robot.nv, len(self.feet)
        self.gravity = float(np.linalg.norm(robot.model.gravity.linear))
        self.mu = float(robot.friction)
        self.lateral_forces = robot.root_kind.lateral_axes
        self.foot_radius = float(robot.foot_radius_m)
        self.leg_length = float(robot.leg_rest_length_m)
        self.clearance_m = opts.clearance_leg_lengths * self.leg_length
        self.n_root_q = robot.state_map.n_root_q
        #: the unit of the joint accelerations' scaling and cost (the Froude acceleration g / l0, :meth:`_layout`)
        self.joint_acceleration_unit = self.gravity / self.leg_length
        #: (i, j) feet with the same stance intervals whose forces are equal (``share_pairs``)
        self.shared_pairs = _synchronous_pairs(self.contact) if opts.share_pairs else ()
        # one node's functions, from the build cache when this model and these options were built before
        self._node_key = self._node_cache_key()
        (functions, meta), self.build_cache_hit = build_cache.cached(self._node_key, self._build_node)
        #: whether :meth:`derivative_functions` read one node's derivatives from the build cache (None: not asked)
        self.derivatives_cache_hit: bool | None = None
        self._set_node(functions, meta)
        self._layout()
        self._build()

    @property
    def dyn(self) -> SymbolicDynamics:
        """The model's symbolic dynamics (shared per process; built on first use)."""
        if self._dyn is None:
            self._dyn = SymbolicDynamics.of(self.robot.model)
        return self._dyn

    @property
    def act(self):
        """The symbolic actuation model (:func:`~ocp.problem.actuation.symbolic_actuation`; built on first use)."""
        if self._act is None:
            opts = self.options
            self._act = symbolic_actuation(self.robot, self.dyn, opts.limit_margin, opts.stroke_margin)
        return self._act

    def force_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The actuators' (margined) force bounds, ``act.force_bounds()`` (SI)."""
        return self._force_bounds[0].copy(), self._force_bounds[1].copy()

    def _node_cache_key(self) -> str:
        """What one node's functions are built from (:mod:`ocp.problem.build_cache`): the robot, the options,
        the synchronous pairs and the robot's contact constants; never the speed or the reference."""
        constants = (self.N, self.mu, self.foot_radius, self.leg_length, self.gravity, self.lateral_forces)
        return build_cache.key(
            "node",
            self.robot.digest(),
            repr(self.options),
            repr(self.shared_pairs),
            repr(constants),
            repr((self.robot.trunk_frame, self.robot.state_map.n_root_v, self.n_root_q)),
        )

    # ------------------------------------------------------------------ layout and scaling
    def _layout(self) -> None:
        n, nq, nv, nu, nf = self.N, self.nq, self.nv, self.nu, self.nf
        blocks, start = {}, 0
        shapes = [("q", n + 1, nq), ("v", n + 1, nv), ("u", n, nu), ("f", n, 3 * nf)]
        if self.free_period:
            shapes.append(("dt", 1, 1))
        for name, rows, cols in shapes:
            blocks[name] = _Block(name, start, rows * cols)
            start += rows * cols
        self.blocks = blocks
        self.nw = start
        lo_u, hi_u = self.force_bounds()
        u_scale = np.maximum(np.abs(lo_u), np.abs(hi_u))
        scale = np.ones(self.nw)
        scale[self._sl("u")] = np.tile(u_scale, n)
        scale[self._sl("f")] = self.mass_kg * self.gravity
        if self.free_period:
            scale[self._sl("dt")] = self.dt
        self.scale = scale

    def _sl(self, name: str) -> slice:
        b = self.blocks[name]
        return slice(b.start, b.start + b.size)

    def _shape(self, name: str) -> tuple[int, int]:
        cols = {"q": self.nq, "v": self.nv, "u": self.nu, "f": 3 * self.nf, "dt": 1}[name]
        return self.blocks[name].size // cols, cols

    def unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """SI arrays ``q (N+1, nq), v (N+1, nv), a (N, nv), u (N, nu), f (N, feet, 3)`` of a scaled point
        (and, with a free period, ``period_s``, a 0-d array); ``a`` is not a variable: the velocities'
        differences over the point's interval, ``(v_k+1 - v_k) / dt``."""
        x = np.asarray(x, dtype=float).ravel()
        dt = self.timing(x)["dt"]
        x = x * self.scale
        out = {name: x[self._sl(name)].reshape(self._shape(name)) for name in self.blocks if name != "dt"}
        with np.errstate(invalid="ignore"):  # unpacking bounds: inf - inf, no acceleration (nan)
            out["a"] = (out["v"][1:] - out["v"][:-1]) / dt
        out["f"] = out["f"].reshape(self.N, self.nf, 3)
        if self.free_period:
            out["period_s"] = np.asarray(x[self._sl("dt")][0] * self.N)
        return out

    def pack(self, q, v, u, f, period_s=None, a=None) -> np.ndarray:
        """Scaled decision vector from SI arrays (the inverse of :meth:`unpack`); ``period_s`` (a free
        period's, default the reference's) is ignored when the period is fixed. The accelerations are
        the velocities' differences, not variables: ``a`` (what :meth:`unpack` returns) is not read."""
        x = np.empty(self.nw)
        for name, arr in (("q", q), ("v", v), ("u", u), ("f", f)):
            arr = np.asarray(arr, dtype=float).reshape(-1)
            if arr.size != self.blocks[name].size:
                raise OcpError(f"{name}: {arr.size} values given, the problem has {self.blocks[name].size}")
            x[self._sl(name)] = arr
        if self.free_period:
            x[self._sl("dt")] = (self.period_s if period_s is None else float(period_s)) / self.N
        return x / self.scale

    def timing(self, x: np.ndarray | None = None) -> dict[str, float | np.ndarray]:
        """``period_s``, ``dt``, ``stride_length_m`` and the node times ``t`` (N+1) of the scaled point
        ``x`` (the reference's when the period is fixed or ``x`` is None)."""
        period = self.period_s
        if self.free_period and x is not None:
            period = (
                float(np.asarray(x, dtype=float).ravel()[self._sl("dt")][0] * self.scale[self._sl("dt")][0]) * self.N
            )
        dt = period / self.N
        stride = self.stride_length_m if not self.free_period else self.speed_m_s * period
        if self.boundary is not None and x is not None:  # the distance travelled: x_N (x_0 = 0)
            stride = float(np.asarray(x, dtype=float).ravel()[self.blocks["q"].start + self.N * self.nq])
            stride *= float(self.scale[self.blocks["q"].start + self.N * self.nq])
        return {"period_s": period, "dt": dt, "stride_length_m": stride, "t": np.arange(self.N + 1) * dt}

    # ------------------------------------------------------------------ building
    def _set_node(self, functions: dict[str, ca.Function], meta: dict) -> None:
        """Take one node's functions and what goes with them (:meth:`_build_node`, or the build cache's copy)."""
        self.dynamics_residual = functions["dynamics_residual"]
        self.feet_positions = functions["feet_positions"]  # 3 x feet
        self.trunk_pose = functions["trunk_pose"]
        #: one node's cost terms (not divided by N): :meth:`cost_breakdown`
        self.node_terms = functions["node_terms"]
        self.node_function = functions["node"]
        self._node_meta = meta
        self.nu = int(meta["nu"])
        self.mass_kg = float(meta["mass_kg"])
        self._force_bounds = tuple(np.asarray(b, dtype=float) for b in meta["force_bounds"])
        mc = meta["motor_constant"]
        self._motor_constant = None if mc is None else np.asarray(mc, dtype=float)
        self.path_names = list(meta["path_names"])
        self._path_bounds = [(name, np.asarray(lo), np.asarray(hi)) for name, lo, hi in meta["path_bounds"]]
        self._velocity_bounds = [
            (name, np.asarray(idx, dtype=int), np.asarray(lo), np.asarray(hi))
            for name, idx, lo, hi in meta["velocity_bounds"]
        ]
        self._node_layout = [tuple(x) for x in meta["node_layout"]]
        self.ng_node = int(meta["ng_node"])
        self.cost_terms = tuple(meta["cost_terms"])

    def _build_node(self) -> tuple[dict[str, ca.Function], dict]:
        """One node's SX functions (constraints and cost, its Jacobian and Hessian) and their metadata."""
        self.nu = nu = self.act.nu
        self.mass_kg = self.dyn.total_mass
        n, nq, nv, nf = self.N, self.nq, self.nv, self.nf
        e = self.dyn.expressions
        wts = self.options.weights
        mg = self.mass_kg * self.gravity
        r = self.foot_radius
        mu_eff = self.mu / math.sqrt(2.0) if self.lateral_forces else self.mu

        # ---- one node, SX: (q_k, v_k, u_k, f_k, q_k+1, v_k+1) -> constraints, cost terms
        q, v, u = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("u", nu)
        f = ca.SX.sym("f", 3 * nf)
        q1, v1 = ca.SX.sym("q1", nq), ca.SX.sym("v1", nv)
        # trunk x, z, pitch; forces; for the energy objective 1 / (m g v) of the cost of transport
        n_ref = 3 + 3 * nf + (1 if self.energy else 0)
        ref = ca.SX.sym("ref", n_ref)
        dt = ca.SX.sym("dt")
        a_sym = ca.SX.sym("a", nv)
        jac_t_f = ca.SX.zeros(nv)
        feet_pos, feet_vel = [], []
        for i, foot in enumerate(self.feet):
            jac = e.frame_jacobian(foot, q)
            jac_t_f += ca.mtimes(jac.T, f[3 * i : 3 * i + 3])
            feet_pos.append(e.frame_position(foot, q))
            feet_vel.append(ca.mtimes(jac, v))
        residual_a = e.rnea(q, v, a_sym) - ca.mtimes(self.act.matrix(q), u) - jac_t_f
        dynamics_residual = ca.Function("dynamics_residual", [q, v, a_sym, u, f], [residual_a])
        # the interval's acceleration: the integrator's velocity row v_k+1 = v_k + dt a_k solved for a_k
        a = (v1 - v) / dt
        residual = ca.substitute(residual_a, a_sym, a)
        pk = ca.horzcat(*feet_pos)
        feet_positions = ca.Function("feet_positions", [q], [pk])  # 3 x feet
        p1 = feet_positions(q1)
        cone = []
        for i in range(nf):
            fx, fy, fz = f[3 * i] / mg, f[3 * i + 1] / mg, f[3 * i + 2] / mg
            cone += [mu_eff * fz - fx, mu_eff * fz + fx]
            if self.lateral_forces:
                cone += [mu_eff * fz - fy, mu_eff * fz + fy]
        path_all = self.act.path_constraints(q, v, u)
        # limits on single velocity components are the velocities' bounds (:meth:`_path_velocity_bounds`), not rows
        path = [p for p in path_all if p.velocity_bound is None]
        share = [(f[3 * i : 3 * i + 3] - f[3 * j : 3 * j + 3]) / mg for i, j in self.shared_pairs]
        skim = []
        if self.options.skim_time_s is not None:  # h / T + v0 -+ v_c >= 0 (c = x, z; y), in units of sqrt(g l0)
            unit = math.sqrt(self.gravity * self.leg_length)
            for i in range(nf):
                room = (pk[2, i] - r) / self.options.skim_time_s + SKIM_SPEED_FROUDE * unit
                for c in (0, 1, 2) if self.lateral_forces else (0, 2):
                    skim += [(room - feet_vel[i][c]) / unit, (room + feet_vel[i][c]) / unit]
        trunk_band = None
        if self.options.trunk_height_band_m is not None:  # (z - z_ref) / D in [-1, 1]
            z_trunk = e.frame_position(self.robot.trunk_frame, q)[2]
            trunk_band = ca.vertcat((z_trunk - ref[1]) / self.options.trunk_height_band_m)
        joint_acc = None
        if self.options.joint_acceleration_bound_rad_s2 is not None:  # |a_joint| / A in [-1, 1] (the root's free)
            n_root = self.robot.state_map.n_root_v
            joint_acc = a[n_root:] / self.options.joint_acceleration_bound_rad_s2
        pieces = [
            ("dynamics", residual / mg),
            ("integrator_q", q1 - e.integrate(q, dt * (0.5 * (v + v1) if self.trapezoidal else v1))),
            ("foot_height", (pk[2, :] - r).T),
            ("stance_fixed", ca.reshape(p1[0:2, :] - pk[0:2, :], 2 * nf, 1)),
            ("touchdown_velocity", ca.vertcat(*feet_vel)),
            ("friction", ca.vertcat(*cone)),
            *([("pair_share", ca.vertcat(*share))] if share else []),
            *([("skim", ca.vertcat(*skim))] if skim else []),
            *([("trunk_height", trunk_band)] if trunk_band is not None else []),
            *([("joint_acceleration", joint_acc)] if joint_acc is not None else []),
        ] + [(f"actuator_{p.name}", p.expr) for p in path]
        node_g = ca.densify(ca.vertcat(*[x for _, x in pieces]))
        node_layout = []
        offset = 0
        for name, expr in pieces:
            node_layout.append((name, offset, expr.shape[0]))
            offset += expr.shape[0]
        trunk = self.robot.trunk_frame
        rot = e.frame_rotation(trunk, q)
        pos = e.frame_position(trunk, q)
        pitch = ca.atan2(rot[0, 2], rot[2, 2])
        trunk_pose = ca.Function("trunk_pose", [q], [ca.vertcat(pos[0], pos[2], pitch)])
        joint_v = list(range(self.robot.state_map.n_root_v, nv))
        acc_scale = self.joint_acceleration_unit
        # the cost's terms at one node, by name (summed in this order; zero weights left out)
        terms: list[tuple[str, ca.SX]] = []
        if wts.effort_power or wts.effort_force:
            terms.append(("effort", self.act.effort(q, v, u, wts.effort_power, wts.effort_force)))
        if wts.positive_work:
            terms.append(
                (
                    self.objective_spec.term,
                    wts.positive_work * self._power_cost(q, v, u, q1, v1, dt, mg) * ref[n_ref - 1],
                )
            )
        if wts.constant_pressure_supply:
            supply = self._chord_power("constant_pressure", q, v, u, q1, v1, dt, mg)
            terms.append(("supply_constant_pressure", wts.constant_pressure_supply * supply * ref[n_ref - 1]))
        if wts.ground_dissipation:
            dissipated = self._ground_dissipation(q, v, f, p1, dt, mg, feet_positions)
            terms.append(("ground_dissipation", wts.ground_dissipation * dissipated * ref[n_ref - 1]))
        tracking = (
            ("body_x", wts.body_x * ((pos[0] - ref[0]) / 0.05) ** 2),
            ("body_z", wts.body_z * ((pos[2] - ref[1]) / 0.05) ** 2),
            ("pitch", wts.pitch * ((pitch - ref[2]) / 0.1) ** 2),
            ("force", wts.force * ca.sumsqr((f - ref[3 : 3 + 3 * nf]) / mg)),
            ("joint_acceleration", wts.joint_acceleration * ca.sumsqr(a[joint_v] / acc_scale)),
        )
        terms += [(name, expr) for name, expr in tracking if getattr(wts, name)]
        if self.lateral_forces and wts.lateral:
            lateral = ca.vertcat(pos[1] / 0.05, rot[1, 0] / 0.1, rot[1, 2] / 0.1, rot[0, 1] / 0.1)
            terms.append(("lateral", wts.lateral * ca.sumsqr(lateral)))
        term = terms[0][1]
        for _, expr in terms[1:]:
            term += expr
        node_args = [q, v, u, f, q1, v1, ref, dt]
        node_terms = ca.Function("node_terms", node_args, [ca.vertcat(*[x for _, x in terms])])
        node_fun = ca.Function("node", node_args, ca.cse([node_g, term / n]))
        lo_u, hi_u = self.act.force_bounds()
        motor_constant = getattr(self.act, "motor_constant", None)
        functions = {
            "dynamics_residual": dynamics_residual,
            "feet_positions": feet_positions,
            "trunk_pose": trunk_pose,
            "node_terms": node_terms,
            "node": node_fun,
        }
        meta = {
            "nu": int(nu),
            "mass_kg": float(self.mass_kg),
            "force_bounds": (np.asarray(lo_u, dtype=float), np.asarray(hi_u, dtype=float)),
            "motor_constant": None if motor_constant is None else np.asarray(motor_constant, dtype=float),
            "path_names": [p.name for p in path_all],
            "path_bounds": [(p.name, np.asarray(p.lower), np.asarray(p.upper)) for p in path],
            "velocity_bounds": [
                (p.name, *(np.asarray(x) for x in p.velocity_bound)) for p in path_all if p.velocity_bound is not None
            ],
            "node_layout": node_layout,
            "ng_node": int(offset),
            "cost_terms": [name for name, _ in terms],
        }
        return functions, meta

    def _build(self) -> None:
        """The stride: N mapped nodes on MX, plus periodicity; the bounds and parameters."""
        n, nq, nv, nf = self.N, self.nq, self.nv, self.nf
        mg = self.mass_kg * self.gravity
        n_cone = 4 if self.lateral_forces else 2
        n_ref = 3 + 3 * nf + (1 if self.energy else 0)
        node_fun = self.node_function
        w = ca.MX.sym("w", self.nw)
        wp = w * ca.DM(self.scale)

        def matrix(name: str) -> ca.MX:
            rows, cols = self._shape(name)
            return ca.reshape(wp[self._sl(name)], cols, rows)  # column k = node k

        Q, V, U, F = (matrix(x) for x in ("q", "v", "u", "f"))
        ref_body, ref_force = self.reference.sample(self.t[:-1])
        self.ref_body, self.ref_force = ref_body, ref_force
        # parameters (so one built solver serves every speed): dt, stride length (a free period: the
        # speed), reference rows
        par = ca.MX.sym("p", 2 + n * n_ref)
        R = ca.reshape(par[2:], n_ref, n)
        rows = [ref_body[:, :3], ref_force.reshape(n, -1)]
        if self.energy:
            speed_floor = IN_PLACE_SPEED_FROUDE * math.sqrt(self.gravity * self.leg_length)
            rows.append(np.full((n, 1), 1.0 / (mg * max(self.speed_m_s, speed_floor))))
        length = self.speed_m_s if self.free_period else self.stride_length_m
        self.parameters = np.concatenate([[self.dt, length], np.column_stack(rows).ravel()])
        #: the interval: a variable with a free period, else the parameter
        self._dt = wp[self._sl("dt")][0] if self.free_period else par[0]
        mapped = node_fun.map(n)
        G, C = mapped(Q[:, :n], V[:, :n], U, F, Q[:, 1:], V[:, 1:], R, self._dt)
        keep = [i for i in range(nq) if not (self.lateral_forces and i == self.n_root_q - 1)]
        if self.boundary is None:
            stride = par[1] * n * self._dt if self.free_period else par[1]
            shifted = ca.vertcat(Q[0, 0] + stride, Q[1:, 0])
            tail = [(Q[:, n] - shifted)[keep], V[:, n] - V[:, 0]]
            tail_names = [("periodic_q", len(keep)), ("periodic_v", nv)]
            if self.lateral_forces:
                tail.append(ca.sumsqr(Q[3:7, 0]) - 1.0)
                tail_names.append(("unit_quaternion", 1))
        else:  # node 0 is fixed by its bounds; node N is the final state up to x
            b = self.boundary
            keep = [i for i in keep if i != 0]
            tail = [(Q[:, n] - ca.DM(b.q_final))[keep], V[:, n] - ca.DM(b.v_final)]
            tail_names = [("final_q", len(keep)), ("final_v", nv)]
        if self.options.force_rise_s is not None:  # (u_k+1 - u_k) / (F dt / T_rise) in [-1, 1]
            lo_u, hi_u = self.force_bounds()
            per_dt = ca.DM(np.maximum(np.abs(lo_u), np.abs(hi_u)) / self.options.force_rise_s)
            nxt = ca.horzcat(U[:, 1:], U[:, :1]) if self.boundary is None else U[:, 1:]
            cur = U if self.boundary is None else U[:, :-1]
            steps = ca.reshape(ca.mtimes(ca.diag(1.0 / per_dt), nxt - cur), -1, 1) / self._dt
            tail.append(steps)
            tail_names.append(("force_rate", int(steps.shape[0])))
        if self.options.ground_force_rise_s is not None:  # (f_k+1 - f_k) / (m g dt / T) in [-1, 1]
            nxt = ca.horzcat(F[:, 1:], F[:, :1]) if self.boundary is None else F[:, 1:]
            cur = F if self.boundary is None else F[:, :-1]
            steps = ca.reshape(nxt - cur, -1, 1) * (self.options.ground_force_rise_s / mg) / self._dt
            tail.append(steps)
            tail_names.append(("ground_force_rate", int(steps.shape[0])))
        self.w = w
        self.p = par
        self._node_inputs = (Q, V, U, F, R)
        self._g_tail = ca.vertcat(*tail)
        self.g = ca.vertcat(ca.reshape(G, -1, 1), self._g_tail)
        self.cost = ca.sum2(C)
        lbg, ubg = self._node_bounds(self._path_bounds, n_cone)
        rates = ("force_rate", "ground_force_rate")
        tail_lo = [np.full(size, -1.0 if name in rates else 0.0) for name, size in tail_names]
        tail_hi = [np.full(size, 1.0 if name in rates else 0.0) for name, size in tail_names]
        self.lbg = np.concatenate([lbg.ravel(), *tail_lo])
        self.ubg = np.concatenate([ubg.ravel(), *tail_hi])
        blocks = []
        for k in range(n):
            for name, off, size in self._node_layout:
                blocks.append((name, k * self.ng_node + off, size))
        start = n * self.ng_node
        for name, size in tail_names:
            blocks.append((name, start, size))
            start += size
        self.constraint_blocks = blocks
        self.lbw, self.ubw = self._variable_bounds()
        self._g_fun = ca.Function("g", [w, par], [self.g])
        self._f_fun = ca.Function("f", [w, par], [self.cost])
        self.structure_key = (
            self.robot.name,
            self.robot.root,
            n,
            self.ng_node,
            repr(self.options.weights),
            round(self.foot_radius, 12),
            self.options.soft_touchdown,
        )
        if self.free_period:  # the default's key as before; the free period's bounds are in lbw/ubw
            # the interval's scale (the reference's dt, a speed's own) is a constant of the built NLP:
            # a solver built at another speed would solve for another period than :meth:`timing` reads
            self.structure_key += ("free_period", float(self.scale[self._sl("dt")][0]))
        if self.boundary is not None:
            self.structure_key += self.boundary.key()
        if self.trapezoidal:
            self.structure_key += ("trapezoidal",)
        if self.shared_pairs:
            self.structure_key += ("pair_share", self.shared_pairs)
        if self.options.force_rise_s is not None:
            self.structure_key += ("force_rise_s", float(self.options.force_rise_s))
        if self.options.skim_time_s is not None:
            self.structure_key += ("skim_time_s", float(self.options.skim_time_s))
        if self.options.trunk_height_band_m is not None:
            self.structure_key += ("trunk_height_band_m", float(self.options.trunk_height_band_m))
        if self.options.ground_force_rise_s is not None:
            self.structure_key += ("ground_force_rise_s", float(self.options.ground_force_rise_s))
        if self.options.limit_margin != 1.0:  # the envelope's constants are in the compiled constraints
            self.structure_key += ("limit_margin", self.options.limit_margin)
        spec = self.objective_spec
        if spec.power is not None and (spec.power, spec.reading) != ("positive", "larger"):
            self.structure_key += (spec.power, spec.reading, self._motor_constant is not None)
            if self._motor_constant is not None:
                self.structure_key += (tuple(np.round(self._motor_constant, 12)),)

    def _power_cost(self, q, v, u, q1, v1, dt, mg: float) -> ca.SX:
        """One interval's costed actuator power (W, summed over actuators) of the objective
        (:class:`ocp.problem.objectives.Objective`: its power model and reading)."""
        spec = self.objective_spec
        eps = self._power_smoothing(mg)
        if spec.reading == "larger" and spec.power == "positive":
            # the first energy objective, as it was: the larger of the two readings of the interval's rate
            # (at v_k and v_k+1), then max(., 0) (their mean, and the mean velocity's reading, let IPOPT
            # chatter: no convergence)
            larger = smooth_max(self.act.power(q, v, u), self.act.power(q, v1, u), eps)
            return ca.sum1(smooth_positive(larger, eps))
        if spec.reading == "larger":
            p0 = self.act.cost_power(spec.power, u, self.act.rates(q, v), eps)
            p1 = self.act.cost_power(spec.power, u, self.act.rates(q, v1), eps)
            return ca.sum1(smooth_max(p0, p1, eps))
        ahead = self._chord_power(spec.power, q, v, u, q1, v1, dt, mg, summed=False)
        if spec.reading == "chord":
            return ca.sum1(ahead)
        # the chord v_k moved the actuators along, from q_k-1 = integrate(q_k, -dt v_k) (exact for
        # semi-implicit Euler) to q_k
        behind = self.act.displacements(self.dyn.expressions.integrate(q, -dt * v), q, v, dt) / dt
        back = self.act.cost_power(spec.power, u, behind, eps)
        if spec.reading == "chords":
            return ca.sum1(0.5 * (back + ahead))
        return ca.sum1(smooth_max(back, ahead, eps))

    def _power_smoothing(self, mg: float) -> float:
        """The smoothing width of the powers' kinks (W): :data:`POWER_SMOOTHING` of the weight times sqrt(g l)."""
        return POWER_SMOOTHING * mg * math.sqrt(self.gravity * self.leg_length)

    def _chord_power(self, model: str, q, v, u, q1, v1, dt, mg: float, summed: bool = True) -> ca.SX:
        """Each actuator's power of ``model`` (:data:`~ocp.problem.actuation.POWER_MODELS`) on the chord, the
        exact travel over the interval (the ``chord`` reading), smoothed within :data:`POWER_SMOOTHING`;
        summed over the actuators unless ``summed`` is False."""
        eps = self._power_smoothing(mg)
        step = 0.5 * (v + v1) if self.trapezoidal else v1  # the integrator's step velocity
        rate = self.act.displacements(q, q1, step, dt) / dt  # chord: the exact travel over the interval
        power = self.act.cost_power(model, u, rate, eps)
        return ca.sum1(power) if summed else power

    def _check_supply_cp(self) -> None:
        """The constant-pressure supply's weight (:attr:`CostWeights.constant_pressure_supply`) is per distance
        beside another costed power: an objective with a power other than the constant-pressure one, else
        :class:`OcpError` naming the objective and the valid ones."""
        if not self.options.weights.constant_pressure_supply:
            return
        if not self.energy or self.objective_spec.power == "constant_pressure":
            valid = [n for n, o in OBJECTIVE_REGISTRY.items() if o.power not in (None, "constant_pressure")]
            raise OcpError(
                f"a supply-cp weight needs an objective costing another power (it adds the constant-pressure supply "
                f"per distance to it); objective {self.options.objective!r}; valid: " + ", ".join(valid)
            )

    def _check_ground_dissipation(self) -> None:
        """The ground dissipation term (:attr:`CostWeights.ground_dissipation`) is per distance, like an energy
        objective's power, and reads the foot's chord behind node k (semi-implicit Euler): else :class:`OcpError`."""
        if not self.options.weights.ground_dissipation:
            return
        if not self.energy:
            raise OcpError(
                f"an impact weight needs an energy objective (it costs the ground's dissipation per distance); "
                f"objective {self.options.objective!r}; valid: "
                + ", ".join(name for name, o in OBJECTIVE_REGISTRY.items() if o.power is not None)
            )
        if self.trapezoidal:
            raise OcpError(
                "an impact weight needs the semi-implicit Euler integrator (it reads the feet's chord behind)"
            )

    def _ground_dissipation(self, q, v, f, p1, dt, mg: float, feet_positions: ca.Function) -> ca.SX:
        """The power (W, summed over the feet) the ground takes out of the robot at one node: the node's ground
        impulse ``dt f_k`` on each foot times the mean of the foot's velocities before and after it (the chords
        behind, from ``integrate(q_k, -dt v_k)``, and ahead, to ``q_k+1``: exact for semi-implicit Euler), its
        negative part. Zero on a foot at rest; at a touch-down node with the foot coming down at ``w`` it is
        ``f_z w / 2``: the model's one loss, which the actuators' net work makes up over a periodic stride
        (docs/gaits.md, session 9). It scales with ``dt`` (the body's load on the landing foot over half a node),
        so an optimum that lands feet loaded gains work on coarse grids."""
        eps = self._power_smoothing(mg)
        pb = feet_positions(self.dyn.expressions.integrate(q, -dt * v))
        velocity = (p1 - pb) / (2.0 * dt)  # 3 x feet: the mean of the chords behind and ahead
        total = 0.0
        for i in range(self.nf):
            power = ca.dot(f[3 * i : 3 * i + 3], velocity[:, i])
            total += smooth_positive(-power, eps)
        return total

    # ------------------------------------------------------------------ derivatives
    def derivative_functions(self) -> tuple[ca.Function, ca.Function]:
        """``jac_g(x, p) -> (g, J)`` and ``hess_lag(x, p, lam_f, lam_g) -> triu(H)`` assembled from
        one node's SX Jacobian and Hessian (built once, mapped over the nodes, scattered into the
        stride's sparsity by a constant 0/1 matrix). Exact, like expanding the whole NLP to SX, but
        built in a fraction of the time because the node is differentiated once, not N times."""
        if getattr(self, "_derivatives", None) is None:
            self._derivatives = self._assemble_derivatives()
        return self._derivatives

    def _z_index(self) -> np.ndarray:
        """(nz, N): indices in w of node k's inputs (q_k, v_k, u_k, f_k, q_k+1, v_k+1, and a free dt)."""
        cols = []
        for k in range(self.N):
            parts = []
            inputs = [("q", k), ("v", k), ("u", k), ("f", k), ("q", k + 1), ("v", k + 1)]
            if self.free_period:
                inputs.append(("dt", 0))
            for name, kk in inputs:
                width = self._shape(name)[1]
                start = self.blocks[name].start + kk * width
                parts.append(np.arange(start, start + width))
            cols.append(np.concatenate(parts))
        return np.column_stack(cols)

    def _assemble_derivatives(self) -> tuple[ca.Function, ca.Function]:
        n, ngn, nw = self.N, self.ng_node, self.nw
        free = self.free_period
        # one node's Jacobian and Hessian: from the build cache when built before (the node's key decides them)
        (found, _), self.derivatives_cache_hit = build_cache.cached(
            build_cache.key("node_derivatives", self._node_key),
            lambda: (dict(zip(("jac", "hess"), _node_derivatives(self.node_function, free), strict=True)), {}),
        )
        jac_fun, hess_fun = found["jac"], found["hess"]
        idx = self._z_index()
        scale = self.scale
        jr, jc = (np.asarray(x) for x in jac_fun.sparsity_out(0).get_triplet())
        hr, hc = (np.asarray(x) for x in hess_fun.sparsity_out(0).get_triplet())
        # global positions and scale factors of every mapped nonzero (node-major, as map outputs them)
        j_rows = np.concatenate([k * ngn + jr for k in range(n)])
        j_cols = np.concatenate([idx[jc, k] for k in range(n)])
        h_a = np.concatenate([idx[hr, k] for k in range(n)])
        h_b = np.concatenate([idx[hc, k] for k in range(n)])
        j_sp, j_map = _scatter(n * ngn, nw, j_rows, j_cols)
        h_sp, h_map = _scatter(nw, nw, np.minimum(h_a, h_b), np.maximum(h_a, h_b))
        Q, V, U, F, R = self._node_inputs
        w, par = self.w, self.p
        Z = ca.vertcat(Q[:, :n], V[:, :n], U, F, Q[:, 1:], V[:, 1:], *([ca.repmat(self._dt, 1, n)] if free else []))
        dt_in = [] if free else [par[0]]
        jac_nodes = jac_fun.map(n)(Z, R, *dt_in)
        j_vals = ca.mtimes(j_map, jac_nodes.nz[:] * ca.DM(scale[j_cols]))
        jac_g = ca.vertcat(ca.MX(j_sp, j_vals), ca.jacobian(self._g_tail, w))
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.g.shape[0])
        hess_nodes = hess_fun.map(n)(Z, R, *dt_in, ca.reshape(lam_g[: n * ngn], ngn, n), lam_f)
        h_vals = ca.mtimes(h_map, hess_nodes.nz[:] * ca.DM(scale[h_a] * scale[h_b]))
        tail_h = ca.triu(ca.hessian(ca.dot(lam_g[n * ngn :], self._g_tail), w)[0])
        hess_l = ca.MX(h_sp, h_vals) + tail_h
        return (
            ca.Function("jac_g", [w, par], [self.g, jac_g], ["x", "p"], ["g", "jac_g_x"]),
            ca.Function("hess_lag", [w, par, lam_f, lam_g], [hess_l], ["x", "p", "lam_f", "lam_g"], ["hess"]),
        )

    def _node_bounds(self, path, n_cone: int) -> tuple[np.ndarray, np.ndarray]:
        """(N, ng_node) bounds: the contact schedule and the clearance profile enter here, as data."""
        n, nf = self.N, self.nf
        lo = np.full((n, self.ng_node), -np.inf)
        hi = np.full((n, self.ng_node), np.inf)
        layout = {name: (off, size) for name, off, size in self._node_layout}
        clear = self._clearance_table()
        # the stance over the interval before each node: cyclic, or a fixed boundary's before node 0
        before = np.roll(self.contact, 1, axis=0)
        if self.boundary is not None:
            before[0] = self.boundary.contact_before[-1]
        for name in ("dynamics", "integrator_q"):
            off, size = layout[name]
            lo[:, off : off + size] = hi[:, off : off + size] = 0.0
        for k in range(n):
            for i in range(nf):
                grounded = self.contact[k, i] or before[k, i]
                off = layout["foot_height"][0] + i
                if grounded:
                    lo[k, off] = hi[k, off] = 0.0
                else:  # every swing node: on or above the ground, and above the clearance profile
                    lo[k, off] = clear[k, i]
                touchdown = self.contact[k, i] and not before[k, i]
                if touchdown and self.options.soft_touchdown:
                    off = layout["touchdown_velocity"][0] + 3 * i
                    comps = (0, 1, 2) if self.lateral_forces else (0, 2)
                    for c in comps:
                        lo[k, off + c] = hi[k, off + c] = 0.0
                if self.contact[k, i]:
                    off = layout["stance_fixed"][0] + 2 * i
                    lo[k, off : off + 2] = hi[k, off : off + 2] = 0.0
                    off = layout["friction"][0] + n_cone * i
                    lo[k, off : off + n_cone] = 0.0
        if "skim" in layout:  # every swing node: a foot near the ground moves slowly over it
            off, size = layout["skim"]
            per_foot = size // nf
            for i in range(nf):
                swing = ~(self.contact[:, i] | before[:, i])
                lo[swing, off + per_foot * i : off + per_foot * (i + 1)] = 0.0
        if "trunk_height" in layout:  # every node: the trunk within the band about the reference's height
            off, _ = layout["trunk_height"]
            lo[:, off], hi[:, off] = -1.0, 1.0
        if "joint_acceleration" in layout:  # every interval: each joint's acceleration within the bound
            off, size = layout["joint_acceleration"]
            lo[:, off : off + size], hi[:, off : off + size] = -1.0, 1.0
        for m, (i, _) in enumerate(self.shared_pairs):  # equal forces over the pair's stance intervals
            off = layout["pair_share"][0] + 3 * m
            stance = self.contact[:, i]
            lo[stance, off : off + 3] = hi[stance, off : off + 3] = 0.0
        for name, lower, upper in path:  # (name, lower, upper) of each actuator path constraint
            off, size = layout[f"actuator_{name}"]
            lo[:, off : off + size] = lower
            hi[:, off : off + size] = upper
        if self.options.touchdown_descent_m_s is not None:
            self._touchdown_approach(lo, hi, layout, before)
        return lo, hi

    def _touchdown_approach(self, lo: np.ndarray, hi: np.ndarray, layout: dict, before: np.ndarray) -> None:
        """``touchdown_descent_m_s`` (lo, hi) into the node bounds, in place: at each touch-down node the
        foot's vertical velocity in [-hi, -lo] m/s and its horizontal velocity zero (the soft touch-down's
        rows); at the swing nodes of the swing's second half a height above the ground of at least
        ``min(h, lo tau)``, ``tau`` the reference's time to the touch-down node, ``h`` the apex clearance
        (cyclic when periodic; a fixed boundary's swing cut by node 0 keeps its nodes after node 0)."""
        v_lo, v_hi = self.options.touchdown_descent_m_s
        n, nf = self.N, self.nf
        periodic = self.boundary is None
        comps = (0, 1) if self.lateral_forces else (0,)
        for i in range(nf):
            grounded = self.contact[:, i] | before[:, i]
            for k in np.flatnonzero(self.contact[:, i] & ~before[:, i]):  # touch-down nodes
                off = layout["touchdown_velocity"][0] + 3 * i
                for c in comps:
                    lo[k, off + c] = hi[k, off + c] = 0.0
                lo[k, off + 2], hi[k, off + 2] = -v_hi, -v_lo
                off = layout["foot_height"][0] + i
                swing = []  # the swing nodes before it, nearest first
                for j in range(1, n):
                    m = k - j
                    if m < 0 and not periodic:
                        break
                    if grounded[m % n]:
                        break
                    swing.append(m % n)
                for j, m in enumerate(swing[: (len(swing) + 1) // 2], start=1):  # its second half
                    lo[m, off] = max(lo[m, off], min(self.clearance_m, v_lo * j * self.dt))

    def _clearance_table(self) -> np.ndarray:
        """(N, feet) minimum height above the foot radius at swing nodes (0 at the node before touch-down:
        the foot only stays above the ground there). A swing's profile spans its whole run of intervals,
        found on the stance table padded by what comes before and after it: the table itself on both
        sides when periodic, a fixed boundary's contact before and after."""
        n = self.N
        if self.boundary is None:
            before, after = self.contact, self.contact
        else:
            before, after = self.boundary.contact_before, self.boundary.contact_after
        padded = np.vstack([before, self.contact, after])
        first = len(before)
        out = np.zeros((n, self.nf))
        for i in range(self.nf):
            col = padded[:, i]
            if col.all() or not col.any():
                continue
            k = 0
            while k < len(col):
                if col[k]:
                    k += 1
                    continue
                ka = k  # a swing run of intervals ka..kb-1, lift-off at node ka
                while k < len(col) and not col[k]:
                    k += 1
                length = k - ka
                if ka == 0 or k == len(col):  # runs cut by the padding's ends: not inside the horizon
                    continue
                for j in range(1, length - 1):  # the node before touch-down has no clearance
                    node = ka + j - first
                    if 0 <= node < n:
                        out[node, i] = self.clearance_m * math.sin(math.pi * j / (length - 1)) ** 2
        return out

    def _variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        n, nf = self.N, self.nf
        lo = np.full(self.nw, -np.inf)
        hi = np.full(self.nw, np.inf)
        model = self.robot.model

        def finite(x: np.ndarray) -> np.ndarray:
            return np.where(np.abs(x) > 1e10, np.inf * np.sign(x), x)

        qlo, qhi = finite(np.array(model.lowerPositionLimit)), finite(np.array(model.upperPositionLimit))
        vmax = finite(np.array(model.velocityLimit))
        qlo[: self.n_root_q], qhi[: self.n_root_q] = -np.inf, np.inf
        vmax[: self.robot.state_map.n_root_v] = np.inf
        lo[self._sl("q")] = np.tile(qlo, n + 1)
        hi[self._sl("q")] = np.tile(qhi, n + 1)
        lo[self._sl("v")] = np.tile(-vmax, n + 1)
        hi[self._sl("v")] = np.tile(vmax, n + 1)
        self._path_velocity_bounds(lo, hi)
        ulo, uhi = self.force_bounds()
        lo[self._sl("u")] = np.tile(ulo, n)
        hi[self._sl("u")] = np.tile(uhi, n)
        flo = np.zeros((n, nf, 3))
        fhi = np.zeros((n, nf, 3))
        for k in range(n):
            for i in range(nf):
                if self.contact[k, i]:
                    flo[k, i] = [-np.inf, -np.inf if self.lateral_forces else 0.0, 0.0]
                    fhi[k, i] = [np.inf, np.inf if self.lateral_forces else 0.0, np.inf]
        if self.options.foot_force_bound_mg is not None:
            self._foot_force_limits(fhi)
        b = self.blocks["f"].start
        lo[b : b + flo.size], hi[b : b + fhi.size] = flo.ravel(), fhi.ravel()
        if self.free_period:
            lo_t, hi_t = self.options.period_bounds
            lo[self._sl("dt")], hi[self._sl("dt")] = lo_t * self.dt, hi_t * self.dt
        q0 = self.blocks["q"].start
        lo[q0], hi[q0] = 0.0, 0.0  # x_0 = 0
        if self.boundary is not None:  # node 0's state is the boundary's (x_0 = 0)
            v0 = self.blocks["v"].start
            lo[q0 + 1 : q0 + self.nq] = hi[q0 + 1 : q0 + self.nq] = self.boundary.q_initial[1:]
            lo[v0 : v0 + self.nv] = hi[v0 : v0 + self.nv] = self.boundary.v_initial
        elif self.lateral_forces:  # y_0 = 0, no roll or yaw at node 0 (quaternion x, z), w > 0
            for idx in (1, 3, 5):
                lo[q0 + idx], hi[q0 + idx] = 0.0, 0.0
            lo[q0 + 6] = 0.0
        return lo / self.scale, hi / self.scale

    def _path_velocity_bounds(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """The actuation's path constraints on single velocity components (a joint motor's speed limit,
        :attr:`~ocp.problem.actuation.PathConstraint.velocity_bound`) into the SI variable bounds, in place:
        at nodes 0..N-1, where the node's rows would hold them (the same feasible set, without a row and a
        slack per limit and node in IPOPT's KKT system: docs/bench.md, "The OCP's solve, session 9")."""
        v0 = self.blocks["v"].start
        for _, index, lower, upper in self._velocity_bounds:
            for k in range(self.N):
                at = v0 + k * self.nv + index
                lo[at] = np.maximum(lo[at], lower)
                hi[at] = np.minimum(hi[at], upper)

    def _foot_force_limits(self, fhi: np.ndarray) -> None:
        """``foot_force_bound_mg`` B into the (N, feet, 3) force upper bounds, in place: f_z <= B m g at
        every stance node (the swing nodes' zero kept)."""
        limit = self.options.foot_force_bound_mg * self.mass_kg * self.gravity
        fhi[:, :, 2] = np.minimum(fhi[:, :, 2], limit)

    # ------------------------------------------------------------------ inspection
    def counts(self) -> dict[str, int]:
        """Sizes: variables, constraints (and per block), nodes, stance intervals."""
        out = {"variables": int(self.nw), "constraints": int(self.g.shape[0]), "nodes": self.N}
        active = np.isfinite(self.lbg) | np.isfinite(self.ubg)
        for name, start, size in self.constraint_blocks:
            out[f"g_{name}"] = out.get(f"g_{name}", 0) + int(active[start : start + size].sum())
        out["constraints_active"] = int(active.sum())
        out["stance_intervals"] = int(self.contact.sum())
        return out

    def residuals(self, x: np.ndarray) -> dict[str, float]:
        """Largest violation per constraint block and of the variable bounds at the scaled point ``x``."""
        x = np.asarray(x, dtype=float).ravel()
        g = np.array(self._g_fun(x, self.parameters)).ravel()
        with np.errstate(invalid="ignore"):
            viol = np.nan_to_num(np.maximum(self.lbg - g, 0.0) + np.maximum(g - self.ubg, 0.0))
        out: dict[str, float] = {}
        for name, start, size in self.constraint_blocks:
            out[name] = max(out.get(name, 0.0), float(viol[start : start + size].max(initial=0.0)))
        bound = np.maximum(self.lbw - x, 0.0) + np.maximum(x - self.ubw, 0.0)
        out["bounds"] = float((bound * self.scale).max(initial=0.0))
        return out

    def objective(self, x: np.ndarray) -> float:
        return float(self._f_fun(np.asarray(x, dtype=float).ravel(), self.parameters))

    def cost_breakdown(self, x: np.ndarray) -> dict[str, float]:
        """Each cost term's share of :meth:`objective` at the scaled point ``x`` (they sum to it)."""
        arr = self.unpack(x)
        timing = self.timing(x)
        n = self.N
        ref = self.parameters[2:].reshape(n, -1).T
        f = arr["f"].reshape(n, -1).T
        values = self.node_terms.map(n)(
            arr["q"][:n].T,
            arr["v"][:n].T,
            arr["u"].T,
            f,
            arr["q"][1:].T,
            arr["v"][1:].T,
            ref,
            timing["dt"],
        )
        total = np.asarray(values).sum(axis=1) / n
        return {name: float(v) for name, v in zip(self.cost_terms, total, strict=True)}


def _node_derivatives(node_fun: ca.Function, free_period: bool) -> tuple[ca.Function, ca.Function]:
    """``node_jac(z, ref[, dt])`` (the node constraints' Jacobian in ``z``) and ``node_hess(z, ref[, dt],
    lam, sigma)`` (the upper triangle of the Hessian of ``sigma cost + lam . g``) of one node, ``z`` its
    inputs q, v, u, f, q1, v1 (and dt when the period is free), after common-subexpression elimination."""
    ins = [ca.SX.sym(node_fun.name_in(i), node_fun.sparsity_in(i)) for i in range(node_fun.n_in())]
    g_node, c_node = node_fun(*ins)
    # with a free period dt is a variable: the last entry of z (one column of w for every node)
    z, ref = ca.vertcat(*ins[:6], *(ins[7:8] if free_period else [])), ins[6]
    fixed = [] if free_period else [ins[7]]
    lam = ca.SX.sym("lam", g_node.shape[0])
    sigma = ca.SX.sym("sigma")
    jac = ca.jacobian(g_node, z)
    hess = ca.triu(ca.hessian(sigma * c_node + ca.dot(lam, g_node), z)[0])
    return (
        ca.Function("node_jac", [z, ref, *fixed], [ca.cse(jac)]),
        ca.Function("node_hess", [z, ref, *fixed, lam, sigma], [ca.cse(hess)]),
    )


def _scatter(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray) -> tuple[ca.Sparsity, ca.DM]:
    """Sparsity of the entries ``(rows, cols)`` (duplicates summed) and the 0/1 matrix taking the
    list of entry values to that sparsity's nonzeros (column-major)."""
    keys = cols.astype(np.int64) * nrow + rows
    unique, inverse = np.unique(keys, return_inverse=True)
    colind = np.searchsorted(unique // nrow, np.arange(ncol + 1))
    pattern = ca.Sparsity(nrow, ncol, colind.tolist(), (unique % nrow).tolist())
    # column j of the 0/1 matrix has its one entry at row inverse[j] (compressed columns, built without scipy:
    # importing scipy.sparse took longer than the rest of a cached build)
    ones = ca.Sparsity(len(unique), len(keys), list(range(len(keys) + 1)), np.ravel(inverse).tolist())
    return pattern, ca.DM(ones, 1.0)
