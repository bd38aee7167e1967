"""Template mode: the paper's controllers and state machines run on the measured full-body state.

Every tick the full robot is measured as its template: CoM (x, z), trunk pitch and their rates, and
per template leg (a virtual leg = the mean of its robot legs: the bound's front leg is FL+FR) the
hip-to-foot length and angle relative to the body, with their rates. Contact events come from the
feet: a template leg touches down when its first robot foot does; it lifts off when its commanded
axial force is gone while the leg lengthens, or at its maximum length (the template's own lift-off
conditions). The controller's leg commands become the QP's reference: stance legs give ground forces
``F u + (tau / l) n`` shared by their feet, swing legs give foot targets from the desired leg angle
and length.

Two corrections make the massless template legs realisable by the robot's legs:

* force lag: the cylinders deliver a force one lag (``actuation.force_lag_s``) late; a lagged spring
  is a spring with negative damping ``-k T_lag`` that pumps energy into the bounce and the pitch
  rocking, so the stance springs are commanded at the leg length one lag ahead;
* swing speed: the template swings a leg in one stance time, which at speed asks the feet for more
  than the actuators' speed limit (cylinder rods at their limit lose all their force); the swing is
  lengthened (within the flight) to keep the foot below ``swing_foot_speed_m_s`` (2 m/s relative to
  the hip, at most half the actuators' limit): a fast-swinging real leg pushes back on the trunk.

And one for the real legs' mass: a stance foot is still on the ground while its hip moves on, so a
leg lifts off lengthening (about ``v sin|phi|``: 2.5-3 m/s for a hind foot far behind the hip at
5 m/s). The template's massless leg stops at once; the robot's foot must be braked, and the swing
task's damping alone (``swing_kd`` times the rate) lets it run on by several centimetres, onto the
straight-knee singularity (the thigh and shank's 0.70 m), where no joint torque shortens the leg any
more. With ``ControlParams.arrest_swing_extension`` (the tuned gallop), swing feet that lengthen
are given the extra deceleration along the leg that stops them 1 cm beyond the leg's ``max_length_m``
(:func:`extension_arrest`).

A stance spring rests where its template leg touched down: at ``min(l0, commanded length)``, as in
the template engine (:class:`ocp.templates.controller.TemplateController`). With ``l0`` instead, the
legs that land before they have re-extended (in place, 0.54-0.58 m of 0.60 m) started their stance
pre-loaded: the robot then hopped 5-11 cm above the apex set-point for the first seconds of the
``paper`` profile and pitched to 0.42-0.43 rad at 1.4 s, against 0.31-0.33 now (the bound's steady
thrust in place was -100 N where the template needs +550 N). On the 5 m/s bound the command has
reached ``l0`` when the feet land, so nothing changes there. (The *measured* length at touch-down
instead, which lags the command by 1-3 cm, took the energy the fast gaits had been tuned with: 3 of 8
noisy gallop runs held 70 s.)
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ocp.templates.controller import (
    BOTTOM,
    LIFTOFF,
    TOUCHDOWN,
    LegMeasurement,
    MeasuredState,
    PhaseEvent,
    TemplateController,
)
from robots.description import LEG_ORDER
from robots.robot import Robot
from wbc.controller import ReferenceSource
from wbc.reference import WbcReference

log = logging.getLogger("cursorial.sim")


class TemplateMode(ReferenceSource):
    #: the swing targets hang from the measured hips (the legs' commanded angle and length), so they
    #: already ride on whatever the trunk rides on (:class:`wbc.sources.ground_relative.GroundRelative`
    #: leaves them)
    feet_targets_from_hips = True

    def __init__(
        self,
        robot: Robot,
        template_model,
        speed_setpoint: Callable[[float], float],
        min_swing_s: float = 0.04,
        min_stance_s: float = 0.02,
        start_memory=None,
        lag_compensation: bool = True,
        swing_foot_speed_m_s: float | None = 2.0,
        contact_hold_s: float = 0.02,
        arrest_max_m_s2: float | None = 400.0,
        swing_kd_1_s: float | None = None,
        arrest_overrun_m: float = 0.01,
        compiled_measure: bool = True,
    ) -> None:
        self.robot = robot
        #: the measurement by one generated call (:mod:`wbc.sources.template_measure`) when the terms
        #: are compiled ones; False: the readable :meth:`_measure_readable` (the tests' reference)
        self.compiled_measure = compiled_measure
        self._fast = None
        self._fast_rows = None
        #: a stance foot keeps its contact this long without contact force (see ``_hold_contacts``)
        self.contact_hold_s = contact_hold_s
        self._contact_last = [-math.inf] * len(robot.feet)
        limit = foot_speed_limit(robot)
        ctl = template_model.control
        if swing_foot_speed_m_s is not None and ctl.max_swing_foot_speed_m_s is None:
            # the template's massless legs swing in one stance time; the robot's swinging legs push
            # back on the trunk the harder the faster they swing, and their feet only move as fast
            # as the actuators let them (at most half of it: the rest is for tracking). Paper bound
            # on the pantograph, 4-8 noisy runs per value: 1.6-2 m/s held 70 s, 2.4-3 m/s mostly fell
            # at 51-58 s
            cap = swing_foot_speed_m_s if limit is None else min(swing_foot_speed_m_s, 0.5 * limit)
            control = replace(template_model.control, max_swing_foot_speed_m_s=cap)
            template_model = replace(template_model, control=control)
        if ctl.robot_pitch_kd:
            # the robot's rocking grows from stride to stride at speed where the template's does not
            gains = replace(ctl.gains, pitch_kd=ctl.gains.pitch_kd + ctl.robot_pitch_kd)
            template_model = replace(template_model, control=replace(template_model.control, gains=gains))
        self.model = template_model
        #: extension arrest of lengthening swing feet (``ControlParams.arrest_swing_extension``; None:
        #: off): the largest deceleration asked (m/s^2) and the QP swing task's damping (1/s,
        #: ``WbcConfig.swing_kd``, its default when not given) it adds to
        on = template_model.control.arrest_swing_extension
        self.arrest_max_m_s2 = arrest_max_m_s2 if on else None
        if swing_kd_1_s is None:
            from wbc.qp import WbcConfig

            swing_kd_1_s = WbcConfig().swing_gains(robot)[1]
        self.swing_kd_1_s = swing_kd_1_s
        self.controller = TemplateController(template_model)
        #: per robot foot, the axial force its leg can push at the stance configuration one stroke
        #: below the template's rest length (:func:`foot_force_capacity`): the horizon's nominal
        #: forces stay within it
        self.foot_capacity_n = foot_force_capacity(robot, template_model)
        self.speed_setpoint = speed_setpoint
        #: controller memory to start from (a periodic orbit's, times relative to its section)
        self.start_memory = start_memory
        self.min_swing_s, self.min_stance_s = min_swing_s, min_stance_s
        #: the actuators deliver a force one lag late: the stance legs' springs are commanded at the
        #: leg length one lag ahead, k (l0 - l - l_dot T_lag), so that the delivered force is the
        #: template's spring and not a spring with negative damping -k T_lag
        lag = robot.actuation.force_lag_s if lag_compensation else 0.0
        self._lag_damping = [lag * leg.stiffness_n_per_m for leg in template_model.legs]
        #: this tick's stance forces as the template asks for them (``ref.forces_n`` adds the lag lead)
        self.template_forces = np.zeros((len(robot.feet), 3))
        feet = list(robot.feet)
        legs_of = template_model.robot_legs or {}
        order = LEG_ORDER
        #: per template leg: indices of its robot feet
        self.groups = [[order.index(r) for r in legs_of.get(leg.name, ())] for leg in template_model.legs]
        if any(not g for g in self.groups):
            raise ValueError(f"template {template_model.name!r} has no robot legs for every leg: {legs_of}")
        self.hip_ids = list(robot.hip_frame_ids)
        self.n_legs = len(template_model.legs)
        self.meas = MeasuredState(
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, legs=[LegMeasurement() for _ in range(self.n_legs)]
        )
        self.in_stance = [False] * self.n_legs
        self.bottomed = [False] * self.n_legs
        self.t_switch = [0.0] * self.n_legs
        self.ref = WbcReference(contact=np.zeros(len(feet), dtype=bool))
        self.ref.joint_positions = robot.q_standing[robot.state_map.n_root_q :].copy()
        self.events_log: list[PhaseEvent] = []
        self.commands = None
        self._hip_p = np.zeros((4, 3))
        self._hip_v = np.zeros((4, 3))
        #: this tick's feet relative to their hips, positions and velocities (world axes)
        self._foot_rel_p = np.zeros((4, 3))
        self._foot_rel_v = np.zeros((4, 3))
        # the arrest's per-foot leg lengths, leg directions and lengthening rates
        self._foot_len = np.zeros(4)
        self._foot_dir = np.zeros((4, 3))
        self._foot_rate = np.zeros(4)
        self._prev_targets = np.zeros((4, 3))
        # hip pivots in the trunk frame (constant) and the averaging matrix of the virtual legs
        data = robot.model.createData()
        robot.update_kinematics(robot.q_standing, data)
        oMt = data.oMf[robot.trunk_frame_id]
        self._hips_in_trunk = np.array([(oMt.inverse() * data.oMf[h]).translation for h in self.hip_ids])
        self._group_mean = np.zeros((self.n_legs, 4))
        #: per robot foot: the length the arrest stops it at (its template leg's maximum length plus
        #: ``arrest_overrun_m``), and whether that leg swings. The pantograph's straight knee is at
        #: 0.70 m, 2 cm beyond the 0.68 m maximum; gallop, paper profile, 12 noisy runs each:
        #: stopping at 0.69 m fell at 53.9-63.8 s (median 56.9), at 0.68 m at 49.0-63.4 s (median 51.5)
        self._foot_max_length = np.zeros(4)
        self._foot_swing = np.zeros(4, dtype=bool)
        for j, group in enumerate(self.groups):
            self._group_mean[j, group] = 1.0 / len(group)
            self._foot_max_length[group] = template_model.legs[j].max_length_m + arrest_overrun_m
        self._t_prev = -1.0
        self._heading = (1.0, 0.0)
        #: a foot of a template leg in stance that has not touched the ground (the pair's second still
        #: landing, or one that bounced off) reaches down at this speed (m/s, :meth:`reach_late_feet`),
        #: aimed ``reach_m`` below the floor; None: aimed at the floor below its hip, where a foot
        #: hovering a hair above it is held (no touch-down, no force) while the trunk sinks onto it
        self.reach_speed_m_s: float | None = None
        self.reach_m = 0.02
        self._reached = np.zeros(len(feet), dtype=bool)
        #: per template leg, its last completed stance and its last touch-down to touch-down
        #: interval (s; NaN before the first): the horizon's timing (:meth:`horizon`)
        self.stance_s = np.full(self.n_legs, math.nan)
        self.stride_s = np.full(self.n_legs, math.nan)
        self._last_touchdown = np.full(self.n_legs, math.nan)
        #: per robot foot: its template leg
        self._leg_of_foot = np.zeros(len(feet), dtype=int)
        for j, group in enumerate(self.groups):
            self._leg_of_foot[group] = j

    # -- measurement --
    def _measure(self, t: float, terms, contact: np.ndarray) -> MeasuredState:
        """The template's state on the full robot (:meth:`_measure_readable`), by the generated
        function when the terms are compiled ones (the same numbers to rounding)"""
        fast = self._fast
        if fast is None or fast.terms is not terms:
            if not (self.compiled_measure and hasattr(terms, "buffers")):
                return self._measure_readable(t, terms, contact)
            fast = self._bind_measure(terms)
        fast()
        c, s, pitch, x, z, vx, vz, pitch_rate = fast.head.tolist()
        self._heading = (c, s)
        m = self.meas
        m.t, m.x, m.z, m.pitch, m.vx, m.vz, m.pitch_rate = t, x, z, pitch, vx, vz, pitch_rate
        down = contact.tolist()
        for j, (lm, (length, rate, angle, angle_rate)) in enumerate(zip(m.legs, fast.legs.tolist(), strict=True)):
            lm.contact = any(down[i] for i in self.groups[j])
            lm.length_m, lm.length_rate_m_s = length, rate
            lm.angle_body_rad, lm.angle_rate_rad_s = angle, angle_rate
        return m

    def _bind_measure(self, terms):
        """The generated measurement bound to ``terms``; the hips' and feet's arrays become its views."""
        from wbc.sources.template_measure import CompiledMeasure

        fast = self._fast = CompiledMeasure(self.robot, terms, self._hips_in_trunk, self._group_mean)
        self._hip_p, self._hip_v = fast.hip_p, fast.hip_v
        self._foot_rel_p, self._foot_rel_v = fast.foot_rel_p, fast.foot_rel_v
        return fast

    def _measure_readable(self, t: float, terms, contact: np.ndarray) -> MeasuredState:
        """The template's state on the full robot, in the trunk's heading frame: its sagittal plane
        is the vertical plane through the trunk's x axis (the world's x-z plane on rails). The
        legs only move their feet in that plane, and the QP's yaw task turns the heading back."""
        com, vcom = terms.com, terms.vcom
        R = terms.trunk_rotation
        pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
        hx, hy = float(R[0, 0]), float(R[1, 0])
        n = math.hypot(hx, hy)
        c, s = hx / n, hy / n  # heading direction (c, s, 0); exactly (1, 0) on rails
        self._heading = (c, s)
        w = terms.trunk_velocity[3:]
        wx, wy, wz = w.tolist()
        m = self.meas
        m.t, m.x, m.z, m.pitch = t, c * float(com[0]) + s * float(com[1]), float(com[2]), pitch
        m.vx, m.vz, m.pitch_rate = c * float(vcom[0]) + s * float(vcom[1]), float(vcom[2]), c * wy - s * wx
        # hips are fixed on the trunk: world positions and velocities (v + w x r) of all four at once
        r = self._hips_in_trunk @ R.T
        np.add(terms.trunk_position, r, out=self._hip_p)
        w_cross = np.array(((0.0, wz, -wy), (-wz, 0.0, wx), (wy, -wx, 0.0)))  # r @ this = w x r
        np.add(terms.trunk_velocity[:3], r @ w_cross, out=self._hip_v)
        G = self._group_mean
        np.subtract(terms.p_feet, self._hip_p, out=self._foot_rel_p)
        np.subtract(terms.v_feet, self._hip_v, out=self._foot_rel_v)
        d = (G @ self._foot_rel_p).tolist()
        dd = (G @ self._foot_rel_v).tolist()
        down = contact.tolist()
        for j, lm in enumerate(m.legs):
            (ax, ay, dz), (bx, by, ddz) = d[j], dd[j]
            dx, ddx = c * ax + s * ay, c * bx + s * by
            l2 = dx * dx + dz * dz
            l = math.sqrt(l2)
            lm.contact = any(down[i] for i in self.groups[j])
            lm.length_m = l
            lm.length_rate_m_s = (dx * ddx + dz * ddz) / l
            lm.angle_body_rad = math.atan2(dx, -dz) + pitch
            lm.angle_rate_rad_s = (-dz * ddx + dx * ddz) / l2 + m.pitch_rate
        return m

    # -- events --
    def _events(self, t: float, meas: MeasuredState) -> list[PhaseEvent]:
        events = []
        cmds = self.commands
        for j, lm in enumerate(meas.legs):
            since = t - self.t_switch[j]
            if not self.in_stance[j]:
                if lm.contact and since >= self.min_swing_s:
                    events.append(PhaseEvent(t, j, TOUCHDOWN))
            else:
                leg = self.model.legs[j]
                if not self.bottomed[j] and lm.length_rate_m_s >= 0.0 and since > 0.0:
                    self.bottomed[j] = True  # deepest compression: the pitch controller samples here
                    events.append(PhaseEvent(t, j, BOTTOM))
                gone = cmds is not None and cmds[j].axial_force_n <= 0.0 and lm.length_rate_m_s > 0.0
                if since >= self.min_stance_s and (gone or lm.length_m >= leg.max_length_m):
                    events.append(PhaseEvent(t, j, LIFTOFF))
        for e in events:
            if e.kind == BOTTOM:
                continue
            if e.kind == LIFTOFF:
                self.stance_s[e.leg] = t - self.t_switch[e.leg]
            else:
                self.stride_s[e.leg] = t - self._last_touchdown[e.leg]
                self._last_touchdown[e.leg] = t
            self.in_stance[e.leg] = e.kind == TOUCHDOWN
            self.t_switch[e.leg] = t
            self.bottomed[e.leg] = False
        self.events_log.extend(events)
        return events

    def _hold_contacts(self, t: float, contact: np.ndarray) -> np.ndarray:
        """The contacts the QP and the state machine see: a foot of a template leg in stance that
        touched the ground stays in contact through gaps of up to ``contact_hold_s`` in its measured
        contact force. In a stance the force flickers around the contact threshold (on the paper
        bound, about 1.3 one-tick gaps per foot and stance, most near lift-off); each gap dropped
        the foot's force and stance constraint from the QP for that tick. Lift-off stays the
        template's event; swing legs see the measured contacts."""
        held = contact.copy()
        last = self._contact_last  # a list: a numpy element read per foot costs more than the test
        for i, down in enumerate(contact.tolist()):
            if down:
                last[i] = t
        for j, group in enumerate(self.groups):
            if self.in_stance[j]:
                for i in group:
                    if not held[i] and t - last[i] <= self.contact_hold_s:
                        held[i] = True
        return held

    def reset(self, t, q, v) -> None:
        pass  # the first reference() call resets the controller on the measured state

    def reference(self, t: float, q, v, terms, contact: np.ndarray) -> WbcReference:
        contact = self._hold_contacts(t, contact)
        meas = self._measure(t, terms, contact)
        if self.commands is None:
            if self.start_memory is not None:
                self.controller.restore(self.start_memory, t_ref=t)
            else:
                self.controller.reset(meas)
            for j, lm in enumerate(meas.legs):
                self.in_stance[j] = lm.contact
                self.t_switch[j] = t
            events = []
        else:
            events = self._events(t, meas)
        self.commands = self.controller.update(meas, events, self.speed_setpoint(t))
        return self._to_reference(meas, terms, contact)

    # -- the horizon (the predictive layer, :mod:`wbc.sources.predictive`) --
    def period_s(self, t: float) -> float:
        """The template's stride period (its controller's last stride; before the first reference,
        that of the memory it starts from)."""
        if self.commands is None and self.start_memory is not None:
            return float(self.start_memory.stride_period)
        return template_timing(self.controller, self.stance_s, self.stride_s, t)[2]

    def use_foot_placement(self) -> bool:
        """The template places its feet by its own speed law: nothing to switch on."""
        return False

    def horizon(self, t: float, terms, ref: WbcReference, dt_s: float, steps: int, com_offset_m: np.ndarray):
        """What the template expects over the next ``steps`` steps (:class:`wbc.sources.predictive.Horizon`).

        * stance: each template leg's stances continue its last touch-down at the template's stride
          period, each as long as its last (:func:`template_timing`), for all of its robot feet
          (this tick's from ``ref``);
        * footholds: a stance foot where it stands; a stance to come where the template's touch-down
          angle puts it, a rest length from its hip (the hip carried with the CoM), on the ground;
        * forces: this tick's the template's (``ref``); a stance to come a half sine over its stance
          time, vertical impulse ``m g T`` per stride shared by the feet, along the leg (foot to hip);
        * trunk: the single rigid body's periodic motion under those forces (:func:`periodic_motion`)
          at the speed set-point, its highest flight apex at the template's apex set-point; pitch
          the template's set-point, level; lateral position, roll and yaw the QP's references (the
          template is planar), forward along the heading.
        """
        from wbc.mpc.model import euler_zyx
        from wbc.sources.lookahead import footholds_along, ground_points, periodic_motion, stance_along
        from wbc.sources.predictive import Horizon

        touchdown, stance_time, T = template_timing(self.controller, self.stance_s, self.stride_s, t)
        legs = self._leg_of_foot
        td, dur = touchdown[legs], stance_time[legs]
        stance = stance_along((td / T) % 1.0, dur / T, (t / T) % 1.0, T, dt_s, steps, ref.contact)
        # the feet of a template leg in stance are in stance now, also the pair's second still landing
        # (else the plan puts the pair's whole force on the first, and the second gets the template's
        # on top when it lands)
        stance[0] |= np.asarray(self.in_stance)[legs]
        n = len(legs)
        c, s = self._heading
        heading = np.array([c, s, 0.0])
        k_end = np.arange(steps + 1) * dt_s
        mid = t + (np.arange(steps) + 0.5) * dt_s
        v_set = np.array([float(self.speed_setpoint(t + tk)) for tk in k_end])
        com_now = np.asarray(terms.com, dtype=float)
        # the CoM carried at the set-point (the hips and landings ride on it)
        travel = np.concatenate([[0.0], np.cumsum(0.5 * (v_set[:-1] + v_set[1:]) * dt_s)])
        carried = com_now[None] + travel[:, None] * heading[None]
        hips = self._hip_p - com_now  # hips relative to the CoM now (world)
        feet_now = ground_points(terms, self.robot.foot_radius_m)
        reach = np.array(
            [
                self.model.legs[j].rest_length_m * math.sin(cmd.touchdown_angle_world_rad)
                for j, cmd in enumerate(self.commands)
            ]
        )
        landing = carried[:steps, None, :] + hips[None] + reach[legs][None, :, None] * heading[None, None]
        landing[..., 2] = 0.0  # the template's ground (wbc.sources.ground_relative puts it on the sensed one)
        footholds = footholds_along(stance, ref.contact, feet_now, landing)
        # nominal forces: a half sine over each stance, the weight's impulse per stride shared, flattened
        # where its peak would exceed the foot's force capacity (:func:`capped_half_sine`)
        m, g = self.robot.mass_kg, self.model.body.gravity_m_s2
        since = (mid[:, None] - td[None]) % T
        peak = math.pi * m * g * T / (2.0 * n * dur)
        phase = np.clip(since / dur[None], 0.0, 1.0)
        if np.any(peak > self.foot_capacity_n):
            profile = capped_half_sine(phase, peak, self.foot_capacity_n)
        else:
            profile = peak[None] * np.sin(math.pi * phase)
        fz = np.where(stance, profile, 0.0)
        hip_at = carried[:steps, None, :] + hips[None]
        lever = hip_at - footholds
        along = (lever @ heading) / np.maximum(lever[..., 2], 0.05)  # the leg's slope, foot to hip
        forces = np.zeros((steps, n, 3))
        forces[..., 2] = fz
        forces[..., :2] = (fz * along)[..., None] * heading[None, None, :2]
        forces[0] = 0.0
        forces[0][ref.contact] = ref.forces_n[ref.contact]
        # the trunk: the periodic motion under those forces
        stride_steps = int(round(T / dt_s))
        total = forces.sum(axis=1)
        z, vz = periodic_motion(total[:, 2] / m - g, dt_s, stride_steps)
        _, vx_dot = periodic_motion(total @ heading / m, dt_s, stride_steps)
        flights = ~stance.any(axis=1)
        z_apex = z[1:][flights].max() if flights.any() else z.max()
        z = z + self.model.control.apex_height_m - z_apex
        com = carried.copy()
        com[:, 2] = z  # above the template's ground, z = 0, as the landings
        # pitch: the template's set-point, level. The periodic rocking under the nominal forces as the
        # reference instead (rocking +-0.2 rad at 3 m/s) held worse: paper bound, free root, 20 s,
        # velocity noise 0.01, seeds 0 and 1: fell at 6.3 and 19.8 s; level: one completed, one fell
        # at 8.1 s
        pitch = np.full(steps + 1, self.model.control.pitch_setpoint_rad)
        pitch_rate = np.zeros(steps + 1)
        # forward: the set-point plus the forces' modulation, carried from the measured CoM
        v_fwd = v_set + vx_dot
        travel = np.concatenate([[0.0], np.cumsum(0.5 * (v_fwd[:-1] + v_fwd[1:]) * dt_s)])
        com[:, :2] = com_now[None, :2] + travel[:, None] * heading[None, :2]
        ref_euler = euler_zyx(ref.trunk_rotation)
        lateral = np.array([-s, c, 0.0])
        com += ((ref.trunk_position_m + ref.trunk_rotation @ com_offset_m - com_now) @ lateral) * lateral
        euler = np.tile(ref_euler, (steps + 1, 1))
        euler[:, 1] = pitch
        velocity = np.zeros((steps + 1, 3))
        velocity[:, :2] = v_fwd[:, None] * heading[None, :2]
        velocity[:, 2] = vz
        omega = pitch_rate[:, None] * lateral[None]
        return Horizon(stance, footholds, com, euler, velocity, omega, forces)

    @property
    def leg_names(self) -> list[str]:
        return [leg.name for leg in self.model.legs]

    def touchdown_times(self, leg: int) -> list[float]:
        return [e.t for e in self.events_log if e.leg == leg and e.kind == TOUCHDOWN]

    def log_writer(self, log):
        """Per-tick values for the simulation log (:mod:`wbc.ticklog`): the template's state, its
        measured legs, set-point and centre of mass, the forces and the legs' commands."""
        nl, nf = self.n_legs, len(self.robot.feet)
        # numbers go in through memoryviews of the rows (no numpy call per number)
        state = memoryview(log.channel("template_state", (), np.int64))
        length = memoryview(log.channel("leg_length_m", (nl,)))
        angle = memoryview(log.channel("leg_angle_rad", (nl,)))
        setpoint = memoryview(log.channel("speed_setpoint_m_s"))
        com = memoryview(log.channel("com", (4,)))
        ref_forces = log.channel("ref_forces_n", (nf, 3))
        template_forces = log.channel("template_forces_n", (nf, 3))
        cmd_angle = memoryview(log.channel("cmd_angle_rad", (nl,)))
        cmd_length = memoryview(log.channel("cmd_length_m", (nl,)))
        cmd_touchdown = memoryview(log.channel("cmd_touchdown_angle_rad", (nl,)))
        stance = memoryview(log.channel("template_stance", (nl,), bool))

        def write(n: int) -> None:
            m = self.meas
            state[n] = self.controller.state
            for j, lm in enumerate(m.legs):
                length[n, j] = lm.length_m
                angle[n, j] = lm.angle_body_rad
                stance[n, j] = self.in_stance[j]
            setpoint[n] = self.speed_setpoint(m.t)
            com[n, 0], com[n, 1], com[n, 2], com[n, 3] = m.x, m.z, m.vx, m.vz
            ref_forces[n] = self.ref.forces_n
            template_forces[n] = self.template_forces
            if self.commands:  # before the first commands: zeros
                for j, c in enumerate(self.commands):
                    cmd_angle[n, j] = c.angle_body_rad
                    cmd_length[n, j] = c.length_m
                    cmd_touchdown[n, j] = c.touchdown_angle_world_rad

        return write

    # -- commands -> QP reference --
    def _to_reference(self, meas: MeasuredState, terms, contact: np.ndarray) -> WbcReference:
        """Template forces and foot targets, from the heading frame (see :meth:`_measure`) to the
        world: by the generated function when the measurement is (:class:`CompiledReference`, the
        same arithmetic as :meth:`_rows_readable`), then the targets' velocities and the arrest."""
        ref = self.ref
        fast = self._fast
        if fast is None or fast.terms is not terms:
            self._rows_readable(meas, terms, contact)
        else:
            rows = self._fast_rows
            if rows is None or rows.measure is not fast:
                from wbc.sources.template_measure import CompiledReference

                rows = self._fast_rows = CompiledReference(self.robot, fast, self.groups, self._lag_damping)
            tick = []
            for j, cmd in enumerate(self.commands):
                tick += (self.in_stance[j], cmd.axial_force_n, cmd.hip_torque_nm, cmd.angle_body_rad, cmd.length_m)
            rows(tick + contact.tolist())
            ref.contact[:] = rows.held
            ref.forces_n[:] = rows.forces
            self.template_forces[:] = rows.template
            ref.feet_position_m[:] = rows.targets
        # target velocities: the targets move with the hips and the commanded leg angle and length
        dt = meas.t - self._t_prev
        if 0.0 < dt < 0.01:
            np.subtract(ref.feet_position_m, self._prev_targets, out=ref.feet_velocity)
            np.divide(ref.feet_velocity, dt, out=ref.feet_velocity)
        else:
            ref.feet_velocity[:] = self._hip_v
        self._prev_targets[:] = ref.feet_position_m  # the template's own: the next tick differentiates these
        self._t_prev = meas.t
        if self.reach_speed_m_s is not None:
            self._reach_late(ref)
        if self.arrest_max_m_s2 is not None:
            self._arrest(ref)
        return ref

    def reach_late_feet(self, speed_m_s: float) -> None:
        """A foot of a template leg in stance that is not on the ground reaches down at ``speed_m_s``
        (m/s) from now on (:attr:`reach_speed_m_s`)."""
        self.reach_speed_m_s = float(speed_m_s)

    def _reach_late(self, ref: WbcReference) -> None:
        """Feet of template legs in stance without contact: their targets ``reach_m`` below the floor,
        moving down at :attr:`reach_speed_m_s` (as gait mode's late feet)."""
        reached = self._reached
        reached[:] = False
        for j, group in enumerate(self.groups):
            if self.in_stance[j]:
                for i in group:
                    reached[i] = not ref.contact[i]
        if reached.any():
            ref.feet_position_m[reached, 2] = self.robot.foot_radius_m - self.reach_m
            ref.feet_velocity[reached, 2] = -self.reach_speed_m_s

    def _rows_readable(self, meas: MeasuredState, terms, contact: np.ndarray) -> None:
        """Per foot its contact, reference force, the template's force and its target position."""
        ref = self.ref
        r_foot = self.robot.foot_radius_m
        c, s = self._heading
        # rows built as Python floats and written once per array (a numpy row write per foot costs
        # about a microsecond each)
        nf = len(ref.contact)
        measured = contact.tolist()
        hips, feet = self._hip_p.tolist(), terms.p_feet.tolist()
        held = [False] * nf
        forces = [(0.0, 0.0, 0.0)] * nf
        template = [(0.0, 0.0, 0.0)] * nf
        targets = ref.feet_position_m.tolist()
        for j, cmd in enumerate(self.commands):
            group = self.groups[j]
            lm = meas.legs[j]
            if self.in_stance[j]:
                phi = lm.angle_body_rad - meas.pitch
                ux, uz = -math.sin(phi), math.cos(phi)  # foot -> hip
                nx, nz = uz, -ux
                tau_l = cmd.hip_torque_nm / max(lm.length_m, 1e-3)
                lead = -self._lag_damping[j] * lm.length_rate_m_s
                fx = cmd.axial_force_n * ux + tau_l * nx
                fz = cmd.axial_force_n * uz + tau_l * nz
                down = [i for i in group if measured[i]] or group
                k = 1.0 / len(down)
                for i in group:
                    held[i] = i in down and measured[i]
                    if held[i]:
                        template[i] = (c * fx * k, s * fx * k, fz * k)
                        gx = (fx + lead * ux) * k
                        forces[i] = (c * gx, s * gx, (fz + lead * uz) * k)
                        # the foot is its own target (the first swing tick's velocity starts from it)
                        targets[i] = feet[i]
                    else:  # the pair's other foot still landing: aim it at the ground below its hip
                        hp, pf = hips[i], feet[i]
                        side = c * (hp[1] - pf[1]) - s * (hp[0] - pf[0])  # hip's offset across the heading
                        targets[i] = (pf[0] - s * side, pf[1] + c * side, r_foot)
            else:
                phi = cmd.angle_body_rad - meas.pitch
                reach = cmd.length_m * math.sin(phi)
                for i in group:
                    hp = hips[i]
                    # not clamped at the floor: a foot that arrives early presses on and touches down
                    z = hp[2] - cmd.length_m * math.cos(phi)
                    targets[i] = (hp[0] + c * reach, hp[1] + s * reach, z)
        ref.contact[:] = held
        ref.forces_n[:] = forces
        self.template_forces[:] = template
        ref.feet_position_m[:] = targets

    def _arrest(self, ref: WbcReference) -> None:
        """Feet of swinging template legs that lengthen get the deceleration along the leg that
        stops them at ``_foot_max_length``, beyond the swing task's own damping
        (:func:`extension_arrest`), as their acceleration reference. Reads the feet relative to
        their hips as :meth:`_measure` left them this tick."""
        ref.feet_acceleration[:] = 0.0
        for j, group in enumerate(self.groups):
            self._foot_swing[group] = not self.in_stance[j]
        if not self._foot_swing.any():
            return
        d, length, u, rate = self._foot_rel_p, self._foot_len, self._foot_dir, self._foot_rate
        np.einsum("ij,ij->i", d, d, out=length)
        np.sqrt(length, out=length)
        np.divide(d, length[:, None], out=u)
        np.einsum("ij,ij->i", self._foot_rel_v, u, out=rate)
        for i in np.flatnonzero(self._foot_swing & (rate > 0.0)):
            a = extension_arrest(
                float(rate[i]),
                float(self._foot_max_length[i] - length[i]),
                self.arrest_max_m_s2,
                self.swing_kd_1_s,
            )
            if a > 0.0:
                ref.feet_acceleration[i] = -a * u[i]


def foot_force_capacity(robot: Robot, template_model, fraction: float = 0.95) -> np.ndarray:
    """Per robot foot (N): ``fraction`` of its template leg's force capacity
    (:func:`ocp.templates.effort.leg_force_capacity_n`) at one stroke (``max_length_m -
    rest_length_m``) below the rest length, shared by the leg's feet (inf for feet of no template
    leg). solo12's fitted bound: 25.4 N a foot (1.04 m g); the pantograph's: 3.0 m g."""
    from ocp.templates.effort import leg_force_capacity_n

    out = np.full(len(robot.feet), math.inf)
    legs_of = template_model.robot_legs or {}
    for j, leg in enumerate(template_model.legs):
        feet = [LEG_ORDER.index(name) for name in legs_of.get(leg.name, ())]
        if not feet:
            continue
        length = 2.0 * leg.rest_length_m - leg.max_length_m
        out[feet] = fraction * float(leg_force_capacity_n(robot, template_model, [length])[j, 0]) / len(feet)
    return out


def capped_half_sine(phase: np.ndarray, peak: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """A stance force profile over ``phase`` (steps x feet, 0 to 1 over each foot's stance) with the
    impulse of the half sine ``peak sin(pi phase)`` and at most ``cap`` (per foot): where the peak is
    above the cap, the sine clipped at a fraction ``c`` of its height and scaled to the cap,
    ``cap min(sin(pi phase) / c, 1)``, ``c`` chosen (bisection) so the impulse is the half sine's;
    where even a constant force at the cap carries less (mean above the cap), that constant. Feet
    within their cap keep the half sine."""
    peak = np.asarray(peak, dtype=float)
    cap = np.broadcast_to(np.asarray(cap, dtype=float), peak.shape)
    need = (2.0 / math.pi) * peak / np.where(np.isfinite(cap), cap, np.inf)  # impulse / (cap dur)

    def impulse(c):  # of min(sin(pi s), c) / c over s in [0, 1]
        return (c * (1.0 - 2.0 * np.arcsin(c) / math.pi) + (2.0 / math.pi) * (1.0 - np.sqrt(1.0 - c * c))) / c

    lo, hi = np.full(peak.shape, 1e-9), np.ones(peak.shape)
    for _ in range(40):  # impulse(c) falls from 1 (c -> 0) to 2/pi (c = 1)
        mid = 0.5 * (lo + hi)
        big = impulse(mid) > need
        lo, hi = np.where(big, mid, lo), np.where(big, hi, mid)
    c = 0.5 * (lo + hi)
    sine = np.sin(math.pi * phase)
    capped = cap[None] * np.minimum(sine / c[None], 1.0)
    flat = np.where(need[None] >= 1.0, peak[None] * (2.0 / math.pi), capped)
    return np.where((peak > cap)[None], flat, peak[None] * sine)


def template_timing(controller: TemplateController, stance_s: np.ndarray, stride_s: np.ndarray, t: float) -> tuple:
    """What the template expects of its legs' timing at ``t``: per template leg its last
    touch-down time (s, its controller's; ``t`` for a leg that has not touched down), the stance time
    it expects (its last completed stance ``stance_s``, else its controller's stance-time estimate of
    the leg's group), and one stride period: the mean of the legs' last touch-down to touch-down
    intervals ``stride_s`` (else the controller's stride period). A leg's next stances follow its last
    touch-down every period: ``(touchdown, stance, period)``.

    The measured intervals and not the controller's ``stride_period``: a periodic orbit's memory
    keeps the stride period of the search's settling run (3 m/s bound: 0.312 s against the orbit's
    0.261 s), and a controller restored from it without adaptation never updates it."""
    mem = controller.mem
    touchdown = np.array([lm.t_td if math.isfinite(lm.t_td) else t for lm in mem.legs])
    model = controller.model
    group_of = {name: gi for gi, group in enumerate(model.groups) for name in group.legs}
    groups = [mem.groups[group_of[leg.name]].ts for leg in model.legs]
    stance = np.where(np.isfinite(stance_s), stance_s, groups)
    measured = np.asarray(stride_s, dtype=float)
    measured = measured[np.isfinite(measured)]
    period = float(measured.mean()) if measured.size else float(mem.stride_period)
    return touchdown, np.minimum(stance, 0.95 * period), period


def foot_speed_limit(robot: Robot) -> float | None:
    """Largest foot speed relative to the hip (m/s) the actuators allow along one axis: cylinders
    move the foot ``n`` times as fast as their rods; joint motors about their speed limit times the
    leg length. None when the robot states no speed limit."""
    return robot.actuation.foot_speed_limit_m_s(robot.leg_rest_length_m)


def extension_arrest(rate_m_s: float, room_m: float, max_m_s2: float, damping_1_s: float) -> float:
    """Deceleration (m/s^2, >= 0) to ask of a foot that moves away from its hip at ``rate_m_s`` with
    ``room_m`` left to its leg's maximum length, on top of a tracking damping ``damping_1_s`` (which
    already gives ``damping_1_s * rate``): the constant deceleration ``rate^2 / (2 room)`` that stops
    it at the limit, at most ``max_m_s2`` (also once the room is gone), minus the damping's share."""
    if rate_m_s <= 0.0:
        return 0.0
    v2 = rate_m_s * rate_m_s
    needed = max_m_s2 if room_m * 2.0 * max_m_s2 <= v2 else v2 / (2.0 * room_m)
    return max(needed - damping_1_s * rate_m_s, 0.0)


def flying_start(robot: Robot, template_model, speed_m_s: float, orbit=None) -> tuple[np.ndarray, np.ndarray]:
    """The templates' start on the full robot: an apex (the template's ground is the foot-sphere
    centre plane, one foot radius above the floor). Without ``orbit`` the apex is level at the
    height set-point with forward speed ``speed_m_s`` and the legs in the standing pose (the
    templates' start from rest); with a periodic ``orbit`` it is the orbit's Poincare-section state
    with the legs where the orbit's controller commands them there."""
    import pinocchio as pin

    from ocp.templates.scenario import initial_state

    x0, z0, pitch0, vx0, vz0, w0 = initial_state(template_model, speed_m_s)
    if orbit is not None:
        z0, pitch0, vx0, w0 = (float(c) for c in orbit.section_state)
        vz0 = 0.0
    model, data = robot.model, robot.model.createData()
    q = robot.q_standing.copy()
    v = np.zeros(robot.nv)
    if orbit is not None and getattr(orbit, "memory", None) is not None:
        # legs where the orbit's controller has them at the section (the front legs about to land at
        # their touch-down angle), not in the standing pose: a flying start lands within a few ticks
        q = _legs_at_start_commands(robot, template_model, orbit, speed_m_s, pitch0, z0, vx0, w0)
    else:
        q = _legs_at_rest_length(robot, template_model, pitch0, q)
    root = robot.root_kind
    root.set_pitch(q, pitch0)
    com = pin.centerOfMass(model, data, q)
    q[root.forward_index] += x0 - com[0]
    q[root.height_index] += z0 + robot.foot_radius_m - com[2]
    root.set_sagittal_velocity(q, v, vx0, vz0, w0)
    return q, v


def _legs_at_rest_length(robot: Robot, template_model, pitch: float, q: np.ndarray) -> np.ndarray:
    """The start from rest: ``q`` (the standing pose) with the legs that stand more than their stroke
    (``max_length_m - rest_length_m``) shorter than their template leg's rest length put at it, each
    foot straight below its hip (the standing pose's lateral offset kept); the others as they are.

    The template starts at its apex set-point with its legs at their rest length and lands from that
    height. solo12's standing legs (0.23 m) are 5 cm shorter than its fitted template's (0.28 m):
    from the standing pose it fell 6 cm and landed at 1.0 m/s, the template springs then asked 4.5
    times the weight in the first stance (the knees' 2.7 N m give about 2), and under the MPC it
    fell at 0.5 s. The pantograph's standing legs are within the stroke (0.58 m of 0.60 m, stroke
    0.08 m): unchanged."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    q = q.copy()
    robot.root_kind.set_pitch(q, pitch)
    legs_of = template_model.robot_legs or {}
    pin.framesForwardKinematics(model, data, q)
    feet, hips = robot.foot_frame_ids, robot.hip_frame_ids
    target = np.array([data.oMf[f].translation for f in feet])
    moved = False
    for leg in template_model.legs:
        for name in legs_of.get(leg.name, ()):
            i = LEG_ORDER.index(name)
            hip = data.oMf[hips[i]].translation
            sagittal = math.hypot(hip[0] - target[i][0], hip[2] - target[i][2])  # as template mode measures
            if sagittal < leg.rest_length_m - (leg.max_length_m - leg.rest_length_m):
                target[i] = (hip[0], target[i][1], hip[2] - leg.rest_length_m)
                moved = True
    return robot.feet_inverse_kinematics(q, target) if moved else q


def _legs_at_start_commands(robot: Robot, template_model, orbit, speed_m_s, pitch, z, vx, pitch_rate) -> np.ndarray:
    """``robot.q_standing`` with the trunk at ``pitch`` and each leg's joints solved
    (:meth:`robots.robot.Robot.feet_inverse_kinematics`) so that its foot is where the template
    controller, restored from the orbit's memory, commands it at the section:
    ``hip + l (sin phi, -cos phi)`` in the sagittal plane, ``phi`` the commanded world leg angle,
    ``l`` the commanded length."""
    import pinocchio as pin

    ctl = TemplateController(template_model)
    ctl.restore(orbit.memory, t_ref=0.0)
    meas = MeasuredState(0.0, 0.0, z, pitch, vx, 0.0, pitch_rate, legs=[LegMeasurement() for _ in template_model.legs])
    cmds = ctl.update(meas, [], speed_m_s)
    model, data = robot.model, robot.model.createData()
    q = robot.q_standing.copy()
    robot.root_kind.set_pitch(q, pitch)
    order = LEG_ORDER
    legs_of = template_model.robot_legs or {}
    foot_ids = [model.getFrameId(f, pin.FrameType.BODY) for f in robot.feet]
    hip_ids = [model.getFrameId(h, pin.FrameType.JOINT) for h in robot.hip_frames]
    pin.framesForwardKinematics(model, data, q)
    target = np.array([data.oMf[f].translation for f in foot_ids])
    for j, leg in enumerate(template_model.legs):
        phi = cmds[j].angle_body_rad - pitch
        for name in legs_of.get(leg.name, ()):
            i = order.index(name)
            hip = data.oMf[hip_ids[i]].translation
            target[i] = hip + cmds[j].length_m * np.array([math.sin(phi), 0.0, -math.cos(phi)])
    return robot.feet_inverse_kinematics(q, target)


def template_mode_config():
    """QP weights for template mode: the template's forces drive the trunk; the trunk task only
    holds what the planar template does not control (lateral position, roll, yaw). The posture task
    only acts on swing legs: on a stance leg its joint damping resists the leg's sweep under the
    trunk, which the QP can only give by bending the ground forces away from the template's (about
    100 N of braking per stance at 3 m/s).

    Without rails the lateral axes weigh 10: at 1 the yaw of the bound in place grew about 3x per
    half second (pitch, the trunk's intermediate principal axis, oscillates by 0.3-0.4 rad) and the
    robot fell at 5 s with 0.002 m/s velocity noise; at 10 y, roll and yaw stay within 0.002 m and
    rad, and the noise-free ``const:3`` run holds 3 m/s to 54 s."""
    from wbc.qp import WbcConfig
    from wbc.tasks import TrunkGains

    return WbcConfig(
        trunk=TrunkGains(weight=(0.0, 10.0, 0.0, 10.0, 0.0, 10.0)), posture_weight=0.01, posture_stance_weight=0.0
    )


def periodic_start(template, profile):
    """For a flying start at V > 0: the template's periodic orbit at V (its apex state and controller
    memory), so the robot starts in step instead of landing both leg pairs at once; the orbit of
    the adapting controller template mode runs (:func:`ocp.templates.periodic.closed_loop_orbit`:
    with the frozen stride map's memory the 3 m/s bound's speed integral jumped to its bound at the
    first touch-down). None otherwise."""
    from ocp import OcpError
    from ocp.templates.periodic import periodic_orbit

    v = profile.initial_speed_m_s
    if v <= 0.0:
        return None
    try:
        return periodic_orbit(template, v, closed_loop=True)
    except OcpError as exc:
        closed_loop_exc = exc
    try:
        orbit = periodic_orbit(template, v)
    except OcpError as exc:
        log.warning("no periodic orbit of %s at %.2f m/s (%s); starting from a level apex", template.name, v, exc)
        return None
    log.warning(
        "no closed-loop orbit of %s at %.2f m/s (%s); starting on the frozen one", template.name, v, closed_loop_exc
    )
    return orbit


def template_source(robot: Robot, gait: str, preset: str, profile):
    """Template mode for ``gait`` on ``robot`` (its template fitted by dynamic similarity, gains
    ``preset``) following ``profile``: a flying start at V > 0 starts on the periodic orbit
    (:func:`periodic_start`) of the template as template mode runs it (``TemplateMode.model``: the
    swing-speed cap and the robot's pitch damping included, which change the strides). A
    :class:`wbc.sources.SourceSetup`."""
    from ocp.templates.robot import template_for_robot
    from wbc.sources import SourceSetup

    template = template_for_robot(gait, robot, preset)
    config = template_mode_config()
    source = TemplateMode(robot, template, profile.speed, swing_kd_1_s=config.swing_gains(robot)[1])
    orbit = periodic_start(source.model, profile)
    source.start_memory = orbit.memory if orbit else None
    q0, v0 = flying_start(robot, source.model, profile.initial_speed_m_s, orbit)
    return SourceSetup(source, q0, v0, config)
