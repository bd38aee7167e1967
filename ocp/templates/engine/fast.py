"""The compiled template engine: :meth:`.loop.TemplateEngine.simulate` and its controller in C.

A 100 s run of the readable engine is 100 000 control ticks of Python (the controller's update,
the step map, the event values: 10-20 us a tick), 60-130x real time. ``fast.c`` is the same engine
and the same :class:`~..controller.TemplateController`, statement for statement with the
floating-point operations in the same order, compiled once with the system C compiler (``-O2``, no
fused multiply-adds, no fast-math) and cached under :func:`ocp.compiled.cache_dir` (keyed by a hash
of the source, the flags and the machine), with the compile lock there. A run of it gives the same
bits as the readable engine: every event time, every logged state, command and set-point
(``tests/test_templates_fast.py``; libm's ``sin``, ``cos``, ``asin``, ``atan2`` and ``pow`` are the
ones Python's :mod:`math` calls); the log's forces and leg lengths, which the readable engine
computes with numpy afterwards, agree to rounding (:func:`_log_arrays`).

What it covers: a run from ``reset`` with the adapting controller (``adapt``), with or without a
log, no Poincare-section stop, up to 8 legs. Anything else (the periodic-orbit search, a controller
restored from a snapshot) and a machine without a C compiler take the readable engine
(:func:`supports` says which). The controller object passed in is not advanced by a compiled run:
its commands and memory stay as ``reset`` left them (the run's result carries the state, the time,
the events and the log).
"""

from __future__ import annotations

import ctypes
import logging
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ocp.compiled import c_library

from ..controller import BOTTOM, LIFTOFF, TOUCHDOWN, TemplateController
from .log import ROW
from .stepper import hip_groups

log = logging.getLogger("cursorial.templates")

SOURCE = Path(__file__).with_name("fast.c")
#: no contraction into fused multiply-adds and no fast-math: the bits of the readable engine
C_FLAGS = ("-O2", "-ffp-contract=off", "-fno-fast-math")
MAX_LEGS = 8
KINDS = (TOUCHDOWN, LIFTOFF, BOTTOM)  # fast.c's event codes 0, 1, 2
PROGRESS_TICKS = 1000
#: the events' buffer: this many plus so many per tick (a gallop has ~0.04 a tick; a run with more
#: events than room is made again with room for them)
MIN_EVENT_ROOM = 64
EVENT_ROOM_PER_TICK = 0.1
_LIB: list = []  # the loaded library (or None when it cannot be built), once per process


def library() -> ctypes.CDLL | None:
    """The compiled engine (compiled and cached when missing, :func:`ocp.compiled.c_library`), None
    when that is not possible."""
    if _LIB:
        return _LIB[0]
    lib = c_library(SOURCE, "template_engine", [C_FLAGS], what="the template engine", fallback="using the readable one")
    if lib is not None:
        _declare(lib)
    _LIB.append(lib)
    return lib


def _declare(lib: ctypes.CDLL) -> None:
    p, i, l, d = ctypes.c_void_p, ctypes.c_int, ctypes.c_long, ctypes.c_double
    lib.tpl_sizeof.restype = i
    lib.tpl_start.argtypes = [p, p, p, p, p, d, p, p, p, l, p, l]
    lib.tpl_start.restype = i
    lib.tpl_run.argtypes = [p, l, l, p, p, p]
    lib.tpl_run.restype = l
    lib.tpl_finish_tick.argtypes = [p, d, p]
    lib.tpl_finish_tick.restype = i
    lib.tpl_time.argtypes = [p]
    lib.tpl_time.restype = d
    lib.tpl_result.argtypes = [p, p, p]
    lib.tpl_result.restype = None
    lib.tpl_log.argtypes = [p, p, p, l] + [p] * 8
    lib.tpl_log.restype = None


def supports(controller: TemplateController, stop_at_section: bool, reset: bool) -> bool:
    """Whether a run can take the compiled engine (see the module docstring)."""
    return (
        type(controller) is TemplateController
        and controller.adapt
        and reset
        and not stop_at_section
        and len(controller.model.legs) <= MAX_LEGS
        and len(controller.model.schedule) <= 32
        and library() is not None
    )


def pack(engine, controller: TemplateController, z_fall: float) -> tuple[np.ndarray, np.ndarray]:
    """The model and the controller's constants in fast.c's ``load_model`` order."""
    model = engine.model
    ctl = model.control
    gn = ctl.gains
    ints = [
        len(model.legs),
        len(model.groups),
        len(model.schedule),
    ]
    hips = hip_groups(engine.legs)
    ints.append(len(hips))
    ints += [
        ctl.torque_min_stance_legs,
        int(controller._foot_offset),
        int(controller._hip_torque),
        int(controller._decompression),
        int(controller._servo),
        int(controller._torque),
        int(ctl.arm_by_schedule),
        int(ctl.max_swing_foot_speed_m_s is not None),
        int(ctl.max_speed_integral is not None),
        int(ctl.pitch_mode == "differential_thrust"),
        int(controller.adapt),
    ]
    ints += controller._group_of
    for _, _, idx in hips:
        ints += [len(idx), *idx]
    for gi, idx in enumerate(controller._group_legs):
        ints += [len(idx), *idx, controller._arm_state[gi]]
    ints += [sum(1 << i for i in st) for st in controller._schedule]
    body = model.body
    dbl = [
        body.gravity_m_s2,
        engine._inv_m,
        engine._inv_J,
        controller._inv2g,
        body.mass_kg,
        engine.dt,
        z_fall,
    ]
    for leg in model.legs:
        dbl += [
            leg.hip_x_m,
            leg.hip_z_m,
            leg.stiffness_n_per_m,
            leg.damping_n_s_per_m,
            leg.rest_length_m,
            leg.max_length_m,
            leg.retraction_m,
            leg.splay_rad,
        ]
    for _, l0g, hbx, hbz, _, psign in controller._gc:
        dbl += [l0g, hbx, hbz, float(psign)]
    dbl += [gn.speed_kp, gn.speed_ki, gn.speed_kd, gn.height_kp_n_per_m, gn.height_ki_n_per_m, gn.height_kd]
    dbl += [gn.pitch_kp, gn.pitch_ki, gn.pitch_kd, gn.thrust_ff_n]
    dbl += [ctl.apex_height_m, ctl.pitch_setpoint_rad, ctl.max_touchdown_angle_rad, ctl.swing_fraction]
    dbl += [
        ctl.max_swing_foot_speed_m_s or 0.0,
        ctl.max_speed_integral or 0.0,
        ctl.extend_fraction,
        ctl.hip_pitch_kp_nm_per_rad,
        ctl.hip_pitch_kd_nm_s_per_rad,
        ctl.max_thrust_n,
        ctl.min_thrust_n,
    ]
    return np.asarray(dbl, dtype=float), np.asarray(ints, dtype=np.intc)


def _ptr(a: np.ndarray | None):
    return None if a is None else a.ctypes.data


def simulate(
    engine,
    controller: TemplateController,
    state0,
    n_ticks: int,
    speed_profile: Callable[[float], float],
    speeds: np.ndarray | None,
    log: bool,
    feet0,
    z_fall: float,
    progress: Callable[[float], None] | None = None,
):
    """:meth:`.loop.TemplateEngine.simulate` on the compiled engine (see :func:`supports`).

    ``speeds``: the set-point at every tick's end ``(tick + 1) dt`` if the caller has them as an
    array (what ``speed_profile`` gives there, e.g. :meth:`..scenario.Profile.speeds`), else they
    are evaluated here. A tick whose advance ends off that grid (an event within rounding of the tick)
    gets ``speed_profile`` at its own time, as in the readable loop. ``progress`` is called with the
    time every :data:`PROGRESS_TICKS` ticks."""
    from .loop import SimResult

    lib = library()
    dt = engine.dt
    if speeds is None:
        speeds = np.fromiter((speed_profile((k + 1) * dt) for k in range(n_ticks)), float, n_ticks)
    speeds = np.ascontiguousarray(speeds, dtype=float)
    n_leg = len(engine.legs)
    p, ip = pack(engine, controller, z_fall)
    sim = ctypes.create_string_buffer(lib.tpl_sizeof())
    st0 = np.asarray([float(v) for v in state0], dtype=float)
    f0 = np.full(n_leg, math.nan) if feet0 is None else np.asarray([math.nan if f is None else f for f in feet0], float)
    ev_cap = MIN_EVENT_ROOM + int(EVENT_ROOM_PER_TICK * n_ticks)
    while True:
        ev_t = np.empty(ev_cap)
        ev_leg = np.empty(ev_cap, dtype=np.intc)
        ev_kind = np.empty(ev_cap, dtype=np.intc)
        rows = np.empty((n_ticks, ROW)) if log else None
        legrow_cap = n_ticks + 1 if log else 0
        legrows = np.empty((max(legrow_cap, 1), 4 * n_leg))
        code = lib.tpl_start(
            sim,
            _ptr(p),
            _ptr(ip),
            _ptr(st0),
            _ptr(f0),
            float(speed_profile(0.0)),
            _ptr(ev_t),
            _ptr(ev_leg),
            _ptr(ev_kind),
            ev_cap,
            _ptr(legrows),
            legrow_cap,
        )
        if code != 0:
            raise RuntimeError(f"the compiled template engine rejected the model (code {code})")
        status = ctypes.c_int(0)
        tick = 0
        fell = False
        while tick < n_ticks:
            row0 = rows[tick:] if rows is not None else None
            end = n_ticks if progress is None else min(n_ticks, tick + PROGRESS_TICKS)
            done = lib.tpl_run(sim, tick, end, speeds[tick:].ctypes.data, _ptr(row0), ctypes.byref(status))
            tick += done
            if progress is not None:
                progress(lib.tpl_time(sim))
            if status.value == 1:
                fell = True
                break
            if status.value == 2:  # off the grid: the set-point at the tick's own time
                v = float(speed_profile(lib.tpl_time(sim)))
                row = rows[tick - 1] if rows is not None else None
                if lib.tpl_finish_tick(sim, v, _ptr(row)):
                    fell = True
                    break
        out_s = np.empty(7)
        counts = np.zeros(5, dtype=np.int_)
        lib.tpl_result(sim, _ptr(out_s), _ptr(counts))
        n_events, n_legrows, overflow = (int(c) for c in counts[:3])
        if not overflow:
            break
        ev_cap = 2 * max(ev_cap, n_events)  # more events than room: run again with room for them
    evs = zip(ev_t[:n_events].tolist(), ev_leg[:n_events].tolist(), ev_kind[:n_events].tolist(), strict=True)
    events = [(t, i, KINDS[k]) for t, i, k in evs]
    s = tuple(float(v) for v in out_s[:6])
    t = float(out_s[6])
    reason = ""
    if fell:
        reason = f"body fell at t = {t:.3f} s (z = {s[1]:.3f} m, pitch = {s[2]:.3f} rad)"
    arrays = None
    if rows is not None and tick > 0:
        arrays = _log_arrays(lib, sim, rows[:tick], legrows, n_leg)
    return SimResult(state=s, t=t, fell=fell, reason=reason, events=events, log=arrays, stopped_at_section=False)


#: the log's arrays in :func:`.log.log_arrays`' order
LOG_KEYS = (
    *("t", "x", "z", "pitch", "vx", "vz", "pitch_rate", "speed_setpoint", "state", "contact", "foot_x"),
    *("force_x", "force_z", "leg_length", "thrust", "hip_torque", "rest_length"),
)
#: the per-leg arrays of the log, in tpl_log's order
LEG_ARRAYS = ("foot_x", "contact", "force_x", "force_z", "leg_length", "thrust", "hip_torque", "rest_length")


def _log_arrays(lib, sim, tab: np.ndarray, legrows: np.ndarray, n_leg: int) -> dict[str, np.ndarray]:
    """:func:`.log.log_arrays` of the run: the body's arrays are the tick rows' columns, the legs' are
    written by ``tpl_log`` (the forces and lengths with libm's functions: equal to rounding)."""
    n = tab.shape[0]
    legs = {k: np.empty((n, n_leg)) for k in LEG_ARRAYS}
    lib.tpl_log(sim, _ptr(tab), _ptr(legrows), n, *(_ptr(legs[k]) for k in LEG_ARRAYS))
    body = ("t", "x", "z", "pitch", "vx", "vz", "pitch_rate", "speed_setpoint", "state")
    out = {k: tab[:, j] for j, k in enumerate(body)}
    out["t"] = out["t"].copy()
    out.update(legs)
    return {k: out[k] for k in LOG_KEYS}
