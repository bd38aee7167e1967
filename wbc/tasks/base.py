"""The one contract of a cost term of the whole-body QP.

A task gives, on the SX stand-ins of one tick (:class:`wbc.symbolic.SymbolicTick`: ``T`` the terms,
``R`` the reference), a weighted residual ``|diag(w) (A x_c - b)|^2`` over a slice ``x_c`` of the
unscaled variables x = [a, f, u] (:meth:`Task.symbolic`). The base class turns that into the QP's
objective, ``A^T W^2 A`` and ``-A^T W^2 b`` (:meth:`Task.objective`), which :mod:`wbc.compiled_qp`
sums over the tasks and generates as one function. A task at its target with zero error asks for
zero correction.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from wbc.layout import Layout

if TYPE_CHECKING:
    from wbc.reference import WbcReference
    from wbc.setup import QpSetup


class Residual(NamedTuple):
    """A task's rows: cost ``|diag(w) (A x_c - b)|^2`` over the task's columns ``x_c``.

    SX expressions from :meth:`Task.symbolic` (``A`` (rows, width), ``b`` and ``w`` columns of
    ``rows``; ``A`` None: the identity), numpy arrays from :meth:`Task.evaluate`."""

    A: Any
    b: Any
    w: Any


class Task:
    """Base of the QP's cost terms: a subclass sets its rows and columns and implements
    :meth:`symbolic`, and :meth:`from_setup` if it is listed in :data:`wbc.tasks.TASKS`.

    ``cols`` is the slice of x = [a, f, u] the residual spans (``layout.a``, ``layout.f``...)."""

    def __init__(self, layout: Layout, rows: int, cols: slice | None = None) -> None:
        self.layout = layout
        self.rows = rows
        self.cols = cols if cols is not None else slice(0, layout.n)

    @property
    def width(self) -> int:
        return self.cols.stop - self.cols.start

    @classmethod
    def from_setup(cls, setup: QpSetup) -> Task | None:
        """The task of the QP described by ``setup`` (None: this QP has no such task)."""
        raise NotImplementedError(f"{cls.__name__} does not say how a QP builds it (from_setup)")

    def symbolic(self, T, R) -> Residual:
        """The residual on the tick's SX stand-ins (see :class:`wbc.symbolic.SymbolicTick`)."""
        raise NotImplementedError(f"{type(self).__name__} has no symbolic form")

    def checked(self, T, R) -> Residual:
        """:meth:`symbolic` with its shapes checked against ``rows`` and ``cols``."""
        import casadi as ca

        from wbc import WbcError

        A, b, w = self.symbolic(T, R)
        want = {"b": (self.rows, 1), "w": (self.rows, 1)}
        got = {"b": ca.SX(b).shape, "w": ca.SX(w).shape}
        if A is not None:
            want["A"], got["A"] = (self.rows, self.width), ca.SX(A).shape
        for key, shape in want.items():
            if got[key] != shape:
                raise WbcError(f"{type(self).__name__}.symbolic gives {key} of shape {got[key]}; expected {shape}")
        return Residual(A, b, w)

    def objective(self, T, R):
        """``(H_c, g_c)``: this task's Hessian and gradient blocks on its columns,
        ``A^T W^2 A`` and ``-A^T W^2 b`` (W = diag(w); ``A`` None: ``W^2`` and ``-W^2 b``)."""
        import casadi as ca

        A, b, w = self.checked(T, R)
        w2 = w * w
        if A is None:
            return ca.diag(w2), -(w2 * b)
        WA = A * ca.repmat(w2, 1, A.shape[1])
        return ca.mtimes(A.T, WA), -ca.mtimes(WA.T, b)

    def evaluate(self, terms, ref: WbcReference) -> Residual:
        """The residual's values at one tick (``terms`` updated at some (q, v)), as numpy arrays
        (``b`` and ``w`` 1-D): for inspection and tests, through CasADi's virtual machine."""
        from wbc.symbolic import evaluate

        A, b, w = evaluate(terms.robot, lambda T, R: self.checked(T, R), terms, ref)
        return Residual(A, b.reshape(-1), w.reshape(-1))


def ca_repeat3(x):
    """Each entry of the column ``x`` three times (per-foot weights to per-component weights)."""
    import casadi as ca

    return ca.vec(ca.repmat(x.T, 3, 1))


def constant(values, rows: int):
    """A constant column of ``rows`` entries (a scalar repeated, or an array of that length)."""
    import casadi as ca

    return ca.DM(np.broadcast_to(np.asarray(values, dtype=float), (rows,)).copy())
