"""The whole-body QP's optimum when no inequality row binds: ``free_optimum.c``, loaded with ctypes.

On the planar pantograph's bound, 96 % of the ticks' problems (8 variables, 36 rows) have their
optimum inside every inequality row; ProxSuite still spends two iterations (33-60 us) reaching it.
:class:`FreeOptimum` solves such a problem directly: the optimum under the equalities alone
(Cholesky of H; with equalities, of the Schur complement A H^-1 A^T), and, when every row
``l <= C z <= u`` holds there, that point is the strictly convex problem's optimum (zero multipliers
on the rows). When a row is violated the QP goes to ProxSuite as before. The library is compiled
once with the system C compiler and cached under :func:`ocp.compiled.cache_dir` (keyed by the source,
the flags and the machine); without a compiler :func:`library` is None and every tick goes to
ProxSuite. ``tests/test_free_optimum.py`` checks it against ProxSuite.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path

import numpy as np

from ocp.compiled import c_library

log = logging.getLogger("cursorial.wbc")

SOURCE = Path(__file__).with_name("free_optimum.c")
#: the C code's floating-point operations in its order (no fused multiply-adds)
C_FLAGS = ("-O2", "-ffp-contract=off", "-fno-fast-math")
#: fo_solve's answers: the optimum (no row binds) / a row is violated / H is not positive definite
#: (or the data are not finite) / the equalities' Schur complement is not (dependent equalities);
#: gi_solve's: the optimum with binding rows / infeasible, a dependent constraint or out of iterations
OPTIMUM, ROW_VIOLATED, NOT_DEFINITE, DEPENDENT_EQUALITIES = 1, 0, -1, -3
ACTIVE_SET_OPTIMUM, ACTIVE_SET_FAILED = 2, -2
_LIB: list = []  # the loaded library (or None), once per process


def library() -> ctypes.PyDLL | None:
    """The compiled ``fo_solve``, compiled and cached when missing (:func:`ocp.compiled.c_library`);
    None when that is not possible."""
    if _LIB:
        return _LIB[0]
    found = c_library(
        SOURCE,
        "free_optimum",
        [C_FLAGS],
        what="the QP's free optimum",
        fallback="ProxSuite solves every tick",
        loader=ctypes.PyDLL,  # a few microseconds: keeps the GIL
    )
    if found is not None:
        p, i = ctypes.c_void_p, ctypes.c_int
        found.fo_solve.argtypes = [i, i, i] + [p] * 9
        found.fo_solve.restype = i
        found.fo_new.argtypes = [p] * 6
        found.gi_work_doubles.argtypes = [i, i]
        found.gi_work_doubles.restype = i
        found.fo_new.restype = p
        found.fo_free.argtypes = [p]
        found.fo_free.restype = None
        found.fo_call.argtypes = [p]
        found.fo_call.restype = i
    _LIB.append(found)
    return found


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


class FreeOptimum:
    """``fo_solve`` bound to one problem's arrays (H, g, A, b, C, l, u: C-contiguous float64, fixed
    for the object's life, e.g. the generated assembly's views): each call solves the problem they
    hold now into :attr:`z` (with ``active_set``, a problem whose rows bind by the dual active-set
    method, ``gi_solve``) and, on success, expands it into :attr:`x`: ``x = T z + t`` with
    ``expansion=(T, t)``, ``x = D z`` with ``expansion=D`` (the assembly's, see
    ``CompiledAssembly.expand``), ``x = z`` without. Returns ``fo_solve``'s answer. None from
    :meth:`of` without the library."""

    def __init__(
        self, lib: ctypes.PyDLL, problem: tuple[np.ndarray, ...], expansion=None, active_set: bool = True
    ) -> None:
        H, g, A, b, C, l, u = problem
        n, ne, ni = H.shape[0], A.shape[0], C.shape[0]
        if isinstance(expansion, tuple):
            T, t, D = *expansion, None
            nx = T.shape[0]
            if T.shape != (nx, n) or t.shape != (nx,):
                raise ValueError(f"expansion shapes {T.shape}, {t.shape} do not fit {n} variables")
        else:
            T = t = None
            D = np.ones(n) if expansion is None else np.ascontiguousarray(expansion, dtype=np.float64)
            nx = n
            if D.shape != (n,):
                raise ValueError(f"expansion scales of shape {D.shape} do not fit {n} variables")
        held = [*problem, T, t, D]
        for arr in held:
            if arr is not None and (arr.dtype != np.float64 or not arr.flags.c_contiguous):
                raise ValueError("the problem's arrays must be C-contiguous float64")
        self._held = held  # the C code reads them by address
        self.z, self.x = np.zeros(n), np.zeros(nx)
        self._work = np.zeros(n * n + n * ne + ne * ne + n + ne)
        self._gi_work = np.zeros(lib.gi_work_doubles(n, ne)) if active_set else None
        self._sizes = np.array([n, ne, ni, nx], dtype=np.intc)
        self._arrays = np.array([0 if a is None else _address(a) for a in held], dtype=np.uintp)
        self._lib = lib
        gi = 0 if self._gi_work is None else _address(self._gi_work)
        self._ctx = lib.fo_new(
            _address(self._sizes), _address(self._arrays), _address(self._work), _address(self.z), _address(self.x), gi
        )
        if not self._ctx:
            raise MemoryError("fo_new")
        call, ctx = lib.fo_call, ctypes.c_void_p(self._ctx)
        self._call = lambda: call(ctx)

    @classmethod
    def of(cls, problem: tuple[np.ndarray, ...], expansion=None, active_set: bool = True) -> FreeOptimum | None:
        lib = library()
        return None if lib is None else cls(lib, problem, expansion, active_set)

    def __call__(self) -> int:
        return self._call()

    def __del__(self) -> None:
        ctx, self._ctx = getattr(self, "_ctx", None), None
        if ctx:
            self._lib.fo_free(ctx)
