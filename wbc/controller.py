"""The 1 kHz whole-body controller: a reference source, the QP, and a safe fallback.

A reference source turns the measured state (and contact events) into a :class:`WbcReference`; the
QP turns that into actuator commands. When the QP fails (no solution within its iterations, or NaN),
the controller falls back, counts it and logs it; it never raises inside the loop:

1. the same tick is solved again with the stance feet as a heavily weighted cost instead of
   equalities (always feasible: it lets a foot that cannot be held slip a little);
2. if that one does not converge either, its last iterate is used when it is finite (the soft
   problem is always feasible, so the iterate is close to its optimum), clipped to the actuator
   envelope;
3. if nothing finite is left, or the state itself is not finite, the last good command is held
   (bounded, and what the actuators were already doing).

Only bad numbers take these paths: a non-finite state (checked before anything uses it), holes
in the reference (zeroed), ProxSuite not solving (its status), and the errors numerical routines
raise on bad numbers (``numpy.linalg.LinAlgError``, ``FloatingPointError``). Anything else, a shape
error for instance, is a bug and surfaces.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from robots.robot import Robot
from wbc.attitude import AttitudeFilter
from wbc.qp import WbcConfig, WholeBodyQP
from wbc.reference import WbcReference
from wbc.ticklog import writer_of

log = logging.getLogger("cursorial.wbc")


class ReferenceSource:
    """Interface of a reference source (standing, template mode, gait mode). A source with per-tick
    values to log offers ``log_writer(log)`` (:mod:`wbc.ticklog`); the controller's writer calls it."""

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        pass

    def reference(self, t: float, q: np.ndarray, v: np.ndarray, terms, contact: np.ndarray) -> WbcReference:
        raise NotImplementedError

    def summary(self, duration_s: float) -> dict:
        """What the source reports of a run (``summary.json``); nothing by default."""
        return {}

    def use_foot_placement(self) -> bool:
        """Switch to holding the speed by foot placement if the source can (True: it did, and needs
        the actuators' full strokes); a source with a speed law of its own keeps it (False)."""
        return False

    def reach_late_feet(self, speed_m_s: float) -> None:
        """A foot the source has on the ground that has not touched it yet reaches down at ``speed_m_s``
        (m/s) from now on; a source without such feet ignores it."""

    def free_straight_path(self, offset_m: float) -> None:
        """Without a steering command, let the trunk be at most ``offset_m`` off its path before the path
        shifts with it (:attr:`wbc.sources.heading.HeadingFrame.straight_offset_m`); a source without a
        heading frame ignores it."""

    def snap_stride_clock_within(self, window: float) -> None:
        """A touch-down moves the source's stride clock to the foot's planned touch-down only when it is
        within ``window`` (fraction of a stride) of it, from now on; a source without a stride clock
        ignores it."""


def _stance_foot_faster(v_feet: np.ndarray, contact: np.ndarray, speed_m_s: float) -> bool:
    """Whether a foot in ``contact`` moves faster than ``speed_m_s`` (``v_feet``: n_feet x 3, m/s). Plain
    floats over the few feet: about 1 us a tick, where numpy's boolean index and einsum took 9."""
    limit = speed_m_s * speed_m_s
    for on, (x, y, z) in zip(contact.tolist(), v_feet.reshape(-1, 3).tolist(), strict=True):
        if on and x * x + y * y + z * z > limit:
            return True
    return False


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
        self.failures = 0  # ticks on which the primary QP failed
        self.soft_fallbacks = 0  # ... and the soft-contact QP gave the command
        self.iterate_fallbacks = 0  # ... and the soft QP's unconverged iterate gave it
        self.held = 0  # ... and the last good command was held
        self.moving_soft = 0  # ticks given to the soft-contact QP because a stance foot moved
        self.reference_faults = 0  # ticks whose reference had non-finite values
        self.ticks = 0
        from dataclasses import replace

        self.fallback_qp = WholeBodyQP(robot, replace(self.qp.config, soft_contacts=True), terms=self.qp.terms)
        tau = self.qp.config.attitude_filter_s
        self.attitude = None if tau is None else AttitudeFilter(robot, tau)
        self.last_u = np.zeros(robot.nu)
        self.last_reference: WbcReference | None = None
        self.last_solution = None

    @property
    def terms(self):
        """This tick's Pinocchio terms (the harness reads the actuator envelope from them)."""
        return self.qp.terms

    def reset(self, t: float, q: np.ndarray, v: np.ndarray, u0: np.ndarray | None = None) -> None:
        if self.attitude is not None:
            self.attitude.reset()
        self.source.reset(t, q, v)
        if u0 is not None:
            self.last_u = np.array(u0, dtype=float)

    def step(self, t: float, q: np.ndarray, v: np.ndarray, contact: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        qp = self.qp
        if self.attitude is not None:  # the orientation fused with the gyro (the source sees it too)
            q = self.attitude.estimate(t, q, v)
        try:
            qp.terms.update(q, v)
            if not math.isfinite(qp.terms.state_sum[0]):  # a NaN or inf in q or v (a numpy sum costs 3 us here)
                self.failures += 1
                self.held += 1
                self._log(t, "non-finite state", "holding the last command")
                return self.last_u
            t1 = time.perf_counter()
            ref = self.source.reference(t, q, v, qp.terms, contact)
            if not math.isfinite(float(ref.forces_n.sum() + ref.feet_position_m.sum())):  # NaN/inf show in the sum
                self.reference_faults += 1  # a reference with holes: keep the rest, zero the holes
                log.warning("non-finite reference at t=%.3f s (%d so far); zeroed", t, self.reference_faults)
                np.nan_to_num(ref.forces_n, copy=False)
                np.nan_to_num(ref.feet_position_m, copy=False)
            t2 = time.perf_counter()
            vmax = qp.config.soft_above_foot_speed_m_s
            if vmax is not None and _stance_foot_faster(qp.terms.v_feet, ref.contact, vmax):
                qp = self.fallback_qp
                self.moving_soft += 1
            qp.assemble(ref)
            t3 = time.perf_counter()
            sol = qp.solve()
            t4 = time.perf_counter()
        except (FloatingPointError, np.linalg.LinAlgError) as exc:  # bad numbers in, not a bug
            self.failures += 1
            self.held += 1
            self._log(t, f"{type(exc).__name__}: {exc}", "holding the last command")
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
            self.failures += 1
            if qp is self.fallback_qp:  # the tick was the soft QP's already (a moving stance foot)
                soft = sol
            else:
                self.fallback_qp.assemble(ref)
                soft = self.fallback_qp.solve()
            if soft.ok:
                self.soft_fallbacks += 1
                self._log(t, sol.status, "used the soft-contact QP")
                self.last_u = soft.u
                return soft.u
            if np.all(np.isfinite(soft.u)):
                self.iterate_fallbacks += 1
                self._log(t, sol.status, "used the soft-contact QP's last iterate")
                u = np.clip(soft.u, qp.terms.force_lo, qp.terms.force_hi)
                self.last_u = u
                return u
            self.held += 1
            self._log(t, sol.status, "holding the last command")
            return self.last_u
        self.last_u = sol.u
        return sol.u

    def log_writer(self, log):
        """Per-tick values for the simulation log (:mod:`wbc.ticklog`): the QP's outcome, contacts
        and forces, the actuators' strokes and rates, then the source's channels."""
        nf, terms = len(self.robot.feet), self.qp.terms
        ok = memoryview(log.channel("qp_ok", (), bool))  # numbers through memoryviews: no numpy call each
        iterations = memoryview(log.channel("qp_iterations", (), np.int64))
        contact = log.channel("qp_contact", (nf,), bool)
        forces = log.channel("qp_forces_n", (nf, 3))
        strokes = log.channel("strokes_m", terms.strokes.shape)
        rates = log.channel("rod_speed_m_s", terms.actuator_rates.shape)
        source = writer_of(self.source, log)

        def write(n: int) -> None:
            sol, ref = self.last_solution, self.last_reference
            if sol is not None:  # before the first solve: False, 0 and zeros
                ok[n] = sol.ok
                iterations[n] = sol.iterations
                forces[n] = sol.f
            if ref is not None:
                contact[n] = ref.contact
            strokes[n] = terms.strokes
            rates[n] = terms.actuator_rates
            if source is not None:
                source(n)

        return write

    def _log(self, t: float, why: str, action: str) -> None:
        if self.failures <= 5 or self.failures % 100 == 0:
            log.warning("QP failed at t=%.3f s (%s); %s (%d failures so far)", t, why, action, self.failures)


class ConstantCommand:
    """The controller switched off: the same actuator command every tick (zero by default). The
    harness clips it to the plant's own envelope. For tests of the plant and its disturbances."""

    def __init__(self, robot: Robot, command: np.ndarray | None = None) -> None:
        self.command = np.zeros(robot.nu) if command is None else np.asarray(command, dtype=float)
        self.failures = 0

    def reset(self, t: float, q: np.ndarray, v: np.ndarray, u0: np.ndarray | None = None) -> None:
        pass

    def step(self, t: float, q: np.ndarray, v: np.ndarray, contact: np.ndarray) -> np.ndarray:
        return self.command
