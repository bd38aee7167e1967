"""The MPC's horizon problem, built as an inspectable object before any solver sees it.

Over ``N`` steps of ``dt`` (zero-order hold, :mod:`wbc.mpc.model`) the decision variables are the
ground forces of the feet in stance at each step -- only those: a foot in swing has no variables,
so its force is exactly zero -- and the states follow the linearised dynamics from the measured
state ``x0``:

    min  sum_{k=1..N} |x_k - x_ref_k|^2_Q  +  sum_{k=0..N-1} |f_k - f_nom_k|^2_R
    s.t. x_{k+1} = A_k x_k + B_k f_k + c_k                  (dynamics, x_0 = x0)
         |f_x|, |f_y| <= mu f_z                             (friction pyramid, world axes)
         f_min <= f_z <= f_max                              (normal force)
         lower - offset <= M_i f_i <= upper - offset        (the leg's actuators, :mod:`wbc.mpc.actuators`)

``f_nom`` are the nominal forces (a reference source's), also the linearisation's forces; the
attitude is linearised about the reference of each step (about ``x0`` at the first). Each step is
one :class:`Stage`; :class:`HorizonProblem` holds them with what they were built from.

Weights (:class:`MpcWeights`) are one dimensionless set, turned into SI by the robot's mass ``m``,
inertia ``I`` and leg length ``l`` only (Froude units: lengths in ``l``, speeds in ``sqrt(g l)``,
rates in ``sqrt(g / l)``, forces in ``m g``). An attitude error about an axis with inertia ``I_a``
is weighed by ``(I_a / (m l^2))^2``, the square of the moment it takes to correct relative to the
force it takes to move the CoM; with that, a weight gives the same closed-loop time constant in
Froude time on any robot whose feet sit at similar fractions of its leg length (an LQR of
``theta'' = (r / I) f``: its bandwidth depends on ``q_theta (r / I)^2 / r_f``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from wbc import WbcError
from wbc.mpc.actuators import LegForceMap
from wbc.mpc.model import DiscreteDynamics, RigidBodyModel

INF = math.inf


def _check_positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise WbcError(f"{name} must be a positive number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class ContactPlan:
    """Which feet are in stance at each step and where they push (world frame, SI)."""

    #: step length (s)
    dt_s: float
    #: (N, n_feet) bool: in stance over step k
    stance: np.ndarray
    #: (N, n_feet, 3): each foot's contact point relative to the CoM over step k (m)
    contact_points_m: np.ndarray

    def __post_init__(self) -> None:
        _check_positive("contact plan dt_s", self.dt_s)
        stance = np.asarray(self.stance, dtype=bool)
        points = np.asarray(self.contact_points_m, dtype=float)
        if stance.ndim != 2 or stance.shape[0] < 1:
            raise WbcError(f"contact plan stance must have shape (steps, feet), got {stance.shape}")
        if points.shape != (*stance.shape, 3):
            raise WbcError(f"contact plan contact_points_m must have shape {(*stance.shape, 3)}, got {points.shape}")
        object.__setattr__(self, "stance", stance)
        object.__setattr__(self, "contact_points_m", points)

    @property
    def steps(self) -> int:
        return self.stance.shape[0]

    @property
    def n_feet(self) -> int:
        return self.stance.shape[1]

    @property
    def duration_s(self) -> float:
        return self.steps * self.dt_s

    @classmethod
    def from_schedule(
        cls, schedule, phase: float, period_s: float, dt_s: float, steps: int, contact_points_m: np.ndarray
    ) -> ContactPlan:
        """The plan of an :class:`ocp.schedule.ContactSchedule` from stride ``phase`` (fraction of the
        stride) on: stance at each step's midpoint. ``contact_points_m`` is (n_feet, 3) for every step
        or (steps, n_feet, 3)."""
        _check_positive("stride period_s", period_s)
        mid = phase + (np.arange(steps) + 0.5) * dt_s / period_s
        rel = (mid[:, None] - np.asarray(schedule.touchdown)[None]) % 1.0
        stance = rel < np.asarray(schedule.duty)[None]  # schedule.in_stance at each midpoint
        points = np.broadcast_to(np.asarray(contact_points_m, dtype=float), (steps, schedule.n_feet, 3))
        return cls(float(dt_s), stance, points.copy())


@dataclass(frozen=True)
class MpcWeights:
    """Dimensionless weights (Froude units, see the module docstring); per axis (x, y, z) or (roll,
    pitch, yaw). The force weight is per foot and component, against the nominal force.

    Measured on one-stride horizons (tests/test_mpc.py): with ``force`` 1.0 the pantograph's plan to
    accelerate at 0.1 g from rest took 0.66 m a in its first step (solo12 0.99) and its standing feet
    3 % of the weight fore-aft; 0.1 gives 0.99 and 1.00 m a, and the statics of shifted feet to 0.2 %
    of the weight on both robots; 0.01 changes those by less than 1 %. Not yet tuned in the closed
    loop of the whole body (that is the integration's)."""

    position: tuple[float, float, float] = (1.0, 1.0, 30.0)
    attitude: tuple[float, float, float] = (50.0, 50.0, 50.0)
    velocity: tuple[float, float, float] = (10.0, 10.0, 3.0)
    angular_velocity: tuple[float, float, float] = (1.0, 1.0, 1.0)
    force: float = 0.1
    #: the planned forces against the last plan's moved on to the steps they now fall on (the
    #: nominal forces where it had none), per foot and component, in the units of ``force``; applied by
    #: the ``proxsuite`` back ends when they are given the last plan (:func:`wbc.mpc.solver.add_force_rate`).
    #: Off (0) by default: at 0.1 the exactly solved free-root 3 m/s bound completed the two seeds that
    #: fell without it but fell on a third and lost speed on a fourth (docs/mpc.md, "Plan time: session 7")
    force_rate: float = 0.0
    #: the stance legs' kinematic rows on the trunk's twist (:mod:`wbc.mpc.stance`), as a velocity
    #: weight (Froude units, per row and step); applied where ``build_horizon`` gets ``leg_directions``.
    #: Off (0) by default: at 100 the turning runs fell later (docs/mpc.md, "Turning") but turned no
    #: better, straight running was the same, and the plan took 1.2x as long
    stance_twist: float = 0.0

    def __post_init__(self) -> None:
        for name in ("position", "attitude", "velocity", "angular_velocity"):
            value = getattr(self, name)
            if len(value) != 3 or not all(math.isfinite(w) and w >= 0 for w in value):
                raise WbcError(f"MPC weights {name} must be three non-negative numbers, got {value!r}")
        _check_positive("MPC weights force", self.force)
        if not (math.isfinite(self.force_rate) and self.force_rate >= 0):
            raise WbcError(f"MPC weights force_rate must be a non-negative number, got {self.force_rate!r}")
        if not (math.isfinite(self.stance_twist) and self.stance_twist >= 0):
            raise WbcError(f"MPC weights stance_twist must be a non-negative number, got {self.stance_twist!r}")

    def scaled(self, model: RigidBodyModel) -> tuple[np.ndarray, float]:
        """(Q, R): the state weights (nx, SI) and the force weight (per N^2) for ``model``."""
        m, g, l = model.mass_kg, model.gravity_m_s2, model.leg_length_m
        inertia = np.diag(model.inertia_kg_m2) / (m * l * l)
        t, r = list(model.axes.translation), list(model.axes.rotation)
        q = np.concatenate(
            [
                np.asarray(self.position)[t] / l**2,
                np.asarray(self.attitude)[r] * inertia[r] ** 2,
                np.asarray(self.velocity)[t] / (g * l),
                np.asarray(self.angular_velocity)[r] * inertia[r] ** 2 * l / g,
            ]
        )
        return q, self.force / (m * g) ** 2


@dataclass(frozen=True)
class ForceLimits:
    """Friction and normal-force limits of every stance foot."""

    #: friction coefficient; None: the robot's
    friction: float | None = None
    #: pyramid inscribed in the cone (mu / sqrt 2), as the whole-body QP's (``WbcConfig.inscribe_pyramid``)
    inscribe_pyramid: bool = True
    normal_min_n: float = 0.0
    #: largest normal force per foot, in the robot's weights (the whole-body QP's bound)
    normal_max_fraction_of_weight: float = 3.0

    def pyramid(self, model: RigidBodyModel) -> float:
        mu = model.friction if self.friction is None else float(self.friction)
        return mu / math.sqrt(2.0) if self.inscribe_pyramid else mu


#: the limits :func:`build_horizon` uses when given none
_DEFAULT_LIMITS = ForceLimits()


@dataclass(frozen=True, eq=False)
class Stage:
    """Step k on its own: ``x_{k+1} = A x_k + B u + c`` with ``u`` the stacked forces of ``feet``
    (``nc`` components each), the cost on ``x_{k+1}`` and ``u``, and the rows ``lower <= C u <= upper``,
    ``u_lower <= u <= u_upper`` (for reading; the solvers use the arrays of :class:`HorizonProblem`)."""

    feet: tuple[int, ...]
    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    #: reference of x_{k+1} and its diagonal weights
    x_ref: np.ndarray
    q: np.ndarray
    #: nominal forces and their diagonal weights
    u_nom: np.ndarray
    r: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray

    @property
    def nu(self) -> int:
        return self.B.shape[1]

    @property
    def ng(self) -> int:
        return self.C.shape[0]


#: :attr:`HorizonProblem.variables` per contact pattern
_VARIABLES: dict[tuple, np.ndarray] = {}


@dataclass(frozen=True, eq=False)
class HorizonProblem:
    """One MPC problem as arrays over the N steps and all feet (a foot's columns are used only at
    the steps where it is in stance: :attr:`variables`); :attr:`stages` is the same step by step."""

    model: RigidBodyModel
    plan: ContactPlan
    #: measured state (nx)
    x0: np.ndarray
    #: (N + 1, nx) reference states (row 0 is not weighed)
    reference: np.ndarray
    #: (N, n_feet, 3) nominal forces (world, N; zero in swing)
    nominal_forces: np.ndarray
    #: discretised dynamics over all feet's forces, (N, nx, nx), (N, nx, n_feet nc), (N, nx)
    dynamics: DiscreteDynamics
    #: diagonal state weights (nx) and the force weight (per N^2)
    q: np.ndarray
    r: float
    #: friction pyramid of one foot, ``pyramid @ f <= 0`` (rows x nc)
    pyramid: np.ndarray
    #: normal force bounds per stance foot (N)
    normal_min_n: float
    normal_max_n: float
    #: actuator rows per step and foot, ``actuator_lower <= actuator_matrix @ f <= actuator_upper``:
    #: (N, n_feet, n_per_leg, nc) and (N, n_feet, n_per_leg) (the offsets folded into the bounds); None: none
    actuator_matrix: np.ndarray | None
    actuator_lower: np.ndarray | None
    actuator_upper: np.ndarray | None
    #: (N, n_rows, nx) the stance legs' weighted kinematic rows on x_{k+1}: ``sum_k |K_k x_{k+1}|^2``
    #: in the cost (:func:`wbc.mpc.stance.stance_twist_rows`); None: none (not in the ``hpipm`` back end)
    stance_rows: np.ndarray | None = None
    #: the weight of the forces against the last plan's (per N^2, :attr:`MpcWeights.force_rate`): the
    #: condensed back ends add ``r_rate |u - u_last|^2`` when they are given the last plan
    r_rate: float = 0.0

    @property
    def steps(self) -> int:
        return self.plan.steps

    @property
    def stance(self) -> np.ndarray:
        return self.plan.stance

    @functools.cached_property
    def variables(self) -> np.ndarray:
        """Indices of the stance feet's force components in the stacked all-feet force vector
        (N * n_feet * nc, step after step, foot after foot)."""
        stance, nc = self.plan.stance, self.model.nc
        key = (stance.shape, stance.tobytes(), nc)
        hit = _VARIABLES.get(key)
        if hit is None:  # once per contact pattern (a periodic gait cycles through a few)
            if len(_VARIABLES) > 256:
                _VARIABLES.clear()
            feet = np.flatnonzero(stance.ravel())
            hit = _VARIABLES[key] = (feet[:, None] * nc + np.arange(nc)[None]).ravel()
            hit.setflags(write=False)
        return hit

    @property
    def n_forces(self) -> int:
        """Number of force variables (stance feet only)."""
        return int(self.plan.stance.sum()) * self.model.nc

    @property
    def rows_per_foot(self) -> int:
        """Inequality rows per stance foot: pyramid faces and actuators."""
        extra = 0 if self.actuator_matrix is None else self.actuator_matrix.shape[2]
        return self.pyramid.shape[0] + extra

    @property
    def n_inequalities(self) -> int:
        return int(self.plan.stance.sum()) * self.rows_per_foot

    @property
    def pattern(self) -> tuple[tuple[int, ...], ...]:
        """The stance feet of each step: what fixes the problem's structure."""
        return tuple(tuple(int(i) for i in np.flatnonzero(row)) for row in self.plan.stance)

    @property
    def x_ref(self) -> np.ndarray:
        """(N, nx) references of x_1 .. x_N."""
        return self.reference[1:]

    @functools.cached_property
    def u_nom(self) -> np.ndarray:
        """(N, n_feet * nc) nominal forces in the model's components."""
        if self.model.every_axis:  # the free root: the components are the world's (a view)
            return self.nominal_forces.reshape(self.steps, -1)
        axes = list(self.model.axes.translation)
        return self.nominal_forces[:, :, axes].reshape(self.steps, -1)

    def full(self, u: np.ndarray) -> np.ndarray:
        """The stacked stance forces ``u`` (n_forces) as the all-feet vector (N * n_feet * nc), zeros in swing."""
        out = np.zeros(self.steps * self.model.n_feet * self.model.nc)
        out[self.variables] = u
        return out

    def forces(self, u: np.ndarray) -> np.ndarray:
        """(N, n_feet, 3) world forces of the stacked stance forces ``u`` (zero for feet in swing)."""
        if self.model.every_axis:  # the free root: the components are the world's
            return self.full(u).reshape(self.steps, self.model.n_feet, 3)
        return self.model.forces_3d(self.full(u).reshape(self.steps, -1))

    @property
    def stages(self) -> tuple[Stage, ...]:
        """The problem step by step, each stage with its stance feet's columns and rows only."""
        nc = self.model.nc
        dyn, out = self.dynamics, []
        for k, feet in enumerate(self.pattern):
            cols = np.array([nc * i + j for i in feet for j in range(nc)], dtype=int)
            blocks, lo, hi = [], [], []
            for j, i in enumerate(feet):
                rows = [self.pyramid]
                lo.append(np.full(self.pyramid.shape[0], -INF))
                hi.append(np.zeros(self.pyramid.shape[0]))
                if self.actuator_matrix is not None:
                    rows.append(self.actuator_matrix[k, i])
                    lo.append(self.actuator_lower[k, i])
                    hi.append(self.actuator_upper[k, i])
                rows = np.vstack(rows)
                block = np.zeros((rows.shape[0], len(cols)))
                block[:, nc * j : nc * (j + 1)] = rows
                blocks.append(block)
            bound_lo = np.full(nc, -INF)
            bound_hi = np.full(nc, INF)
            bound_lo[-1], bound_hi[-1] = self.normal_min_n, self.normal_max_n
            out.append(
                Stage(
                    feet=feet,
                    A=dyn.A[k],
                    B=dyn.B[k][:, cols],
                    c=dyn.c[k],
                    x_ref=self.reference[k + 1],
                    q=self.q,
                    u_nom=self.u_nom[k, cols],
                    r=np.full(len(cols), self.r),
                    C=np.vstack(blocks) if blocks else np.zeros((0, 0)),
                    lower=np.concatenate(lo) if lo else np.zeros(0),
                    upper=np.concatenate(hi) if hi else np.zeros(0),
                    u_lower=np.tile(bound_lo, len(feet)),
                    u_upper=np.tile(bound_hi, len(feet)),
                )
            )
        return tuple(out)

    def split(self, u: np.ndarray) -> list[np.ndarray]:
        """The stacked stance forces as one array per step."""
        ends = np.cumsum(self.plan.stance.sum(axis=1) * self.model.nc)
        return np.split(np.asarray(u), ends[:-1])

    def rollout(self, u: np.ndarray) -> np.ndarray:
        """(N + 1, nx) states of the linear dynamics from ``x0`` under the stacked stance forces ``u``."""
        f = self.full(u).reshape(self.steps, -1)
        dyn = self.dynamics
        x = np.zeros((self.steps + 1, self.model.nx))
        x[0] = self.x0
        for k in range(self.steps):
            x[k + 1] = dyn.A[k] @ x[k] + dyn.B[k] @ f[k] + dyn.c[k]
        return x

    def cost(self, u: np.ndarray) -> float:
        x = self.rollout(u)[1:]
        e = x - self.x_ref
        d = (self.full(u).reshape(self.steps, -1) - self.u_nom)[self.plan.stance.repeat(self.model.nc, axis=1)]
        kin = 0.0 if self.stance_rows is None else float(np.sum(np.einsum("kri,ki->kr", self.stance_rows, x) ** 2))
        return float(np.sum(e * e * self.q) + self.r * d @ d) + kin

    def violation(self, u: np.ndarray) -> float:
        """Largest violation of the inequality rows and bounds at ``u`` (N or effort units)."""
        worst = 0.0
        for stage, uk in zip(self.stages, self.split(u), strict=True):
            if stage.ng:
                g = stage.C @ uk
                worst = max(worst, float(np.max(stage.lower - g)), float(np.max(g - stage.upper)))
            if stage.nu:
                worst = max(worst, float(np.max(stage.u_lower - uk)), float(np.max(uk - stage.u_upper)))
        return worst


@functools.lru_cache(maxsize=64)
def _scaled(weights: MpcWeights, model: RigidBodyModel) -> tuple[np.ndarray, float]:
    return weights.scaled(model)


@functools.lru_cache(maxsize=64)
def _friction_rows(nc: int, mu: float) -> np.ndarray:
    """Pyramid faces of one foot, ``C f <= 0``: +-f_t - mu f_z for each tangential component."""
    rows = []
    for t in range(nc - 1):
        for sign in (1.0, -1.0):
            row = np.zeros(nc)
            row[t], row[nc - 1] = sign, -mu
            rows.append(row)
    return np.array(rows)


def impulse_shares(stance: np.ndarray) -> np.ndarray:
    """(N, n_feet) nominal vertical force of each stance foot in body weights: ``1 / n_mean`` with
    ``n_mean`` the mean number of stance feet over the plan, so that the nominal forces carry the
    weight over the horizon (a vertical impulse of m g N dt; with four feet down, a quarter each)."""
    stance = np.asarray(stance, dtype=bool)
    mean = max(float(stance.sum(axis=1).mean()), 1e-9)
    return stance / mean


def build_horizon(
    model: RigidBodyModel,
    plan: ContactPlan,
    x0: np.ndarray,
    reference: np.ndarray,
    nominal_forces: np.ndarray | None = None,
    weights: MpcWeights | None = None,
    limits: ForceLimits | None = None,
    legs: LegForceMap | None = None,
    legs_later: LegForceMap | None = None,
    leg_directions: np.ndarray | None = None,
) -> HorizonProblem:
    """The horizon problem (see the module docstring).

    ``reference``: (N + 1, nx) states in the model's layout (:meth:`RigidBodyModel.state`);
    ``nominal_forces``: (N, n_feet, 3) world (None: vertical, :func:`impulse_shares` of the weight);
    ``legs``: the actuator map at the current state, for each foot's steps up to its first lift-off
    in the plan; ``legs_later``: for the stances after that (None: ``legs``); both None: no actuator rows;
    ``leg_directions``: (n_feet, n_rows, 3) the directions the stance legs cannot move their feet in
    (trunk frame, :func:`wbc.mpc.stance.leg_null_directions`), their rows on the trunk's twist weighted
    by ``weights.stance_twist`` (None: no rows).
    """
    weights = MpcWeights() if weights is None else weights
    limits = _DEFAULT_LIMITS if limits is None else limits
    N, nf, nc, nx = plan.steps, model.n_feet, model.nc, model.nx
    if plan.n_feet != nf:
        raise WbcError(f"contact plan has {plan.n_feet} feet, the model {nf}")
    x0 = np.asarray(x0, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if x0.shape != (nx,) or reference.shape != (N + 1, nx):
        raise WbcError(
            f"x0 must have shape ({nx},) and reference ({N + 1}, {nx}), got {x0.shape} and {reference.shape}"
        )
    axes = list(model.axes.translation)
    if nominal_forces is None:
        nominal = np.zeros((N, nf, 3))
        nominal[:, :, 2] = impulse_shares(plan.stance) * model.weight_n
    else:
        nominal = np.asarray(nominal_forces, dtype=float)
        if nominal.shape != (N, nf, 3):
            raise WbcError(f"nominal_forces must have shape {(N, nf, 3)}, got {nominal.shape}")
        nominal = np.where(plan.stance[:, :, None], nominal, 0.0)
    every_axis = axes == [0, 1, 2]  # the free root: the components are the world's (no copy to pick them)
    f_nom = (nominal if every_axis else nominal[:, :, axes]).reshape(N, nf * nc)

    points = np.concatenate([x0[None], reference[1:N]])
    dyn = model.linearise_discrete(points, f_nom, plan.contact_points_m, plan.dt_s)
    # a foot in swing has no force: its columns are zero (and no solver variable)
    dyn.B[:] *= plan.stance.repeat(nc, axis=1)[:, None, :]
    q, r = _scaled(weights, model)
    matrix = lower = upper = None
    if legs is not None or legs_later is not None:
        now = legs if legs is not None else legs_later
        later = now if legs_later is None else legs_later
        if later is now:  # one map for every step (the closed loop's case): the same rows, repeated
            m_now = now.matrix if every_axis else now.matrix[..., axes]
            matrix = m_now[None].repeat(N, axis=0)
            lower = (now.lower - now.offset)[None].repeat(N, axis=0)
            upper = (now.upper - now.offset)[None].repeat(N, axis=0)
        else:
            # each foot's current stance (from step 0 to its first lift-off) uses the map at the current state
            current = np.cumprod(plan.stance, axis=0).astype(bool)[:, :, None]
            matrix = np.where(current[..., None], now.matrix[None][..., axes], later.matrix[None][..., axes])
            lower = np.where(current, (now.lower - now.offset)[None], (later.lower - later.offset)[None])
            upper = np.where(current, (now.upper - now.offset)[None], (later.upper - later.offset)[None])
    return HorizonProblem(
        model=model,
        plan=plan,
        x0=x0,
        reference=reference,
        nominal_forces=nominal,
        dynamics=dyn,
        q=q,
        r=r,
        pyramid=_friction_rows(nc, limits.pyramid(model)).copy(),
        normal_min_n=float(limits.normal_min_n),
        normal_max_n=limits.normal_max_fraction_of_weight * model.weight_n,
        actuator_matrix=matrix,
        actuator_lower=lower,
        actuator_upper=upper,
        stance_rows=_stance_rows(model, plan, x0, reference, leg_directions, weights),
        r_rate=weights.force_rate / model.weight_n**2,
    )


def _stance_rows(model, plan, x0, reference, leg_directions, weights: MpcWeights) -> np.ndarray | None:
    """The weighted kinematic rows of the stance legs (:mod:`wbc.mpc.stance`) along ``x0`` and then
    ``reference``'s rows, None without any."""
    if leg_directions is None or weights.stance_twist == 0.0:
        return None
    from wbc.mpc.stance import stance_twist_rows

    reference = np.concatenate([x0[None], reference[1:]])
    weight = weights.stance_twist / (model.gravity_m_s2 * model.leg_length_m)
    return stance_twist_rows(model, plan, reference, leg_directions, weight)


def constant_velocity_reference(
    model: RigidBodyModel,
    x0: np.ndarray,
    steps: int,
    dt_s: float,
    velocity_m_s: np.ndarray,
    height_m: float,
    yaw_rate_rad_s: float = 0.0,
    yaw_rad: float | None = None,
) -> np.ndarray:
    """(steps + 1, nx): the CoM at ``height_m`` moving at the world ``velocity_m_s`` (x, y; its z is
    ignored) from ``x0``'s position, the trunk level, turning at ``yaw_rate_rad_s`` from ``yaw_rad``
    (None: ``x0``'s yaw) -- MIT Cheetah 3's reference from a velocity command."""
    p0, e0, _, _ = model.unpack(x0)
    t = np.arange(steps + 1) * dt_s
    vel = np.array([velocity_m_s[0], velocity_m_s[1], 0.0])
    yaw0 = e0[2] if yaw_rad is None else yaw_rad
    euler = np.zeros((steps + 1, 3))
    euler[:, 2] = yaw0 + yaw_rate_rad_s * t
    c, s = np.cos(euler[:, 2] - yaw0), np.sin(euler[:, 2] - yaw0)
    v = np.stack([c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], np.zeros_like(t)], axis=1)
    p = p0[None] + np.concatenate([np.zeros((1, 3)), np.cumsum(v[:-1] * dt_s, axis=0)])
    p[:, 2] = height_m
    omega = np.zeros((steps + 1, 3))
    omega[:, 2] = yaw_rate_rad_s
    return model.state(p, euler, v, omega)
