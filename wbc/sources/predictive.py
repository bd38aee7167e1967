"""The predictive layer: a centroidal MPC (:mod:`wbc.mpc`) between a reference source and the 1 kHz QP.

:class:`PredictiveSource` wraps a source that can look ahead (:class:`Lookahead`: gait mode and
template mode). Every ``replan_s`` it asks the source for the horizon -- which feet will be in stance
at each step, where they will push, the trunk trajectory to follow and the nominal forces -- plans
the stance feet's ground forces over it with the single-rigid-body model (one stride at ``dt_s``
steps, warm-started from the last plan), and between plans hands the QP the planned forces of the
current step and the model's CoM and angular accelerations as its force and trunk references.
Everything else (swing-foot targets, posture, the contact state) stays the source's.

A plan that fails (the QP back end does not converge, non-finite numbers) is counted and the
source's own forces are used until the next plan; the loop never stops for it.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import NamedTuple, Protocol

import numpy as np

from robots.robot import Robot
from wbc.controller import ReferenceSource
from wbc.reference import WbcReference
from wbc.ticklog import writer_of

log = logging.getLogger("cursorial.wbc")


class Horizon(NamedTuple):
    """What a source expects over the next ``steps`` steps of ``dt_s`` (world frame, SI)."""

    #: (N, n_feet) bool: in stance over step k
    stance: np.ndarray
    #: (N, n_feet, 3): each foot's contact point (world, on the ground) over step k
    footholds_m: np.ndarray
    #: (N + 1, 3) each: the trunk's CoM position, Z-Y-X Euler angles, CoM velocity and angular
    #: velocity (world) at the start of each step and the end of the last
    com_m: np.ndarray
    euler_rad: np.ndarray
    com_velocity_m_s: np.ndarray
    angular_velocity_rad_s: np.ndarray
    #: (N, n_feet, 3): nominal ground forces (world, N; zero in swing)
    forces_n: np.ndarray


class Lookahead(Protocol):
    """A reference source that can tell the MPC what it expects over a horizon."""

    def horizon(self, t: float, terms, ref: WbcReference, dt_s: float, steps: int, com_offset_m: np.ndarray) -> Horizon:
        """The horizon from now (after :meth:`ReferenceSource.reference` of this tick gave ``ref``);
        ``com_offset_m``: the CoM in the trunk frame (the single rigid body's, at the standing pose)."""

    def period_s(self, t: float) -> float:
        """The stride period now (s)."""


@dataclass(frozen=True)
class MpcSettings:
    """How often and how far the MPC plans, and with what."""

    #: step of the horizon (s)
    dt_s: float = 0.02
    #: at least this many steps, and at least one stride
    min_steps: int = 10
    #: re-plan every (s)
    replan_s: float = 0.02
    #: QP back end (:data:`wbc.mpc.solver.BACKENDS`)
    backend: str = "proxsuite"
    #: the MPC's weights (dimensionless, :class:`wbc.mpc.MpcWeights`); None: its defaults
    weights: object = None
    #: use the planned CoM and angular accelerations as the QP's trunk feed-forward. Off: with it the
    #: free-root 3 m/s gait-mode bound fell at 5.2-9.0 s (10 s runs), without it it completed; the
    #: planned forces alone carry the plan (the QP's trunk task then tracks the source's trajectory)
    trunk_feedforward: bool = False
    #: the whole-body QP's force-tracking weight under the MPC (``WbcConfig.force_weight``: per
    #: newton, relative to 1 m/s^2 of trunk error, times m g), for every source: the plan's forces
    #: are the references the QP must meet. At gait mode's own 3 the QP did not follow them (free-root
    #: 3 m/s bound: the plan asked for +156-268 N forward per stance foot, the QP gave -33 to +15 N),
    #: so the plan could not hold the speed (see docs/mpc.md). 30 against 10, same session, free root
    #: with ``--velocity-noise 0.01``: gait mode's 20 s bound 4 of 4 seeds complete at 2.95-3.01 m/s
    #: (10: 2 of 4, 2.52-2.71); template mode's paper profile with the issue's noise falls at
    #: 33.5-46.0 s (10: 1.9-25.4 s); noise-free runs the same or closer to their set-points
    qp_force_weight: float = 30.0
    #: the leg (m) the QP's swing gains are tuned on: under the MPC they are scaled to the robot's leg
    #: in Froude units (``WbcConfig.swing_gains``; solo12's free-root bound fell at 1.37 s without)
    swing_reference_leg_m: float = 0.6
    #: the leg mass fraction the QP's swing weight is tuned on: under the MPC a robot with heavier legs
    #: has it scaled up (``WbcConfig.swing_task_weight``; solo12's free-root 1.5 m/s bound fell at 1.95 s
    #: without, its hind feet reaching half their clearance)
    swing_reference_leg_mass_fraction: float = 0.02
    #: a tick on which a stance foot moves faster than this (m/s: a landing, or a bounce after a
    #: one-tick contact gap) is solved by the soft-contact QP (``WbcConfig.soft_above_foot_speed_m_s``;
    #: None: never). With the hard stance rows such a foot took 10-50 m/s^2 of correction and the QP put
    #: its pair's load on one foot at the bound and none on the other; free-root 3 m/s bound, 10 s,
    #: seeds 0-15: 16 of 16 complete at 2.99-3.01 m/s, against 12 (3 lost speed, 1 fell) without
    #: (docs/robustness.md, "The flat MPC run's falls")
    qp_soft_above_foot_speed_m_s: float | None = 0.3
    #: how fast a foot the plan has on the ground but that has not touched it reaches down, in Froude
    #: units of the robot's leg (``sqrt(g l)``; the pantograph's 0.6 m leg: 1.0 m/s; :meth:`late_reach_m_s`),
    #: against gait mode's own 0.3 m/s (None: the source's own). At 0.3 m/s the free-root 3 m/s gallop's
    #: second front foot, a few mm above the floor when the first landed late and rewound the clock,
    #: hovered 3-9 mm high for 60 ms: the first stood alone up to 2.5 times as long as planned, its
    #: fore-aft force turned and sped up the trunk, and every 10 s run fell (seeds 0-7 at 3.1-6.2 s);
    #: at 1.0 m/s seeds 0-7 complete at 3.00-3.01 m/s (docs/mpc.md, "The free-root gallop under the MPC,
    #: session 10")
    late_reach_froude: float | None = 0.412
    #: without a steering command, how far the trunk may be off its path before the path shifts with it
    #: (m, :meth:`ReferenceSource.free_straight_path`; None: the source's own, gait mode's the world's x
    #: axis). On the world's axis the free-root 3 m/s gallop, drifting sideways at its 0.004-0.005 rad of
    #: yaw, was pulled back by rolling its trunk 0.4 rad per metre off (legs without abduction), until
    #: the lone stances broke: 30 s, 3 of 8 seeds complete; with the path abreast (0) 8 of 8, max |roll|
    #: 0.013-0.015 rad (docs/mpc.md, "The free-root gallop for 20 s, session 11")
    straight_offset_m: float | None = 0.0
    #: a touch-down snaps the source's stride clock to the foot's planned touch-down only within this
    #: fraction of a stride of it (:meth:`ReferenceSource.snap_stride_clock_within`; None: the source's
    #: own, gait mode's 0.12); 0: the clock keeps the plan's cadence and a touch-down moves no other
    #: foot's reference. The snap moves every foot's reference with the clock: the free-root 5 m/s
    #: gallop's first foot of a pair, landing up to 0.11 stride early, advanced its partner's swing
    #: target 26-68 mm down its descent; the partner landed 0.04-0.2 stride late, the lone stances
    #: doubled, and the paper profile from the gallop library fell at 5 m/s in 8 of 8 seeds (51-56 s);
    #: with 0, 8 of 8 complete within issue 16's line; the bound from its library 6 of 6 (main 5) (docs/mpc.md,
    #: "The free-root gallop at 5 m/s, session 13")
    stride_clock_snap_window: float | None = 0.0
    #: the controller's trunk orientation fused with the gyro over this time constant (s,
    #: ``WbcConfig.attitude_filter_s``, :class:`wbc.attitude.AttitudeFilter`; None: the IMU's orientation
    #: as measured). The IMU's orientation noise set the free-root 5 m/s bound's stride-to-stride speed
    #: error (touch-downs 5-8 ms off, footholds 3-5 cm); the paper profile from the bound library with
    #: the issue's noise, seeds 0-7: 7 complete, all 7 within issue 16's line (RMS 0.049-0.067 m/s),
    #: against 5 complete, 2 within it, measured as is (docs/mpc.md, "The free-root paper bound, session 12")
    attitude_filter_s: float | None = 0.02

    def late_reach_m_s(self, leg_length_m: float) -> float | None:
        """:attr:`late_reach_froude` in m/s on a leg of ``leg_length_m`` (None: the source's own speed)."""
        if self.late_reach_froude is None:
            return None
        from ocp.templates.conventions import GRAVITY_M_S2

        return self.late_reach_froude * math.sqrt(GRAVITY_M_S2 * leg_length_m)

    def qp_config(self, config):
        """The whole-body QP's ``config`` under the MPC: the plan's forces weighed by
        :attr:`qp_force_weight`, the swing feet's gains in Froude units of the robot's leg and their
        weight scaled by its legs' mass, the trunk's orientation filtered (:attr:`attitude_filter_s`)."""
        return replace(
            config,
            force_weight=self.qp_force_weight,
            swing_reference_leg_m=self.swing_reference_leg_m,
            swing_reference_leg_mass_fraction=self.swing_reference_leg_mass_fraction,
            soft_above_foot_speed_m_s=self.qp_soft_above_foot_speed_m_s,
            attitude_filter_s=self.attitude_filter_s,
        )


@dataclass
class MpcStats:
    """What the MPC did in a run (for ``summary.json``)."""

    solve_us: list[float] = field(default_factory=list)
    plans: int = 0
    failures: int = 0

    def summary(self, duration_s: float | None = None) -> dict:
        a = np.asarray(self.solve_us)
        out = {
            "mpc_plans": self.plans,
            "mpc_failures": self.failures,
            "mpc_solve_us": (
                {"median": round(float(np.median(a)), 1), "p99": round(float(np.percentile(a, 99)), 1)}
                if a.size
                else None
            ),
        }
        if duration_s:
            out["mpc_rate_hz"] = round(self.plans / duration_s, 2)
        return out


@functools.cache
def _mpc():
    """What :meth:`PredictiveSource._plan` calls of :mod:`wbc.mpc` (imported on first use, once:
    an import statement in the plan costs its lookup every plan)."""
    from wbc.mpc import ContactPlan, LegForceMap, build_horizon
    from wbc.mpc.stance import leg_null_directions

    return ContactPlan, LegForceMap, build_horizon, leg_null_directions


class PredictiveSource(ReferenceSource):
    """``inner``'s references with the MPC's forces and trunk accelerations (module docstring)."""

    def __init__(self, robot: Robot, inner: ReferenceSource, settings: MpcSettings | None = None) -> None:
        from wbc.mpc import MpcWeights, RigidBodyModel, make_solver

        if not hasattr(inner, "horizon"):
            from wbc import WbcError

            raise WbcError(f"{type(inner).__name__} cannot look ahead: the MPC needs a source with a horizon")
        self.robot = robot
        self.inner = inner
        self.settings = settings or MpcSettings()
        self.model = RigidBodyModel.from_robot(robot)
        self.weights = self.settings.weights or MpcWeights()
        self.solver = make_solver(self.settings.backend)
        self.stats = MpcStats()
        self._data = robot.model.createData()
        self.solution = None
        self.t_plan = -math.inf
        self.com_offset_m = self._com_offset()
        self.planned_forces_n = np.zeros((len(robot.feet), 3))
        #: the horizon's length, fixed for the run (its generated linearisation is compiled now, not
        #: in the middle of a control tick): one stride at the start's period, at least ``min_steps``
        s = self.settings
        self.n_steps = max(s.min_steps, int(math.ceil(inner.period_s(0.0) / s.dt_s - 1e-9)))
        self.model.linearise_discrete(
            np.zeros((self.n_steps, self.model.nx)),
            np.zeros((self.n_steps, self.model.n_feet * self.model.nc)),
            np.zeros((self.n_steps, self.model.n_feet, 3)),
            s.dt_s,
        )
        prepare = getattr(inner, "prepare_horizon", None)  # a source's own generated code, compiled now too
        if prepare is not None:
            prepare(self.n_steps)

    def _com_offset(self) -> np.ndarray:
        """The CoM at the standing pose in the trunk frame (m)."""
        import pinocchio as pin

        model, data, q = self.robot.model, self._data, self.robot.q_standing
        com = pin.centerOfMass(model, data, q)
        pin.updateFramePlacements(model, data)
        M = data.oMf[model.getFrameId(self.robot.trunk_frame, pin.FrameType.BODY)]
        return M.rotation.T @ (com - M.translation)

    # -- the source's interface, delegated --
    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.inner.reset(t, q, v)
        self.solution = None
        self.t_plan = -math.inf

    def __getattr__(self, name: str):  # touchdown_times, leg_names, period_s, ... are the source's
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def summary(self, duration_s: float) -> dict:
        return self.stats.summary(duration_s)

    def log_writer(self, log):
        """Per-tick values for the simulation log (:mod:`wbc.ticklog`): the source's, then the
        planned forces of this tick."""
        inner = writer_of(self.inner, log)
        planned = log.channel("mpc_forces_n", self.planned_forces_n.shape)

        def write(n: int) -> None:
            if inner is not None:
                inner(n)
            planned[n] = self.planned_forces_n

        return write

    # -- the plan --
    def _plan(self, t: float, q: np.ndarray, v: np.ndarray, terms, ref: WbcReference) -> None:
        ContactPlan, LegForceMap, build_horizon, leg_null_directions = _mpc()
        model, s = self.model, self.settings
        t0 = time.perf_counter()
        steps = self.n_steps
        x0 = model.state_from_terms(terms)
        hz = self.inner.horizon(t, terms, ref, s.dt_s, steps, self.com_offset_m)
        if not hz.stance.any():  # in flight over the whole horizon: no force to plan
            self.solution, self.t_plan = None, t
            return
        com_now = model.unpack(x0)[0]
        points = hz.footholds_m - np.concatenate([com_now[None], hz.com_m[1:steps]])[:, None, :]
        plan = ContactPlan(s.dt_s, hz.stance, points)
        reference = model.state(hz.com_m, hz.euler_rad, hz.com_velocity_m_s, hz.angular_velocity_rad_s)
        reference[0] = x0
        try:
            legs = LegForceMap.from_terms(terms)
            null = None
            if self.weights.stance_twist > 0.0:
                null = leg_null_directions(terms.J_feet, self.robot.state_map.n_root_v, terms.trunk_rotation)
            problem = build_horizon(
                model, plan, x0, reference, hz.forces_n, weights=self.weights, legs=legs, leg_directions=null
            )
            shift = 1 if self.solution is None else max(1, int(round((t - self.t_plan) / s.dt_s)))
            solution = self.solver.solve(problem, self.solution, shift=shift)
            ok = solution.ok and bool(np.isfinite(solution.u).all())
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            ok, solution = False, None
            log.warning("MPC plan failed at t=%.3f s (%s)", t, exc)
        self.stats.plans += 1
        self.stats.solve_us.append((time.perf_counter() - t0) * 1e6)
        if not ok:
            self.stats.failures += 1
            if self.stats.failures <= 5 or self.stats.failures % 100 == 0:
                log.warning(
                    "MPC plan failed at t=%.3f s (%s); the source's forces until the next plan (%d so far)",
                    t,
                    getattr(solution, "status", "exception"),
                    self.stats.failures,
                )
            self.solution = None
        else:
            self.solution = solution
            self._forces = solution.forces_n
            self._stance = plan.stance
            self._states = solution.states if self.settings.trunk_feedforward else None
            self._acc = {}
        self.t_plan = t

    def reference(self, t: float, q: np.ndarray, v: np.ndarray, terms, contact: np.ndarray) -> WbcReference:
        ref = self.inner.reference(t, q, v, terms, contact)
        if t - self.t_plan >= self.settings.replan_s - 1e-9:
            self._plan(t, q, v, terms, ref)
        if self.solution is None:
            self.planned_forces_n[:] = 0.0
            return ref
        k = min(int((t - self.t_plan) / self.settings.dt_s + 1e-9), self._forces.shape[0] - 1)
        f = self._forces[k]
        use = ref.contact & self._stance[k]
        ref.forces_n[use] = f[use]
        self.planned_forces_n[:] = f
        if self.settings.trunk_feedforward:
            acc = self._accelerations(k, f)
            ref.trunk_acceleration = acc
        return ref

    def _accelerations(self, k: int, f: np.ndarray) -> np.ndarray:
        """CoM and angular acceleration (world) the planned forces of step ``k`` give the model (once
        per step and plan)."""
        if k not in self._acc:
            p = self.solution.problem
            comps = f[:, list(self.model.axes.translation)].ravel()
            self._acc[k] = self.model.accelerations(self._states[k], comps, p.plan.contact_points_m[k])
        return self._acc[k].copy()
