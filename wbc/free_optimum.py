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
import hashlib
import logging
import os
import platform
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ocp.compiled import cache_dir, compile_lock, compiler

log = logging.getLogger("cursorial.wbc")

SOURCE = Path(__file__).with_name("free_optimum.c")
#: the C code's floating-point operations in its order (no fused multiply-adds)
C_FLAGS = ("-O2", "-ffp-contract=off", "-fno-fast-math")
#: fo_solve's answers: the optimum (no row binds) / a row is violated / H or the Schur complement
#: is not positive definite
OPTIMUM, ROW_VIOLATED, NOT_DEFINITE = 1, 0, -1
_LIB: list = []  # the loaded library (or None), once per process


def library_path() -> Path:
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(" ".join(C_FLAGS).encode())
    h.update(platform.machine().encode())
    return cache_dir() / "free_optimum" / f"{h.hexdigest()[:20]}.so"


def _compile(library: Path) -> bool:
    cc = compiler()
    if cc is None:
        return False
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        out = Path(tmp) / "free_optimum.so"
        run = subprocess.run(
            [cc, *C_FLAGS, "-fPIC", "-shared", str(SOURCE), "-o", str(out), "-lm"], capture_output=True, text=True
        )
        if run.returncode != 0:
            log.warning("compiling the QP's free optimum failed (%s); ProxSuite solves every tick", run.stderr[-300:])
            return False
        os.replace(out, library)
    return True


def library() -> ctypes.PyDLL | None:
    """The compiled ``fo_solve``, compiled and cached when missing; None when that is not possible."""
    if _LIB:
        return _LIB[0]
    found = None
    path = library_path()
    try:
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            with compile_lock(path):
                if not path.exists():
                    _compile(path)
        if path.exists():
            found = ctypes.PyDLL(str(path))  # a few microseconds: keeps the GIL
            p, i = ctypes.c_void_p, ctypes.c_int
            found.fo_solve.argtypes = [i, i, i] + [p] * 9
            found.fo_solve.restype = i
    except OSError as exc:  # unwritable cache, no disk space: ProxSuite alone
        log.warning("cannot build the QP's free optimum in %s (%s)", path.parent, exc)
    _LIB.append(found)
    return found


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


class FreeOptimum:
    """``fo_solve`` bound to one problem's arrays (H, g, A, b, C, l, u: C-contiguous float64, fixed
    for the object's life, e.g. the generated assembly's views): each call solves the problem they
    hold now into :attr:`z` and returns ``fo_solve``'s answer. None from :meth:`of` without the
    library."""

    def __init__(self, lib: ctypes.PyDLL, problem: tuple[np.ndarray, ...]) -> None:
        H, g, A, b, C, l, u = problem
        for arr in problem:
            if arr.dtype != np.float64 or not arr.flags.c_contiguous:
                raise ValueError("the problem's arrays must be C-contiguous float64")
        n, ne, ni = H.shape[0], A.shape[0], C.shape[0]
        self._problem = problem  # held: the C code reads them by address
        self.z = np.zeros(n)
        self._work = np.zeros(n * n + n * ne + ne * ne + n + ne)
        a = _address
        args = (n, ne, ni, a(H), a(g), a(A), a(b), a(C), a(l), a(u), a(self._work), a(self.z))
        solve = lib.fo_solve
        self._call = lambda: solve(*args)

    @classmethod
    def of(cls, problem: tuple[np.ndarray, ...]) -> FreeOptimum | None:
        lib = library()
        return None if lib is None else cls(lib, problem)

    def __call__(self) -> int:
        return self._call()
