"""The MuJoCo simulation harness: 0.5 ms physics, 1 kHz control, the actuator plant in between.

A run never dies on a bad controller tick (the controller falls back); a diverging simulation
(NaN state, MuJoCo instability) stops with a clear message, and the log up to that point is kept;
Ctrl-C stops the run and keeps the log too (status ``interrupted``).

The plant may differ from the controller's model (:mod:`wbc.sim.disturbances`): terrain edits the
scene before it is compiled, and payloads, friction and actuator changes edit the plant's own copy
of the MuJoCo model at their onset; the controller keeps the robot's models throughout.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from robots.robot import Robot
from wbc.sim.contacts import FootContacts
from wbc.sim.disturbances import FLAT, TOUCHDOWN_MIN_AIR_S, Push, check_robot, check_together, terrain_of
from wbc.sim.fast_tick import BAD_QACC, FALLEN, MJ_ERROR, NEXT_SHIFT, NONFINITE, SATURATED, FastTick
from wbc.sim.plant import Plant
from wbc.sim.sensors import SensorModel
from wbc.ticklog import writer_of

log = logging.getLogger("cursorial.sim")


def _mujoco_warning(message: str) -> None:
    log.warning("MuJoCo: %s", message.strip())


def route_mujoco_warnings(mujoco) -> None:
    """Send MuJoCo's warnings (NaN controls, instabilities) to this module's log instead of letting
    MuJoCo append them to a ``MUJOCO_LOG.TXT`` in the working directory. Process-wide, idempotent."""
    if mujoco.get_mju_user_warning() is not _mujoco_warning:
        mujoco.set_mju_user_warning(_mujoco_warning)


def _step(m, d, substeps: int, k: int, stamps: np.ndarray, physics: np.ndarray) -> None:
    """MuJoCo's step of tick ``k``, stamped for the bench (``SimConfig.time_ticks``): the tick's start
    in ``stamps`` and the step's own time in ``physics`` (s)."""
    import mujoco

    stamps[k] = t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=substeps)
    physics[k] = time.perf_counter() - t0


@dataclass(frozen=True)
class SimConfig:
    duration_s: float = 10.0
    control_dt_s: float = 0.001
    sensors: SensorModel = SensorModel()
    #: the run counts as a fall when the trunk gets this low above the ground under it (fraction of
    #: standing height) ...
    fall_height_fraction: float = 0.5
    #: ... or tilts this far (rad, pitch or roll)
    fall_tilt_rad: float = 1.2
    log_every_ticks: int = 1
    #: :mod:`wbc.sim.disturbances` applied to the plant
    disturbances: tuple = ()
    #: terrain is built up to this x (m); None: 200 m
    track_length_m: float | None = None
    #: the harness's own per-tick work (state read, finite check, foot contacts, fall check, clip,
    #: its log row) in compiled C (:mod:`wbc.sim.fast_tick`) when it can be built; False: the
    #: readable Python loop it reproduces bit for bit (the tests' reference)
    compiled_tick: bool = True
    #: record, per tick, a ``time.perf_counter`` stamp (s) just before MuJoCo's step and the step's
    #: wall time (s) in ``SimLog.tick_stamps_s`` and ``SimLog.physics_s`` (``cursorial bench``'s
    #: breakdown; nothing else changes)
    time_ticks: bool = False


class SimLog:
    """Arrays per logged tick (world frame, SI units), preallocated for the whole run; ``status``
    says how the run ended. ``arrays()`` gives the logged ticks. Each channel is declared once,
    before the run (:meth:`channel`, the log's side of :mod:`wbc.ticklog`)."""

    BASE = ("t", "q", "v", "u_cmd", "u", "contact", "foot_forces")

    def __init__(self, capacity: int = 0) -> None:
        self.capacity = int(capacity)
        self.n = 0
        self._data: dict[str, np.ndarray] = {}
        self.status = "running"
        self.fell = False
        self.fall_time_s: float | None = None
        self.wall_s = 0.0
        self.interrupted = False
        #: which loop ran: "compiled" (:mod:`wbc.sim.fast_tick`) or "readable"
        self.tick_kind = ""
        #: what each disturbance did to the plant (``report`` of :mod:`wbc.sim.disturbances`)
        self.disturbances: list[dict] = []
        #: with ``SimConfig.time_ticks``, per tick run: the stamp before MuJoCo's step and the
        #: step's wall time (s); empty otherwise
        self.tick_stamps_s = np.zeros(0)
        self.physics_s = np.zeros(0)

    def channel(self, name: str, shape: tuple[int, ...] = (), dtype: type | np.dtype = np.float64) -> np.ndarray:
        """The array of channel ``name`` for the whole run, ``(capacity, *shape)`` of ``dtype``
        (zeros); its producer writes row ``n`` of each logged tick."""
        if name in self._data:
            raise ValueError(f"log channel {name!r} declared twice")
        arr = self._data[name] = np.zeros((max(self.capacity, 1), *shape), dtype=dtype)
        return arr

    def advance(self) -> None:
        self.n += 1

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: self._data[k][: self.n] for k in self.BASE if k in self._data}
        for k, val in self._data.items():
            if k not in out:
                out[k] = val[: self.n]
        return out

    def __getattr__(self, name: str):  # log.t, log.q, ... as arrays of the logged ticks
        data = self.__dict__.get("_data")
        if data is not None and name in data:
            return data[name][: self.n]
        raise AttributeError(name)


class TickLogger:
    """Writes one logged tick into a :class:`SimLog`: the harness's channels (state, commands,
    contacts, the measured state when the sensing is not ideal, the actuators' state when a
    disturbance changes their gain), then the controller's (its ``log_writer``, :mod:`wbc.ticklog`).
    Every channel is declared before the run; a tick writes rows of the preallocated arrays
    (``tick``) and makes no arrays of its own."""

    def __init__(self, sim: Simulation, slog: SimLog) -> None:
        self.sim, self.slog = sim, slog
        robot, m = sim.robot, sim.m
        nf = len(robot.feet)
        ch = slog.channel
        a_t, a_q, a_v = memoryview(ch("t")), ch("q", (robot.nq,)), ch("v", (robot.nv,))
        a_ucmd, a_u = ch("u_cmd", (robot.nu,)), ch("u", (m.nu,))
        a_contact, a_forces = ch("contact", (nf,), bool), ch("foot_forces", (nf, 3))
        measured = sim._log_measured
        if measured:
            a_qm, a_vm = ch("q_measured", (robot.nq,)), ch("v_measured", (robot.nv,))
            a_cm = ch("contact_measured", (nf,), bool)
        activation = self._activation_writer() if sim._log_activation else None
        controller = writer_of(sim.controller, slog)
        actuator_force = sim.d.actuator_force  # a view into MjData
        #: the harness's own channels, which the compiled tick writes (:mod:`wbc.sim.fast_tick`)
        self.base = (slog._data["t"], a_q, a_v, a_ucmd, a_u, a_contact, a_forces)

        def rest(n, qm, vm, cm) -> None:
            if measured:
                a_qm[n] = qm
                a_vm[n] = vm
                a_cm[n] = cm
            if activation is not None:
                activation(n)
            if controller is not None:
                controller(n)

        #: what the compiled tick leaves to Python: the measured state, the actuators' state, the
        #: controller's channels (None when there are none)
        self.rest = rest if measured or activation is not None or controller is not None else None
        #: ``rest`` reads MuJoCo's data after the clip (the actuators' state): it must run between
        #: the clip and the step
        self.rest_reads_mujoco = activation is not None
        extra = self.rest

        def tick(t, q, v, u_cmd, contact, forces, qm, vm, cm) -> None:
            n = slog.n
            a_t[n] = t
            a_q[n] = q
            a_v[n] = v
            a_ucmd[n] = u_cmd
            a_u[n] = actuator_force
            a_contact[n] = contact
            a_forces[n] = forces
            if extra is not None:
                extra(n, qm, vm, cm)
            slog.n = n + 1

        self.tick = tick

    def _activation_writer(self):
        """The actuators' state and the force MuJoCo delivers from it, both now."""
        sim = self.sim
        mujoco, sc, m = sim._mujoco, sim._scratch, sim.m
        act = self.slog.channel("actuator_activation", (m.na if m.na else m.nu,))
        force = self.slog.channel("actuator_force_now", (m.nu,))

        def write(n: int) -> None:
            mujoco.mj_copyData(sc, m, sim.d)
            mujoco.mj_forward(m, sc)
            act[n] = sc.act if m.na else sc.ctrl
            force[n] = sc.actuator_force

        return write


def trunk_tilt(robot: Robot, q: np.ndarray) -> tuple[float, float]:
    """(pitch, roll) of the trunk (rad)."""
    return robot.root_kind.tilt(q)


class Simulation:
    """``controller`` offers ``reset(t, q, v, u0)``, ``step(t, q, v, contact) -> u`` and optionally
    ``log_writer(log)`` (its per-tick channels, :mod:`wbc.ticklog`) and ``terms`` (its
    :class:`~wbc.compiled_terms.CompiledTickTerms` of the tick, whose actuator envelope the plant
    applies while the controller measures the true state and the plant's actuators are nominal;
    otherwise the plant computes the envelope at the true rod speeds)."""

    def __init__(self, robot: Robot, controller, config: SimConfig | None = None, observers=()) -> None:
        import mujoco

        route_mujoco_warnings(mujoco)
        self._mujoco = mujoco
        self.robot = robot
        self.controller = controller
        self.config = cfg = config or SimConfig()
        self.disturbances = tuple(cfg.disturbances)
        check_together(self.disturbances)
        check_robot(self.disturbances, robot)
        self.terrain = terrain_of(self.disturbances)
        self.m = self._plant_model()
        self.d = mujoco.MjData(self.m)
        self._scratch = mujoco.MjData(self.m)
        delay = sum(x.delay_ticks for x in self.disturbances) + cfg.sensors.latency_ticks
        self.plant = Plant(robot, cfg.sensors, max_delay_ticks=delay + cfg.sensors.contact_delay_ticks)
        self.contacts = FootContacts(robot, model=self.m)
        self.observers = list(observers)  # callables (sim, t) run every tick, e.g. a video recorder
        self.substeps = max(1, round(cfg.control_dt_s / self.m.opt.timestep))
        self.perturbations: list = []  # (t_start, t_end, body, world force (3,)) pushes
        self.trunk_body = self.m.body(robot.trunk_frame).id
        self.foot_geoms = self.contacts.foot_geoms
        self.ground_geoms = np.flatnonzero(self.m.geom_bodyid == 0)
        self._pushes = [PushDriver(p, self) for p in self.disturbances if isinstance(p, Push)]
        self._onsets = sorted((x for x in self.disturbances if x.KIND in ("plant", "sensor")), key=lambda x: x.onset_s)
        self._log_measured = not cfg.sensors.ideal or any(x.KIND == "sensor" for x in self.disturbances)
        self._log_activation = any(x.FAMILY == "force-gain" for x in self.disturbances)
        self.onset_times: dict[str, float] = {}
        self.plant_mass_kg = self.total_mass_kg()
        self._state: dict[int, dict] = {}

    def state_of(self, disturbance) -> dict:
        """A disturbance's own memory for this run (the disturbances themselves are frozen values)."""
        return self._state.setdefault(id(disturbance), {})

    # -- the plant's model --
    def _plant_model(self):
        robot, cfg = self.robot, self.config
        if self.terrain is not FLAT:
            from robots.loader import compile_spec

            spec = robot.plant_spec()
            y_half = 2.0 if robot.root_kind.lateral_axes else 0.5
            self.terrain.edit(spec, cfg.track_length_m or 200.0, y_half)
            return compile_spec(spec, robot.description)
        if any(x.KIND == "plant" for x in self.disturbances):
            return copy.copy(robot.mj_model)  # the plant's own copy: onsets edit it
        return robot.mj_model

    def refresh_constants(self) -> None:
        """After an edit of masses or inertias: MuJoCo's derived constants (subtree masses, the
        constraint solver's inverse weights), computed on scratch data so the run's state stays."""
        self._mujoco.mj_setConst(self.m, self._scratch)

    def total_mass_kg(self) -> float:
        return float(self.m.body_subtreemass[0])

    def momentum(self) -> np.ndarray:
        """Linear momentum of the whole robot now (N s, world), from the current state."""
        mujoco, s = self._mujoco, self._scratch
        mujoco.mj_copyData(s, self.m, self.d)
        mujoco.mj_forward(self.m, s)
        mujoco.mj_subtreeVel(self.m, s)
        return self.m.body_subtreemass[0] * s.subtree_linvel[0].copy()

    def actuator_rates(self) -> np.ndarray:
        """True actuator rates (cylinder rod speeds, joint speeds) at the current velocity, with the
        moment arms of the last physics step (``actuator_moment``, (ds/dq)^T for the cylinders)."""
        m, d = self.m, self.d
        if not hasattr(self, "_moment"):
            self._moment = np.zeros((m.nu, m.nv))
        self._mujoco.mju_sparse2dense(
            self._moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind
        )
        return self._moment @ d.qvel

    def set_state(self, q: np.ndarray, v: np.ndarray, u0: np.ndarray | None = None) -> None:
        mujoco = self._mujoco
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[:], self.d.qvel[:] = self.robot.to_mujoco(q, v)
        if u0 is not None and self.m.na:
            self.d.act[:] = u0
        mujoco.mj_forward(self.m, self.d)

    def push(self, t_start: float, duration_s: float, force_n, body: str | None = None) -> None:
        self.perturbations.append((t_start, t_start + duration_s, body or self.robot.trunk_frame, np.asarray(force_n)))

    def height_above_ground(self, q: np.ndarray) -> float:
        x, y, z = self.robot.root_kind.position(q)
        if self.terrain is FLAT:
            return z
        return z - float(self.terrain.height(x, y))

    def run(self, progress=None) -> SimLog:
        """Simulate ``config.duration_s``: per 1 ms tick measure, disturb, control, log, step.

        The loop's own cost is kept low (docs/bench.md has what it costs): the state read, the
        finite check, the foot contacts, the fall check, the clip and the harness's log row are two
        compiled calls per tick over preallocated arrays (:mod:`wbc.sim.fast_tick`,
        ``SimConfig.compiled_tick``); the readable loop (:meth:`_loop_readable`) does the same in
        Python and numpy, bit for bit. The log writes into its preallocated arrays
        (:class:`TickLogger`, :mod:`wbc.ticklog`), and the disturbances' and sensors' hooks run only
        when a run has them."""
        m, d, cfg = self.m, self.d, self.config
        n_ticks = int(round(cfg.duration_s / cfg.control_dt_s))
        slog = SimLog(capacity=-(-n_ticks // cfg.log_every_ticks))
        logger = TickLogger(self, slog)
        fast = FastTick.of(self, check_height=self.terrain is FLAT) if cfg.compiled_tick else None
        #: the run's compiled tick (None: the readable loop), e.g. for an observer to read
        self.fast_tick = fast
        q, v = self.robot.from_mujoco(d.qpos, d.qvel)
        self.controller.reset(d.time, q, v, u0=d.act.copy() if m.na else None)
        if cfg.time_ticks:
            slog.tick_stamps_s, slog.physics_s = np.zeros(n_ticks), np.zeros(n_ticks)
        t_wall = time.perf_counter()
        try:
            slog.tick_kind = "readable" if fast is None else "compiled"
            if fast is None:
                self._loop_readable(slog, logger, n_ticks, progress)
            else:
                self._loop_compiled(fast, slog, logger, n_ticks, progress)
        except KeyboardInterrupt:
            slog.status = f"interrupted at t={d.time:.3f} s"
            slog.interrupted = True
            log.warning("simulation %s; keeping the log so far", slog.status)
        slog.wall_s = time.perf_counter() - t_wall
        if cfg.time_ticks:
            ran = int(np.count_nonzero(slog.tick_stamps_s))  # the stamps of the steps taken, in order
            slog.tick_stamps_s, slog.physics_s = slog.tick_stamps_s[:ran], slog.physics_s[:ran]
        arrays = slog.arrays()
        slog.disturbances = [x.report(self, arrays) for x in self.disturbances]
        return slog

    def _onsets_due(self, t: float, onsets: list) -> None:
        """Apply the disturbances whose onset is ``t`` (or passed), in order."""
        while onsets and t >= onsets[0].onset_s - 1e-9:
            x = onsets.pop(0)
            x.apply(self)
            self.onset_times[x.spec()] = float(t)
            log.info("disturbance %s from t=%.3f s", x.spec(), t)

    def _plant_envelope(self, u_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plant's force bounds at the true actuator rates (and the reduced supply's count)."""
        plant = self.plant
        rates = self.actuator_rates()
        lo, hi = plant.envelope(rates)
        if plant.supply_factor != 1.0:
            nominal = np.clip(u_cmd, *self.robot.actuation.bounds_at_rates(rates))
            plant.supply_clipped_ticks += bool((np.clip(nominal, lo, hi) != nominal).any())
        return lo, hi

    def _diverged(self, slog: SimLog, why: str) -> None:
        slog.status = f"diverged: {why}"
        log.error("simulation %s; keeping the log so far", slog.status)

    def _fell(self, slog: SimLog, t: float) -> None:
        slog.fell = True
        slog.fall_time_s = float(t)
        slog.status = f"fell at t={t:.3f} s"

    def _loop_readable(self, slog: SimLog, logger: TickLogger, n_ticks: int, progress) -> None:
        """The tick in Python and numpy: the reference of :meth:`_loop_compiled`."""
        mujoco, m, d, robot, cfg = self._mujoco, self.m, self.d, self.robot, self.config
        z_stand = robot.q_standing[robot.root_kind.height_index]
        plant, pushes, onsets = self.plant, self._pushes, list(self._onsets)
        qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl  # views into MjData, valid for the whole run
        warnings = d.warning.number
        bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        from_mujoco, measure_contacts, controller = robot.from_mujoco, self.contacts.measure, self.controller
        isfinite = math.isfinite
        tilt, position = robot.root_kind.tilt, robot.root_kind.position
        fall_height = cfg.fall_height_fraction * z_stand
        fall_tilt, log_every, substeps = cfg.fall_tilt_rad, cfg.log_every_ticks, self.substeps
        observers, perturbations = self.observers, self.perturbations
        log_tick = logger.tick
        clip = plant.clip
        flat = self.terrain is FLAT
        # both change only at a disturbance's onset
        own_envelope, exact_sensing = plant.own_envelope, plant.exact_sensing
        timed, stamps, physics = cfg.time_ticks, slog.tick_stamps_s, slog.physics_s
        for k in range(n_ticks):
            t = d.time
            q, v = from_mujoco(qpos, qvel)
            if not isfinite(sum(q.tolist()) + sum(v.tolist())):  # a NaN or inf anywhere shows in the sum
                self._diverged(slog, f"non-finite state at t={t:.4f} s")
                return
            contact, forces = measure_contacts(m, d)
            if onsets and t >= onsets[0].onset_s - 1e-9:
                self._onsets_due(t, onsets)
                own_envelope, exact_sensing = plant.own_envelope, plant.exact_sensing
            qm, vm, cm = (q, v, contact) if exact_sensing else plant.measure(q, v, contact)
            u_cmd = controller.step(t, qm, vm, cm)
            terms = getattr(controller, "terms", None)
            if own_envelope or terms is None:
                lo, hi = self._plant_envelope(u_cmd)
            else:  # the controller measured the true state: its envelope is the plant's
                lo, hi = terms.force_lo, terms.force_hi
            ctrl[:] = clip(u_cmd, lo, hi)
            if perturbations or pushes:
                self._apply_pushes(t)
                for p in pushes:
                    p.tick(k, t, contact, forces)
            if k % log_every == 0:
                log_tick(t, q, v, u_cmd, contact, forces, qm, vm, cm)
            if observers:
                for obs in observers:
                    obs(self, t)
            _step(m, d, substeps, k, stamps, physics) if timed else mujoco.mj_step(m, d, nstep=substeps)
            if warnings[bad_qacc]:
                self._diverged(slog, f"MuJoCo reported bad accelerations at t={d.time:.4f} s")
                return
            pitch, roll = tilt(q)
            height = position(q)[2] if flat else self.height_above_ground(q)
            if height < fall_height or max(abs(pitch), abs(roll)) > fall_tilt:
                self._fell(slog, t)
                return
            if progress is not None:
                progress(k, n_ticks, t)
        slog.status = "completed"

    def _loop_compiled(self, fast: FastTick, slog: SimLog, logger: TickLogger, n_ticks: int, progress) -> None:
        """:meth:`_loop_readable` with its state read, finite check, contacts, fall check, clip, log
        row and MuJoCo's step in one C call per tick (:mod:`wbc.sim.fast_tick` ``advance``: the
        clip, the row, the step, the next tick's measurement). When something runs between the clip
        and the step (pushes, observers, the actuators' state logged), the tick is two C calls
        around the binding's ``mj_step``. The controller gets copies of the state and the contact
        flags, as it gets new arrays there."""
        mujoco, m, d, robot, cfg = self._mujoco, self.m, self.d, self.robot, self.config
        z_stand = robot.q_standing[robot.root_kind.height_index]
        plant, pushes, onsets = self.plant, self._pushes, list(self._onsets)
        warnings = d.warning.number
        bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        controller = self.controller
        fall_height = cfg.fall_height_fraction * z_stand  # the C code checks it too, on flat ground
        log_every, substeps = cfg.log_every_ticks, self.substeps
        observers, perturbations = self.observers, self.perturbations
        fast.log_into(*logger.base)
        log_rest, rest_reads_mujoco = logger.rest, logger.rest_reads_mujoco
        timed, stamps, physics = cfg.time_ticks, slog.tick_stamps_s, slog.physics_s
        if timed:
            fast.time_into(stamps, physics)
        measure, command, advance, ctx, bounds = (
            fast.measure_c,
            fast.command_c,
            fast.advance_c,
            fast.context,
            fast.bounds,
        )
        q_now, v_now, contact_now, forces, u_in = fast.q, fast.v, fast.contact, fast.forces, fast.u_cmd
        lo_held = hi_held = None
        flat = self.terrain is FLAT
        own_envelope, exact_sensing = plant.own_envelope, plant.exact_sensing
        # something runs between the clip and MuJoCo's step: the two-call tick (a disturbance's
        # onset can add pushes or observers)
        between = bool(perturbations or pushes or observers or rest_reads_mujoco)
        measured = -1  # this tick's measurement, when the last advance made it
        for k in range(n_ticks):
            t = d.time
            if measured < 0:
                measured = measure(ctx)
            if measured & NONFINITE:
                self._diverged(slog, f"non-finite state at t={t:.4f} s")
                return
            q, v, contact = q_now.copy(), v_now.copy(), contact_now.copy()
            if onsets and t >= onsets[0].onset_s - 1e-9:
                self._onsets_due(t, onsets)
                own_envelope, exact_sensing = plant.own_envelope, plant.exact_sensing
                between = bool(perturbations or pushes or observers or rest_reads_mujoco)
            qm, vm, cm = (q, v, contact) if exact_sensing else plant.measure(q, v, contact)
            u_cmd = controller.step(t, qm, vm, cm)
            terms = getattr(controller, "terms", None)
            if own_envelope or terms is None:
                lo, hi = self._plant_envelope(u_cmd)
            else:
                lo, hi = terms.force_lo, terms.force_hi
            if lo is not lo_held or hi is not hi_held:
                bounds(lo, hi)
                lo_held, hi_held = lo, hi
            u_in[:] = u_cmd
            row = slog.n if k % log_every == 0 else -1
            if not between:
                if row >= 0:
                    if log_rest is not None:  # the producers' channels, the measured state: not MuJoCo's
                        log_rest(row, qm, vm, cm)
                    slog.n = row + 1
                out = advance(ctx, row, k)  # ctrl, the log row, the step, the next measurement
                if out & SATURATED:
                    plant.saturated_ticks += 1
                if out & MJ_ERROR:
                    raise mujoco.FatalError(fast.error())
                if out & BAD_QACC:
                    self._diverged(slog, f"MuJoCo reported bad accelerations at t={d.time:.4f} s")
                    return
                if measured & FALLEN or (not flat and self.height_above_ground(q) < fall_height):
                    self._fell(slog, t)
                    return
                measured = out >> NEXT_SHIFT
                if progress is not None:
                    progress(k, n_ticks, t)
                continue
            if command(ctx, row):  # MuJoCo's ctrl, and the harness's log row when row >= 0
                plant.saturated_ticks += 1  # (its other bit, arrays not set, cannot be: both set above)
            if perturbations or pushes:
                self._apply_pushes(t)
                for p in pushes:
                    p.tick(k, t, contact, forces)
            if row >= 0:
                if log_rest is not None:
                    log_rest(row, qm, vm, cm)
                slog.n = row + 1
            if observers:
                for obs in observers:
                    obs(self, t)
            _step(m, d, substeps, k, stamps, physics) if timed else mujoco.mj_step(m, d, nstep=substeps)
            if warnings[bad_qacc]:
                self._diverged(slog, f"MuJoCo reported bad accelerations at t={d.time:.4f} s")
                return
            if measured & FALLEN or (not flat and self.height_above_ground(q) < fall_height):
                self._fell(slog, t)
                return
            measured = -1
            if progress is not None:
                progress(k, n_ticks, t)
        slog.status = "completed"

    def _apply_pushes(self, t: float) -> None:
        if not self.perturbations and not self._pushes:
            return
        self.d.xfrc_applied[:] = 0.0
        for t0, t1, body, f in self.perturbations:
            if t0 <= t < t1:
                bid = self.m.body(body).id
                self.d.xfrc_applied[bid, :3] += f


class PushDriver:
    """Runs one :class:`~wbc.sim.disturbances.Push`: finds its start (time, or stride phase from the
    first foot's touch-downs), applies its force on the trunk's centre of mass for a whole number of
    ticks, and measures the momentum change of the whole robot over the window."""

    def __init__(self, push: Push, sim: Simulation) -> None:
        self.push, self.sim = push, sim
        dt = sim.config.control_dt_s
        self.n_ticks = max(1, int(round(push.duration_s / dt)))
        self.dt = dt
        self.force_n = np.asarray(push.impulse_n_s) / (self.n_ticks * dt)
        self.start_k: int | None = None
        self.start_t: float | None = None
        self.phase_at_start: float | None = None
        self._k_end: int | None = None
        self._fl_last: float | None = None
        self._fl_period: float | None = None
        self._prev_contact = True  # a foot in contact at the start has not touched down
        self._air_since: float | None = None
        self._prev_phase = -1.0
        self.p0 = self.p1 = None
        self.ground = np.zeros(3)
        self.done = False

    def _stride_phase(self, t: float) -> float | None:
        if self._fl_last is None or not self._fl_period:
            return None
        return (t - self._fl_last) / self._fl_period

    def tick(self, k: int, t: float, contact: np.ndarray, forces: np.ndarray) -> None:
        if self.done:
            return
        sim, push = self.sim, self.push
        c = bool(contact[0])
        if not c and self._prev_contact:
            self._air_since = t
        touchdown = c and not self._prev_contact and self._air_since is not None
        touchdown = touchdown and t - self._air_since >= TOUCHDOWN_MIN_AIR_S - 1e-9  # not the impact's chatter
        self._prev_contact = c
        if touchdown:
            if self._fl_last is not None:
                self._fl_period = t - self._fl_last
            self._fl_last = t
        phase = self._stride_phase(t)
        if self.start_k is None and t >= push.t_s - 1e-9:
            if push.phase is None:
                start = True
            elif phase is None:
                start = False
            elif push.phase == 0.0:
                start = touchdown
            else:
                start = phase >= push.phase and (self._prev_phase < push.phase or touchdown)
            if start:
                self.start_k, self.start_t, self.phase_at_start = k, float(t), phase
                self._k_end = k + self.n_ticks
                self.p0 = sim.momentum()
                log.info("push %s starts at t=%.3f s", push.spec(), t)
        if phase is not None:
            self._prev_phase = phase
        if self.start_k is not None:
            if k < self._k_end:
                sim.d.xfrc_applied[sim.trunk_body, :3] += self.force_n
                self.ground += forces.sum(axis=0) * self.dt
            else:
                self.p1 = sim.momentum()
                self.done = True

    def report(self) -> dict:
        push = self.push
        out = {"commanded_impulse_n_s": list(push.impulse_n_s)}
        if self.start_k is None:
            out["applied"] = False
            out["why"] = (
                "the run ended before the push's start"
                if push.phase is None
                else "no stride phase measured after T (fewer than two touch-downs of the first foot)"
            )
            return out
        window = self.n_ticks * self.dt
        out.update(
            {
                "applied": True,
                "start_s": self.start_t,
                "stride_phase_at_start": self.phase_at_start,
                "window_s": window,
                "applied_impulse_n_s": (self.force_n * window).tolist(),
            }
        )
        if self.p1 is None:
            out["why_not_measured"] = "the run ended during the push"
            return out
        mass = self.sim.plant_mass_kg
        gravity = np.array([0.0, 0.0, -mass * 9.81 * window])
        dp = self.p1 - self.p0
        felt = dp - gravity - self.ground
        J = np.asarray(push.impulse_n_s)
        out.update(
            {
                "momentum_change_n_s": dp.tolist(),
                "gravity_impulse_n_s": gravity.tolist(),
                "ground_impulse_n_s": self.ground.tolist(),
                "felt_impulse_n_s": felt.tolist(),
                "felt_along_commanded_ratio": float(felt @ J / (J @ J)) if J @ J > 0 else None,
            }
        )
        return out
