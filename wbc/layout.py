"""Decision variables of the whole-body QP: x = [a (nv), f (3 per foot, all feet), u (nu)].

Dimensions are fixed across ticks: swing feet keep their force variables, bounded to zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Layout:
    nv: int
    nf: int
    nu: int

    @property
    def n(self) -> int:
        return self.nv + 3 * self.nf + self.nu

    @property
    def a(self) -> slice:
        return slice(0, self.nv)

    @property
    def f(self) -> slice:
        return slice(self.nv, self.nv + 3 * self.nf)

    def foot(self, i: int) -> slice:
        start = self.nv + 3 * i
        return slice(start, start + 3)

    @property
    def u(self) -> slice:
        return slice(self.nv + 3 * self.nf, self.n)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return x[self.a], x[self.f].reshape(self.nf, 3), x[self.u]
