"""The per-tick Pinocchio terms from one generated, compiled CasADi function.

Written out readably, the terms are a dozen Pinocchio calls and a few dozen small numpy operations
per tick, which cost ~100 us in Python on a slow core although Pinocchio's own
work is a few microseconds (that readable version is the tests' reference, ``tests/reference_terms.py``).
:class:`CompiledTickTerms` computes every term with a single function ``(q, v) -> everything``
built from :mod:`ocp.dynamics` (the SX model of the same ``pinocchio.Model``), generated as C,
compiled once with the system C compiler and cached on disk, then called every tick through
CasADi's buffer interface into preallocated numpy memory, so every attribute is a fixed view into
one output array. Without a C compiler the same function runs in CasADi's virtual machine (slower,
same numbers). The tests check it against the reference at random states for every robot and root.

Cache: ``$CURSORIAL_CACHE`` or ``$XDG_CACHE_HOME/cursorial`` (default ``~/.cache/cursorial``),
keyed by a hash of the model, the actuation, the frames, :data:`BUILDER_VERSION` and the host
CPU's instruction set (the code is compiled for it, see :data:`C_FLAGS`).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ocp.compiled import cache_folder, touch
from ocp.compiled import compile_lock as _compile_lock
from ocp.compiled import compiler as _compiler
from robots.files import source_digest
from robots.robot import Robot

log = logging.getLogger("cursorial.wbc")

#: bump when the outputs or their order change (invalidates cached libraries)
BUILDER_VERSION = "3"
_FUNCTIONS: dict[str, object] = {}  # fingerprint -> casadi.Function (external or SX), per process
#: C compiler flags of the generated functions. They are long straight-line code (the free root's
#: QP assembly: ~35k scalar operations) called once per tick after MuJoCo and Python have evicted
#: it from the caches. Measured in the closed loop, same run, against -O1: -O2 alone 0.85x,
#: -O1 -march=native 0.96x, -O2 -march=native 0.51x (vector instructions); results agree to 1e-11.
#: The libraries are keyed by the host's instruction set (:func:`host_isa`), so a cache shared by
#: machines of other CPUs never loads code built for another one; a compiler that rejects
#: -march=native gets ``PORTABLE_C_FLAGS``.
C_FLAGS = ("-O2", "-march=native")
PORTABLE_C_FLAGS = ("-O2",)


def _generator_modules():
    import ocp.dynamics
    import ocp.problem.actuation

    return (sys.modules[__name__], *ocp.dynamics.generator_modules(), ocp.problem.actuation)


@functools.cache
def host_isa() -> str:
    """The machine and the instruction-set extensions of this CPU (what -march=native compiles for)."""
    import platform

    flags = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(("flags", "Features")):  # x86, arm
                    flags = " ".join(sorted(line.split(":", 1)[1].split()))
                    break
    except OSError:
        flags = platform.processor()
    return f"{platform.machine()}|{flags}"


def _fingerprint(robot: Robot) -> str:
    h = hashlib.sha256()
    h.update(BUILDER_VERSION.encode())
    h.update(host_isa().encode())
    h.update(source_digest(*_generator_modules()))
    h.update(robot.digest())  # the force-velocity envelope is generated with the actuators' limits
    return h.hexdigest()[:24]


def term_layout(robot: Robot) -> list[tuple[str, tuple[int, ...]]]:
    """Output arrays in order, row-major shapes (the function writes each as vec of its transpose)."""
    nv, nu, nf, nh = robot.nv, robot.nu, len(robot.feet), len(robot.hip_frames)
    return [
        ("M", (nv, nv)),
        ("h", (nv,)),
        ("J_feet", (nf, 3, nv)),
        ("dJv_feet", (nf, 3)),
        ("p_feet", (nf, 3)),
        ("v_feet", (nf, 3)),
        ("J_trunk", (6, nv)),
        ("dJv_trunk", (6,)),
        ("trunk_rotation", (3, 3)),
        ("trunk_position", (3,)),
        ("trunk_velocity", (6,)),
        ("com", (3,)),
        ("vcom", (3,)),
        ("p_hips", (nh, 3)),
        ("stroke_jacobian", (nu, nv)),
        ("strokes", (nu,)),
        ("stroke_drift", (nu,)),
        ("actuator_rates", (nu,)),
        ("force_lo", (nu,)),
        ("force_hi", (nu,)),
        ("state_sum", (1,)),  # sum of q and v: not finite when the state is not (the controller's check)
    ]


def _build_sx(robot: Robot):
    """The SX function (q, v) -> one dense column with every output of :func:`term_layout`."""
    import casadi as ca

    from ocp.dynamics import SymbolicDynamics
    from ocp.problem.actuation import symbolic_actuation

    dyn = SymbolicDynamics(robot.model)
    e = dyn.expressions
    nv = robot.nv
    q = ca.SX.sym("q", robot.nq)
    v = ca.SX.sym("v", nv)
    eps = ca.SX.sym("eps")

    def rows(mat):  # row-major flattening of a matrix
        return ca.vec(mat.T)

    def along_v(expr_of_q):  # d/dt expr(q(t)) for q(t) = integrate(q, t v), i.e. at zero acceleration
        moved = expr_of_q(e.integrate(q, eps * v))
        return ca.substitute(ca.jacobian(moved, eps), eps, 0.0)

    feet = robot.feet
    J_feet = [e.frame_jacobian(f, q) for f in feet]
    world, vel, acc = e.frame_motion(robot.trunk_frame, q, v)
    R = world.rotation
    w = ca.mtimes(R, vel.angular)
    J_trunk = ca.vertcat(e.frame_jacobian(robot.trunk_frame, q), ca.jacobian(w, v))
    dJv_trunk = ca.vertcat(e.frame_acceleration_drift(robot.trunk_frame, q, v), ca.mtimes(R, acc.angular))
    com = e.com(q)
    act = symbolic_actuation(robot, dyn)
    limits = robot.actuation.limits
    if robot.actuation.has_strokes:
        from robots.hydraulics import force_envelope

        Js = act.stroke_jacobian(q)
        strokes = act.strokes(q)
        drift = along_v(lambda qq: ca.mtimes(act.stroke_jacobian(qq), v))
        force_lo, force_hi = force_envelope(
            ca.mtimes(Js, v),
            ca.DM(limits.force_max),
            ca.DM(-np.asarray(limits.force_min)),
            ca.DM(limits.rod_speed_max_m_s),
            minimum=ca.fmin,
        )
    else:
        Js = ca.DM(np.asarray(act.B, dtype=float).T)
        strokes = ca.SX.zeros(robot.nu)
        drift = ca.SX.zeros(robot.nu)
        force_lo, force_hi = ca.DM(np.asarray(limits.force_min, float)), ca.DM(np.asarray(limits.force_max, float))
    outs = {
        "M": rows(e.mass_matrix(q)),
        "h": e.nonlinear_effects(q, v),
        "J_feet": ca.vertcat(*[rows(J) for J in J_feet]),
        "dJv_feet": ca.vertcat(*[e.frame_acceleration_drift(f, q, v) for f in feet]),
        "p_feet": ca.vertcat(*[e.frame_position(f, q) for f in feet]),
        "v_feet": ca.vertcat(*[ca.mtimes(J, v) for J in J_feet]),
        "J_trunk": rows(J_trunk),
        "dJv_trunk": dJv_trunk,
        "trunk_rotation": rows(R),
        "trunk_position": world.translation,
        "trunk_velocity": ca.mtimes(J_trunk, v),
        "com": com,
        "vcom": along_v(e.com),
        "p_hips": ca.vertcat(*[e.frame_position(hp, q) for hp in robot.hip_frames]),
        "stroke_jacobian": rows(ca.SX(Js)),
        "strokes": strokes,
        "stroke_drift": drift,
        "actuator_rates": ca.mtimes(ca.SX(Js), v),
        "force_lo": force_lo,
        "force_hi": force_hi,
        "state_sum": ca.sum1(q) + ca.sum1(v),
    }
    flat = ca.densify(ca.vertcat(*[ca.SX(outs[name]) for name, _ in term_layout(robot)]))
    return ca.Function("cursorial_tick_terms", [q, v], [flat], ["q", "v"], ["terms"], {"cse": True})


def compile_function(fn, library: Path) -> bool:
    """C code of ``fn`` compiled to ``library`` (written atomically). False if that fails."""
    import casadi as ca

    cc = _compiler()
    if cc is None:
        return False
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        src = Path(tmp) / "terms.c"
        out = Path(tmp) / "terms.so"
        gen = ca.CodeGenerator("terms.c")
        gen.add(fn)
        gen.generate(tmp + os.sep)
        for flags in (C_FLAGS, PORTABLE_C_FLAGS):
            cmd = [cc, *flags, "-fPIC", "-shared", str(src), "-o", str(out), "-lm"]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode == 0:
                break
        if run.returncode != 0:
            log.warning("compiling %s failed (%s); using CasADi's virtual machine", fn.name(), run.stderr[-300:])
            return False
        os.replace(out, library)
    return True


def cached_function(key: str, kind: str, name: str, build, compiled: bool = True):
    """The casadi.Function ``name`` keyed by ``key``: once per process, from the compiled library
    ``cache_folder(kind)/key.so`` (built by ``build()`` and compiled when missing), or ``build()``'s SX
    function itself when ``compiled`` is False or compiling is not possible."""
    import casadi as ca

    memo = f"{key}-{'so' if compiled else 'sx'}"
    if memo in _FUNCTIONS:
        return _FUNCTIONS[memo]
    fn = None
    if compiled:
        library = cache_folder(kind) / f"{key}.so"
        if not library.exists():
            try:
                library.parent.mkdir(parents=True, exist_ok=True)
                with _compile_lock(library):
                    if not library.exists():  # another process may have compiled it while this one waited
                        compile_function(build(), library)
            except OSError as exc:  # unwritable cache, no disk space: run in the virtual machine
                log.warning("cannot cache compiled %s in %s (%s)", name, library.parent, exc)
        if library.exists():
            touch(library)
            fn = ca.external(name, str(library))
    if fn is None:
        fn = build()
    _FUNCTIONS[memo] = fn
    return fn


#: alignment of the generated functions' buffers (a cache line, an AVX-512 vector)
ALIGN_BYTES = 64


def aligned_zeros(n: int) -> np.ndarray:
    """``np.zeros(n)`` whose data starts on an ``ALIGN_BYTES`` boundary. Vectorised kernels
    (ProxSuite's Eigen, BLAS) split a loop at the first aligned element, so the rounding of a
    reduction depends on where the array happens to sit in memory; at a fixed alignment that source
    of run-to-run difference is gone (a newly created ProxSuite solver still differs, see README)."""
    per = ALIGN_BYTES // 8
    raw = np.zeros(n + per)
    skip = (-raw.ctypes.data % ALIGN_BYTES) // 8
    return raw[skip : skip + n]


def flat_views(shapes) -> tuple[np.ndarray, list[np.ndarray]]:
    """One zeroed float array and row-major views of ``shapes`` into it, in order (a generated
    function writes the array; its consumers read the views). The array starts on an
    ``ALIGN_BYTES`` boundary, so every view sits at the same alignment in every run."""
    sizes = [int(np.prod(s)) for s in shapes]
    out = aligned_zeros(sum(sizes))
    views, r = [], 0
    for s, k in zip(shapes, sizes, strict=True):
        views.append(out[r : r + k].reshape(s))
        r += k
    return out, views


class CompiledTickTerms:
    """Dynamics and kinematics of one robot at the current state (the arrays of :func:`term_layout`
    as attributes, plus ``B`` = ``stroke_jacobian.T``), from one generated function call per tick
    (compiled C; CasADi's virtual machine when ``compiled`` is False or compiling fails)."""

    def __init__(self, robot: Robot, compiled: bool = True) -> None:
        self.robot = robot
        self.model = robot.model
        self.nv, self.nu, self.nf = robot.nv, robot.nu, len(robot.feet)
        self.has_strokes = robot.actuation.has_strokes
        key = _fingerprint(robot)
        #: identifies the generated function (the compiled assembly's key builds on it)
        self.fingerprint = f"{key}-{'so' if compiled else 'sx'}"
        fn = cached_function(key, "terms", "cursorial_tick_terms", lambda: _build_sx(robot), compiled)
        self.function = fn
        self._q = np.zeros(robot.nq)
        self._v = np.zeros(robot.nv)
        layout = term_layout(robot)
        self._out, views = flat_views([shape for _, shape in layout])
        if self._out.size != fn.nnz_out(0):
            raise RuntimeError(f"tick terms function writes {fn.nnz_out(0)} values, expected {self._out.size}")
        for (name, _), view in zip(layout, views, strict=True):  # fixed views into the one output array
            setattr(self, name, view)
        self.B = self.stroke_jacobian.T  # (nv, nu) view
        self._buffer, self._eval = fn.buffer()
        self._buffer.set_arg(0, memoryview(self._q))
        self._buffer.set_arg(1, memoryview(self._v))
        self._buffer.set_res(0, memoryview(self._out))
        #: (q, v, outputs): the arrays a compiled consumer (:mod:`wbc.compiled_qp`) binds to
        self.buffers = (self._q, self._v, self._out)
        self.q = None
        self.v = None

    def update(self, q: np.ndarray, v: np.ndarray) -> CompiledTickTerms:
        self.q, self.v = q, v
        self._q[:] = q
        self._v[:] = v
        self._eval()
        return self
