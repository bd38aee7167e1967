"""Gait mode's MPC horizon (:meth:`wbc.sources.gait.GaitMode.horizon`) in one generated call.

The readable horizon is some 350 small numpy calls a plan (the heading path, the rotations, the
unwrapping, the rotated footholds and forces), none of them large: 0.5-0.8 ms of call overhead. Its
smooth part -- from the gait's samples at the steps' ends and midpoints, the heading frame, the
steering command and the measured trunk to the CoM, Euler angles, velocities, the landing points and
the rotated forces -- is the same formulas written once more for CasADi here, generated, compiled and
cached like the MPC's linearisation (:func:`wbc.compiled_terms.cached_function`), and called through
fixed buffers. The readable :meth:`GaitMode.horizon_readable` is the reference; ``tests/test_mpc.py``
checks that the two agree.

A second function (``on_ground``, :class:`GeneratedPlan`) is the whole contact plan the MPC gets
through the ground wrapper in the same call: the above, then the stance along the clock, the steered
touch-downs, the footholds and the stance feet's nominal forces, then the trunk's trajectory and the
stances to come on the estimated ground plane (:meth:`GaitMode.horizon_on_ground`; the readable chain
is :meth:`wbc.sources.ground_relative.GroundRelative.horizon_readable` over
:meth:`GaitMode.horizon_readable`). In the closed loop it took the plan to 0.875x of its CPU time
(docs/mpc.md, "Plan time: session 9"). Its input rows (the gait's samples, the nominal forces held per
node interval on the stance along the clock) are one call of ``gait_rows.c`` (:meth:`GeneratedPlan.set_rows`;
the numpy :meth:`GeneratedPlan.set_rows_readable` is its reference, bit for bit): the contact plan's
call 0.43-0.52x of its CPU time in the loop (docs/mpc.md, "Plan time: session 13").

Inputs, one flat vector each: ``ends`` (N + 1 rows of the gait's ``trunk_p``, ``trunk_rotvec``,
``trunk_v``), ``mids`` (N rows of ``feet_rel``, ``forces``), ``params`` (:data:`PARAMS`). Output:
``com``, ``euler``, ``com_v``, ``omega`` (N + 1, 3 each), ``landing`` and ``forces`` (N, n_feet, 3).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import math
import sys
from pathlib import Path

import numpy as np

from ocp.templates.conventions import GRAVITY_M_S2

#: the scalars of one call, in order
PARAMS = (
    "t",
    "dt",
    "yaw",
    "origin_x",
    "origin_y",
    "origin_z",
    "yaw_rate",
    "lateral_speed",
    "start",
    "trunk_x",
    "trunk_y",
    "trunk_z",
    "measured_yaw",
    "offset_x",
    "offset_y",
    "offset_z",
    "speed_setpoint",
    "ramp",
)
#: columns of an end row and a mid row
END_WIDTH = 12
FUNCTION_NAME = "gait_horizon"


def _rot(ca, c, s, v):
    """``Rz v`` with its cosine and sine."""
    return ca.vertcat(c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def _bank(ca, c, s, v):
    """``Rx v`` with its cosine and sine (:func:`wbc.sources.heading.turn`'s roll)."""
    return ca.vertcat(v[0], c * v[1] - s * v[2], s * v[1] + c * v[2])


def _rotvec_matrix(ca, r):
    """:func:`wbc.mpc.model.rotation_from_rotvec` of one rotation vector."""
    a2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    a = ca.sqrt(a2)
    small = a < 1e-4
    safe = ca.if_else(small, 1.0, a)
    sinc = ca.if_else(small, 1.0 - a2 / 6.0, ca.sin(safe) / safe)
    cosc = ca.if_else(small, 0.5 - a2 / 24.0, (1.0 - ca.cos(safe)) / (safe * safe))
    K = ca.vertcat(
        ca.horzcat(0, -r[2], r[1]),
        ca.horzcat(r[2], 0, -r[0]),
        ca.horzcat(-r[1], r[0], 0),
    )
    return ca.SX.eye(3) + sinc * K + cosc * ca.mtimes(K, K)


def _fraction(ca, P, time):
    """:meth:`wbc.sources.heading.Steering.fraction`: 0 before the start, then rising to 1 over the ramp
    (a step without one)."""
    start, ramp = P["start"], P["ramp"]
    ramped = ca.fmin(ca.fmax((time - start) / ca.if_else(ramp > 0.0, ramp, 1.0), 0.0), 1.0)
    return ca.if_else(ramp > 0.0, ramped, ca.if_else(time >= start, 1.0, 0.0))


def build(steps: int, n_feet: int, on_ground: bool = False):
    """The generated function of a horizon of ``steps`` steps and ``n_feet`` feet; ``on_ground``: the
    whole contact plan on the estimated ground in the same call (:func:`_on_ground`, a fourth input
    :data:`PLAN_PARAMS`)."""
    import casadi as ca

    N, nf = steps, n_feet
    if on_ground:  # one input of the samples' rows: the ends' (N + 1) and then the midpoints' (N)
        width = END_WIDTH + 6 * nf
        rows = ca.SX.sym("rows", (2 * N + 1) * width)
        ends = ca.vertcat(*[rows[j * width : j * width + END_WIDTH] for j in range(N + 1)])
        mids = ca.vertcat(*[rows[j * width + END_WIDTH : (j + 1) * width] for j in range(N + 1, 2 * N + 1)])
    else:
        ends = ca.SX.sym("ends", (N + 1) * END_WIDTH)
        mids = ca.SX.sym("mids", N * nf * 6)
    par = ca.SX.sym("params", len(PARAMS))
    P = {name: par[i] for i, name in enumerate(PARAMS)}
    t, dt, W, VY = P["t"], P["dt"], P["yaw_rate"], P["lateral_speed"]
    E = [ends[k * END_WIDTH : (k + 1) * END_WIDTH] for k in range(N + 1)]
    trunk_p = [e[0:3] for e in E]
    rotvec = [e[3:6] for e in E]
    trunk_v = [e[6:12] for e in E]

    def rate(time):  # Steering.yaw_rate / lateral_speed
        return W * _fraction(ca, P, time)

    def lateral(time):
        return VY * _fraction(ca, P, time)

    ts = [t + k * dt for k in range(N + 1)]
    # predict_path: the heading frame over the horizon
    yaw = [P["yaw"]]
    for k in range(N):
        yaw.append(yaw[-1] + rate(ts[k] + 0.5 * dt) * dt)
    rates = [rate(time) for time in ts]
    origin = [ca.vertcat(P["origin_x"], P["origin_y"], P["origin_z"])]
    for k in range(N):
        fwd = 0.5 * (trunk_v[k][0] + trunk_v[k + 1][0])
        lat = lateral(ts[k] + 0.5 * dt)
        turn = yaw[k + 1] - yaw[k]
        x = turn / 2.0  # np.sinc(turn / 2 pi) = sin(turn / 2) / (turn / 2)
        chord = dt * ca.if_else(turn == 0, 1.0, ca.sin(x) / x)
        mid = yaw[k] + 0.5 * turn
        step = _rot(ca, ca.cos(mid), ca.sin(mid), ca.vertcat(fwd * chord, lat * chord, 0.0))
        origin.append(origin[-1] + step)
    origin = [ca.vertcat(o[0], o[1], 0.0) for o in origin]
    cos_psi = [ca.cos(p) for p in yaw]
    sin_psi = [ca.sin(p) for p in yaw]
    psi_mid = [0.5 * (yaw[k] + yaw[k + 1]) for k in range(N)]
    v_world, omega = [], []
    for k in range(N + 1):
        v = trunk_v[k]
        v_lin = ca.vertcat(v[0], v[1] + lateral(ts[k]), v[2])
        v_world.append(_rot(ca, cos_psi[k], sin_psi[k], v_lin))
        w = _rot(ca, cos_psi[k], sin_psi[k], v[3:6])
        omega.append(ca.vertcat(w[0], w[1], w[2] + rates[k]))
    carried = [ca.vertcat(P["trunk_x"], P["trunk_y"], P["trunk_z"])]
    travel = ca.SX.zeros(3)
    for k in range(N):
        travel = travel + 0.5 * (v_world[k] + v_world[k + 1]) * dt
        carried.append(carried[0] + travel)
    # :func:`wbc.sources.heading.bank_angle` of the speed set-point and each end's yaw rate
    bank = [-ca.atan(P["speed_setpoint"] * r / GRAVITY_M_S2) for r in rates]
    offset_b = ca.vertcat(P["offset_x"], P["offset_y"], P["offset_z"])
    com, com_v, euler_rows = [], [], []
    for k in range(N + 1):
        side = _rot(ca, cos_psi[k], sin_psi[k], ca.vertcat(0.0, trunk_p[k][1], 0.0))
        tp = origin[k] + side
        tp = ca.vertcat(tp[0], tp[1], trunk_p[k][2])
        Rz = ca.vertcat(
            ca.horzcat(cos_psi[k], -sin_psi[k], 0.0),
            ca.horzcat(sin_psi[k], cos_psi[k], 0.0),
            ca.horzcat(0.0, 0.0, 1.0),
        )
        # the banked heading frame of a turn (:func:`wbc.sources.heading.banked_matrix`)
        cb, sb = ca.cos(bank[k]), ca.sin(bank[k])
        Rx = ca.vertcat(ca.horzcat(1.0, 0.0, 0.0), ca.horzcat(0.0, cb, -sb), ca.horzcat(0.0, sb, cb))
        R = ca.mtimes(ca.mtimes(Rz, Rx), _rotvec_matrix(ca, rotvec[k]))
        off = ca.mtimes(R, offset_b)
        com.append(tp + off)
        com_v.append(v_world[k] + ca.cross(omega[k], off))
        euler_rows.append(
            (
                ca.atan2(R[2, 1], R[2, 2]),
                ca.asin(ca.fmin(ca.fmax(-R[2, 0], -1.0), 1.0)),
                ca.atan2(R[1, 0], R[0, 0]),
            )
        )
    # unwrap_near: np.unwrap of the yaws, then whole turns to within pi of the measured yaw
    two_pi = 2.0 * math.pi
    yaws = [e[2] for e in euler_rows]
    unwrapped = [yaws[0]]
    correction = 0.0
    for k in range(1, N + 1):
        d = yaws[k] - yaws[k - 1]
        dm = (d + math.pi) - two_pi * ca.floor((d + math.pi) / two_pi) - math.pi
        dm = ca.if_else(ca.logic_and(dm == -math.pi, d > 0), math.pi, dm)
        correction = correction + ca.if_else(ca.fabs(d) < math.pi, 0.0, dm - d)
        unwrapped.append(yaws[k] + correction)
    turns = ca.floor((P["measured_yaw"] - unwrapped[0]) / two_pi + 0.5)
    euler = [ca.vertcat(e[0], e[1], u + two_pi * turns) for e, u in zip(euler_rows, unwrapped, strict=True)]
    landing, forces = [], []
    for k in range(N):
        c, s = ca.cos(psi_mid[k]), ca.sin(psi_mid[k])
        b = 0.5 * (bank[k] + bank[k + 1])
        cb, sb = ca.cos(b), ca.sin(b)
        row = mids[k * nf * 6 : (k + 1) * nf * 6]
        for i in range(nf):
            landing.append(carried[k] + _rot(ca, c, s, _bank(ca, cb, sb, row[3 * i : 3 * i + 3])))
        for i in range(nf):
            forces.append(_rot(ca, c, s, _bank(ca, cb, sb, row[3 * (nf + i) : 3 * (nf + i) + 3])))
    if not on_ground:
        out = ca.vertcat(*com, *euler, *com_v, *omega, *landing, *forces)
        return ca.Function(FUNCTION_NAME, [ends, mids, par], [out], {"cse": True})
    plan = ca.SX.sym("plan", plan_width(nf))
    out = _on_ground(ca, N, nf, P, plan, ts, com, euler, com_v, omega, landing, forces)
    return ca.Function(PLAN_FUNCTION_NAME, [rows, par, plan], [ca.vertcat(*out)], {"cse": True})


#: the scalars that open the on-ground call's ``plan`` input; then per foot its schedule's touch-down
#: phase and duty, the measured contact (1/0), its planned stance (s), and per foot (x, y, z) its
#: ground point now and this tick's reference force
PLAN_PARAMS = ("phase", "period", "plane_height", "plane_slope_x", "plane_slope_y")
PLAN_FUNCTION_NAME = "gait_plan"


def plan_width(n_feet: int) -> int:
    """Entries of the on-ground call's ``plan`` input."""
    return len(PLAN_PARAMS) + 4 * n_feet + 6 * n_feet


def _on_ground(ca, N, nf, P, plan, ts, com, euler, com_v, omega, landing, forces):
    """The rest of the contact plan in the generated call, the same formulas as the readable path's:
    the stance along the clock (:func:`wbc.sources.lookahead.stance_along`), the steered touch-downs
    (:meth:`GaitMode._steered_landing`), the footholds (:func:`~wbc.sources.lookahead.footholds_along`)
    and the nominal forces of the stance feet, then the ground wrapper's
    (:meth:`wbc.sources.ground_relative.GroundRelative.horizon`): the trunk's trajectory on the
    plane and the stances to come on it (:func:`~wbc.sources.ground_relative.on_ground_footholds`).
    Rows: com, euler, com_v, omega (N + 1, 3), footholds, forces (N, n_feet, 3), stance (N, n_feet; 1/0)."""
    n0 = len(PLAN_PARAMS)
    phase, period, h, sx, sy = (plan[i] for i in range(n0))
    touchdown, duty, contact, stance_s = (plan[n0 + j * nf : n0 + (j + 1) * nf] for j in range(4))
    base = n0 + 4 * nf
    points = [plan[base + 3 * i : base + 3 * i + 3] for i in range(nf)]
    ref_forces = [plan[base + 3 * (nf + i) : base + 3 * (nf + i) + 3] for i in range(nf)]
    dt, W = P["dt"], P["yaw_rate"]
    stance = [[contact[i] for i in range(nf)]]
    for k in range(1, N):
        mid = phase + ((k + 0.5) * dt) / period
        rel = [mid - touchdown[i] for i in range(nf)]
        stance.append([ca.if_else(r - ca.floor(r) < duty[i], 1.0, 0.0) for r, i in zip(rel, range(nf), strict=True)])
    footholds, nominal = [], []
    for k in range(N):
        rate = W * _fraction(ca, P, ts[0] + (k + 0.5) * dt)
        for i in range(nf):
            pivot = com[k]
            d = landing[k * nf + i] - pivot
            a = rate * 0.5 * stance_s[i]
            steered = pivot + _rot(ca, ca.cos(a), ca.sin(a), d)
            land = ca.if_else(W == 0, landing[k * nf + i], steered)
            on = stance[k][i] > 0.5
            current = contact[i] > 0.5  # still in the stance it stands in now
            for j in range(1, k + 1):
                current = ca.logic_and(current, stance[j][i] > 0.5)
            if k == 0:
                new = ca.logic_not(current)
                last = ca.SX.zeros(3)
            else:
                new = stance[k - 1][i] < 0.5
                last = footholds[(k - 1) * nf + i]
            xy = ca.if_else(current, points[i], ca.if_else(new, land, last))
            z = ca.if_else(current, points[i][2], (h + sx * xy[0]) + sy * xy[1])
            footholds.append(ca.if_else(on, ca.vertcat(xy[0], xy[1], z), ca.SX.zeros(3)))
            f = ref_forces[i] if k == 0 else forces[k * nf + i]
            nominal.append(ca.if_else(on, f, ca.SX.zeros(3)))
    ground_com = [ca.vertcat(c[0], c[1], c[2] + ((h + sx * c[0]) + sy * c[1])) for c in com]
    ground_v = [ca.vertcat(v[0], v[1], v[2] + (sx * v[0] + sy * v[1])) for v in com_v]
    ground_euler = [ca.vertcat(e[0], e[1] + -ca.atan(sx * ca.cos(e[2]) + sy * ca.sin(e[2])), e[2]) for e in euler]
    flags = [s for row in stance for s in row]
    return [*ground_com, *ground_euler, *ground_v, *omega, *footholds, *nominal, *flags]


class GeneratedHorizon:
    """The generated function of one horizon size, called through fixed buffers."""

    def __init__(self, steps: int, n_feet: int, compiled: bool = True) -> None:
        from robots.files import source_digest
        from wbc.compiled_terms import cached_function, host_isa

        self.steps, self.n_feet = steps, n_feet
        h = hashlib.sha256(source_digest(sys.modules[__name__]))
        h.update(f"{host_isa()}|{steps}|{n_feet}".encode())
        fn = cached_function(h.hexdigest()[:24], "mpc", FUNCTION_NAME, lambda: build(steps, n_feet), compiled)
        N, nf = steps, n_feet
        self.ends = np.zeros((N + 1, END_WIDTH))
        self.mids = np.zeros((N, 2, nf, 3))  # feet_rel, forces
        self.params = np.zeros(len(PARAMS))
        self.out = np.zeros(4 * (N + 1) * 3 + 2 * N * nf * 3)
        self._buffer, self._eval = fn.buffer()
        for i, arr in enumerate((self.ends, self.mids, self.params)):
            self._buffer.set_arg(i, memoryview(arr))
        self._buffer.set_res(0, memoryview(self.out))

    def __call__(self) -> tuple[np.ndarray, ...]:
        """(com, euler, com_v, omega, landing, forces) of the inputs set in :attr:`ends`,
        :attr:`mids`, :attr:`params` (fresh arrays)."""
        self._eval()
        N, nf = self.steps, self.n_feet
        out = self.out.copy()
        a = 4 * (N + 1) * 3
        com, euler, com_v, omega = out[:a].reshape(4, N + 1, 3)
        landing, forces = out[a:].reshape(2, N, nf, 3)
        return com, euler, com_v, omega, landing, forces


@functools.lru_cache(maxsize=8)
def generated(steps: int, n_feet: int, compiled: bool = True) -> GeneratedHorizon:
    """The generated horizon of ``steps`` steps and ``n_feet`` feet (once per process)."""
    return GeneratedHorizon(steps, n_feet, compiled)


class GeneratedPlan:
    """The on-ground generated call (:func:`build` with ``on_ground``) of one horizon size, called
    through fixed buffers: :attr:`rows` (the gait's samples at the steps' ends and then midpoints,
    :func:`interpolate_into`), :attr:`params` as :class:`GeneratedHorizon`'s, :attr:`plan`
    (:data:`PLAN_PARAMS`, then the per-foot rows: set through :attr:`feet` and :attr:`feet_xyz`)."""

    def __init__(self, steps: int, n_feet: int, compiled: bool = True) -> None:
        from robots.files import source_digest
        from wbc.compiled_terms import cached_function, host_isa

        self.steps, self.n_feet = steps, n_feet
        h = hashlib.sha256(source_digest(sys.modules[__name__]))
        h.update(f"{host_isa()}|{steps}|{n_feet}|on_ground".encode())
        name = PLAN_FUNCTION_NAME
        fn = cached_function(h.hexdigest()[:24], "mpc", name, lambda: build(steps, n_feet, True), compiled)
        N, nf = steps, n_feet
        self.rows = np.zeros((2 * N + 1, END_WIDTH + 6 * nf))
        self.params = np.zeros(len(PARAMS))
        self.plan = np.zeros(plan_width(nf))
        #: the table whose schedule :attr:`feet` holds
        self.table = None
        n0 = len(PLAN_PARAMS)
        #: views of :attr:`plan`: (4, n_feet) touch-down phase, duty, contact, stance (s); (2, n_feet, 3)
        #: the ground points now and the reference forces
        self.feet = self.plan[n0 : n0 + 4 * nf].reshape(4, nf)
        self.feet_xyz = self.plan[n0 + 4 * nf :].reshape(2, nf, 3)
        self.out = np.zeros(4 * (N + 1) * 3 + 2 * N * nf * 3 + N * nf)
        self._buffer, self._eval = fn.buffer()
        for i, arr in enumerate((self.rows, self.params, self.plan)):
            self._buffer.set_arg(i, memoryview(arr))
        self._buffer.set_res(0, memoryview(self.out))
        #: ``gait_rows.c``'s arguments for the last pair of tables (:meth:`set_rows`)
        self._rows_call: tuple | None = None

    def set_rows(self, lo, hi, w: float) -> None:
        """:attr:`rows` from the gait tables ``lo`` and ``hi`` blended by ``w`` at the steps' ends and
        midpoints, the midpoints' forces held per node interval on the stance along the clock of the
        schedule in :attr:`feet` (:meth:`set_rows_readable`'s numbers, in one call of ``gait_rows.c``;
        :attr:`params` and :attr:`plan` set first). Without a C compiler, :meth:`set_rows_readable`."""
        lib = rows_library()
        if lib is None:
            self.set_rows_readable(lo, hi, w)
            return
        hit = self._rows_call
        if hit is None or hit[0] is not lo or hit[1] is not hi:
            P_lo, P_hi = _columns(lo), _columns(hi)
            codes_lo, codes_hi = (np.ascontiguousarray(t._contact_codes, dtype=np.int64) for t in (lo, hi))
            single = hi is lo
            args = [
                self.steps,
                self.n_feet,
                self.rows.shape[1],
                self.params.ctypes.data,
                self.plan.ctypes.data,
                len(PLAN_PARAMS),
                0.0,
                lo.N,
                P_lo.ctypes.data,
                codes_lo.ctypes.data,
                hi.N,
                None if single else P_hi.ctypes.data,
                codes_hi.ctypes.data,
                self.rows.ctypes.data,
            ]
            hit = self._rows_call = (lo, hi, args, (P_lo, P_hi, codes_lo, codes_hi))
        args = hit[2]
        args[6] = w
        lib.gait_rows(*args)

    def set_rows_readable(self, lo, hi, w: float) -> None:
        """:meth:`set_rows` in numpy (the reference): :func:`interpolate_into`, then
        :meth:`wbc.sources.gait.GaitTable.stance_along` of the played schedule and the tables'
        :meth:`~wbc.sources.gait.GaitTable.held_forces` blended (:meth:`GaitMode._held_forces`)."""
        from wbc.sources.gait import _ENDS_AND_MIDS, GaitMode
        from wbc.sources.lookahead import stance_along

        N, nf = self.steps, self.n_feet
        dt, (phase, T) = self.params[1], self.plan[:2]
        phase, T, dt = float(phase), float(T), float(dt)
        phases = phase + _ENDS_AND_MIDS[N] * (dt / T)
        interpolate_into(self.rows, lo, hi, w, phases)
        touchdown, duty, contact = self.feet[0], self.feet[1], self.feet[2] > 0.5
        stance = stance_along(touchdown, duty, phase, T, dt, N, contact)
        held = GaitMode._held_forces(lo, hi, w, phases[N + 1 :], stance)
        self.rows[N + 1 :, END_WIDTH + 3 * nf :] = held.reshape(N, 3 * nf)

    def __call__(self) -> tuple[np.ndarray, ...]:
        """(stance, footholds, com, euler, com_v, omega, forces): :class:`wbc.sources.predictive.Horizon`'s
        fields (fresh arrays)."""
        self._eval()
        N, nf = self.steps, self.n_feet
        out = self.out.copy()
        a, b = 4 * (N + 1) * 3, 2 * N * nf * 3
        com, euler, com_v, omega = out[:a].reshape(4, N + 1, 3)
        footholds, forces = out[a : a + b].reshape(2, N, nf, 3)
        return out[a + b :].reshape(N, nf) > 0.5, footholds, com, euler, com_v, omega, forces


@functools.lru_cache(maxsize=8)
def generated_plan(steps: int, n_feet: int, compiled: bool = True) -> GeneratedPlan:
    """The on-ground generated call of ``steps`` steps and ``n_feet`` feet (once per process)."""
    return GeneratedPlan(steps, n_feet, compiled)


ROWS_SOURCE = Path(__file__).with_name("gait_rows.c")
_ROWS_LIB: list = []  # the loaded library (or None), once per process


def _declare_rows(lib) -> None:
    i, p, d = ctypes.c_int, ctypes.c_void_p, ctypes.c_double
    lib.gait_rows.argtypes = [i, i, i, p, p, i, d, i, p, p, i, p, p, p]
    lib.gait_rows.restype = None


def rows_library() -> ctypes.PyDLL | None:
    """The compiled ``gait_rows.c`` (:func:`wbc.mpc.condensed.compiled_library`), once per process;
    None when that is not possible (:meth:`GeneratedPlan.set_rows_readable` is used)."""
    if not _ROWS_LIB:
        from wbc.mpc.condensed import compiled_library

        _ROWS_LIB.append(compiled_library(ROWS_SOURCE, "the gait's compiled horizon rows", _declare_rows))
    return _ROWS_LIB[0]


_COLUMNS: dict[int, tuple] = {}


def _columns(table) -> np.ndarray:
    """The table's packed rows (:class:`wbc.sources.gait.GaitTable`) of what an end row and then a
    mid row hold, side by side (once per table)."""
    key = id(table)
    hit = _COLUMNS.get(key)
    if hit is None or hit[0] is not table:
        where = {name: sl for name, sl, _ in table._fields}
        names = ("trunk_p", "trunk_rotvec", "trunk_v", "feet_rel", "forces")
        cols = np.concatenate([np.arange(where[n].start, where[n].stop) for n in names])
        # row-major (an index array on the second axis gives a column-major copy)
        hit = _COLUMNS[key] = (table, np.ascontiguousarray(table._packed[:, cols]))
    return hit[1]


def _interpolate(table, phases: np.ndarray) -> np.ndarray:
    """:meth:`GaitTable.sample_many`'s interpolation of the table's :func:`_columns` at ``phases``."""
    P = _columns(table)
    s = (np.clip(phases, 0.0, 1.0) if table.once else phases % 1.0) * table.N
    k = np.minimum(s.astype(int), table.N - 1)
    w = (s - k)[:, None]
    return P[k] * (1.0 - w) + P[k + 1] * w


def set_samples(fn: GeneratedHorizon, lo, hi, w: float, phases: np.ndarray) -> None:
    """``fn``'s ``ends`` and ``mids`` from the gait tables ``lo`` and ``hi`` blended by ``w``
    (:meth:`GaitMode.samples`, only the columns the horizon reads) at ``phases``: the steps' ends
    (N + 1) and then their midpoints (N)."""
    rows = _interpolate(lo, phases)
    if hi is not lo:
        rows = (1.0 - w) * rows + w * _interpolate(hi, phases)
    n = fn.steps + 1
    fn.ends[:] = rows[:n, :END_WIDTH]
    fn.mids.reshape(fn.steps, -1)[:] = rows[n:, END_WIDTH:]


def interpolate_into(out: np.ndarray, lo, hi, w: float, phases: np.ndarray) -> None:
    """:func:`set_samples`'s rows (the same arithmetic) written into ``out`` (len(phases), width)."""
    P = _columns(lo)
    s = (np.clip(phases, 0.0, 1.0) if lo.once else phases % 1.0) * lo.N
    k = np.minimum(s.astype(int), lo.N - 1)
    f = (s - k)[:, None]
    np.multiply(P[k], 1.0 - f, out=out)
    out += P[k + 1] * f
    if hi is not lo:
        out[:] = (1.0 - w) * out + w * _interpolate(hi, phases)
