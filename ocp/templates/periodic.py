"""Periodic strides: fixed points of the stride (Poincare) map by Newton, Floquet multipliers, export.

Section: the apex (``vz = 0``) of the flight in the last state of the schedule (the flight before the
first group's touch-down). Section coordinates ``y = (z, pitch, vx, pitch_rate)``; ``x`` is cyclic
and ``vz = 0`` on the section.

The stride map is the template under its controller with the controller's stride-to-stride memory
(stance-time and air-time estimates, integral terms, differential-thrust force) held at the
operating point (``TemplateController(adapt=False)``): a function of the body state alone, smooth
because every event is located exactly and commands are recomputed at events. The timing memory is
made consistent with the orbit itself (stance time = the orbit's stance, air time = period - stance)
by a short outer iteration, so re-simulating the orbit with these estimates reproduces it.
The speed is imposed through the speed set-point seen by the map (an extra unknown): the P term then
supplies the foot placement bias that the integral term supplies in closed loop.

``stride`` (and ``export``, its file form) gives the reference the OCP needs: one stride of body
trajectory (``t, x, z, pitch`` and rates), per-leg world-frame ground-reaction forces keyed by robot
leg (FL, FR, HL, HR: a bound's front virtual leg maps to FL and FR, each carrying half), per-leg
touch-down / lift-off times, period and stride length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp import OcpError

from .controller import LIFTOFF, TOUCHDOWN, TemplateController
from .engine import TemplateEngine
from .params import TemplateModel


@dataclass
class Orbit:
    """A periodic stride and its stability."""

    model: TemplateModel
    section_state: np.ndarray  # (z, pitch, vx, pitch_rate) at the apex
    speed_command_m_s: float
    period_s: float
    stride_length_m: float
    floquet_multipliers: np.ndarray
    fixed_point_residual: float
    newton_iterations: int
    memory: object

    @property
    def speed_m_s(self) -> float:
        return self.stride_length_m / self.period_s


class StrideMap:
    """``y -> P(y)`` for ``model`` with frozen controller memory ``memory`` and speed command ``v``."""

    def __init__(self, model: TemplateModel, memory, dt_s: float = 1e-3) -> None:
        self.model = model
        self.memory = memory
        self.engine = TemplateEngine(model, dt_s)
        self.controller = TemplateController(model, adapt=False)

    def run(self, y, v_cmd: float, log: bool = False, max_time_s: float = 3.0):
        z, th, vx, w = (float(v) for v in y)
        self.controller.restore(self.memory)
        res = self.engine.simulate(
            self.controller,
            (0.0, z, th, vx, 0.0, w),
            max_time_s,
            lambda t: v_cmd,
            log=log,
            stop_at_section=True,
            min_section_time_s=1e-9,
            reset=False,
        )
        if res.fell or not res.stopped_at_section:
            raise OcpError(
                f"stride map of {self.model.name}: no return to the section from y = {np.round(y, 5).tolist()}"
                + (f" ({res.reason})" if res.reason else "")
            )
        return res

    def __call__(self, y, v_cmd: float) -> tuple[np.ndarray, float, float]:
        res = self.run(y, v_cmd)
        x, z, th, vx, vz, w = res.state
        return np.array([z, th, vx, w]), res.t, x


def _consistent_memory(model: TemplateModel, memory, res) -> object:
    """Timing estimates of ``memory`` replaced by the values of the stride ``res``."""
    import copy

    mem = copy.deepcopy(memory)
    period = res.t
    names = [leg.name for leg in model.legs]
    td = {i: None for i in range(len(names))}
    stance = {}
    for t, i, kind in res.events:
        if kind == TOUCHDOWN:
            td[i] = t
        elif kind == LIFTOFF and td[i] is not None:
            stance[i] = (td[i], t)
    for i, lm in enumerate(mem.legs):
        if i in stance:
            a, b = stance[i]
            lm.air_last = period - (b - a)
            lm.t_lo = b - period  # the previous lift-off, in the section's time
            lm.t_td = a - period
    for gi, grp in enumerate(model.groups):
        idx = [names.index(n) for n in grp.legs]
        spans = [stance[i] for i in idx if i in stance]
        if spans:
            mem.groups[gi].ts = max(b for _, b in spans) - min(a for a, _ in spans)
    # flight before the section: from the last lift-off of the stride to its end + the section apex
    last_lo = max((b for _, b in stance.values()), default=0.0)
    first_td = min((a for a, _ in stance.values()), default=0.0)
    mem.tf_last = (period - last_lo) + first_td
    return mem


def find_orbit(
    model: TemplateModel,
    speed_m_s: float,
    settle_s: float = 8.0,
    tol: float = 1e-10,
    max_iter: int = 30,
    fd_step: float = 1e-7,
) -> Orbit:
    """Periodic stride of ``model`` at ``speed_m_s`` (Newton on the stride map, see the module doc)."""
    from .scenario import const_profile, initial_state

    engine = TemplateEngine(model)
    ctl = TemplateController(model)
    # warm-up: from rest, 3 s in place, ramp at 0.25 m/s^2, settle
    prof = const_profile(speed_m_s, accel_m_s2=0.25, in_place_s=3.0)
    warmup_s = prof.ramp_end_s + settle_s
    res = engine.simulate(
        ctl,
        initial_state(model, 0.0),
        warmup_s + 5.0,
        prof.speed,
        log=False,
        stop_at_section=True,
        min_section_time_s=warmup_s,
    )
    if res.fell or not res.stopped_at_section:
        raise OcpError(
            f"{model.name} at {speed_m_s} m/s: the closed loop does not settle ({res.reason or 'no section'})"
        )
    x, z, th, vx, vz, w = res.state
    memory = ctl.snapshot(res.t)
    y = np.array([z, th, vx, w])
    v_cmd = speed_m_s
    n_it = 0
    residual = np.inf
    for _outer in range(4):
        smap = StrideMap(model, memory)
        for _ in range(max_iter):
            n_it += 1
            f0, period, length = smap(y, v_cmd)
            r = np.concatenate([f0 - y, [length / period - speed_m_s]])
            residual = float(np.max(np.abs(r)))
            if residual <= tol:
                break
            jac = np.zeros((5, 5))
            u = np.concatenate([y, [v_cmd]])
            for j in range(5):
                du = np.zeros(5)
                h = fd_step * max(1.0, abs(u[j]))
                du[j] = h
                fp, pp, lp = smap((u + du)[:4], (u + du)[4])
                fm, pm, lm = smap((u - du)[:4], (u - du)[4])
                rp = np.concatenate([fp - (u + du)[:4], [lp / pp - speed_m_s]])
                rm = np.concatenate([fm - (u - du)[:4], [lm / pm - speed_m_s]])
                jac[:, j] = (rp - rm) / (2 * h)
            try:
                step = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                raise OcpError(
                    f"{model.name} at {speed_m_s} m/s: the stride map's Jacobian is singular at y = "
                    f"{np.round(y, 5).tolist()} (no isolated periodic stride there)"
                ) from None
            scale = min(1.0, 0.05 / max(1e-12, float(np.max(np.abs(step[:4])))))
            u = u + scale * step
            y, v_cmd = u[:4], float(u[4])
        res = smap.run(y, v_cmd)
        new_mem = _consistent_memory(model, memory, res)
        changed = max(abs(a.ts - b.ts) for a, b in zip(new_mem.groups, memory.groups, strict=True)) + abs(
            new_mem.tf_last - memory.tf_last
        )
        memory = new_mem
        if changed < 1e-12 and residual <= tol:
            break
    smap = StrideMap(model, memory)
    f0, period, length = smap(y, v_cmd)
    r = np.concatenate([f0 - y, [length / period - speed_m_s]])
    residual = float(np.max(np.abs(r)))
    # Floquet multipliers: eigenvalues of dP/dy at the fixed point (speed command held)
    jac = np.zeros((4, 4))
    for j in range(4):
        dy = np.zeros(4)
        h = 1e-6 * max(1.0, abs(y[j]))
        dy[j] = h
        jac[:, j] = (smap(y + dy, v_cmd)[0] - smap(y - dy, v_cmd)[0]) / (2 * h)
    mult = np.linalg.eigvals(jac)
    mult = mult[np.argsort(-np.abs(mult))]
    return Orbit(
        model=model,
        section_state=y,
        speed_command_m_s=v_cmd,
        period_s=period,
        stride_length_m=length,
        floquet_multipliers=mult,
        fixed_point_residual=residual,
        newton_iterations=n_it,
        memory=memory,
    )


@dataclass(frozen=True)
class OrbitStride:
    """One stride of an orbit, re-simulated and keyed by robot leg (what :func:`export` writes and
    the OCP's reference reads). ``t`` (s) from the section to the next; ``body`` (len, 6): x, z,
    pitch, vx, vz, pitch_rate; per robot leg (FL, FR, HL, HR, or the template's own leg names when
    it maps none) ``forces`` (len, 2): world-frame ground reaction fx, fz (N, the template leg's
    force times ``share``), ``touchdown_s`` and ``liftoff_s`` within the stride, the template leg."""

    t: np.ndarray
    body: np.ndarray
    forces: dict[str, np.ndarray]
    touchdown_s: dict[str, list[float]]
    liftoff_s: dict[str, list[float]]
    template_leg: dict[str, str]
    share: dict[str, float]


def stride(orbit: Orbit) -> OrbitStride:
    """The stride of ``orbit`` (:class:`OrbitStride`), one re-simulation of the stride map."""
    model = orbit.model
    smap = StrideMap(model, orbit.memory)
    res = smap.run(orbit.section_state, orbit.speed_command_m_s, log=True)
    log = res.log
    x, z, th, vx, vz, w = res.state
    t = np.append(log["t"], res.t)
    body = np.column_stack([log[k] for k in ("x", "z", "pitch", "vx", "vz", "pitch_rate")])
    body = np.vstack(
        [
            np.concatenate(
                [
                    [0.0],
                    [orbit.section_state[0], orbit.section_state[1]],
                    [orbit.section_state[2], 0.0, orbit.section_state[3]],
                ]
            ),
            body,
            [x, z, th, vx, vz, w],
        ]
    )
    t = np.concatenate([[0.0], t])
    names = [leg.name for leg in model.legs]
    fx = np.vstack([np.zeros(len(names)), log["force_x"], np.zeros(len(names))])
    fz = np.vstack([np.zeros(len(names)), log["force_z"], np.zeros(len(names))])
    robot_map = model.robot_legs or {n: () for n in names}
    forces, tds_of, los_of, leg_of, share_of = {}, {}, {}, {}, {}
    for i, n in enumerate(names):
        tds = [ev[0] for ev in res.events if ev[1] == i and ev[2] == TOUCHDOWN]
        los = [ev[0] for ev in res.events if ev[1] == i and ev[2] == LIFTOFF]
        targets = robot_map.get(n, ())
        share = 1.0 / len(targets) if targets else 1.0
        for leg in targets or (n,):
            forces[leg] = np.column_stack([share * fx[:, i], share * fz[:, i]])
            tds_of[leg], los_of[leg], leg_of[leg], share_of[leg] = tds, los, n, share
    return OrbitStride(t, body, forces, tds_of, los_of, leg_of, share_of)


def export(orbit: Orbit) -> tuple[dict, dict[str, np.ndarray]]:
    """The OCP reference of ``orbit``: (``orbit.json`` content, ``orbit.npz`` arrays)."""
    model = orbit.model
    st = stride(orbit)
    timing = {
        leg: {
            "touchdown_s": st.touchdown_s[leg],
            "liftoff_s": st.liftoff_s[leg],
            "template_leg": st.template_leg[leg],
            "force_share": st.share[leg],
        }
        for leg in st.forces
    }
    info = {
        "template": model.name,
        "preset": model.preset,
        "period_s": orbit.period_s,
        "stride_length_m": orbit.stride_length_m,
        "speed_m_s": orbit.speed_m_s,
        "speed_command_m_s": orbit.speed_command_m_s,
        "floquet_multipliers": [[float(m.real), float(m.imag)] for m in orbit.floquet_multipliers],
        "floquet_abs": [float(abs(m)) for m in orbit.floquet_multipliers],
        "stable": bool(np.max(np.abs(orbit.floquet_multipliers)) < 1.0),
        "fixed_point_residual": orbit.fixed_point_residual,
        "newton_iterations": orbit.newton_iterations,
        "section": "apex of the flight before the first touch-down of the stride",
        "section_state": dict(
            zip(("z_m", "pitch_rad", "vx_m_s", "pitch_rate_rad_s"), map(float, orbit.section_state), strict=True)
        ),
        "legs": timing,
        "conventions": "x forward, z up, pitch about +y (nose down +); forces: world ground reaction on the robot, N",
        "body_mass_kg": model.body.mass_kg,
        "pitch_inertia_kg_m2": model.body.pitch_inertia_kg_m2,
        "hip_x_m": {leg.name: leg.hip_x_m for leg in model.legs},
        "arrays": "orbit.npz: t (s), body (x, z, pitch, vx, vz, pitch_rate), force_<LEG> (fx, fz) per robot leg",
    }
    arrays = {"t": st.t, "body": st.body}
    for leg, f in st.forces.items():
        arrays[f"force_{leg}"] = f
    return info, arrays


#: orbits found in this process, by :func:`orbit_key`
_ORBITS: dict[str, Orbit] = {}
#: bump when what a cached orbit holds changes (invalidates the orbits on disk)
ORBIT_CACHE_VERSION = "1"


def orbit_key(model: TemplateModel, speed_m_s: float, closed_loop: bool) -> str:
    """The cache key of :func:`periodic_orbit`: the template's parameters, the speed, the kind of
    orbit and the source of every module of ``ocp.templates`` (the engine, the controller, the search)."""
    from .digest import canonical, templates_digest

    return templates_digest(ORBIT_CACHE_VERSION, repr((float(speed_m_s), bool(closed_loop), canonical(model))))


def periodic_orbit(model: TemplateModel, speed_m_s: float, closed_loop: bool = False) -> Orbit:
    """:func:`find_orbit` of ``model`` at ``speed_m_s`` and, with ``closed_loop``, its
    :func:`closed_loop_orbit` at that set-point: what a flying start needs. Both searches run the
    template for a few seconds (about 1.5 s of CPU for the pantograph's bound, several times that
    on a loaded machine, in every process of a stress campaign), so the orbit is kept in this
    process and in the project's cache (``template_orbit/KEY.json``, :func:`orbit_key`); an entry
    that cannot be read is found again. A search that fails raises :class:`ocp.OcpError` and
    stores nothing."""
    from robots.cache import cache_folder, touch
    from robots.files import atomic_write_json

    key = orbit_key(model, speed_m_s, closed_loop)
    if key in _ORBITS:
        return _ORBITS[key]
    path = cache_folder("template_orbit") / f"{key}.json"
    orbit = _orbit_from_json(path, model)
    if orbit is not None:
        touch(path)
    else:
        orbit = find_orbit(model, speed_m_s)
        if closed_loop:
            orbit = closed_loop_orbit(orbit, speed_m_s)
        try:
            atomic_write_json(path, _orbit_to_json(orbit), parents=True)
        except OSError:  # a read-only cache: the orbit is only kept in this process
            pass
    _ORBITS[key] = orbit
    return orbit


def _orbit_to_json(orbit: Orbit) -> dict:
    """``orbit`` without its template (the cache key holds it) as JSON values; the Floquet
    multipliers as (real, imaginary) pairs."""
    from .controller import memory_to_json

    mult = np.asarray(orbit.floquet_multipliers, dtype=complex)
    return {
        "section_state": [float(v) for v in orbit.section_state],
        "speed_command_m_s": float(orbit.speed_command_m_s),
        "period_s": float(orbit.period_s),
        "stride_length_m": float(orbit.stride_length_m),
        "floquet_multipliers": [[float(m.real), float(m.imag)] for m in mult],
        "fixed_point_residual": float(orbit.fixed_point_residual),
        "newton_iterations": int(orbit.newton_iterations),
        "memory": memory_to_json(orbit.memory),
    }


def _orbit_from_json(path, model: TemplateModel) -> Orbit | None:
    """The orbit of ``model`` :func:`_orbit_to_json` wrote to ``path``; None when it is missing or
    unreadable (it is then found again)."""
    import json

    from .controller import memory_from_json

    try:
        d = json.loads(path.read_text())
        mult = np.array([complex(re, im) for re, im in d["floquet_multipliers"]])
        return Orbit(
            model=model,
            section_state=np.array(d["section_state"], dtype=float),
            speed_command_m_s=float(d["speed_command_m_s"]),
            period_s=float(d["period_s"]),
            stride_length_m=float(d["stride_length_m"]),
            floquet_multipliers=mult if np.any(mult.imag) else mult.real,
            fixed_point_residual=float(d["fixed_point_residual"]),
            newton_iterations=int(d["newton_iterations"]),
            memory=memory_from_json(d["memory"]),
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def closed_loop_orbit(
    orbit: Orbit, speed_setpoint_m_s: float | None = None, tol: float = 1e-10, max_iter: int = 30
) -> Orbit:
    """``orbit`` made a periodic orbit of the *adapting* controller (``TemplateController(adapt=True)``,
    what template mode and a template run use) at the set-point ``speed_setpoint_m_s`` (default: the
    orbit's speed): the section state and a controller memory from which every stride returns to
    the same state with the same memory.

    :func:`find_orbit`'s memory is the frozen stride map's: its integrals are held and the speed is
    imposed through the set-point the map sees (``speed_command_m_s``, 3.18 m/s for the 3 m/s bound),
    its stride-averaged speed memory (``x_td``, ``t_td``) is the warm-up's, in the warm-up's
    positions. Restored into an adapting controller at the real set-point, the first touch-down then
    took the distance from the warm-up's last touch-down (tens of metres) as one stride, the speed
    integral jumped to its anti-windup bound, and the 3 m/s template ran to 4.4 m/s within 2 s before
    it came back. Here the orbit is solved again with what the adapting controller holds still on a
    periodic orbit as unknowns and conditions: the speed integral (through the map's set-point, then
    folded into the integral: ``ki S' = ki S + kp (v_d - v_cmd)``) with the stride-averaged speed at
    the set-point, the height integral with the stride's mean flight apex at the apex set-point, the
    differential-thrust force ``F_p`` with the groups' mean pitch at their deepest compressions at the
    pitch set-point (``F_p = ki sum``); the timing memory and the last touch-downs (time and position,
    in the section's frame: x = 0 at the section) are the orbit's own. Templates whose pitch law is the
    hip torque keep that law's integral as it is (it does not enter the condition)."""
    import copy

    model = orbit.model
    ctl = model.control
    gains = ctl.gains
    v_d = orbit.speed_m_s if speed_setpoint_m_s is None else float(speed_setpoint_m_s)
    diff = ctl.pitch_mode == "differential_thrust" and gains.pitch_ki != 0.0
    names = [leg.name for leg in model.legs]
    group_legs = [[names.index(n) for n in g.legs] for g in model.groups]
    memory = copy.deepcopy(orbit.memory)
    # unknowns: the section state, the map's set-point, the height integral, F_p
    y = np.asarray(orbit.section_state, dtype=float).copy()
    v_cmd = float(orbit.speed_command_m_s)

    def with_unknowns(mem, y, v_cmd, sum_h, fp_n):
        m = copy.deepcopy(mem)
        m.groups[0].sum_h = sum_h
        m.fp_n = fp_n
        m.apex_run = float(y[0])  # the flight in progress: its apex is the section's
        for g in m.groups:
            g.e_h_prev = 0.0
            g.e_v_prev = v_d - v_cmd  # the adapting controller's last stride error (0) under v_cmd
        m.dpitch = m.dpitch_prev = 0.0
        return m

    def run(mem, u, log=False):
        smap = StrideMap(model, with_unknowns(mem, u[:4], u[4], u[5], u[6]))
        res = smap.run(u[:4], u[4], log=log)
        return smap, res

    def residual(mem, u):
        smap, res = run(mem, u)
        x, z, th, vx, vz, w = res.state
        cm = smap.controller.mem
        apex = (cm.apex_sum + cm.apex_run) / (cm.apex_n + 1)
        r = [z - u[0], th - u[1], vx - u[2], w - u[3], x / res.t - v_d, ctl.apex_height_m - apex]
        if diff:
            ext = [g.pitch_ext for g in cm.groups]
            r.append(sum(ext) / len(ext) - ctl.pitch_setpoint_rad)
        return np.array(r)

    u = np.concatenate([y, [v_cmd, memory.groups[0].sum_h, memory.fp_n]])
    n = 7 if diff else 6
    res_norm = np.inf
    n_it = 0
    jac = None
    for _outer in range(10):
        # chord Newton: the Jacobian (central differences) kept while the residual at least halves
        last = np.inf
        for _ in range(max_iter):
            n_it += 1
            r = residual(memory, u)
            res_norm = float(np.max(np.abs(r)))
            if res_norm <= tol:
                break
            if jac is None or res_norm > 0.5 * last:
                jac = np.zeros((n, n))
                for j in range(n):
                    du = np.zeros(7)
                    h = 1e-7 * max(1.0, abs(u[j]))
                    du[j] = h
                    jac[:, j] = (residual(memory, u + du) - residual(memory, u - du)) / (2 * h)
            last = res_norm
            try:
                step = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                raise OcpError(
                    f"{model.name} at {v_d} m/s: no isolated closed-loop orbit near the frozen one"
                ) from None
            scale = min(1.0, 0.25 / max(1e-12, float(np.max(np.abs(step[:4])))))
            u[:n] = u[:n] + scale * step
        # the memory the orbit itself leaves: timing, the gathered flight's apex, the last touch-downs
        smap, res = run(memory, u, log=True)
        new = _consistent_memory(model, with_unknowns(memory, u[:4], u[4], u[5], u[6]), res)
        cm = smap.controller.mem
        new.apex_sum, new.apex_n = float(cm.apex_sum), int(cm.apex_n)
        new.stride_period = res.t
        log = res.log
        for gi, idx in enumerate(group_legs):
            tds = [ev[0] for ev in res.events if ev[2] == TOUCHDOWN and ev[1] in idx]
            g = new.groups[gi]
            g.pitch_ext = cm.groups[gi].pitch_ext  # the pitch law reads the other group's last one
            g.t_td = min(tds) - res.t
            g.x_td = float(np.interp(min(tds), log["t"], log["x"])) - float(res.state[0])
            g.v_avg = v_d
            if gi == 0:
                new.t_stride0 = g.t_td
        changed = (
            max(abs(a.ts - b.ts) for a, b in zip(new.groups, memory.groups, strict=True))
            + abs(new.tf_last - memory.tf_last)
            + abs(new.apex_sum / max(new.apex_n, 1) - memory.apex_sum / max(memory.apex_n, 1))
        )
        memory = new
        if changed < 1e-12 and res_norm <= tol:
            break
    memory = with_unknowns(memory, u[:4], u[4], u[5], u[6])
    # fold the map's set-point into the speed integrals, F_p into the pitch integral
    kp, ki = gains.speed_kp, gains.speed_ki
    for g in memory.groups:
        g.e_v_prev = 0.0
        if ki != 0.0:
            g.sum_v += kp * (v_d - u[4]) / ki
    if diff:
        memory.sum_pitch = memory.fp_n / gains.pitch_ki
    if ctl.max_speed_integral is not None and ki > 0.0:
        bound = ctl.max_speed_integral / ki
        if any(abs(g.sum_v) > bound for g in memory.groups):
            raise OcpError(f"{model.name} at {v_d} m/s: the closed-loop orbit's speed integral is beyond its bound")
    # the check: one stride of the adapting controller from the section returns to it
    y = u[:4].copy()
    engine = TemplateEngine(model)
    adapting = TemplateController(model)
    adapting.restore(memory)
    res = engine.simulate(
        adapting,
        (0.0, y[0], y[1], y[2], 0.0, y[3]),
        3.0,
        lambda t: v_d,
        log=False,
        stop_at_section=True,
        min_section_time_s=1e-9,
        reset=False,
    )
    x, z, th, vx, vz, w = res.state
    residual_adapting = float(np.max(np.abs(np.array([z, th, vx, w]) - y)))
    return Orbit(
        model=model,
        section_state=y,
        speed_command_m_s=v_d,
        period_s=res.t,
        stride_length_m=x,
        floquet_multipliers=orbit.floquet_multipliers,
        fixed_point_residual=max(res_norm, residual_adapting),
        newton_iterations=n_it,
        memory=memory,
    )
