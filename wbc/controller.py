"""The 1 kHz whole-body controller: a reference source, the QP, and a safe fallback.

A reference source turns the measured state (and contact events) into a :class:`WbcReference`; the
QP turns that into actuator commands. When the QP fails or returns NaN, the controller holds its last
good command (the documented safe command: bounded, and what the actuators were already doing),
counts the failure and logs it; it never raises inside the loop.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from robots.robot import Robot
from wbc.qp import WbcConfig, WholeBodyQP
from wbc.reference import WbcReference

log = logging.getLogger("cursorial.wbc")


class ReferenceSource:
    """Interface of a reference source (standing, template mode, gait mode)."""

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        pass

    def reference(self, t: float, q: np.ndarray, v: np.ndarray, terms, contact: np.ndarray) -> WbcReference:
        raise NotImplementedError


@dataclass
class TickTimes:
    """Per-tick wall times (microseconds) of the controller's parts."""

    model_us: list[float] = field(default_factory=list)
    reference_us: list[float] = field(default_factory=list)
    assemble_us: list[float] = field(default_factory=list)
    solve_us: list[float] = field(default_factory=list)
    total_us: list[float] = field(default_factory=list)

    def summary(self) -> dict:
        out = {}
        for key in ("model_us", "reference_us", "assemble_us", "solve_us", "total_us"):
            arr = np.asarray(getattr(self, key))
            if arr.size:
                out[key] = {"median": float(np.median(arr)), "p99": float(np.percentile(arr, 99))}
        return out


class WholeBodyController:
    def __init__(self, robot: Robot, source: ReferenceSource, config: WbcConfig | None = None) -> None:
        self.robot = robot
        self.source = source
        self.qp = WholeBodyQP(robot, config)
        self.times = TickTimes()
        self.failures = 0
        self.ticks = 0
        self.last_u = np.zeros(robot.nu)
        self.last_reference: WbcReference | None = None
        self.last_solution = None

    def reset(self, t: float, q: np.ndarray, v: np.ndarray, u0: np.ndarray | None = None) -> None:
        self.source.reset(t, q, v)
        if u0 is not None:
            self.last_u = np.array(u0, dtype=float)

    def step(self, t: float, q: np.ndarray, v: np.ndarray, contact: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        qp = self.qp
        try:
            qp.terms.update(q, v)
            t1 = time.perf_counter()
            ref = self.source.reference(t, q, v, qp.terms, contact)
            t2 = time.perf_counter()
            qp.assemble(ref)
            t3 = time.perf_counter()
            sol = qp.solve()
            t4 = time.perf_counter()
        except (FloatingPointError, ValueError, np.linalg.LinAlgError) as exc:  # bad numbers in, not a bug
            self._fail(t, f"{type(exc).__name__}: {exc}")
            return self.last_u
        self.ticks += 1
        self.last_reference = ref
        self.last_solution = sol
        tm = self.times
        tm.model_us.append((t1 - t0) * 1e6)
        tm.reference_us.append((t2 - t1) * 1e6)
        tm.assemble_us.append((t3 - t2) * 1e6)
        tm.solve_us.append((t4 - t3) * 1e6)
        tm.total_us.append((t4 - t0) * 1e6)
        if not sol.ok:
            self._fail(t, sol.status)
            return self.last_u
        self.last_u = sol.u
        return sol.u

    def tick_info(self) -> dict:
        """Per-tick values for the simulation log."""
        sol = self.last_solution
        info = {
            "qp_ok": bool(sol.ok) if sol is not None else False,
            "qp_iterations": int(sol.iterations) if sol is not None else 0,
            "qp_contact": self.last_reference.contact.copy() if self.last_reference is not None else np.zeros(4, bool),
        }
        extra = getattr(self.source, "tick_info", None)
        if extra is not None:
            info.update(extra())
        return info

    def _fail(self, t: float, why: str) -> None:
        self.failures += 1
        if self.failures <= 5 or self.failures % 100 == 0:
            log.warning("QP failed at t=%.3f s (%s); holding the last command (%d failures)", t, why, self.failures)
