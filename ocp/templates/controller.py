"""The paper's template controllers and event-driven state machines, on a measured state.

Interface (shared by the template engine and the 1 kHz whole-body controller)::

    ctrl = TemplateController(model)              # model: params.TemplateModel
    ctrl.reset(meas)                              # once, before the first update
    cmds = ctrl.update(meas, events, speed_setpoint_m_s)   # every control tick (1 kHz) and at events

* ``meas`` is a :class:`MeasuredState`: time, body ``x, z, pitch`` (pitch about +y, nose down +, see
  :mod:`.conventions`) and their rates, and per leg a :class:`LegMeasurement` (contact flag, leg length
  hip->foot and its rate, leg angle relative to the body and its rate).
* ``events`` are the :class:`PhaseEvent` s since the last call (``touchdown`` / ``liftoff`` of a leg,
  with their exact time). The template engine locates them to integrator precision; the full-body
  harness detects them from contacts. The state machine advances only on events, never on a clock.
* The result is one :class:`LegCommand` per leg, in ``model.legs`` order. Angles are **relative to the
  body** (``angle_body_rad``, ``a = phi + pitch``), except ``touchdown_angle_world_rad``. In stance,
  ``axial_force_n`` is the total commanded axial force ``k (r - l) - c dl + thrust_n`` at the measured
  leg state (what the whole-body controller asks of the leg), with the template engine's rest length
  ``r = min(l0, commanded length at touch-down)``; ``thrust_n`` alone is the feed-forward part
  (height thrust share + differential-thrust pitch share) and ``hip_torque_nm`` the hip torque (body
  on leg, about +y). In swing, ``angle_body_rad`` and ``length_m`` are the desired leg pose.
* The returned objects are reused between calls: copy what you keep.

Laws (Section 3 of the paper; signs derived from the physics under the conventions above):

* speed, ``foot_offset`` (SLIP, bound): foot offset ahead of the hip at touch-down
  ``d = v T_s/2 + kp (v - v_d) + ki sum(v - v_d) + kd (e_k - e_{k-1})``, ``phi_td = asin(d / l0)``.
  A robot slower than ``v_d`` puts its foot behind the neutral point and is accelerated. (The paper
  writes ``kp (v_d - v)`` with its own angle convention; under ours the error enters with ``v - v_d``.)
* speed, ``neutral_angle`` (D-SLIP, gallop): ``phi_td = atan(v T_s / 2 / Z_r) + kp (v - v_d) + ...``
  with ``Z_r`` the group's measured hip height. Leading and following legs add their ``splay_rad``.
* body-relative swing target ``a_td = phi_td + pitch`` (the paper's ``theta_touch - beta``).
* height: one stance thrust per stride for every group, ``F_cc + kp (h_d - h_apex) + ki sum(...)``,
  updated at the first group's touch-down, ``h_apex`` the mean apex of the stride's flights, each
  predicted ballistically ``z + max(vz, 0)^2 / 2g``; split equally among a group's legs, applied over
  the whole stance (``thrust_phase = "stance"``, the paper) or after the deepest compression
  (``"decompression"``).
* pitch, ``hip_torque`` (SLIP, D-SLIP): ``tau = kp (pitch - pitch_d) + kd pitch_rate + ki sum`` in
  stance (body feels ``-tau``, so a nose-down error gives a nose-up couple); D-SLIP only while both legs
  are down.
* pitch, ``differential_thrust`` (bound, gallop): ``dpitch = (pitch_front + pitch_hind)/2 - pitch_d``
  from the pitch at each group's deepest compression, ``F_p = kp dpitch + ki sum + kd pitch_rate``
  (the paper's ``kd d(dpitch)/dt`` read as the live pitch rate in stance: it damps the pitch
  oscillation), added to front legs and taken from hind legs (``LegGroup.pitch_sign``). Nose-down
  error -> more front push -> nose up.
* stance time: first ``T_1 = pi sqrt(m / k_group)`` (half the spring-mass period: the paper prints
  ``2 pi sqrt(m/k)``, the full period, which is twice the stance of a spring-mass), then the last stance.
* swing: ``a = a_keep + (a_td - a_keep)(3 s^2 - 2 s^3)``, ``s = T_tr / T_sw``,
  ``T_sw = min(T_s, swing_fraction * last air time)`` (the paper's ``T_sw = T_s``, bounded so a short
  flight still lands at the target angle), lengthened up to ``swing_fraction * air`` when the peak foot
  speed ``1.5 |a_td - a_keep| l0 / T_sw`` would exceed ``max_swing_foot_speed_m_s``; length: retract
  by ``Delta l`` over the first ``T_f``, hold, re-extend over ``T_f`` ending at ``extend_fraction * last
  air time`` (the paper ends at ``T_s + 2 T_f``, the bound's air time).
* integral terms advance once per stance of their group (speed), once per stride (height, at the
  first group's touch-down; pitch, at its lift-off); the speed integral integrates the error of the
  stride-averaged speed (distance between two touch-downs of the group over their time), so the mean
  speed, not only the flight speed, reaches ``v_d``; ``max_speed_integral`` (None in the paper) bounds
  the integral's share of the correction (anti-windup: a robot that cannot reach ``v_d`` does not put
  its feet ever further back).

Events: ``touchdown`` (the foot reaches the ground with the leg compressing), ``liftoff`` (axial
force back to zero, or the leg at its maximum length), ``bottom`` (deepest compression: leg length
rate crosses zero; it stamps the pitch used by the differential-thrust law and starts a
``decompression`` thrust). A harness without ``bottom`` events still works with
``thrust_phase = "stance"`` but then has no pitch extremes (the pitch at lift-off is used).

State machine: ``model.schedule`` is a cycle of :class:`~.params.Phase` (state 1..N, 0 = start). On an
event the machine moves to the next state in the cycle whose stance set equals the new contact set;
a contact set found nowhere in the cycle keeps the state and sets ``off_schedule`` (e.g. a bound's
double stance during the start). A gait's cycle is derived from its contact schedule
(:func:`ocp.gaits.phase_cycle`). Bound: 1 front stance, 2 flight (gathered), 3 hind stance, 4 flight
(extended). Gallop: 1 FR (leading), 2 FR + FL, 3 FL (following), 4 flight (gathered), 5 HL
(leading), 6 HL + HR, 7 HR (following), 8 flight (extended). ``ControlParams.arm_by_schedule``
(off in both presets) holds a swing leg retracted until the machine reaches the state before its
group's stance.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field

from .params import TemplateModel

TOUCHDOWN = "touchdown"
LIFTOFF = "liftoff"
#: a stance leg at its deepest compression (leg length rate crosses zero upwards)
BOTTOM = "bottom"


@dataclass(slots=True)
class LegMeasurement:
    """Measured state of one leg (length hip->foot, angle relative to the body, rates)."""

    contact: bool = False
    length_m: float = 0.0
    length_rate_m_s: float = 0.0
    angle_body_rad: float = 0.0
    angle_rate_rad_s: float = 0.0


@dataclass(slots=True)
class MeasuredState:
    """Measured body state (pitch about +y, nose down +) and per-leg measurements, ``model.legs`` order."""

    t: float
    x: float
    z: float
    pitch: float
    vx: float
    vz: float
    pitch_rate: float
    legs: list[LegMeasurement] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class PhaseEvent:
    """A touch-down or lift-off of leg ``leg`` (index into ``model.legs``) at time ``t``."""

    t: float
    leg: int
    kind: str


@dataclass(slots=True)
class LegCommand:
    """Command of one leg (see the module docstring for frames and signs)."""

    name: str
    stance: bool = False
    angle_body_rad: float = 0.0
    length_m: float = 0.0
    touchdown_angle_world_rad: float = 0.0
    thrust_n: float = 0.0
    axial_force_n: float = 0.0
    hip_torque_nm: float = 0.0
    expect_contact: bool = False


def _smooth(s: float) -> float:
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * (3.0 - 2.0 * s)


@dataclass
class _LegMem:
    contact: bool = False
    t_td: float = -math.inf
    t_lo: float = -math.inf
    a_keep: float = 0.0
    l_keep: float = 0.0
    air_last: float = 0.0
    armed: bool = True
    t_arm: float = -math.inf
    bottomed: bool = False
    #: the stance spring's rest length: l0 until a touch-down sets min(l0, commanded length) (see
    #: ``_touchdown``)
    rest_m: float = math.nan


@dataclass
class _GroupMem:
    n_stance: int = 0
    t_td: float = 0.0
    ts: float = 0.2
    e_v_prev: float = 0.0
    sum_v: float = 0.0
    e_h_prev: float = 0.0
    sum_h: float = 0.0
    thrust_n: float = 0.0
    n_bottom: int = 0
    pitch_bottom_sum: float = 0.0
    pitch_ext: float | None = None
    sum_tau: float = 0.0
    x_td: float = math.nan
    v_avg: float = math.nan


@dataclass
class _Mem:
    legs: list[_LegMem]
    groups: list[_GroupMem]
    state: int = 0
    off_schedule: bool = False
    strides: int = 0
    airborne: bool = True
    t_flight0: float = 0.0
    tf_last: float = 0.0
    apex_run: float = 0.0
    apex_last: float = 0.0
    apex_sum: float = 0.0
    apex_n: int = 0
    dpitch: float = 0.0
    dpitch_prev: float = 0.0
    sum_pitch: float = 0.0
    fp_n: float = 0.0
    t_stride0: float = 0.0
    stride_period: float = 0.4


def memory_to_json(mem: _Mem) -> dict:
    """``mem`` (a :meth:`TemplateController.snapshot`) as plain JSON values: every field is a scalar
    (infinities and NaN written as JSON's ``Infinity``/``NaN``), so :func:`memory_from_json` returns
    it bit for bit."""
    return dataclasses.asdict(mem)


def memory_from_json(data: dict) -> _Mem:
    """The memory :func:`memory_to_json` wrote; KeyError/TypeError on another layout."""
    rest = {k: v for k, v in data.items() if k not in ("legs", "groups")}
    return _Mem(legs=[_LegMem(**leg) for leg in data["legs"]], groups=[_GroupMem(**g) for g in data["groups"]], **rest)


def _shift(mem: _Mem, dt: float) -> None:
    for lm in mem.legs:
        lm.t_td += dt
        lm.t_lo += dt
        lm.t_arm += dt
    for g in mem.groups:
        g.t_td += dt
    mem.t_flight0 += dt
    mem.t_stride0 += dt


class TemplateController:
    """Event-driven SLIP-family controller of ``model`` (see the module docstring)."""

    def __init__(self, model: TemplateModel, adapt: bool = True) -> None:
        self.model = model
        #: False freezes every stride-to-stride memory (integrals, T_s, air times, F_p): used by the
        #: periodic-orbit search so that the stride map is a function of the body state only
        self.adapt = adapt
        self._legs = model.legs
        names = [leg.name for leg in model.legs]
        self._index = {n: i for i, n in enumerate(names)}
        self._group_of = [0] * len(names)
        self._group_legs: list[list[int]] = []
        for gi, g in enumerate(model.groups):
            idx = [self._index[n] for n in g.legs]
            self._group_legs.append(idx)
            for i in idx:
                self._group_of[i] = gi
        self._schedule = [frozenset(self._index[n] for n in ph.stance) for ph in model.schedule]
        # a group's swing legs are armed (re-extend, may touch down) once the machine is in the state
        # before the group's first stance state of the cycle
        n_ph = len(self._schedule)
        self._arm_state = []
        self._first_phase = []
        for idx in self._group_legs:
            first = next(k for k, st in enumerate(self._schedule) if st & set(idx))
            self._first_phase.append(first)
            self._arm_state.append((first - 1) % n_ph + 1)
        self.commands = [LegCommand(name=n) for n in names]
        #: bumped whenever a held stance quantity (``thrust_n``, ``hip_torque_nm``) changes
        self.version = 0
        # constants of the hot loop
        ctl = model.control
        self._ctl = ctl
        self._inv2g = 1.0 / (2.0 * model.body.gravity_m_s2)
        gn = ctl.gains
        self._speed_gains = (gn.speed_kp, gn.speed_ki, gn.speed_kd)
        self._pitch_gains = (gn.pitch_kp, gn.pitch_ki, gn.pitch_kd)
        self._foot_offset = ctl.speed_law == "foot_offset"
        self._swing_speed = ctl.max_swing_foot_speed_m_s
        self._hip_torque = ctl.pitch_mode == "hip_torque"
        self._decompression = ctl.thrust_phase == "decompression"
        self._servo = not self._hip_torque and (ctl.hip_pitch_kp_nm_per_rad or ctl.hip_pitch_kd_nm_s_per_rad) != 0
        #: stance legs get a hip torque (the hip-torque law or the hip pitch servo)
        self._torque = self._hip_torque or self._servo
        self._lc = [
            (
                self._group_of[i],
                leg.splay_rad,
                leg.rest_length_m,
                leg.stiffness_n_per_m,
                leg.damping_n_s_per_m,
                leg.retraction_m,
            )
            for i, leg in enumerate(model.legs)
        ]
        self._gc = []
        for gi, idx in enumerate(self._group_legs):
            l0 = model.legs[idx[0]]
            self._gc.append((idx, l0.rest_length_m, l0.hip_x_m, l0.hip_z_m, len(idx), model.groups[gi].pitch_sign))
        self.speed_setpoint_m_s = 0.0
        self.mem = self._fresh()

    # ------------------------------------------------------------------ memory
    def _fresh(self) -> _Mem:
        m = self.model.body.mass_kg
        groups = []
        for idx in self._group_legs:
            k = sum(self._legs[i].stiffness_n_per_m for i in idx)
            groups.append(_GroupMem(ts=math.pi * math.sqrt(m / k)))
        legs = [
            _LegMem(air_last=2.5 * groups[self._group_of[i]].ts, rest_m=leg.rest_length_m)
            for i, leg in enumerate(self._legs)
        ]
        for g in groups:
            g.thrust_n = self.model.control.gains.thrust_ff_n
        return _Mem(legs=legs, groups=groups)

    def snapshot(self, t_ref: float = 0.0) -> _Mem:
        """A deep copy of the controller memory with its times shifted by ``-t_ref``."""
        mem = copy.deepcopy(self.mem)
        _shift(mem, -t_ref)
        return mem

    def restore(self, mem: _Mem, t_ref: float = 0.0) -> None:
        """Restore a :meth:`snapshot` (times shifted by ``+t_ref``)."""
        self.mem = copy.deepcopy(mem)
        _shift(self.mem, t_ref)

    @property
    def state(self) -> int:
        """State-machine state: 0 = start, k = ``model.schedule[k-1]``."""
        return self.mem.state

    @property
    def strides(self) -> int:
        return self.mem.strides

    @property
    def off_schedule(self) -> bool:
        return self.mem.off_schedule

    def reset(self, meas: MeasuredState) -> None:
        """Start (state 0) from ``meas``; legs already in contact count as touched down now."""
        self.mem = self._fresh()
        mem = self.mem
        mem.t_flight0 = meas.t
        mem.apex_run = meas.z + max(meas.vz, 0.0) ** 2 / (2 * self.model.body.gravity_m_s2)
        mem.apex_last = mem.apex_run
        mem.t_stride0 = meas.t
        for i, lm in enumerate(meas.legs):
            if lm.contact:
                self._touchdown(i, meas.t, meas)

    # ------------------------------------------------------------------ events
    def _contact_set(self) -> frozenset[int]:
        return frozenset(i for i, lm in enumerate(self.mem.legs) if lm.contact)

    def _advance_state(self) -> None:
        mem = self.mem
        cs = self._contact_set()
        n = len(self._schedule)
        start = mem.state  # state k is schedule[k-1]; search from the next one
        for step in range(1, n + 1):
            k = (start - 1 + step) % n if start > 0 else step - 1
            if self._schedule[k] == cs:
                mem.state = k + 1
                mem.off_schedule = False
                return
        mem.off_schedule = True

    def _touchdown(self, i: int, t: float, meas: MeasuredState) -> None:
        mem = self.mem
        lm = mem.legs[i]
        if lm.contact:
            return
        lm.contact = True
        lm.bottomed = meas.legs[i].length_rate_m_s >= 0.0  # touching down while extending
        # the template leg touches down at its commanded swing length; shorter than the rest length
        # (not yet re-extended), that length is its spring's rest length for the stance, as in the
        # template engine: a spring pre-loaded at touch-down would give the stance free energy. A leg
        # that never lifted off has had no swing command: it lands at l0
        l0 = self._lc[i][2]
        lm.rest_m = l0 if lm.t_lo == -math.inf else min(l0, self.commands[i].length_m)
        if self.adapt and math.isfinite(lm.t_lo):
            lm.air_last = t - lm.t_lo
        lm.t_td = t
        if mem.airborne:
            self._flight_ends(t)
        gi = self._group_of[i]
        g = mem.groups[gi]
        g.n_stance += 1
        if g.n_stance == 1:  # the group touches down
            if self.adapt and math.isfinite(g.x_td) and t > g.t_td:
                g.v_avg = (meas.x - g.x_td) / (t - g.t_td)  # stride-averaged speed
            g.x_td = meas.x
            g.t_td = t
            g.n_bottom = 0
            g.pitch_bottom_sum = 0.0
            if gi == 0:  # a stride starts
                self._stride_starts(g, t)

    def _flight_ends(self, t: float) -> None:
        """The first touch-down after a flight: its time and predicted apex enter the memory."""
        mem = self.mem
        mem.airborne = False
        if self.adapt:
            mem.tf_last = t - mem.t_flight0
        mem.apex_last = mem.apex_run
        mem.apex_sum += mem.apex_run
        mem.apex_n += 1

    def _stride_starts(self, g: _GroupMem, t: float) -> None:
        """The first group touches down: the height law sets one thrust for every group."""
        mem = self.mem
        thrust = self._height_thrust(g)
        for gr in mem.groups:
            gr.thrust_n = thrust
        if self.adapt and mem.strides > 0:
            mem.stride_period = t - mem.t_stride0
        mem.t_stride0 = t
        mem.strides += 1

    def _height_thrust(self, g: _GroupMem) -> float:
        """The height law (the paper's ``F_thrust``): PID on the mean apex of the stride's flights,
        clipped to ``[min_thrust_n, max_thrust_n]``; its memory is the first group's ``g``."""
        mem = self.mem
        ctl = self._ctl
        gains = ctl.gains
        apex = mem.apex_sum / mem.apex_n if mem.apex_n else mem.apex_last
        mem.apex_sum = 0.0
        mem.apex_n = 0
        e_h = ctl.apex_height_m - apex
        if self.adapt:
            g.sum_h += e_h
        thrust = (
            gains.thrust_ff_n
            + gains.height_kp_n_per_m * e_h
            + gains.height_ki_n_per_m * g.sum_h
            + gains.height_kd * (e_h - g.e_h_prev)
        )
        g.e_h_prev = e_h
        return min(max(thrust, ctl.min_thrust_n), ctl.max_thrust_n)

    def _liftoff(self, i: int, t: float, meas: MeasuredState) -> None:
        mem = self.mem
        lm = mem.legs[i]
        if not lm.contact:
            return
        lm.contact = False
        lm.t_lo = t
        lm.armed = not self._ctl.arm_by_schedule
        lm.a_keep = meas.legs[i].angle_body_rad
        lm.l_keep = meas.legs[i].length_m
        gi = self._group_of[i]
        g = mem.groups[gi]
        g.n_stance = max(0, g.n_stance - 1)
        if g.n_stance == 0:  # the group lifts off
            if self.adapt:
                self._stance_ends(g, t, meas)
            g.pitch_ext = g.pitch_bottom_sum / g.n_bottom if g.n_bottom else meas.pitch
            if self._ctl.pitch_mode == "differential_thrust" and self.adapt:
                self._differential_thrust_step(gi)
        if not any(leg.contact for leg in mem.legs):
            mem.airborne = True
            mem.t_flight0 = t
            # the ballistic apex predicted now (not -inf: a flight can end before the next tick
            # updates it, e.g. on the full robot, and -inf would poison the height integrator)
            mem.apex_run = meas.z + max(meas.vz, 0.0) ** 2 * self._inv2g

    def _stance_ends(self, g: _GroupMem, t: float, meas: MeasuredState) -> None:
        """A group's stance ends: its stance time, the speed law's integral (of the stride-averaged
        speed's error, bounded by ``max_speed_integral``) and the hip-torque pitch integral advance."""
        ctl = self._ctl
        g.ts = max(t - g.t_td, 0.02)
        e_v = (g.v_avg if math.isfinite(g.v_avg) else meas.vx) - self.speed_setpoint_m_s
        g.sum_v += e_v
        ki, cap = ctl.gains.speed_ki, ctl.max_speed_integral
        if cap is not None and ki > 0.0:
            g.sum_v = min(max(g.sum_v, -cap / ki), cap / ki)
        g.e_v_prev = e_v
        tau_err = meas.pitch - ctl.pitch_setpoint_rad
        g.sum_tau += tau_err

    def _differential_thrust_step(self, gi: int) -> None:
        """The differential-thrust pitch law, once every group has a pitch extreme: ``dpitch`` from the
        groups' mean pitch at their deepest compressions, ``F_p = kp dpitch + ki sum`` (the integral
        advances at the first group's lift-off)."""
        mem = self.mem
        ctl = self._ctl
        ext = [gr.pitch_ext for gr in mem.groups if gr.pitch_ext is not None]
        if len(ext) == len(mem.groups):
            mem.dpitch_prev = mem.dpitch
            mem.dpitch = sum(ext) / len(ext) - ctl.pitch_setpoint_rad
            if gi == 0:
                mem.sum_pitch += mem.dpitch
            mem.fp_n = ctl.gains.pitch_kp * mem.dpitch + ctl.gains.pitch_ki * mem.sum_pitch

    def _bottom(self, i: int, meas: MeasuredState) -> None:
        lm = self.mem.legs[i]
        if lm.contact and not lm.bottomed:
            lm.bottomed = True
            g = self.mem.groups[self._group_of[i]]
            g.n_bottom += 1
            g.pitch_bottom_sum += meas.pitch

    def _on_event(self, ev: PhaseEvent, meas: MeasuredState) -> None:
        """One phase event: the leg's and group's memory, then (touch-down, lift-off) the state machine."""
        if ev.kind == TOUCHDOWN:
            self._touchdown(ev.leg, ev.t, meas)
        elif ev.kind == LIFTOFF:
            self._liftoff(ev.leg, ev.t, meas)
        else:
            self._bottom(ev.leg, meas)
            return
        self._advance_state()
        self._arm(ev.t)

    def _arm(self, t: float) -> None:
        """Arm the swing legs of the groups whose stance comes next in the cycle (``arm_by_schedule``)."""
        mem = self.mem
        for gi, idx in enumerate(self._group_legs):
            if mem.state == self._arm_state[gi]:
                for i in idx:
                    lmi = mem.legs[i]
                    if not lmi.contact and not lmi.armed:
                        lmi.armed = True
                        lmi.t_arm = t

    # ------------------------------------------------------------------ update
    def update(self, meas: MeasuredState, events=(), speed_setpoint_m_s: float | None = None) -> list[LegCommand]:
        """Process ``events`` (in time order), then return the leg commands at ``meas``.

        The steps: each phase event (:meth:`_on_event`: the leg's and group's memory, the height law
        at a stride's start, the speed and pitch integrals at a group's lift-off, the state machine);
        in flight the height law's apex prediction ``z + max(vz, 0)^2 / 2g``; per group the speed law's
        touch-down angle (:meth:`_touchdown_angle`), the pitch law's hip torque (:meth:`_pitch_torque`)
        and each leg's thrust share (the height thrust and the differential-thrust pitch share); per
        leg its command (:meth:`_stance_command`, :meth:`_swing_command`)."""
        if speed_setpoint_m_s is not None:
            self.speed_setpoint_m_s = speed_setpoint_m_s
        for ev in events:
            self._on_event(ev, meas)
        mem = self.mem
        if mem.airborne:  # the height law's apex: the highest ballistic apex predicted in this flight
            vz = meas.vz
            cand = meas.z + (vz * vz * self._inv2g if vz > 0.0 else 0.0)
            if cand > mem.apex_run:
                mem.apex_run = cand
        e_v = meas.vx - self.speed_setpoint_m_s
        cmds = self.commands
        mlegs = mem.legs
        mmeas = meas.legs
        for g, (idx, l0g, hbx, hbz, n_g, psign) in zip(mem.groups, self._gc, strict=True):
            n_st = g.n_stance
            phi = self._touchdown_angle(g, l0g, hbx, hbz, meas, e_v) if n_st < n_g else 0.0
            tau = self._pitch_torque(g, n_st, meas) if n_st > 0 and self._torque else 0.0
            # differential thrust: F_p added to front legs, taken from hind legs; its kd on the pitch rate
            share = (g.thrust_n + psign * mem.fp_n) / n_g
            damp = psign * self._pitch_gains[2] * meas.pitch_rate / n_g if psign else 0.0
            for i in idx:
                c = cmds[i]
                lm = mlegs[i]
                c.touchdown_angle_world_rad = phi_i = phi + self._lc[i][1]
                if lm.contact:
                    self._stance_command(i, c, lm, mmeas[i], share, damp, tau)
                else:
                    self._swing_command(i, c, lm, g, phi_i + meas.pitch, meas.t)
        return cmds

    def _touchdown_angle(
        self, g: _GroupMem, l0g: float, hbx: float, hbz: float, meas: MeasuredState, e_v: float
    ) -> float:
        """The speed law: the group's world touch-down angle from the speed error ``e_v``, the
        ``foot_offset`` or the ``neutral_angle`` law, clipped to ``max_touchdown_angle_rad``."""
        kp_v, ki_v, kd_v = self._speed_gains
        vx = meas.vx
        corr = kp_v * e_v + ki_v * g.sum_v + kd_v * (e_v - g.e_v_prev)
        if self._foot_offset:
            d = (vx * g.ts * 0.5 + corr) / l0g
            d = -0.999 if d < -0.999 else (0.999 if d > 0.999 else d)
            phi = math.asin(d)
        else:
            pitch = meas.pitch
            zr = meas.z - hbx * math.sin(pitch) + hbz * math.cos(pitch)
            phi = math.atan2(vx * g.ts * 0.5, zr if zr > 0.05 else 0.05) + corr
        max_phi = self._ctl.max_touchdown_angle_rad
        if phi > max_phi:
            return max_phi
        if phi < -max_phi:
            return -max_phi
        return phi

    def _pitch_torque(self, g: _GroupMem, n_st: int, meas: MeasuredState) -> float:
        """The hip-torque pitch law (SLIP, D-SLIP; D-SLIP only with ``torque_min_stance_legs`` down),
        or the hip pitch servo of the differential-thrust templates, shared by the stance legs."""
        ctl = self._ctl
        if self._hip_torque and n_st >= ctl.torque_min_stance_legs:
            kp_p, ki_p, kd_p = self._pitch_gains
            return (kp_p * (meas.pitch - ctl.pitch_setpoint_rad) + kd_p * meas.pitch_rate + ki_p * g.sum_tau) / n_st
        if self._servo:
            n_all = 0
            for lmi in self.mem.legs:
                if lmi.contact:
                    n_all += 1
            return (
                ctl.hip_pitch_kp_nm_per_rad * (meas.pitch - ctl.pitch_setpoint_rad)
                + ctl.hip_pitch_kd_nm_s_per_rad * meas.pitch_rate
            ) / n_all
        return 0.0

    def _stance_command(
        self, i: int, c: LegCommand, lm: _LegMem, ms: LegMeasurement, share: float, damp: float, tau: float
    ) -> None:
        """A stance leg: its measured pose, the group's thrust share (from the deepest compression on
        with ``decompression``) plus the pitch damping, the hip torque, the total axial force."""
        _, _, _, k, cdamp, _ = self._lc[i]
        c.stance = True
        c.expect_contact = True
        c.angle_body_rad = ms.angle_body_rad
        c.length_m = ms.length_m
        thr = (share if (lm.bottomed or not self._decompression) else 0.0) + damp
        if thr != c.thrust_n or tau != c.hip_torque_nm:
            c.thrust_n = thr
            c.hip_torque_nm = tau
            self.version += 1
        c.axial_force_n = k * (lm.rest_m - ms.length_m) - cdamp * ms.length_rate_m_s + thr

    def _swing_command(self, i: int, c: LegCommand, lm: _LegMem, g: _GroupMem, a_td: float, t: float) -> None:
        """A swing leg: no force; its pose follows the swing trajectory to the body-relative touch-down
        angle ``a_td`` (a leg that never lifted off holds the touch-down pose).

        Angle: ``a_keep + (a_td - a_keep)(3 s^2 - 2 s^3)``, ``s = T_tr / T_sw``, ``T_sw = min(T_s,
        swing_fraction * air)``, lengthened (up to that bound) to keep the peak foot speed under
        ``max_swing_foot_speed_m_s``. Length: retract by ``Delta l`` over the first ``T_f``, hold,
        re-extend over ``T_f`` ending at ``extend_fraction * air`` (at once when armed by another
        group's event); ``expect_contact`` once re-extending."""
        c.stance = False
        if c.thrust_n != 0.0 or c.hip_torque_nm != 0.0:
            c.thrust_n = 0.0
            c.hip_torque_nm = 0.0
            self.version += 1
        c.axial_force_n = 0.0
        _, _, l0, _, _, dl = self._lc[i]
        t_lo = lm.t_lo
        if t_lo == -math.inf:  # never lifted off: hold the touch-down pose
            c.angle_body_rad = a_td
            c.length_m = l0
            c.expect_contact = True
            return
        ctl = self._ctl
        ttr = t - t_lo
        air = lm.air_last
        # angle
        tsw_max = ctl.swing_fraction * air
        tsw = g.ts if g.ts < tsw_max else tsw_max
        if self._swing_speed is not None:
            t_speed = 1.5 * abs(a_td - lm.a_keep) * l0 / self._swing_speed
            if t_speed > tsw:
                tsw = t_speed if t_speed < tsw_max else tsw_max
        s = ttr / tsw
        c.angle_body_rad = a_td if s >= 1.0 else lm.a_keep + (a_td - lm.a_keep) * (s * s * (3.0 - 2.0 * s))
        # length
        tr = self.mem.tf_last
        if tr < 0.15 * air:
            tr = 0.15 * air
        elif tr > 0.35 * air:
            tr = 0.35 * air
        t_ext = ctl.extend_fraction * air - tr  # extension starts (time since lift-off) ...
        if lm.armed:
            if lm.t_arm > t_lo:  # armed by another group's event: extend now
                t_ext = lm.t_arm - t_lo
            c.expect_contact = ttr >= t_ext
        else:
            t_ext = math.inf
            c.expect_contact = False
        if ttr < tr and ttr < t_ext:
            c.length_m = lm.l_keep + (l0 - dl - lm.l_keep) * _smooth(ttr / tr)
        elif ttr < t_ext:
            c.length_m = l0 - dl
        elif ttr < t_ext + tr:
            c.length_m = l0 - dl + dl * _smooth((ttr - t_ext) / tr)
        else:
            c.length_m = l0
