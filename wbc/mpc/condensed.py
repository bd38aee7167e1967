"""The horizon problem condensed onto the forces: the states eliminated through the dynamics.

With ``x_{k+1} = A_k x_k + B_k f_k + c_k`` from ``x0``, the stacked states are
``X = G U + h`` (``G`` block lower triangular, ``h`` the free response), so the problem becomes a
dense QP over the stance forces ``U`` alone (MIT Cheetah 3's formulation):

    min 1/2 U^T H U + g^T U   s.t.  l <= C U <= u,  U_lo <= U <= U_hi
    H = 2 (G^T Q G + R),  g = 2 (G^T Q (h - X_ref) - R U_nom)

The rows are block diagonal (each stance foot's pyramid faces and actuator rows on its own forces).
For the solvers the variables are scaled to the robot's weight (``U = m g U_hat``) and each row to
unit norm, so that every entry is of order one.

``G``, ``h``, ``G^T Q G`` and ``G^T Q (h - X_ref)`` come from ``condense.c`` (a backward recursion
over the steps, compiled once with the system C compiler and cached, loaded with ctypes) when it
can be built; the numpy products below are the readable reference (``compiled=False``), and
``tests/test_mpc.py`` checks that the two agree.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbc.mpc.horizon import HorizonProblem

log = logging.getLogger("cursorial.wbc")

SOURCE = Path(__file__).with_name("condense.c")
#: tried in turn: for this machine's vector units, then portable
C_FLAGS = (("-O3", "-march=native"), ("-O2",))
_LIB: list = []  # the loaded library (or None), once per process


def library() -> ctypes.PyDLL | None:
    """The compiled ``condense.c`` (compiled and cached under :func:`ocp.compiled.cache_dir` when
    missing, keyed by its source, flags and machine); None when that is not possible."""
    if _LIB:
        return _LIB[0]
    from ocp.compiled import cache_dir, compile_lock, compiler
    from wbc.compiled_terms import host_isa

    found = None
    key = hashlib.sha256(SOURCE.read_bytes() + repr(C_FLAGS).encode() + host_isa().encode())
    path = cache_dir() / "mpc" / f"condense-{key.hexdigest()[:20]}.so"
    try:
        if not path.exists() and compiler() is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            with compile_lock(path):
                if not path.exists():
                    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
                        out = Path(tmp) / "condense.so"
                        for flags in C_FLAGS:
                            cmd = [compiler(), *flags, "-fPIC", "-shared", str(SOURCE), "-o", str(out)]
                            run = subprocess.run(cmd, capture_output=True, text=True)
                            if run.returncode == 0:
                                os.replace(out, path)
                                break
                        else:
                            log.warning("compiling the MPC's condensing failed (%s); numpy", run.stderr[-300:])
        if path.exists():
            lib = ctypes.PyDLL(str(path))  # keeps the GIL: a call of some 10 us
            i, p = ctypes.c_int, ctypes.c_void_p
            lib.mpc_condense.argtypes = [i, i, i, i] + [p] * 13
            lib.mpc_condense.restype = None
            found = lib
    except OSError as exc:  # unwritable cache, no disk space: the numpy products
        log.warning("cannot build the MPC's compiled condensing in %s (%s)", path.parent, exc)
    _LIB.append(found)
    return found


def _products_numpy(problem: HorizonProblem, lay: _Layout) -> tuple[np.ndarray, ...]:
    """(G, h, G^T Q G, G^T Q (h - X_ref)) by the dense products: the readable reference."""
    N, nx = problem.steps, problem.model.nx
    n, ends = len(lay.columns), lay.ends
    A, B, c = problem.dynamics.A, problem.dynamics.B, problem.dynamics.c
    # (nx, n): each step's stance columns of B
    Bs = B.transpose(1, 0, 2).reshape(nx, -1)[:, lay.columns]
    # [G_k, h_k] = A_k [G_{k-1}, h_{k-1}] + [B_k's columns, c_k], from [0, x0]: one product a step
    # (the columns of later steps are zero until their step, and stay so)
    Gh = np.empty((N, nx, n + 1))
    prev = np.zeros((nx, n + 1))
    prev[:, n] = problem.x0
    for k in range(N):
        lo, hi = ends[k], ends[k + 1]
        out = Gh[k]
        np.matmul(A[k], prev, out=out)
        out[:, lo:hi] = Bs[:, lo:hi]
        out[:, n] += c[k]
        prev = out
    G = Gh[:, :, :n].reshape(N * nx, n)
    h = Gh[:, :, n].ravel()
    GQ = G.T * np.tile(problem.q, N)
    return G, h, GQ @ G, GQ @ (h - problem.x_ref.ravel())


def _products_compiled(problem: HorizonProblem, lay: _Layout, lib) -> tuple[np.ndarray, ...]:
    """The same products by ``condense.c``'s backward recursion (module docstring)."""
    N, nx = problem.steps, problem.model.nx
    n = len(lay.columns)
    dyn = problem.dynamics
    A, B, c = (np.ascontiguousarray(a, dtype=float) for a in (dyn.A, dyn.B, dyn.c))
    x0 = np.ascontiguousarray(problem.x0, dtype=float)
    q = np.ascontiguousarray(problem.q, dtype=float)
    xref = np.ascontiguousarray(problem.x_ref, dtype=float)
    G = np.empty((N * nx, n))
    h = np.empty(N * nx)
    H = np.empty((n, n))
    gq = np.empty(n)
    work = np.empty(2 * nx * nx + 2 * nx + nx * n)
    nu = B.shape[2]
    lib.mpc_condense(
        N, nx, n, nu,
        *(a.ctypes.data for a in (lay.ends, lay.step_columns, A, B, c, x0, q, xref, G, h, H, gq, work)),
    )  # fmt: skip
    return G, h, H, gq


@dataclass(frozen=True, eq=False)
class CondensedQp:
    """The dense QP of one horizon problem in scaled variables ``U_hat = U / scale``."""

    H: np.ndarray
    g: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray
    #: force scale (N): the robot's weight
    scale: float
    #: rows per stance foot
    rows_per_foot: int
    #: the prediction ``X = G U + h`` (unscaled): (N * nx, n) and (N * nx)
    G: np.ndarray
    h: np.ndarray
    #: (N, n_feet) bool: the contact pattern the blocks come from
    stance: np.ndarray

    @property
    def n(self) -> int:
        return self.H.shape[0]

    @property
    def m(self) -> int:
        return self.C.shape[0]


@dataclass(frozen=True, eq=False)
class _Layout:
    """What the condensed QP's structure depends on, the contact pattern and the rows per foot,
    worked out once per pattern (a periodic gait cycles through a few): the stance blocks, where each
    block's rows go in ``C``, and the unscaled bound templates."""

    #: (N + 1): where step k's variables start and end
    ends: np.ndarray
    #: (n_stance,) each: the step and the foot of each stance block
    steps: np.ndarray
    feet: np.ndarray
    #: flat indices into ``C`` (count * rpf, n) of each block's (rpf, nc) entries
    scatter: np.ndarray
    #: (n,): index of each variable's column in the stacked all-feet B (N * n_feet * nc)
    columns: np.ndarray
    #: (n,): the same within its step's B (n_feet * nc), int64 (for ``condense.c``)
    step_columns: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray


_LAYOUTS: dict[tuple, _Layout] = {}


def _layout(stance: np.ndarray, nc: int, rpf: int, normal_min: float, normal_max: float) -> _Layout:
    key = (stance.shape, stance.tobytes(), nc, rpf, normal_min, normal_max)
    layout = _LAYOUTS.get(key)
    if layout is None:
        if len(_LAYOUTS) > 256:  # patterns of a few gaits; bounded for a long run of changing ones
            _LAYOUTS.clear()
        steps, feet = np.nonzero(stance)
        count, n = len(steps), len(steps) * nc
        rows = np.arange(count)[:, None, None] * rpf + np.arange(rpf)[None, :, None]
        cols = np.arange(count)[:, None, None] * nc + np.arange(nc)[None, None, :]
        u_lo = np.full(nc, -np.inf)
        u_hi = np.full(nc, np.inf)
        u_lo[-1], u_hi[-1] = normal_min, normal_max
        n_feet = stance.shape[1]
        layout = _Layout(
            ends=np.concatenate([[0], np.cumsum(stance.sum(axis=1) * nc)]).astype(np.int64),
            steps=steps,
            feet=feet,
            scatter=(rows * n + cols).ravel(),
            columns=((steps * n_feet + feet)[:, None] * nc + np.arange(nc)[None]).ravel(),
            step_columns=(feet[:, None] * nc + np.arange(nc)[None]).ravel().astype(np.int64),
            u_lower=np.tile(u_lo, count),
            u_upper=np.tile(u_hi, count),
        )
        for arr in vars(layout).values():
            arr.setflags(write=False)
        _LAYOUTS[key] = layout
    return layout


def condense(problem: HorizonProblem, compiled: bool = True) -> CondensedQp:
    """The condensed, scaled QP of ``problem`` (see the module docstring); ``compiled`` False: the
    numpy products (the reference), as without a C compiler."""
    model, plan = problem.model, problem.plan
    nc = model.nc
    s = model.weight_n
    rpf = problem.rows_per_foot
    lay = _layout(plan.stance, nc, rpf, problem.normal_min_n / s, problem.normal_max_n / s)
    n = len(lay.columns)
    lib = library() if compiled else None
    G, h, H, gq = _products_compiled(problem, lay, lib) if lib is not None else _products_numpy(problem, lay)
    H[np.diag_indices(n)] += problem.r
    H *= 2.0 * s * s
    u_nom = problem.u_nom.ravel()[lay.columns]
    g = (2.0 * s) * (gq - problem.r * u_nom)

    count = len(lay.steps)
    pyr = problem.pyramid
    npyr = pyr.shape[0]
    blocks = np.empty((count, rpf, nc))
    blocks[:, :npyr] = pyr
    lower = np.empty((count, rpf))
    upper = np.empty((count, rpf))
    lower[:, :npyr] = -np.inf
    upper[:, :npyr] = 0.0
    if problem.actuator_matrix is not None:
        blocks[:, npyr:] = problem.actuator_matrix[lay.steps, lay.feet]
        lower[:, npyr:] = problem.actuator_lower[lay.steps, lay.feet]
        upper[:, npyr:] = problem.actuator_upper[lay.steps, lay.feet]
    # rows of unit norm in the scaled variables (the scale cancels in the norm)
    norms = np.sqrt(np.einsum("bij,bij->bi", blocks, blocks))
    blocks /= norms[:, :, None]
    C = np.zeros((count * rpf, n))
    C.ravel()[lay.scatter] = blocks.ravel()
    return CondensedQp(
        H=H,
        g=g,
        C=C,
        lower=(lower / (s * norms)).ravel(),
        upper=(upper / (s * norms)).ravel(),
        u_lower=lay.u_lower,
        u_upper=lay.u_upper,
        scale=s,
        rows_per_foot=rpf,
        G=G,
        h=h,
        stance=plan.stance,
    )
