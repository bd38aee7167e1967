"""Gait mode: follow OCP gait files (one, or a library interpolated over speed), phase-indexed by an
event-driven clock. The contact schedule (touch-down phase and duty per foot) is the gait file's
(``Gait.schedule``, from its meta); nothing here depends on which gait it is.

The stride phase advances with time (dt / period) and snaps to a foot's planned touch-down phase when
that foot touches the ground (the event); a foot switches to swing when the plan says its stance is
over. Feet the plan puts down together (the left/right feet of a planar pair) act as a unit: once one
touches, a partner within ``partner_gap_m`` of the floor counts as touching too (they never touch on
the same tick, and the first alone would be asked for the whole pair's force). At the current phase
the gait gives the trunk's height, orientation, velocity and acceleration, the feet's positions
relative to the trunk (swing targets), the ground forces (stance) and the joint posture. With a
library, the two gaits around the speed set-point are blended at the same phase.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from robots.description import LEG_ORDER
from robots.robot import Robot
from wbc.controller import ReferenceSource
from wbc.reference import WbcReference
from wbc.sources.heading import HeadingFrame, Steering, bank_angle, rotate, steered_offsets, turn

#: the per-node arrays of a :class:`GaitTable` that :meth:`GaitTable.sample` interpolates
_SAMPLED = (
    "trunk_p",
    "trunk_rotvec",
    "trunk_v",
    "trunk_a",
    "feet_rel",
    "feet_v_rel",
    "feet_z",
    "feet_a",
    "forces",
    "joints",
    "joint_v",
    "joint_a",
)


class _EndsAndMids(dict):
    """steps -> the steps' ends and then midpoints in steps, ``[0, 1, ..., N, 0.5, ..., N - 0.5]``."""

    def __missing__(self, steps: int) -> np.ndarray:
        self[steps] = np.concatenate([np.arange(steps + 1), np.arange(steps) + 0.5])
        return self[steps]


_ENDS_AND_MIDS = _EndsAndMids()


class GaitTable:
    """Per-node references of one gait on one robot, sampled by stride phase (linear interpolation)."""

    def __init__(self, robot: Robot, gait) -> None:
        import pinocchio as pin

        model, data = robot.model, robot.model.createData()
        N = gait.n_nodes
        self.gait = gait
        self.period_s = gait.period_s
        self.speed_m_s = gait.speed_m_s
        self.N = N
        tid = model.getFrameId(robot.trunk_frame, pin.FrameType.BODY)
        fids = [model.getFrameId(f, pin.FrameType.BODY) for f in robot.feet]
        self.trunk_p = np.zeros((N + 1, 3))
        self.trunk_rotvec = np.zeros((N + 1, 3))
        self.trunk_v = np.zeros((N + 1, 6))
        self.trunk_a = np.zeros((N + 1, 6))
        self.feet_rel = np.zeros((N + 1, len(fids), 3))  # feet relative to the trunk, world axes
        self.feet_v_rel = np.zeros((N + 1, len(fids), 3))  # their velocities relative to the trunk's
        self.feet_z = np.zeros((N + 1, len(fids)))  # foot heights above the floor (world)
        self.feet_a = np.zeros((N + 1, len(fids), 3))  # foot accelerations (world, classical)
        lwa = pin.LOCAL_WORLD_ALIGNED
        for k in range(N + 1):
            kk = min(k, N - 1)
            q, v, a = gait.q[k], gait.v[k], gait.a[kk]
            pin.forwardKinematics(model, data, q, v, a)
            pin.updateFramePlacements(model, data)
            M = data.oMf[tid]
            self.trunk_p[k] = M.translation
            self.trunk_rotvec[k] = pin.log3(M.rotation)
            vel = pin.getFrameVelocity(model, data, tid, lwa)
            acc = pin.getFrameClassicalAcceleration(model, data, tid, lwa)
            self.trunk_v[k] = np.r_[vel.linear, vel.angular]
            self.trunk_a[k] = np.r_[acc.linear, acc.angular]
            for i, fid in enumerate(fids):
                self.feet_rel[k, i] = data.oMf[fid].translation - M.translation
                self.feet_v_rel[k, i] = pin.getFrameVelocity(model, data, fid, lwa).linear - vel.linear
                self.feet_z[k, i] = data.oMf[fid].translation[2]
                self.feet_a[k, i] = pin.getFrameClassicalAcceleration(model, data, fid, lwa).linear
        self.forces = np.vstack([gait.f, gait.f[:1]])
        self.contact = gait.contact.astype(bool)
        nr = robot.state_map.n_root_q
        nrv = robot.state_map.n_root_v
        self.joints = gait.q[:, nr:]
        self.joint_v = gait.v[:, nrv:]
        self.joint_a = np.vstack([gait.a, gait.a[:1]])[:, nrv:]
        #: played once (a transition, :mod:`ocp.transition`: its phase runs over all its strides) or periodic
        self.once = gait.kind == "transition"
        #: strides per table period (a transition's phase 0..1 spans them all)
        self.n_strides = len(gait.strides.nodes)
        if self.once:  # a transition: the speed ramps from the gait before to the gait after
            info = gait.meta["transition"]
            self.speed_range_m_s = (float(info["from"]["speed_m_s"]), float(info["to"]["speed_m_s"]))
            self.schedule = None
            tds, los = gait.strides.events()
            self.touchdown_phases = [np.asarray(x) for x in tds]
            self.liftoff_phases = [np.asarray(x) for x in los]
            self.touchdown_phase = np.array([x[0] if x.size else np.nan for x in tds])
            self.liftoff_phase = np.array([x[0] if x.size else np.nan for x in los])
        else:
            self.speed_range_m_s = (self.speed_m_s, self.speed_m_s)
            # the gait's contact schedule (its meta), and each foot's planned touch-down and lift-off
            # phases on the gait's node grid (the edges of the schedule's stance table, which is ``contact``)
            self.schedule = gait.schedule
            self.touchdown_phase, self.liftoff_phase = self.schedule.node_phases(N)
            self.touchdown_phases = [np.array([x]) if np.isfinite(x) else np.zeros(0) for x in self.touchdown_phase]
            self.liftoff_phases = [np.array([x]) if np.isfinite(x) else np.zeros(0) for x in self.liftoff_phase]
        c = self.contact
        # every sampled array side by side, so that a sample is one interpolation of one row
        self._fields = []
        cols = []
        r = 0
        for key in _SAMPLED:
            arr = getattr(self, key)
            width = int(np.prod(arr.shape[1:]))
            self._fields.append((key, slice(r, r + width), arr.shape[1:]))
            cols.append(arr.reshape(N + 1, width))
            r += width
        self._packed = np.hstack(cols)
        self._forces_columns = next(sl for key, sl, _ in self._fields if key == "forces")
        #: each node interval's contact row as one integer (bit i: foot i), for :meth:`step_nodes`
        self._contact_bits = 1 << np.arange(c.shape[1])
        self._contact_codes = c @ self._contact_bits
        #: feet the plan puts down together (same touch-down node), e.g. the left/right feet of a pair
        self.partners = [
            [j for j in range(c.shape[1]) if j != i and np.array_equal(c[:, i], c[:, j]) and c[:, i].any()]
            for i in range(c.shape[1])
        ]

    def speed_at(self, phase: float) -> float:
        """The speed set-point at ``phase``: the gait's; across a transition, from the speed before to the after."""
        lo, hi = self.speed_range_m_s
        return lo + (hi - lo) * min(max(float(phase), 0.0), 1.0)

    def nearest_touchdown(self, foot: int, phase: float) -> float:
        """The planned touch-down of ``foot`` nearest ``phase`` (cyclic for a periodic gait; NaN: none)."""
        tds = self.touchdown_phases[foot]
        if not tds.size:
            return math.nan
        d = tds - phase
        if not self.once:
            d = (d + 0.5) % 1.0 - 0.5
        return float(tds[int(np.argmin(np.abs(d)))])

    def next_touchdown(self, foot: int, phase: float) -> float:
        """The first planned touch-down of ``foot`` after ``phase`` (a periodic gait's, wrapped to within a
        stride after it; a transition's, 1 when none is left: its end)."""
        tds = self.touchdown_phases[foot]
        if not tds.size:
            return math.nan
        if not self.once:
            return float(phase + (tds[0] - phase) % 1.0)
        later = tds[tds > phase]
        return float(later[0]) if later.size else 1.0

    def stance_along(self, phase: float, period_s: float, dt_s: float, steps: int, contact_now) -> np.ndarray:
        """(steps, feet) planned stance over ``steps`` steps of ``dt_s`` from ``phase`` (periodic: the
        schedule's; a transition: its stance table, its last interval's beyond its end)."""
        from wbc.sources.lookahead import stance_along

        if not self.once:
            return stance_along(self.schedule.touchdown, self.schedule.duty, phase, period_s, dt_s, steps, contact_now)
        mid = phase + (np.arange(steps) + 0.5) * dt_s / period_s
        k = np.clip((mid * self.N).astype(int), 0, self.N - 1)
        stance = self.contact[k].copy()
        stance[0] = contact_now
        return stance

    def step_nodes(self, phases: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """(steps,) the node interval whose forces a horizon step takes (:meth:`held_forces`): the one
        holding the step's midpoint phase ``phases[k]``, or, where that interval's contact row is not
        the plan's ``stance[k]`` (a schedule edge between the midpoint and the interval's own midpoint,
        which decides :attr:`contact`), the nearer neighbour whose row is (unchanged if neither is)."""
        ph = np.asarray(phases, dtype=float)
        N = self.N
        s = (np.clip(ph, 0.0, 1.0) if self.once else ph % 1.0) * N
        k = np.minimum(s.astype(int), N - 1)
        want = stance @ self._contact_bits  # each row's contact set as one integer
        wrong = self._contact_codes[k] != want
        if not wrong.any():
            return k
        side = np.where(s - k >= 0.5, 1, -1)
        for c in (k + side, k - side):
            c = np.clip(c, 0, N - 1) if self.once else c % N
            take = wrong & (self._contact_codes[c] == want)
            k = np.where(take, c, k)
            wrong &= ~take
        return k

    def held_forces(self, phases: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """(steps, feet, 3) the gait's forces over horizon steps of midpoint phases ``phases`` and
        planned ``stance`` (steps, feet): each step's one node interval (:meth:`step_nodes`), held over
        the step as the gait holds it over the interval. Not interpolated between nodes: across a
        contact change that mixes two intervals' contact sets into one step (a pair's forces into its
        first foot's lone stance), forces the plan's stance of that step does not have."""
        rows = self._packed[self.step_nodes(phases, stance), self._forces_columns]
        return rows.reshape(len(phases), *self.forces.shape[1:])

    def sample_many(self, phases: np.ndarray) -> dict:
        """:meth:`sample` at each of ``phases`` at once: every array with a leading axis (no contacts)."""
        ph = np.asarray(phases, dtype=float)
        s = (np.clip(ph, 0.0, 1.0) if self.once else ph % 1.0) * self.N
        k = np.minimum(s.astype(int), self.N - 1)
        w = (s - k)[:, None]
        P = self._packed
        rows = P[k] * (1.0 - w) + P[k + 1] * w
        return {key: rows[:, sl].reshape(len(k), *shape) for key, sl, shape in self._fields}

    def _interp(self, phase: float):
        s = (min(max(phase, 0.0), 1.0) if self.once else phase % 1.0) * self.N
        k = int(s)
        return k, s - k

    def sample(self, phase: float) -> dict:
        """Every per-node array linearly interpolated at ``phase`` (fresh arrays), plus the contact
        flags of the node's interval."""
        k, w = self._interp(phase)
        P = self._packed
        row = P[k] * (1.0 - w)
        row += P[k + 1] * w
        out = {key: row[sl].reshape(shape) for key, sl, shape in self._fields}
        out["contact"] = self.contact[min(k, self.N - 1)]
        return out


def blend(a: dict, b: dict, w: float, contact_from_b: bool | None = None) -> dict:
    """Node-wise blend of two samples (w = 0: a, w = 1: b); contacts from ``b`` if ``contact_from_b``
    (None: from the nearer one)."""
    if contact_from_b is None:
        contact_from_b = w >= 0.5
    out = {key: (1.0 - w) * a[key] + w * b[key] for key in a if key != "contact"}
    out["contact"] = b["contact"] if contact_from_b else a["contact"]
    return out


@dataclass(frozen=True)
class SpeedLoop:
    """Forward-speed feedback of gait mode: Raibert foot placement on the gait's swing targets.

    Without it, nothing ties the stride to the speed set-point: a robot that falls behind its gait
    lands its feet ahead of the plan's relative footholds, brakes and falls further behind (3 m/s
    bound, 20 s: it slowed to 0.1 m/s with the actuators' full strokes). A swing foot lands
    dx = k_p e + k_i integral(e) further forward, e = measured CoM speed - set-point (running fast:
    forward, braking; slow: back, pushing), blended in over the swing so that lift-off is smooth."""

    #: foot offset per m/s of speed error (s)
    kp_s: float = 0.4
    #: foot offset per metre of integrated speed error (removes the steady error)
    ki: float = 0.0
    #: bound on |dx| (m)
    max_offset_m: float = 0.15

    @classmethod
    def for_leg(cls, leg_length_m: float) -> SpeedLoop:
        """Gains in Froude units of a leg of length l: kp = 1.6 sqrt(l / g), |dx| <= l / 4, ki = 2
        (the pantograph's 0.6 m leg: 0.40 s, 0.15 m; solo12's 0.24 m: 0.25 s, 0.06 m). The same
        numbers unscaled made solo12's 1 m/s bound fall at 1.1 s; scaled, it holds 1.00 m/s."""
        return cls(kp_s=1.6 * math.sqrt(leg_length_m / 9.81), ki=2.0, max_offset_m=0.25 * leg_length_m)


def hermite(u: float, duration_s: float, p0, v0, p1, v1, a0=0.0, a1=0.0) -> tuple:
    """The quintic from ``(p0, v0, a0)`` to ``(p1, v1, a1)`` over ``duration_s`` (positions m,
    velocities m/s, accelerations m/s^2) at ``u`` = elapsed / duration in [0, 1]: its position,
    velocity and acceleration."""
    w = duration_s
    d, V0, V1, A0, A1 = p1 - p0, v0 * w, v1 * w, a0 * (w * w), a1 * (w * w)
    c3 = 10 * d - 6 * V0 - 4 * V1 - (3 * A0 - A1) / 2
    c4 = -15 * d + 8 * V0 + 7 * V1 + (3 * A0 - 2 * A1) / 2
    c5 = 6 * d - 3 * V0 - 3 * V1 - (A0 - A1) / 2
    p = p0 + u * (V0 + u * (A0 / 2 + u * (c3 + u * (c4 + u * c5))))
    v = (V0 + u * (A0 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))) / w
    a = (A0 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))) / (w * w)
    return p, v, a


@dataclass(frozen=True)
class TouchdownRule:
    """Ground-speed matching at touch-down (leg retraction), for every gait and robot: over the last
    ``window`` of each swing the foot's targets get a correction that brings the foot to rest over
    the ground fore-aft and sideways at the planned touch-down (a constant deceleration relative to
    the gait's swing, so the foothold moves back by half the velocity shed times the window), and
    down to ``landing_speed_m_s`` at the ground's height (:meth:`GaitMode._touchdown`).

    Why: the gait's own swing lands the foot moving. Its OCP puts the impact between two nodes, so
    the foot's velocity before it is the flight's (free-root bound library, 3-5 m/s: +0.4-0.8 m/s
    forward, 0.5-0.7 m/s down, over the ground) and the sampled reference drops it to the stance's
    within one node (7 ms); the speed loop's offset, ramped in over the swing, adds its rate (up to
    0.15 m over a 0.2 s swing: 0.75 m/s); the measured trunk's excess speed adds itself.

    Not switched on by the MPC: measured there (docs/mpc.md, "Touch-downs, session 7") the swing
    feet do not follow these targets to the touch-down (they land 0.17-0.32 m/s behind their target
    fore-aft with it or without, so the landing speed over the ground does not drop above 1.5 m/s),
    gait mode at 3 m/s fell on one seed of four with it and the library's paper runs fell sooner
    (median 43.0 s against 44.1, four seeds); ``GaitMode(touchdown=
    TouchdownRule())`` runs it."""

    #: the part of the swing (by phase) over which the foot is brought to the ground's speed fore-aft
    window: float = 0.3
    #: the part of the swing over which its descent is brought to the landing speed
    vertical_window: float = 0.3
    #: the foot's downward speed at the planned touch-down (m/s; > 0, so that the touch-down is seen)
    landing_speed_m_s: float = 0.25


class GaitMode(ReferenceSource):
    """Gait mode: the QP tracks gait files (one, or a library blended by the speed set-point) through
    an event-driven phase machine.

    The defaults are the values the closed loop was tuned with:

    * ``snap_window`` 0.12 stride: a touch-down snaps the clock only when it is within 0.12 stride of
      the plan's (a foot that lands later than that restarts its stance where it is, instead of
      rewinding the trunk reference);
    * ``early_stances``: a foot that touches down before its planned stance, too early for the clock
      to snap to it, is in stance from then on (the plan's force from its planned touch-down, on its own
      clock until the stride clock enters the plan's stance); before, it was dropped back to swing on the
      next tick and the QP held a foot on the ground at zero force (the 3 m/s least-energy gallop, whose
      front feet land 0.2-0.3 stride early once its trunk pitches nose-down: docs/gaits.md);
    * ``posture_swing_scale`` 0.7: a swinging leg's joints weigh 0.7 of a stance leg's in the posture
      task (a swing foot's target fixes its joints, and the gait's joint angles disagree with it by
      the trunk's pitch error). At full weight the 3 m/s OCP gallop fell within 3 s; lower, the bound
      runs faster than its gait (20 s runs: 3.8 m/s at 0.1, 3.55 at 0.5, 3.32 at 0.7, against 3.0 at
      1.0).
    """

    def __init__(
        self,
        robot: Robot,
        tables: list[GaitTable],
        speed_setpoint: Callable[[float], float] | None = None,
        min_swing_fraction: float = 0.2,
        snap_window: float = 0.12,
        reach_m: float = 0.02,
        reach_speed_m_s: float = 0.3,
        partner_gap_m: float = 0.005,
        posture_swing_scale: float = 0.7,
        speed_loop: SpeedLoop | None = None,
        touchdown: TouchdownRule | None = None,
        steering: Steering | None = None,
        then: tuple[GaitTable, ...] = (),
        switch_after_strides: int = 2,
        switch_after_s: float = 0.0,
        early_stances: bool = True,
    ) -> None:
        import pinocchio as pin

        self._pin = pin
        self.robot = robot
        #: what is played, one segment after the other: ``tables`` (one gait, or a library blended by the
        #: speed set-point), then each of ``then`` (a transition once, a periodic gait until the next switch;
        #: the last for ever). A periodic segment hands over at a stride boundary once it has run
        #: ``switch_after_strides`` strides and ``switch_after_s`` has passed; a transition at its end
        self.segments = [sorted(tables, key=lambda tb: tb.speed_m_s)] + [[tb] for tb in then]
        self.segment = 0
        self.switch_after_strides = int(switch_after_strides)
        self.switch_after_s = float(switch_after_s)
        self._strides_in_segment = 0
        #: (time, segment entered) of every switch
        self.switches: list[tuple[float, int]] = []
        self._setpoint = speed_setpoint
        self.speed_setpoint = speed_setpoint or (lambda t: self.tables[0].speed_at(self.phase))
        self.min_swing_fraction = min_swing_fraction
        self.snap_window = snap_window
        self.reach_m, self.reach_speed_m_s = reach_m, reach_speed_m_s
        self.partner_gap_m = partner_gap_m
        #: the ground the feet's heights are judged above (a :class:`wbc.ground.GroundPlane`, set by
        #: :class:`wbc.sources.ground_relative.GroundRelative`; None: the gait's own, z = 0)
        self.ground = None
        #: the posture task's weight on a swinging leg's joints, relative to a stance leg's
        self.posture_swing_scale = posture_swing_scale
        self.speed_loop = speed_loop
        #: how a swing foot lands (None: on the gait's own swing)
        self.touchdown = touchdown
        #: where the run is going (:mod:`wbc.sources.heading`; no steering: the world's frame)
        self.heading = HeadingFrame(steering)
        self._speed_integral = 0.0  # integral of the speed error (m)
        self.foot_offset_m = 0.0
        self._leg_joints = [np.flatnonzero(row) for row in robot.foot_joint_mask()]
        self._joint_scale = np.ones(robot.nv - robot.state_map.n_root_v)
        self.phase = 0.0
        self.t_prev: float | None = None
        self.in_stance = np.zeros(len(robot.feet), dtype=bool)
        self.swing_since = np.zeros(len(robot.feet))
        #: a touch-down before the plan's stance starts the stance (:meth:`_stance_started`); False: the
        #: foot is dropped back to swing on the next tick (the phase machine before)
        self.early_stances = bool(early_stances)
        #: an early stance's start (s) and planned touch-down phase (NaN: none, the stride clock's)
        self.stance_t0 = np.full(len(robot.feet), np.nan)
        self.stance_td = np.full(len(robot.feet), np.nan)
        self.events_log: list[tuple[float, int, str]] = []
        #: the gait of a blended library pair whose contact schedule this stride plays (:meth:`_schedule`)
        self._held: GaitTable | None = None
        self.ref = WbcReference(contact=np.zeros(len(robot.feet), dtype=bool))
        self._lengths = [0.0] * len(robot.feet)

    @property
    def tables(self) -> list[GaitTable]:
        """The gait (or library) being played now."""
        return self.segments[self.segment]

    def _stride_end(self, t: float, phase: float) -> float:
        """The clock passed the end of the table's stride at ``phase`` (>= 1): count it, switch to the next
        segment if it is due, and return the phase in the (new) table's units."""
        self._strides_in_segment += 1
        self._held = None  # the next stride plays the schedule of the gait nearest the speed then
        nxt = self.segment + 1
        due = nxt < len(self.segments) and (
            self.tables[0].once or (self._strides_in_segment >= self.switch_after_strides and t >= self.switch_after_s)
        )
        if not due:
            return phase - 1.0
        old = self.period_s(t)
        self.segment, self._strides_in_segment = nxt, 0
        self.switches.append((t, nxt))
        ratio = old / self.period_s(t)
        # the feet's swing starts, in the new table's phase (before its start: negative)
        self.swing_since[:] = (self.swing_since - 1.0) * ratio
        return (phase - 1.0) * ratio

    def played_speed(self, t: float) -> float:
        """The speed set-point the played sequence had at ``t`` (after the run: its switches are known):
        each periodic gait's speed, across a transition the ramp from the speed before to the after."""
        seg, start = 0, 0.0
        for ts, k in self.switches:
            if t >= ts:
                seg, start = k, ts
        table = self.segments[seg][0]
        if seg == 0 and self._setpoint is not None:
            return float(self._setpoint(t))
        return table.speed_at((t - start) / table.period_s) if table.once else table.speed_m_s

    def setpoint_profile(self, profile):
        """``profile`` with the played sequence's set-point (:meth:`played_speed`); one gait: ``profile``."""
        if len(self.segments) == 1:
            return profile
        return replace(profile, speed=self.played_speed)

    def sequence_summary(self) -> list[dict]:
        """Each segment entered: when, which gait, its speed (empty for one gait)."""
        if len(self.segments) == 1:
            return []
        out = []
        for ts, k in [(0.0, 0), *self.switches]:
            g = self.segments[k][0]
            out.append(
                {
                    "t_s": round(ts, 4),
                    "gait": str(g.gait.meta["gait"]),
                    "kind": g.gait.kind,
                    "speed_m_s": round(g.speed_m_s, 4),
                }
            )
        return out

    # -- the gait at the current speed set-point --
    def _pick(self, speed: float) -> tuple[GaitTable, GaitTable, float]:
        tb = self.tables
        if speed <= tb[0].speed_m_s or len(tb) == 1:
            return tb[0], tb[0], 0.0
        if speed >= tb[-1].speed_m_s:
            return tb[-1], tb[-1], 0.0
        for lo, hi in zip(tb[:-1], tb[1:], strict=True):
            if lo.speed_m_s <= speed <= hi.speed_m_s:
                return lo, hi, (speed - lo.speed_m_s) / (hi.speed_m_s - lo.speed_m_s)
        return tb[-1], tb[-1], 0.0

    def _schedule(self, lo: GaitTable, hi: GaitTable, w: float) -> GaitTable:
        """The gait of the blended pair (``lo``, ``hi``, weight ``w``) whose contact schedule (stances,
        touch-down and lift-off phases) is played: the nearer one, chosen at the stride's start and held
        through the stride. The pair's schedules differ by a few hundredths of a stride (the library's
        4 and 4.5 m/s bounds: hind touch-down at 0.625 and 0.65); switching them mid-stride, as the set-
        point passed the pair's middle, moved a landing foot's planned touch-down from behind it to ahead
        of it (docs/mpc.md, "The paper profile on the free root, session 11")."""
        held = self._held
        if held is None or (held is not lo and held is not hi):
            held = self._held = lo if w < 0.5 else hi
        return held

    def period_s(self, t: float) -> float:
        """Stride period at the speed set-point (blended like the samples)."""
        lo, hi, w = self._pick(self.speed_setpoint(t))
        return (1.0 - w) * lo.period_s + w * hi.period_s

    def sample(self, t: float, phase: float | None = None) -> tuple[dict, GaitTable]:
        """The gait at the speed set-point of ``t`` and stride ``phase`` (None: the clock's)."""
        phase = self.phase if phase is None else phase
        lo, hi, w = self._pick(self.speed_setpoint(t))
        table = self._schedule(lo, hi, w)
        s = lo.sample(phase)
        if hi is not lo:
            s = blend(s, hi.sample(phase), w, contact_from_b=table is hi)
        s["period_s"] = (1.0 - w) * lo.period_s + w * hi.period_s
        return s, table

    def samples(self, t: float, phases: np.ndarray) -> tuple[dict, GaitTable]:
        """The gait at the speed set-point of ``t`` at each of ``phases`` (arrays with a leading axis)."""
        lo, hi, w = self._pick(self.speed_setpoint(t))
        s = lo.sample_many(phases)
        if hi is not lo:
            other = hi.sample_many(phases)
            s = {key: (1.0 - w) * s[key] + w * other[key] for key in s}
        return s, self._schedule(lo, hi, w)

    @staticmethod
    def _held_forces(lo, hi, w: float, phases: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """(steps, feet, 3) the nominal forces of horizon steps of midpoint phases ``phases`` and
        planned ``stance``: :meth:`GaitTable.held_forces` of ``lo`` and ``hi`` blended by ``w``."""
        forces = lo.held_forces(phases, stance)
        if hi is not lo:
            forces = (1.0 - w) * forces + w * hi.held_forces(phases, stance)
        return forces

    def prepare_horizon(self, steps: int) -> None:
        """Load (or generate and compile) the generated horizons of ``steps`` steps now, not in a tick."""
        from wbc.sources.gait_horizon import generated, generated_plan

        generated(steps, len(self.robot.feet))
        generated_plan(steps, len(self.robot.feet))

    @functools.cached_property
    def _foot_radius_z(self) -> np.ndarray:
        """(0, 0, foot radius): a foot's centre less this is its ground point
        (:func:`~wbc.sources.lookahead.ground_points`)."""
        return np.array([0.0, 0.0, self.robot.foot_radius_m])

    def horizon_on_ground(self, t: float, terms, ref: WbcReference, dt_s: float, steps: int, com_offset_m, plane):
        """:meth:`horizon` put on ``plane`` (:class:`wbc.ground.GroundPlane`) as
        :meth:`wbc.sources.ground_relative.GroundRelative.horizon` puts it, all in one generated call
        (:mod:`wbc.sources.gait_horizon`'s on-ground function: the stance along the clock, the
        footholds and the ground too; the same to rounding, tests/test_mpc.py); None for a
        transition's table (its stance is a table's, not the clock's): the caller takes the readable
        path."""
        from wbc.sources.gait_horizon import generated_plan
        from wbc.sources.predictive import Horizon

        hf = self.heading
        st = hf.steering
        speed = self.speed_setpoint(t)
        lo, hi, w = self._pick(speed)
        table = self._schedule(lo, hi, w)
        if lo.once or hi.once:
            return None
        T = (1.0 - w) * lo.period_s + w * hi.period_s  # period_s(t)
        fn = generated_plan(steps, len(self.robot.feet))
        R, o, x, c = terms.trunk_rotation, hf.origin_m, terms.trunk_position, com_offset_m
        yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))  # euler_zyx(R)[2]
        W, VY, start = st.yaw_rate_rad_s, st.lateral_speed_m_s, st.start_s
        fn.params[:] = (
            t,
            dt_s,
            hf.yaw_rad,
            o[0],
            o[1],
            o[2],
            W,
            VY,
            start,
            x[0],
            x[1],
            x[2],
            yaw,
            c[0],
            c[1],
            c[2],
            speed,
            st.ramp_s,
        )
        fn.plan[:5] = self.phase, T, plane.height_m, plane.slope_x, plane.slope_y
        feet = fn.feet
        if fn.table is not table:
            feet[0], feet[1] = table.schedule.touchdown, table.schedule.duty
            fn.table = table
        feet[2] = ref.contact
        if W != 0.0:  # the touch-downs are steered (:meth:`_steered_landing`)
            feet[3] = np.nan_to_num((table.liftoff_phase - table.touchdown_phase) % 1.0, nan=0.0) * T
        xyz = fn.feet_xyz
        np.subtract(terms.p_feet, self._foot_radius_z, out=xyz[0])  # ground_points
        xyz[1] = ref.forces_n
        # the gait's samples at the steps' ends and midpoints, the midpoints' nominal forces held per
        # node interval (:meth:`GaitTable.held_forces`) on the stance the generated call puts along the
        # clock: one compiled call (``gait_rows.c``) of the parameters and plan set above
        fn.set_rows(lo, hi, w)
        return Horizon(*fn())

    def horizon(self, t: float, terms, ref: WbcReference, dt_s: float, steps: int, com_offset_m: np.ndarray):
        """:meth:`horizon_readable` with its arithmetic in one generated call
        (:mod:`wbc.sources.gait_horizon`; the same to rounding, tests/test_mpc.py)."""
        from wbc.mpc.model import euler_zyx
        from wbc.sources.gait_horizon import generated, set_samples
        from wbc.sources.lookahead import footholds_along, ground_height, ground_points
        from wbc.sources.predictive import Horizon

        hf = self.heading
        lo, hi, w = self._pick(self.speed_setpoint(t))
        T = (1.0 - w) * lo.period_s + w * hi.period_s  # period_s(t)
        fn = generated(steps, len(self.robot.feet))
        phases = self.phase + _ENDS_AND_MIDS[steps] * (dt_s / T)
        set_samples(fn, lo, hi, w, phases)
        stance = self._schedule(lo, hi, w).stance_along(self.phase, T, dt_s, steps, ref.contact)
        fn.mids[:, 1] = self._held_forces(lo, hi, w, phases[steps + 1 :], stance)
        st = hf.steering
        p = fn.params
        p[0:3] = t, dt_s, hf.yaw_rad
        p[3:6] = hf.origin_m
        p[6:9] = st.yaw_rate_rad_s, st.lateral_speed_m_s, st.start_s
        p[9:12] = terms.trunk_position
        p[12] = euler_zyx(terms.trunk_rotation)[2]
        p[13:16] = com_offset_m
        p[16] = self.speed_setpoint(t)
        p[17] = hf.steering.ramp_s
        com, euler, com_v, omega, landing, forces = fn()
        landing = self._steered_landing(t, dt_s, steps, com, landing)
        feet_now = ground_points(terms, self.robot.foot_radius_m)
        landing[..., 2] = ground_height(feet_now, ref.contact)
        footholds = footholds_along(stance, ref.contact, feet_now, landing)
        forces *= stance[:, :, None]
        forces[0][ref.contact] = ref.forces_n[ref.contact]
        return Horizon(stance, footholds, com, euler, com_v, omega, forces)

    def horizon_readable(self, t: float, terms, ref: WbcReference, dt_s: float, steps: int, com_offset_m: np.ndarray):
        """What the gait expects over the next ``steps`` steps (:class:`wbc.sources.predictive.Horizon`):
        stance from the gait's schedule along the clock (this tick's from ``ref``), the trunk
        trajectory of the gait in the heading frame (:mod:`wbc.sources.heading`) along the frame's
        predicted path (its forward position carried from the measured one at the gait's velocity),
        footholds where the stance feet are and, for stances to come, where the gait puts the foot
        relative to the trunk at its touch-down (turned with the heading), the gait's forces as the
        nominal."""
        from wbc.mpc.model import euler_zyx, euler_zyx_many, rotation_from_rotvec
        from wbc.sources.heading import banked_matrix, predict_path, unwrap_near
        from wbc.sources.lookahead import footholds_along, ground_height, ground_points
        from wbc.sources.predictive import Horizon

        hf = self.heading
        T = self.period_s(t)
        # the steps' ends (steps + 1) and midpoints (steps) sampled in one call
        phases = self.phase + np.concatenate([np.arange(steps + 1), np.arange(steps) + 0.5]) * dt_s / T
        both, table = self.samples(t, phases)
        ends = {key: value[: steps + 1] for key, value in both.items()}
        mids = {key: value[steps + 1 :] for key, value in both.items()}
        stance = table.stance_along(self.phase, T, dt_s, steps, ref.contact)
        trunk_v = ends["trunk_v"]
        # the heading frame over the horizon: its origin carried on at the gait's forward speed
        forward = 0.5 * (trunk_v[:-1, 0] + trunk_v[1:, 0])
        path = predict_path(hf.steering, t, hf.yaw_rad, hf.origin_m, dt_s, steps, forward)
        psi = path.yaw_rad
        psi_mid = 0.5 * (psi[:-1] + psi[1:])
        lateral = hf.steering.lateral_speed(t + np.arange(steps + 1) * dt_s)
        v_lin = trunk_v[:, :3].copy()
        v_lin[:, 1] += lateral
        v_world = rotate(psi, v_lin)
        omega = rotate(psi, trunk_v[:, 3:])
        omega[:, 2] += path.yaw_rate_rad_s
        # where the trunk gets to: the measured position carried on at the gait's (turned) velocity
        travel = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (v_world[:-1] + v_world[1:]) * dt_s, axis=0)])
        carried = np.asarray(terms.trunk_position, dtype=float)[None] + travel
        # the reference: the gait's lateral position and height about the path (forward position free)
        side = np.zeros((steps + 1, 3))
        side[:, 1] = ends["trunk_p"][:, 1]
        trunk_p = path.origin_m + rotate(psi, side)
        trunk_p[:, 2] = ends["trunk_p"][:, 2]
        # the frame banks into the turn (the speed set-point's coordinated roll, :func:`bank_angle`)
        bank = bank_angle(self.speed_setpoint(t), path.yaw_rate_rad_s)
        bank_mid = 0.5 * (bank[:-1] + bank[1:])
        R = banked_matrix(psi, bank) @ rotation_from_rotvec(ends["trunk_rotvec"])
        offset = R @ com_offset_m
        com = trunk_p + offset
        com_v = v_world + np.cross(omega, offset)
        euler = euler_zyx_many(R)
        euler[:, 2] = unwrap_near(euler[:, 2], float(euler_zyx(terms.trunk_rotation)[2]))
        feet_now = ground_points(terms, self.robot.foot_radius_m)
        # a touch-down to come: the gait's foothold relative to the trunk (turned with the heading), on the ground
        landing = carried[:steps, None, :] + turn(psi_mid, bank_mid, mids["feet_rel"])
        landing = self._steered_landing(t, dt_s, steps, com, landing)
        landing[..., 2] = ground_height(feet_now, ref.contact)
        footholds = footholds_along(stance, ref.contact, feet_now, landing)
        lo, hi, w = self._pick(self.speed_setpoint(t))
        held = self._held_forces(lo, hi, w, phases[steps + 1 :], stance)  # not the midpoints' interpolation
        forces = turn(psi_mid, bank_mid, held) * stance[:, :, None]
        forces[0][ref.contact] = ref.forces_n[ref.contact]
        return Horizon(stance, footholds, com, euler, com_v, omega, forces)

    def stance_durations_s(self, t: float) -> np.ndarray:
        """(n_feet,) each foot's planned stance (s) in the stride at ``t`` (0: a foot that never stands)."""
        lo, hi, w = self._pick(self.speed_setpoint(t))
        table = self._schedule(lo, hi, w)
        fraction = np.nan_to_num((table.liftoff_phase - table.touchdown_phase) % 1.0, nan=0.0)
        return fraction * self.period_s(t)

    def _steered_landing(self, t: float, dt_s: float, steps: int, com: np.ndarray, landing: np.ndarray) -> np.ndarray:
        """The horizon's touch-downs to come (``landing``, (steps, n_feet, 3)) turned about the step's
        CoM by the heading's yaw over half of each stance (:func:`~wbc.sources.heading.steered_offsets`,
        what the swing feet are sent to); straight on: unchanged."""
        st = self.heading.steering
        if st.yaw_rate_rad_s == 0.0:
            return landing
        rate = st.yaw_rate(t + (np.arange(steps) + 0.5) * dt_s)
        pivot = com[:steps, None, :]
        return pivot + steered_offsets(landing - pivot, rate, self.stance_durations_s(t))

    def reset(self, t, q, v) -> None:
        self.t_prev = None
        self.heading.reset()

    def reference(self, t: float, q, v, terms, contact: np.ndarray) -> WbcReference:
        pin = self._pin
        if self.t_prev is None:
            self.t_prev = t
            s, table = self.sample(t)
            self.in_stance[:] = s["contact"] & contact
            # feet in swing at the start have swung since their planned lift-off
            lo = table.liftoff_phase
            self.swing_since[:] = np.where(np.isfinite(lo), lo, self.phase - 0.5) % 1.0
        dt = t - self.t_prev
        phase = self.phase + dt / self.period_s(t)
        self.t_prev = t
        if phase >= 1.0:
            phase = self._stride_end(t, phase)
        self.phase = phase % 1.0
        s, table = self.sample(t)
        # a foot within a few mm of the floor whose partner (same planned touch-down) touches counts
        # as touching: the feet of a planar pair never touch on the same tick, and one of them alone
        # would carry the pair's force
        near = self._feet_clearance_m(terms) < self.partner_gap_m
        contact = contact.copy()
        for i in range(len(contact)):
            if near[i] and any(contact[j] for j in table.partners[i]):
                contact[i] = True
        # events: touch-down (measured contact after enough swing) snaps the clock; planned lift-off
        for i in range(len(contact)):
            if not self.in_stance[i]:
                # fractions of a stride (a transition's phase spans its strides)
                swung = self.phase - self.swing_since[i]
                swung = swung * table.n_strides if table.once else swung % 1.0
                if contact[i] and swung >= self.min_swing_fraction:
                    self.in_stance[i] = True
                    self.events_log.append((t, i, "touchdown"))
                    td = table.nearest_touchdown(i, self.phase)
                    if np.isfinite(td):
                        d = td - self.phase if table.once else (td - self.phase + 0.5) % 1.0 - 0.5
                        # a periodic gait just entered is not rewound into the segment before
                        back = not table.once and self.segment > 0 and self._strides_in_segment == 0
                        if abs(d) * table.n_strides < self.snap_window and not (back and self.phase + d < 0.0):
                            phase = self.phase + d
                            if phase >= 1.0:
                                phase = self._stride_end(t, phase)
                            elif phase < 0.0:  # rewound into the stride before: its end comes again
                                self._strides_in_segment -= 1
                            self.phase = phase % 1.0
                            s, table = self.sample(t)
                    self._stance_started(i, t, table)
            elif self._stance_over(i, t, s, table):
                self.in_stance[i] = False
                self.swing_since[i] = self.phase
                self.events_log.append((t, i, "liftoff"))
        ref = self.ref
        # a stance foot's contact and force follow the measured contact (keeping them through its gaps
        # held a 20 ms contact delay under the MPC but made the flat 3 m/s free-root bound fall in 3-4
        # of 8 seeds: docs/robustness.md, "Pushes and contact delay under the MPC, session 8")
        ref.contact[:] = self.in_stance & contact
        # the gait runs straight along the heading frame's x (:mod:`wbc.sources.heading`): its
        # references are turned into the world by the frame's yaw; the forward position is free
        # (the speed is tracked, not x)
        hf = self.heading
        R = terms.trunk_rotation
        hf.update(t, terms.trunk_position, math.atan2(float(R[1, 0]), float(R[0, 0])))
        psi, w = hf.yaw_rad, hf.yaw_rate_rad_s
        bank = float(bank_angle(self.speed_setpoint(t), w)) if w != 0.0 else 0.0
        ref.forces_n[:] = turn(psi, bank, self._stance_forces(t, s, table)) * ref.contact[:, None]
        trunk = hf.trunk_reference(
            s["trunk_p"], pin.exp3(s["trunk_rotvec"]), s["trunk_v"], s["trunk_a"], terms.trunk_position, bank
        )
        ref.trunk_position_m = trunk.position_m
        ref.trunk_rotation = trunk.rotation
        ref.trunk_velocity = trunk.velocity
        ref.trunk_acceleration = trunk.acceleration
        ref.trunk_heading_rad = psi
        # swing targets: fore-aft and sideways the gait's feet relative to the trunk (turned with the
        # heading), carried by the measured trunk; heights the gait's own (clearance does not depend
        # on the trunk's pitch error)
        feet_rel = turn(psi, bank, s["feet_rel"])
        if w != 0.0:  # the swing feet land where their hips will be half-way through the stance
            swing = ~ref.contact
            feet_rel[swing] = steered_offsets(feet_rel, w, self.stance_durations_s(t))[swing]
        feet_v_rel = turn(psi, bank, s["feet_v_rel"])
        ref.feet_position_m = terms.trunk_position + feet_rel
        ref.feet_position_m[:, 2] = s["feet_z"]
        ref.feet_velocity = terms.trunk_velocity[:3] + feet_v_rel
        ref.feet_velocity[:, 2] = s["feet_v_rel"][:, 2] + s["trunk_v"][2]
        # the gait's foot accelerations feed forward (without them the PD lags the swing by a/kp, cm)
        ref.feet_acceleration[:] = rotate(psi, s["feet_a"])
        if w != 0.0:  # the feet's offsets turn with the frame
            ref.feet_velocity[:, :2] += w * np.stack([-feet_rel[:, 1], feet_rel[:, 0]], axis=1)
            v_feet = trunk.velocity[:3] + feet_v_rel
            ref.feet_acceleration[:, :2] += w * np.stack([-v_feet[:, 1], v_feet[:, 0]], axis=1)
        # a foot the plan has on the ground that has not touched yet reaches for it (a target on the
        # floor would hold it a hair above, and no touch-down would ever be seen)
        late = s["contact"] & ~ref.contact & self._may_touch(table)
        ref.feet_position_m[late, 2] = self.robot.foot_radius_m - self.reach_m
        ref.feet_velocity[late, 2] = -self.reach_speed_m_s
        ref.feet_acceleration[late] = 0.0
        if self.touchdown is not None:
            self._touchdown(t, terms, table, ref, psi, bank, s)
        if self.speed_loop is not None:
            self._speed_loop(t, dt, terms, table, ref)
        ref.joint_positions = s["joints"]
        if self.posture_swing_scale != 1.0:
            js = self._joint_scale
            js[:] = 1.0
            for i in np.flatnonzero(~ref.contact):
                js[self._leg_joints[i]] = self.posture_swing_scale
            ref.joint_weight_scale = js
        ref.joint_velocities = s["joint_v"]
        ref.joint_accelerations = s["joint_a"]
        ref.trunk_weight_scale = 1.0 if ref.contact.any() else 0.0
        self._lengths = np.linalg.norm(terms.p_feet - terms.p_hips, axis=1).tolist()
        return ref

    def _feet_clearance_m(self, terms) -> np.ndarray:
        """The feet's heights above the ground under them (m): :attr:`ground`'s, or z = 0."""
        gap = terms.p_feet[:, 2] - self.robot.foot_radius_m
        return gap if self.ground is None else gap - self.ground.height(terms.p_feet)

    # -- a touch-down before the plan's stance: the foot is on the ground, so it is in stance --
    def _stance_started(self, foot: int, t: float, table: GaitTable) -> None:
        """``foot`` touched down at ``t`` outside the plan's stance (the stride clock not snapped to it):
        it stays in stance, on its own clock from its planned touch-down, until the stride clock enters
        the plan's stance (:meth:`_stance_over`); inside the plan's stance it follows the stride clock."""
        self.stance_t0[foot] = t
        early = self.early_stances and not table.once and not table.sample(self.phase)["contact"][foot]
        self.stance_td[foot] = table.next_touchdown(foot, self.phase) if early else math.nan

    def _foot_phase(self, foot: int, t: float) -> float:
        """The plan's phase of an early stance of ``foot`` on its own clock."""
        return self.stance_td[foot] + (t - self.stance_t0[foot]) / self.period_s(t)

    def _stance_over(self, foot: int, t: float, s: dict, table: GaitTable) -> bool:
        """The stance of ``foot`` ends when the stride clock leaves the plan's stance; an early stance
        (:meth:`_stance_started`) hands over to the stride clock once that enters the plan's stance."""
        if np.isfinite(self.stance_td[foot]):
            if not s["contact"][foot]:
                return False
            self.stance_td[foot] = math.nan
        return not s["contact"][foot]

    def _stance_forces(self, t: float, s: dict, table: GaitTable) -> np.ndarray:
        """The plan's ground forces (feet, 3): an early stance's from its own clock, the rest the stride clock's."""
        forces = s["forces"]
        clocked = self.in_stance & np.isfinite(self.stance_td)
        if not clocked.any():
            return forces
        forces = forces.copy()
        for i in np.flatnonzero(clocked):
            forces[i] = table.sample(self._foot_phase(i, t))["forces"][i]
        return forces

    def _may_touch(self, table: GaitTable) -> np.ndarray:
        """Feet whose swing is long enough for a touch-down to count (``min_swing_fraction``)."""
        swung = self.phase - self.swing_since
        swung = swung * table.n_strides if table.once else swung % 1.0
        return swung >= self.min_swing_fraction

    def use_foot_placement(self) -> bool:
        """Hold the speed by Raibert foot placement (:meth:`SpeedLoop.for_leg`) whatever the gait and
        root (what the predictive layer runs with; without it gait mode follows each gait's
        ``GaitModeHints``)."""
        self.speed_loop = SpeedLoop.for_leg(self.robot.leg_rest_length_m)
        return True

    def reach_late_feet(self, speed_m_s: float) -> None:
        """A foot the plan has on the ground that has not touched reaches for it at ``speed_m_s`` (m/s;
        gait mode's own: ``reach_speed_m_s``, 0.3)."""
        self.reach_speed_m_s = float(speed_m_s)

    def free_straight_path(self, offset_m: float) -> None:
        """The heading frame's :attr:`~wbc.sources.heading.HeadingFrame.straight_offset_m` (m)."""
        self.heading.straight_offset_m = float(offset_m)

    def snap_stride_clock_within(self, window: float) -> None:
        """:attr:`snap_window` from now on (a fraction of a stride, 0 <= window < 0.5; 0: a touch-down
        never moves the clock)."""
        if not 0.0 <= float(window) < 0.5:
            from wbc import WbcError

            raise WbcError(f"snap window {window!r}: a fraction of a stride, 0 <= window < 0.5")
        self.snap_window = float(window)

    def _touchdown(self, t: float, terms, table: GaitTable, ref: WbcReference, psi, bank, now: dict) -> None:
        """:class:`TouchdownRule` on the swing feet in the last part of their swing: the targets the
        gait gives (relative to the measured trunk, plus the speed loop's offset, added after this by
        :meth:`_speed_loop`, with its ramp's rate here as the velocity it adds) plus a correction,
        a cubic in time from zero (value and rate) at the window's start to the values that put the
        foot at the gait's foothold at the planned touch-down, at rest over the ground fore-aft and
        sideways and coming down at the landing speed. In the gait's last node before the
        touch-down the gait is carried on at its velocity there (the node's interpolation would
        drop the flight's velocity to the stance's within one node)."""
        rule = self.touchdown
        T = self.period_s(t)
        v_trunk = terms.trunk_velocity[:3]
        h = self.heading.forward
        node = 1.0 / table.N
        for i in np.flatnonzero(~ref.contact & ~now["contact"]):
            td, swing, done = self._swing_progress(i, table)
            if not np.isfinite(td):
                continue
            left = swing - done
            if swing <= 0.0 or not 0.0 < left <= max(rule.window, rule.vertical_window) * swing:
                continue
            last = td - min(node, 0.5 * swing)  # the gait's last swing node
            g, _ = self.samples(t, np.array([last, td]))
            rel = turn(psi, bank, g["feet_rel"][:, i])
            v_rel = turn(psi, bank, g["feet_v_rel"][0, i])
            vz = g["feet_v_rel"][0, i, 2] + g["trunk_v"][0, 2]
            # the gait's target carried on from its last swing node to the touch-down ...
            tail = (td - last) * T
            end = np.r_[rel[0, :2] + v_rel[:2] * tail, g["feet_z"][0, i] + vz * tail]
            # ... and the foot's velocity over the ground there (with the offset's ramp rate)
            rate = self.foot_offset_m / (swing * T) * h if self.speed_loop is not None else np.zeros(3)
            v_end = np.r_[v_trunk[:2] + v_rel[:2] + rate[:2], vz]
            if left < td - last:  # in the last node: the carried-on target
                back = (td - last - left) * T
                ref.feet_position_m[i, :2] = terms.trunk_position[:2] + rel[0, :2] + v_rel[:2] * back
                ref.feet_position_m[i, 2] = g["feet_z"][0, i] + vz * back
                ref.feet_velocity[i, :2] = v_end[:2] - rate[:2]
                ref.feet_velocity[i, 2] = vz
            goal = np.r_[rel[1, :2], g["feet_z"][1, i]]
            v_goal = np.r_[0.0, 0.0, -rule.landing_speed_m_s]
            for axes, part in ((slice(0, 2), rule.window), (slice(2, 3), rule.vertical_window)):
                span = part * swing
                if left > span:
                    continue
                u = 1.0 - left / span
                dp, dv = goal[axes] - end[axes], v_goal[axes] - v_end[axes]
                if axes.start == 0:  # fore-aft: a constant deceleration, the foothold moved back by its travel
                    w = span * T
                    c, dc, ddc = hermite(u, w, 0.0, 0.0, dp + 0.5 * dv * w, dv, dv / w, dv / w)
                else:
                    c, dc, ddc = hermite(u, span * T, 0.0, 0.0, dp, dv)
                ref.feet_position_m[i, axes] += c
                ref.feet_velocity[i, axes] += dc
                ref.feet_acceleration[i, axes] += ddc
                if axes.start == 0:  # the offset's rate, blended in over the window (none at its start)
                    ref.feet_velocity[i, axes] += rate[axes] * (u * u * (3.0 - 2.0 * u))

    def _swing_progress(self, foot: int, table: GaitTable) -> tuple[float, float, float]:
        """``(td, swing, done)`` of a swinging ``foot``: its next planned touch-down phase (NaN: none),
        the swing's length and how much of it has passed (fractions of the stride)."""
        td = table.next_touchdown(foot, self.swing_since[foot])
        done = self.phase - self.swing_since[foot]
        if not table.once:
            done %= 1.0
        return td, td - self.swing_since[foot], done

    def _speed_loop(self, t: float, dt: float, terms, table: GaitTable, ref: WbcReference) -> None:
        loop = self.speed_loop
        h = self.heading.forward
        e = float(terms.vcom @ h) - float(self.speed_setpoint(t))
        if loop.ki > 0.0:
            cap = loop.max_offset_m / loop.ki
            self._speed_integral = min(max(self._speed_integral + e * dt, -cap), cap)
        dx = loop.kp_s * e + loop.ki * self._speed_integral
        dx = min(max(dx, -loop.max_offset_m), loop.max_offset_m)
        self.foot_offset_m = dx
        for i in np.flatnonzero(~ref.contact):
            td, swing, done = self._swing_progress(i, table)
            if not np.isfinite(td):
                continue
            ref.feet_position_m[i] += (dx * (min(done / swing, 1.0) if swing > 0.0 else 1.0)) * h

    def touchdown_times(self, foot: int) -> list[float]:
        return [t for t, i, kind in self.events_log if i == foot and kind == "touchdown"]

    @property
    def leg_names(self) -> list[str]:
        return list(LEG_ORDER)

    def log_writer(self, log):
        """Per-tick values for the simulation log (:mod:`wbc.ticklog`): the phase, the reference
        forces, the legs' lengths and the speed loop's foot offset."""
        nf = len(self.robot.feet)
        phase = memoryview(log.channel("gait_phase"))  # numbers through memoryviews: no numpy call each
        ref_forces = log.channel("ref_forces_n", (nf, 3))
        lengths = memoryview(log.channel("leg_length_m", (nf,)))
        offset = memoryview(log.channel("foot_offset_m"))

        def write(n: int) -> None:
            phase[n] = self.phase
            ref_forces[n] = self.ref.forces_n
            for i, length in enumerate(self._lengths):
                lengths[n, i] = length
            offset[n] = self.foot_offset_m

        return write


def gait_mode_config(forward_weight: float = 0.1):
    """QP weights for gait mode: the gait's trunk motion and forces are both references.

    With one leg pair in stance the planar trunk has three degrees of freedom (x, z, pitch) and the
    pair two: the trunk task cannot meet all three, and pitch errors (which the next flight turns into
    a late or early touch-down) matter more than a transient speed error. Pitch weighs 3, forward
    speed ``forward_weight``: 0.1 with foot placement (the phase clock, the force reference and the
    loop carry the speed), :data:`STROKE_RANGE_FORWARD_WEIGHT` without (:func:`gait_mode_settings`).

    The posture task (the gait's joint angles, rates and accelerations) weighs 0.3: at 1.0 it
    overrode the trunk and swing tasks (the 3 m/s bound fell at 3.5 s; at 0.5 its speed decayed to
    zero in 8 s), at 0.1 and below the speed crept up (4.3 m/s after 10 s at 0.1, a fall at 0.03).

    Without rails the lateral axes (y, roll, yaw) weigh 10, as in template mode: at 1 the free-root
    3 m/s bound with 0.002 m/s velocity noise completed 20 s in 3 of 4 runs with 241-316 QP
    failures; at 10, 4 of 4 with 74-92."""
    from wbc.qp import WbcConfig
    from wbc.tasks import TrunkGains

    w = (forward_weight, 10.0, 1.0, 10.0, 3.0, 10.0)
    return WbcConfig(trunk=TrunkGains(weight=w), force_weight=3.0, posture_weight=0.3)


#: how far gait mode lets a cylinder stroke beyond the gaits' own envelope (m)
GAIT_STROKE_MARGIN_M = 0.01
#: the trunk task's weight on the forward speed where no foot placement holds the speed (the stroke range's
#: gaits): there the trunk task is the speed loop. At gait_mode_config's 0.1 the QP gave up forward speed for
#: pitch and height: the 3 m/s least-energy gallop's front-right foot braked up to 107 N s per second while
#: its plan pushed, 2.95 -> 1.23 m/s in 8 s, a fall at 8-15 s in 6 of 6 runs; at 2 it ran 20 s in 5 of 6 and
#: the smooth gallop 2.98-2.99 m/s (2.83-2.86 at 0.1; docs/gaits.md, "Least-energy gaits in gait mode, session 9")
STROKE_RANGE_FORWARD_WEIGHT = 2.0


@dataclass(frozen=True)
class GaitModeSettings:
    """How gait mode closes the speed loop for one kind of gait: Raibert foot placement
    (:class:`SpeedLoop`), or a QP stroke range near the gait's own that keeps the feet
    in the plan's workspace (``stroke_margin_m``, see :func:`gait_stroke_range`; None: the
    actuators' full range)."""

    speed_loop: SpeedLoop | None = None
    stroke_margin_m: float | None = None
    #: the trunk task's weight on the forward speed (:func:`gait_mode_config`)
    forward_weight: float = 0.1


def gait_mode_settings(gait: str, robot) -> GaitModeSettings:
    """Gait mode's speed loop for ``gait`` on ``robot``: Raibert foot placement
    (:meth:`SpeedLoop.for_leg`, gains in Froude units of the leg) with the actuators'
    full strokes on the roots the gait lists in ``GaitSpec.gait_mode.foot_placement_roots``, else no
    speed loop and the QP's stroke range near the gait's own (:func:`gait_stroke_range`). What was
    measured to choose this is in each gait's ``GaitModeHints.reasons`` (``ocp/gaits/``): the
    foot-placement loop works where the stance legs' sweep sets the speed (the planar bound)."""
    from ocp import gaits

    if robot.root in gaits.get(gait).gait_mode.foot_placement_roots:
        return GaitModeSettings(speed_loop=SpeedLoop.for_leg(robot.leg_rest_length_m), stroke_margin_m=None)
    return GaitModeSettings(
        speed_loop=None, stroke_margin_m=GAIT_STROKE_MARGIN_M, forward_weight=STROKE_RANGE_FORWARD_WEIGHT
    )


#: what separates the gait files of a sequence in ``sim --reference`` (``A.npz,T.npz,B.npz``)
SEQUENCE_SEPARATOR = ","
#: strides the first gait of a sequence runs (after the profile's ramp) before it hands over
SEQUENCE_HOLD_STRIDES = 2


def _check_sequence(reference: str, first: list, then: list) -> None:
    """A sequence alternates periodic gaits and transitions, each transition between the gaits either
    side of it (their gait and speed, :mod:`ocp.transition`'s meta), and ends on a periodic gait."""
    from wbc import WbcError

    if not then:
        if first[0].kind == "transition":
            raise WbcError(f"reference {reference}: a transition plays between two gaits: give A.npz,T.npz,B.npz")
        return
    if len(first) > 1:
        raise WbcError(f"reference {reference}: a sequence starts on one gait file, not a library")
    seq = first + then
    if seq[-1].kind == "transition" or seq[0].kind == "transition":
        raise WbcError(f"reference {reference}: a sequence starts and ends on a periodic gait (A.npz,T.npz,B.npz)")
    for before, g, after in zip(seq[:-2], seq[1:-1], seq[2:], strict=True):
        if g.kind != "transition":
            continue
        info = g.meta["transition"]
        for side, other in (("from", before), ("to", after)):
            want = info[side]
            if (
                before.kind == "transition"
                or after.kind == "transition"
                or (want["gait"] != other.meta["gait"] or abs(want["speed_m_s"] - other.speed_m_s) > 1e-6)
            ):
                raise WbcError(
                    f"reference {reference}: the transition goes from the {info['from']['gait']} at "
                    f"{info['from']['speed_m_s']:g} m/s to the {info['to']['gait']} at {info['to']['speed_m_s']:g} "
                    f"m/s; the gaits beside it must be those"
                )


#: phases (per stride) on which two gaits' contact schedules are compared by :func:`align_phases`
_ALIGN_GRID = 720


def schedule_agreement(a, b) -> float:
    """The fraction of the stride, averaged over the feet, in which two contact schedules
    (:class:`ocp.schedule.ContactSchedule`) agree on stance or swing (1: the same schedule)."""
    phases = (np.arange(_ALIGN_GRID) + 0.5) / _ALIGN_GRID
    rel_a = (phases[:, None] - np.asarray(a.touchdown)[None]) % 1.0 < np.asarray(a.duty)[None]
    rel_b = (phases[:, None] - np.asarray(b.touchdown)[None]) % 1.0 < np.asarray(b.duty)[None]
    return float(np.mean(rel_a == rel_b))


def align_phases(gaits: list) -> list:
    """A gait library's periodic gaits (sorted by speed) with their phases lined up: each gait after
    the slowest is started later by the whole number of its nodes (:meth:`ocp.gaitfile.Gait.shifted`)
    whose contact schedule best agrees with the (aligned) gait before it (:func:`schedule_agreement`;
    of equal agreements, the smallest shift). The OCP fixes no phase origin, so neighbouring gaits of
    a library can start their strides at different events, and gait mode blends two gaits node by node
    at the same phase: in the free-root bound library over 0-5 m/s the 4 m/s gait (from the impulse
    reference, its neighbours from the template) touches down 1/8 stride before its neighbours, so
    between 3.5 and 4.5 m/s stances were blended with flights. Aligned, the paper profile under the
    MPC still falls (seeds 0-4 at 42-59 s, main at 43-62 s: docs/mpc.md)."""
    out = list(gaits[:1])
    for g in gaits[1:]:
        if g.kind == "transition" or out[-1].kind == "transition":
            out.append(g)
            continue
        prev, n = out[-1].schedule, g.n_nodes
        sched = g.schedule
        best, best_score = 0, -1.0
        for s in sorted(range(n), key=lambda s: min(s, n - s)):
            shifted = type(sched)(sched.name, tuple((td - s / n) % 1.0 for td in sched.touchdown), sched.duty)
            score = schedule_agreement(prev, shifted)
            if score > best_score + 1e-9:
                best, best_score = s, score
        out.append(g.shifted(best))
    return out


def gait_source(robot, reference: str, profile, gait: str | None = None, steering: Steering | None = None):
    """Gait-mode source from a gait file or a gait-library folder (its contact schedule from the
    files' meta); the run starts on the gait's first node (its state at phase 0), which a flying
    start at the gait's speed matches; with the stroke range its QP keeps the cylinders in
    (:func:`gait_stroke_range`, None: their own) by :func:`gait_mode_settings` of the file's gait;
    steered by ``steering`` (:mod:`wbc.sources.heading`; None: straight on)."""
    from ocp import gaitfile
    from ocp.library import load_library
    from wbc.sources import SourceSetup

    first_ref, *rest = str(reference).split(SEQUENCE_SEPARATOR)
    path = Path(first_ref)
    if path.is_dir():
        lib = load_library(path)
        files = align_phases([lib.gait(s, robot, gait=gait) for s in sorted(lib.speeds)])
    else:
        files = [gaitfile.load(path, robot, gait=gait)]
    then = [gaitfile.load(Path(x), robot) for x in rest]
    _check_sequence(str(reference), files, then)
    tables = [GaitTable(robot, g) for g in files]
    speed = profile.speed if len(tables) > 1 else None
    settings = gait_mode_settings(str(files[0].meta["gait"]), robot)
    # a sequence hands over from its first gait once the set-point is reached (the profile's ramp's end)
    # and it has run SEQUENCE_HOLD_STRIDES strides
    source = GaitMode(
        robot,
        tables,
        speed,
        speed_loop=settings.speed_loop,
        steering=steering,
        then=tuple(GaitTable(robot, g) for g in then),
        switch_after_strides=SEQUENCE_HOLD_STRIDES,
        switch_after_s=profile.ramp_end_s,
    )
    first = min(tables, key=lambda tb: abs(tb.speed_m_s - profile.speed(0.0))).gait
    played = files + [g for g in then if g.kind != "transition"]
    strokes = None if settings.stroke_margin_m is None else gait_stroke_range(robot, played, settings.stroke_margin_m)
    config = gait_force_bound(replace(gait_mode_config(settings.forward_weight), stroke_range_m=strokes), robot, played)
    return SourceSetup(source, first.q[0].copy(), first.v[0].copy(), config)


#: how far above the gaits' own largest normal force gait mode's QP lets a foot push (a fraction of it)
GAIT_FORCE_HEADROOM = 0.1


def gait_force_bound(config, robot, gaits, headroom: float = GAIT_FORCE_HEADROOM):
    """``config`` with a normal-force bound per foot that the played gaits' own ground forces fit under:
    the larger of the config's (3 m g by default) and (1 + ``headroom``) times the largest normal force
    of any gait at any node. A least-energy plan loads one foot of a split pair up to 4.7 m g
    (3 m/s gallop: 3.45 kN per foot for five nodes at the joint-acceleration weight 1e-3); a QP capped
    below the plan cannot deliver its stance impulse, the trunk sinks and the next stance overloads
    (docs/gaits.md, "Followable least-energy gaits, session 7"). The smooth gaits peak near 1.4 m g: the
    default stays."""
    peak = max(float(np.max(g.f[..., 2])) for g in gaits) / (robot.mass_kg * 9.81)
    bound = max(float(config.normal_force_max_fraction_of_weight), (1.0 + headroom) * peak)
    return replace(config, normal_force_max_fraction_of_weight=bound)


def gait_stroke_range(robot, gaits, margin_m: float = GAIT_STROKE_MARGIN_M) -> tuple | None:
    """The fore-aft strokes the gaits use (min, max per horizontal cylinder over every node), widened
    by ``margin_m``: gait mode's QP keeps those cylinders there (the vertical ones keep their own
    range). Without a speed loop (:func:`gait_mode_settings`) a robot that falls behind its gait
    swings its feet ever further forward, lands them ahead of the plan and brakes (3 m/s bound,
    horizontal strokes allowed to +-0.14 m: the hind feet reached +0.135 m against the gait's
    +0.086 m and the run decayed to a stop in 7 s). A stroke range near the gait's own holds the feet
    in the plan's workspace; with the old +-0.10 m strokes the hardware did that by itself. The
    margin matters (3 m/s gaits, 20 s flying starts): 0.005 m let the bound fall at 1.7 s; 0.015 m
    let the free-root bound fall at 20.0 s and the gallop slow to 2.3 m/s; 0.01 m holds all three
    (bound 2.56, gallop 2.86, free-root bound 2.61 m/s).
    None for joint motors."""
    if not robot.actuation.has_strokes:
        return None
    import pinocchio as pin

    data = robot.model.createData()
    lo = np.full(robot.nu, np.inf)
    hi = np.full(robot.nu, -np.inf)
    for gait in gaits:
        for q in gait.q:
            pin.framesForwardKinematics(robot.model, data, q)
            s = robot.actuation.strokes(data)
            np.minimum(lo, s, out=lo)
            np.maximum(hi, s, out=hi)
    fore_aft = robot.actuation.fore_aft_units()
    lo = np.where(fore_aft, lo - margin_m, -np.inf)
    hi = np.where(fore_aft, hi + margin_m, np.inf)
    return lo, hi
