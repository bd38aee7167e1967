"""One progress display for every long command (tqdm; quiet when stderr is not a terminal)."""

from __future__ import annotations

import sys
from contextlib import contextmanager


class _Bar:
    def __init__(self, bar) -> None:
        self.bar = bar
        self._last = 0.0

    def sim_callback(self, k: int, n: int, t: float) -> None:
        """For :meth:`wbc.sim.Simulation.run`: advance in simulated seconds, 10 updates per second."""
        if self.bar is None:
            return
        if self.bar.total is None:
            self.bar.total = round(n / 1000.0, 1)
        if t - self._last >= 0.1:
            self.bar.update(round(t - self._last, 3))
            self._last = t

    def update(self, n: float = 1.0) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def set_postfix(self, **kw) -> None:
        if self.bar is not None:
            self.bar.set_postfix(**kw)


@contextmanager
def progress_bar(desc: str, total: float | None = None, unit: str = "it"):
    if not sys.stderr.isatty():
        yield _Bar(None)
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True) as bar:
        yield _Bar(bar)


def ipopt_callback(bar):
    """IPOPT iteration callback advancing a :func:`progress_bar` (None when the bar is quiet)."""
    if bar.bar is None:
        return None

    def callback(iteration: int, objective: float, infeasibility: float) -> None:
        bar.update(1)
        bar.set_postfix(obj=f"{objective:.4g}", inf=f"{infeasibility:.1e}")

    return callback
