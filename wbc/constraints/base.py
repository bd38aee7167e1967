"""The one contract of a constraint of the whole-body QP.

An equality gives ``A x = b``, an inequality ``l <= C x <= u``, as CasADi expressions on the SX
stand-ins of one tick (:class:`wbc.symbolic.SymbolicTick`), rows over the unscaled variables
x = [a, f, u] (:meth:`symbolic`). Row counts are fixed at construction, so the QP's dimensions do
not change across ticks: a swing foot keeps its rows, made trivially satisfied (0 = 0, f = 0).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

from wbc.layout import Layout

if TYPE_CHECKING:
    from wbc.reference import WbcReference
    from wbc.setup import QpSetup

#: an absent bound
INF = 1e20


class EqualityRows(NamedTuple):
    A: Any
    b: Any


class InequalityRows(NamedTuple):
    C: Any
    l: Any  # noqa: E741
    u: Any


class Constraint:
    """Base: ``rows`` rows over the full width of x. A subclass implements :meth:`symbolic`, and
    :meth:`from_setup` if it is listed in :data:`wbc.constraints.CONSTRAINTS`."""

    rows_type: type = EqualityRows

    def __init__(self, layout: Layout, rows: int) -> None:
        self.layout = layout
        self.rows = rows

    @classmethod
    def from_setup(cls, setup: QpSetup) -> Constraint | None:
        """The constraint of the QP described by ``setup`` (None: this QP has no such constraint)."""
        raise NotImplementedError(f"{cls.__name__} does not say how a QP builds it (from_setup)")

    def symbolic(self, T, R):
        raise NotImplementedError(f"{type(self).__name__} has no symbolic form")

    def checked(self, T, R):
        """:meth:`symbolic` as SX matrices, with their shapes checked against ``rows``."""
        import casadi as ca

        from wbc import WbcError

        parts = [ca.SX(p) for p in self.symbolic(T, R)]
        fields = self.rows_type._fields
        for key, p in zip(fields, parts, strict=True):
            shape = (self.rows, self.layout.n) if key in ("A", "C") else (self.rows, 1)
            if p.shape != shape:
                raise WbcError(f"{type(self).__name__}.symbolic gives {key} of shape {p.shape}; expected {shape}")
        return self.rows_type(*parts)

    def evaluate(self, terms, ref: WbcReference):
        """The rows' values at one tick (``terms`` updated at some (q, v)) as numpy arrays (vectors
        1-D): for inspection and tests, through CasADi's virtual machine."""
        from wbc.symbolic import evaluate

        vals = evaluate(terms.robot, lambda T, R: self.checked(T, R), terms, ref)
        return self.rows_type(*(v if i == 0 else v.reshape(-1) for i, v in enumerate(vals)))


class Equality(Constraint):
    """``A x = b``: :meth:`symbolic` returns ``(A, b)``."""

    rows_type = EqualityRows

    def symbolic(self, T, R) -> EqualityRows:
        raise NotImplementedError(f"{type(self).__name__} has no symbolic form")


class Inequality(Constraint):
    """``l <= C x <= u`` (:data:`INF` for an absent bound): :meth:`symbolic` returns ``(C, l, u)``."""

    rows_type = InequalityRows

    def symbolic(self, T, R) -> InequalityRows:
        raise NotImplementedError(f"{type(self).__name__} has no symbolic form")
