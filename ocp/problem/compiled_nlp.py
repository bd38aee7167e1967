"""The OCP's derivative functions generated as C, compiled once and cached across processes.

IPOPT calls the constraint Jacobian, the Lagrangian's Hessian and the cost gradient once or twice per
iteration; in CasADi's virtual machine (the node functions mapped over the nodes and scattered into
the stride's sparsity, :meth:`~ocp.problem.builder.PeriodicGaitProblem.derivative_functions`) they take
a third of an iteration of the solo12 bound. :func:`compiled_derivatives` writes the three functions
(on the rows IPOPT sees) as one C file, compiles it with :data:`C_FLAGS` and loads it with
``casadi.external``: the same numbers, bit for bit in the tests, several times faster per call.

The library is keyed by everything the generated code depends on: the robot's digest, the problem's
structure key, its variable scaling, the rows, the source of the modules that build the NLP and the
CasADi version. Compiling takes a while (about 15-50 s for the solo12 free-root bound on a busy
core), so a solve compiles only when asked (``SolverSettings(compiled="always")``, ``cursorial gait
--compile-derivatives``); by default (``"auto"``) it uses a library already in the cache
(:func:`cached`) and CasADi's virtual machine otherwise. Once compiled, every later process loads it in
milliseconds. Without a C compiler, or when compiling fails, the caller keeps the virtual machine's
functions.
"""

from __future__ import annotations

import hashlib
import inspect
import logging
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from ocp.compiled import cache_folder, compile_lock, compiler, touch
from robots.files import source_digest

log = logging.getLogger("cursorial.ocp")

#: bump when the generated functions change (invalidates cached libraries)
BUILDER_VERSION = "1"
#: C compiler flags: -O1 compiles the solo12 bound's 6.6 MB of straight-line C in about half the time
#: of -O2 for most of its speed (measured: VM 11 / 16 ms per Jacobian / Hessian call, -O0 4.2 / 5.9 ms,
#: -O1 2.4 / 2.7 ms)
C_FLAGS = ("-O1",)
_LOADED: dict[str, tuple[ca.Function, ca.Function, ca.Function]] = {}


def _generator_modules():
    import ocp.dynamics
    import ocp.problem.actuation
    import ocp.problem.builder
    import ocp.problem.objectives

    return (
        sys.modules[__name__],
        *ocp.dynamics.generator_modules(),
        ocp.problem.actuation,
        ocp.problem.builder,
        ocp.problem.objectives,
    )


def library_key(problem, rows: np.ndarray) -> str:
    """The cache key of ``problem``'s compiled derivatives on the constraint rows ``rows``."""
    h = hashlib.sha256()
    h.update(BUILDER_VERSION.encode())
    h.update(ca.__version__.encode())
    h.update(problem.robot.digest())
    h.update(repr(problem.structure_key).encode())
    h.update(np.asarray(problem.scale, dtype=float).tobytes())
    h.update(np.asarray(rows, dtype=np.int64).tobytes())
    h.update(repr((problem.nw, problem.g.shape[0], problem.p.shape[0])).encode())
    h.update(source_digest(*_generator_modules()))
    # of ocp.problem.solve only the functions that make the virtual machine's row subset (its IPOPT options
    # change no generated code)
    solve = sys.modules["ocp.problem.solve"]
    for fn in (solve._derivatives, solve._rows_of_g, solve._row_derivatives):
        h.update(inspect.getsource(fn).encode())
    return h.hexdigest()[:32]


def _compile(functions: list[ca.Function], library: Path) -> bool:
    cc = compiler()
    if cc is None:
        return False
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        src, out = Path(tmp) / "nlp.c", Path(tmp) / "nlp.so"
        gen = ca.CodeGenerator("nlp.c")
        for fn in functions:
            gen.add(fn)
        gen.generate(tmp + os.sep)
        run = subprocess.run([cc, *C_FLAGS, "-fPIC", "-shared", str(src), "-o", str(out), "-lm"], capture_output=True)
        if run.returncode != 0:
            log.warning(
                "compiling the OCP's derivatives failed (%s); using CasADi's virtual machine", run.stderr[-300:]
            )
            return False
        os.replace(out, library)
    return True


def library_path(problem, rows: np.ndarray) -> Path:
    """Where ``problem``'s compiled derivatives on the constraint rows ``rows`` live in the cache (the key
    is computed once per problem and rows)."""
    keys = problem.__dict__.setdefault("_compiled_library_keys", {})
    index = hashlib.sha256(np.asarray(rows, dtype=np.int64).tobytes()).hexdigest()
    if index not in keys:
        keys[index] = library_key(problem, rows)
    return cache_folder("ocp_nlp") / f"{keys[index]}.so"


def cached(problem, rows: np.ndarray) -> bool:
    """Whether ``problem``'s compiled derivatives on the rows ``rows`` are loaded or in the cache (what
    ``SolverSettings(compiled="auto")`` uses without compiling)."""
    library = library_path(problem, rows)
    return library.stem in _LOADED or library.exists()


def compiled_derivatives(
    problem, rows: np.ndarray, virtual_machine: Callable[[], tuple[ca.Function, ca.Function]]
) -> tuple[ca.Function, ca.Function, ca.Function] | None:
    """``(jac_g, hess_lag, grad_f)`` of ``problem`` on the rows ``rows``, compiled and loaded from the
    cache (compiled first when missing, from the virtual machine's ``jac_g`` and ``hess_lag`` on those
    rows that ``virtual_machine()`` returns: called only then); None when that is not possible."""
    library = library_path(problem, rows)
    key = library.stem
    if key in _LOADED:
        return _LOADED[key]
    try:
        if not library.exists():
            library.parent.mkdir(parents=True, exist_ok=True)
            with compile_lock(library):
                if not library.exists():  # another process may have compiled it while this one waited
                    jac_g, hess_lag = virtual_machine()
                    w, p = problem.w, problem.p
                    grad_f = ca.Function(
                        "grad_f", [w, p], [problem.cost, ca.gradient(problem.cost, w)], ["x", "p"], ["f", "grad_f_x"]
                    )
                    _compile([jac_g, hess_lag, grad_f], library)
    except OSError as exc:  # an unwritable cache, no disk space: the virtual machine
        log.warning("cannot cache the OCP's compiled derivatives in %s (%s)", library.parent, exc)
    if not library.exists():
        return None
    touch(library)
    loaded = tuple(ca.external(name, str(library)) for name in ("jac_g", "hess_lag", "grad_f"))
    _LOADED[key] = loaded
    return loaded
