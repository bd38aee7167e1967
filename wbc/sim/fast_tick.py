"""The harness's per-tick work compiled: ``fast_tick.c``, loaded with ctypes.

:class:`FastTick` holds one run's context: MuJoCo's ``mjModel``/``mjData`` (their addresses), the
index maps of :class:`~robots.conventions.StateMap`, the feet of
:class:`~wbc.sim.contacts.FootContacts`, the fall thresholds, and preallocated arrays for what a tick
measures (``q``, ``v``, ``contact``, ``forces``) and for the command. Per tick the loop makes one C
call over those arrays, ``advance`` (the clip and the log row, MuJoCo's step, the next tick's
measurement), or, when something runs between the clip and the step, ``measure`` and ``command``
and MuJoCo's step through the binding. The readable
loop in :mod:`wbc.sim.harness` is the reference; ``tests/test_fast_tick.py`` checks the two bit for
bit. The library is compiled once with the system C compiler against the headers MuJoCo's wheel
ships and cached under :func:`ocp.compiled.cache_dir` (keyed by the source, the flags, MuJoCo's
version and the machine); :func:`library` is None without a compiler or the headers, and the
harness then runs the readable loop.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path

import numpy as np

from ocp.compiled import c_library

log = logging.getLogger("cursorial.sim")

SOURCE = Path(__file__).with_name("fast_tick.c")
#: the floating-point operations of the readable loop, in its order (no fused multiply-adds)
C_FLAGS = ("-O2", "-ffp-contract=off", "-fno-fast-math")
#: ft_measure's return bits
NONFINITE, FALLEN = 1, 2
#: ft_command's return bits: the clip changed the command; the command's or the log's arrays
#: were not set (:meth:`FastTick.bounds`, :meth:`FastTick.log_into`), nothing was written
SATURATED, UNSET = 1, 2
#: ft_advance's further bits: MuJoCo reported bad accelerations / raised an error in its step
#: (:meth:`FastTick.error`); the next tick's measurement (ft_measure's bits) is ``out >> NEXT_SHIFT``
BAD_QACC, MJ_ERROR, NEXT_SHIFT = 4, 8, 4
#: how the C code reads the trunk's tilt: one coordinate of q is the pitch (no roll) / the unit
#: quaternion's Z-Y-X angles (robots/roots.py ``tilt``)
TILT_PITCH_COORDINATE, TILT_QUATERNION = 0, 1
_LIB: list = []  # the loaded library (or None), once per process


def _mujoco_include() -> Path | None:
    import mujoco

    path = Path(mujoco.__file__).parent / "include"
    return path if (path / "mujoco" / "mjdata.h").exists() else None


def _mujoco_library() -> Path | None:
    import mujoco

    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*")) + sorted(
        Path(mujoco.__file__).parent.glob("libmujoco*.dylib")
    )
    return found[0] if found else None


def library() -> tuple[ctypes.PyDLL, tuple[int, int, int]] | None:
    """(the compiled tick, the addresses of MuJoCo's ``mj_contactForce``, ``mj_step`` and its error
    hook ``mju_user_error``), compiled and cached when missing (:func:`ocp.compiled.c_library`, keyed
    also by MuJoCo's version and headers); None when that is not possible."""
    if _LIB:
        return _LIB[0]
    import mujoco

    found = None
    include, mj_lib = _mujoco_include(), _mujoco_library()
    if include is not None and mj_lib is not None:
        key = mujoco.__version__.encode() + b"".join(
            (include / "mujoco" / header).read_bytes() for header in ("mjdata.h", "mjmodel.h")
        )
        # PyDLL: the calls keep the GIL (they are a few microseconds; releasing and taking it back
        # would cost more)
        lib = c_library(
            SOURCE,
            "fast_tick",
            [C_FLAGS],
            what="the harness's compiled tick",
            fallback="using the readable loop",
            args=("-I", str(include), "-lm"),
            key=key,
            loader=ctypes.PyDLL,
        )
        if lib is not None:
            try:
                _declare(lib)
                # the library the bindings loaded (dlopen of the same file returns it)
                mj = ctypes.CDLL(str(mj_lib))
                symbols = (
                    ctypes.cast(mj.mj_contactForce, ctypes.c_void_p).value,
                    ctypes.cast(mj.mj_step, ctypes.c_void_p).value,
                    ctypes.addressof(ctypes.c_void_p.in_dll(mj, "mju_user_error")),
                )
                found = (lib, symbols)
            except (OSError, AttributeError, ValueError) as exc:  # no such symbol: the readable loop
                log.warning("cannot use the harness's compiled tick (%s); using the readable loop", exc)
    _LIB.append(found)
    return found


def _declare(lib: ctypes.PyDLL) -> None:
    p, i, l, d = ctypes.c_void_p, ctypes.c_int, ctypes.c_long, ctypes.c_double
    lib.ft_new.argtypes = [p] * 13
    lib.ft_new.restype = p
    lib.ft_free.argtypes = [p]
    lib.ft_free.restype = None
    lib.ft_set_command.argtypes = [p, p, p, p]
    lib.ft_set_command.restype = None
    lib.ft_set_log.argtypes = [p] * 8
    lib.ft_set_log.restype = None
    lib.ft_measure.argtypes = [p]
    lib.ft_measure.restype = i
    lib.ft_command.argtypes = [p, l]
    lib.ft_command.restype = i
    lib.ft_pitch.argtypes = [p]
    lib.ft_pitch.restype = d
    lib.ft_roll.argtypes = [p]
    lib.ft_roll.restype = d
    lib.ft_set_step.argtypes = [p, p, p, i]
    lib.ft_set_step.restype = None
    lib.ft_set_timing.argtypes = [p, p, p, l]
    lib.ft_set_timing.restype = None
    lib.ft_advance.argtypes = [p, l, l]
    lib.ft_advance.restype = i
    lib.ft_error.argtypes = [p]
    lib.ft_error.restype = ctypes.c_char_p


def tilt_layout(root) -> tuple[int, int] | None:
    """(tilt kind, index) with which the C code reads ``root.tilt`` (robots/roots.py), or None for a
    root kind it does not know: a unit quaternion (x, y, z, w) at ``root.quaternion``, or a root
    without one rotating about the trunk's y only, whose pitch is its coordinate at the pitch rate's
    index (such a root's q and v hold the same coordinates)."""
    if root.quaternion is not None:
        return TILT_QUATERNION, root.quaternion.start
    if tuple(root.rotation_axes) == (1,) and root.nq == root.nv:
        return TILT_PITCH_COORDINATE, root.angular_velocity.start
    return None


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def _owned(a, dtype) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=dtype)
    return out.copy() if out is a else out


class FastTick:
    """One run's compiled tick over ``sim``'s plant (see the module docstring). ``None`` from
    :meth:`of` when the library or the robot's root kind is not supported."""

    def __init__(self, lib, symbols: tuple[int, int, int], sim, tilt: tuple[int, int], check_height: bool) -> None:
        robot, m, d, cfg = sim.robot, sim.m, sim.d, sim.config
        smap, fc = robot.state_map, sim.contacts
        self._lib = lib
        nf = len(robot.feet)
        # everything the context points at is held here for the run
        self._q_idx = _owned(smap.q_idx, np.intc)
        self._v_idx = _owned(smap.v_idx, np.intc)
        self._foot_of_geom = _owned(fc._foot_of_geom, np.int_)
        self._foot_geom = _owned(fc.foot_geoms, np.int_)
        z_stand = robot.q_standing[robot.root_kind.height_index]
        self._sizes = np.array(
            [
                robot.nq,
                robot.nv,
                robot.nu,
                m.nu,
                nf,
                m.ngeom,
                int(robot.root_kind.quaternion is not None),  # MuJoCo's free joint (StateMap checks it)
                tilt[0],
                tilt[1],
                robot.root_kind.height_index,
                int(check_height),
            ],
            dtype=np.intc,
        )
        self._reals = np.array([fc.threshold_n, cfg.fall_height_fraction * z_stand, cfg.fall_tilt_rad])
        #: what :meth:`measure` fills (the controller is handed copies; ``forces`` is overwritten per tick)
        self.q, self.v = np.zeros(robot.nq), np.zeros(robot.nv)
        self.contact, self.forces = np.zeros(nf, dtype=bool), np.zeros((nf, 3))
        #: the command :meth:`command` clips (the loop copies the controller's into it)
        self.u_cmd = np.zeros(robot.nu)
        self._m, self._d = m, d  # keep the structs alive
        a = _address
        self._ctx = lib.ft_new(
            m._address,
            d._address,
            symbols[0],
            a(self._sizes),
            a(self._q_idx),
            a(self._v_idx),
            a(self._foot_of_geom),
            a(self._foot_geom),
            a(self._reals),
            a(self.q),
            a(self.v),
            a(self.forces),
            a(self.contact),
        )
        if not self._ctx:
            raise MemoryError("ft_new")
        lib.ft_set_step(self._ctx, symbols[1], symbols[2], sim.substeps)
        self._bounds: tuple = (None, None)
        self._set_command = lib.ft_set_command
        #: one call each, bound once
        self.measure_c, self.command_c, self.advance_c = lib.ft_measure, lib.ft_command, lib.ft_advance

    @classmethod
    def of(cls, sim, check_height: bool) -> FastTick | None:
        found = library()
        tilt = tilt_layout(sim.robot.root_kind)
        if found is None or tilt is None or sim.robot.nu != sim.m.nu:
            return None
        return cls(*found, sim, tilt, check_height)

    def log_into(self, t, q, v, u_cmd, u, contact, forces) -> None:
        """The log's channels of the harness's row (C-contiguous arrays of the whole run)."""
        arrays = (t, q, v, u_cmd, u, contact, forces)
        for arr in arrays:
            if not arr.flags.c_contiguous:
                raise ValueError("log channels must be C-contiguous")
        self._log_arrays = arrays
        self._lib.ft_set_log(self._ctx, *(_address(x) for x in arrays))

    def time_into(self, stamps_s: np.ndarray, physics_s: np.ndarray) -> None:
        """Per tick k, ``advance`` writes a ``time.perf_counter`` stamp just before MuJoCo's step
        into ``stamps_s[k]`` and the step's duration (s) into ``physics_s[k]`` (float64 arrays of
        the same length, held while in use)."""
        for arr in (stamps_s, physics_s):
            if arr.dtype != np.float64 or not arr.flags.c_contiguous or len(arr) != len(stamps_s):
                raise ValueError("timing arrays must be C-contiguous float64 arrays of one length")
        self._timing = (stamps_s, physics_s)
        self._lib.ft_set_timing(self._ctx, _address(stamps_s), _address(physics_s), len(stamps_s))

    def error(self) -> str:
        """The message of the error MuJoCo raised in ``advance``'s step."""
        return self._lib.ft_error(self._ctx).decode(errors="replace")

    def bounds(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Point the clip at the envelope ``lo``, ``hi`` (held while in use; the same arrays from
        tick to tick cost nothing)."""
        held_lo, held_hi = self._bounds
        if lo is held_lo and hi is held_hi:
            return
        lo_c = np.ascontiguousarray(lo, dtype=np.float64)
        hi_c = np.ascontiguousarray(hi, dtype=np.float64)
        # a converted copy would not follow later writes into lo, hi: converted again next tick
        self._bounds = (lo, hi) if lo_c is lo and hi_c is hi else (None, None)
        self._bounds_c = (lo_c, hi_c)
        self._set_command(self._ctx, _address(self.u_cmd), _address(lo_c), _address(hi_c))

    @property
    def context(self) -> int:
        return self._ctx

    def tilt(self) -> tuple[float, float]:
        """(pitch, roll) of the last :meth:`measure` (rad)."""
        return self._lib.ft_pitch(self._ctx), self._lib.ft_roll(self._ctx)

    def __del__(self) -> None:
        ctx, self._ctx = getattr(self, "_ctx", None), None
        if ctx:
            self._lib.ft_free(ctx)
