"""The equations of motion as an equality of the QP."""

from __future__ import annotations

from wbc.constraints.base import Equality, EqualityRows
from wbc.layout import Layout


class Dynamics(Equality):
    """Floating-base dynamics M a + h = B u + sum_i J_i^T f_i."""

    def __init__(self, layout: Layout) -> None:
        super().__init__(layout, layout.nv)

    @classmethod
    def from_setup(cls, setup) -> Dynamics:
        return cls(setup.layout)

    def symbolic(self, T, R) -> EqualityRows:
        import casadi as ca

        return EqualityRows(ca.horzcat(T.M, -T.J_feet.T, -T.B), -T.h)
