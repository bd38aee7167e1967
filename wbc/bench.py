"""``cursorial bench wbc``: controller step (median, p99, breakdown) and closed-loop real-time factor;
one QP step on solo12 standing with a trunk sway (:func:`stance_sway_step`, the scenario the peers'
whole-body QPs are timed on by ``cursorial bench --peers``).

What the same tick costs without code generation (the readable Pinocchio terms and numpy assembly
the tests check the generated ones against) is measured by ``python tests/reference_wbc.py``."""

from __future__ import annotations

import time

import numpy as np

#: the sway of :func:`stance_sway_step`: trunk height +-2 cm at 1 Hz, roll +-0.1 rad at 0.5 Hz
SWAY_HEIGHT_M, SWAY_HEIGHT_HZ = 0.02, 1.0
SWAY_ROLL_RAD, SWAY_ROLL_HZ = 0.1, 0.5


def _percentile(values: list[float], p: float) -> float:
    return float(np.percentile(np.asarray(values), p))


def stance_sway_step(robot_name: str = "solo12", steps: int = 1000, warmup: int = 50, dt_s: float = 0.001) -> dict:
    """One whole-body QP step per 1 ms on ``robot_name`` (free root) standing on its four feet while
    the trunk tracks a sway (:data:`SWAY_HEIGHT_M` at :data:`SWAY_HEIGHT_HZ`, :data:`SWAY_ROLL_RAD`
    at :data:`SWAY_ROLL_HZ`, with its velocity and acceleration as feed-forward), posture and forces
    from the standing reference. The state is integrated from the QP's accelerations (semi-implicit
    Euler on the configuration manifold), no simulator. Timed per step: the tick terms at (q, v),
    the assembly and the warm-started solve, i.e. what the peers' scripts time (TSID's
    ``computeProblemData`` + solve, placo's solve + kinematics); the sway reference is computed
    outside. Times in microseconds (median, p99 over ``steps`` after ``warmup``)."""
    import pinocchio as pin

    import robots
    from wbc.qp import WholeBodyQP
    from wbc.sources.standing import StandingReference

    robot = robots.load(robot_name, "free")
    qp = WholeBodyQP(robot)
    source = StandingReference(robot)
    q, v = robot.q_standing.copy(), np.zeros(robot.nv)
    source.reset(0.0, q, v)
    ref = source.ref
    p0, R0 = ref.trunk_position_m.copy(), ref.trunk_rotation.copy()
    wz, wr = 2 * np.pi * SWAY_HEIGHT_HZ, 2 * np.pi * SWAY_ROLL_HZ
    step_us, solve_us, fails, iterations = [], [], 0, []
    z, roll = [], []
    for k in range(warmup + steps):
        t = k * dt_s
        sz, cz, sr, cr = np.sin(wz * t), np.cos(wz * t), np.sin(wr * t), np.cos(wr * t)
        ref.trunk_position_m = p0 + np.array([0.0, 0.0, SWAY_HEIGHT_M * sz])
        ref.trunk_rotation = R0 @ pin.rpy.rpyToMatrix(SWAY_ROLL_RAD * sr, 0.0, 0.0)
        ref.trunk_velocity = np.array([0.0, 0.0, SWAY_HEIGHT_M * wz * cz, SWAY_ROLL_RAD * wr * cr, 0.0, 0.0])
        ref.trunk_acceleration = np.array(
            [0.0, 0.0, -SWAY_HEIGHT_M * wz**2 * sz, -SWAY_ROLL_RAD * wr**2 * sr, 0.0, 0.0]
        )
        t0 = time.perf_counter()
        qp.terms.update(q, v)
        qp.assemble(ref)
        sol = qp.solve()
        t1 = time.perf_counter()
        v = v + dt_s * sol.a
        q = pin.integrate(robot.model, q, dt_s * v)
        if k >= warmup:
            step_us.append((t1 - t0) * 1e6)
            solve_us.append(sol.solve_us)
            iterations.append(sol.iterations)
            fails += not sol.ok
            z.append(robot.root_kind.position(q)[2])
            roll.append(robot.root_kind.tilt(q)[1])
    H, _, A, _, C, _, _ = qp.problem
    return {
        "robot": robot_name,
        "steps": steps,
        "dt_s": dt_s,
        "step_median_us": float(np.median(step_us)),
        "step_p99_us": _percentile(step_us, 99),
        "solve_median_us": float(np.median(solve_us)),
        "solve_p99_us": _percentile(solve_us, 99),
        "iterations_median": float(np.median(iterations)),
        "qp_failures": fails,
        "variables": int(H.shape[0]),
        "equalities": int(A.shape[0]),
        "inequalities": int(C.shape[0]),
        "trunk_height_range_m": round(max(z) - min(z), 5),
        "trunk_roll_range_rad": round(max(roll) - min(roll), 5),
    }


class _Timed:
    """Wall time spent inside one callable (seconds: summed, and per call), for the closed loop's
    breakdown."""

    def __init__(self, fn) -> None:
        self.fn, self.s, self.calls = fn, 0.0, []

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            dt = time.perf_counter() - t0
            self.s += dt
            self.calls.append(dt)


def _tick_medians(stamps: np.ndarray, step: _Timed, physics: np.ndarray, writers: list[_Timed]) -> dict:
    """Per-tick medians (us) from the ticks' time stamps (the harness's, one per tick just before
    MuJoCo's step: ``SimConfig.time_ticks``) and each part's per-call times. A tick in which another
    process had the core is an outlier here and drops out of the median, which the totals
    (``per_tick_us``) keep."""
    n = len(stamps) - 1
    if n < 1:
        return {}
    tick = np.diff(stamps)
    parts = {
        "controller": np.asarray(step.calls[1 : n + 1]),  # tick k + 1's step follows tick k's stamp
        "mujoco": np.asarray(physics[:n]),
        "producers_log": np.asarray(writers[0].calls[1 : n + 1]) if writers else np.zeros(n),
    }
    if any(len(x) != n for x in parts.values()):
        return {}
    harness = tick - sum(parts.values())
    out = {"tick": tick, **parts, "harness": harness}
    medians = {k: round(float(np.median(x)) * 1e6, 3) for k, x in out.items()}
    medians["harness_over_mujoco"] = round(float(np.median(harness / np.maximum(parts["mujoco"], 1e-12))), 3)
    return medians


def _closed_loop(root: str, duration_s: float, compiled_tick: bool):
    """One closed-loop run of the in-place bound with the controller's step timed around its call
    and MuJoCo's step timed by the harness (``SimConfig.time_ticks``): (figures, the controller)."""
    import dataclasses

    from wbc.sim.run import SimRequest, build

    # the paper's start (bounding in place): the closed loop does not yet hold a flying 3 m/s start
    req = SimRequest(gait="bound", root=root, profile="paper", duration_s=duration_s)
    robot, controller, sim, *_ = build(req)
    sim.config = dataclasses.replace(sim.config, compiled_tick=compiled_tick, time_ticks=True)
    # per tick: the controller's step, MuJoCo's physics and the controller's log row (its
    # producers' writers), each timed around its call; the rest of the wall time is the harness's
    # own (state read, contacts, clip, its log row, checks, the loop; and the stamps, ~0.1 us)
    controller.step = timed_step = _Timed(controller.step)
    # the controller's and its source's log rows (their ``log_writer``, wbc/ticklog.py), timed apart
    make_writer, writers = controller.log_writer, []

    def timed_writer(log):
        writers.append(_Timed(make_writer(log)))
        return writers[-1]

    controller.log_writer = timed_writer
    t0 = time.perf_counter()
    slog = sim.run()
    wall = time.perf_counter() - t0
    ticks = max(len(slog.t), 1)
    sim_time = float(slog.t[-1]) if len(slog.t) else 0.0
    producers = sum(w.s for w in writers)
    physics_s = float(slog.physics_s.sum())
    harness = wall - timed_step.s - physics_s - producers
    figures = {
        "status": slog.status,
        "tick": slog.tick_kind,
        "real_time_factor": sim_time / wall,
        "per_tick_us": {
            "wall": wall / ticks * 1e6,
            "controller": timed_step.s / ticks * 1e6,
            "mujoco": physics_s / ticks * 1e6,
            "producers_log": producers / ticks * 1e6,
            "harness": harness / ticks * 1e6,
        },
        "harness_over_mujoco": harness / max(physics_s, 1e-12),
        # the same split as medians over the ticks: robust to the ticks another process took
        "per_tick_median_us": _tick_medians(slog.tick_stamps_s, timed_step, slog.physics_s, writers),
        # MuJoCo's steps alone along the same run: the ceiling of the closed loop's real-time factor
        "mujoco_only_real_time_factor": sim.config.control_dt_s * ticks / max(physics_s, 1e-12),
    }
    return figures, controller


def _median_of(runs: list[dict]) -> dict:
    """The rounds' median of every number (nested), the first run's strings."""
    out: dict = {}
    for key, first in runs[0].items():
        if isinstance(first, dict):
            out[key] = _median_of([r[key] for r in runs])
        elif isinstance(first, (int, float)) and not isinstance(first, bool):
            out[key] = round(float(np.median([r[key] for r in runs])), 3)
        else:
            out[key] = first
    return out


def run(quick: bool = False) -> dict:
    duration = 2.0 if quick else 5.0
    rounds = 1 if quick else 3
    out: dict = {"budget_us": 1000.0}
    for root in ("planar",) if quick else ("planar", "free"):
        # the harness's compiled tick and its readable loop, interleaved (alternating which goes first)
        compiled, readable = [], []
        for r in range(rounds):
            for kind in (True, False) if r % 2 == 0 else (False, True):
                figures, ctrl = _closed_loop(root, duration, compiled_tick=kind)
                (compiled if kind else readable).append(figures)
                if kind:
                    controller = ctrl
        times = controller.times.summary()
        step = times.get("total_us", {})
        entry = out[f"pantograph_{root}_bound_in_place"] = {
            "rounds": rounds,
            "controller_step_us": step,
            "breakdown_us": {k: v for k, v in times.items() if k != "total_us"},
            "step_over_budget": round(step.get("median", np.nan) / 1000.0, 4),
            **_median_of(compiled),
            "readable_tick": _median_of(readable),
            "readable_over_compiled_harness": round(
                float(
                    np.median(
                        [
                            b["per_tick_us"]["harness"] / a["per_tick_us"]["harness"]
                            for a, b in zip(compiled, readable, strict=True)
                        ]
                    )
                ),
                3,
            ),
            # the ticks solved without ProxSuite (wbc.free_optimum): no row binding, rows binding
            "qp_free_optimum_ticks": controller.qp.free_solves - controller.qp.active_set_solves,
            "qp_active_set_ticks": controller.qp.active_set_solves,
            "qp_ticks": controller.ticks,
            "qp_failures": controller.failures,
            "qp_cold_retries": controller.qp.retries,
        }
        # warm vs cold solve of the same QP (the last one of the run), same process, same data
        qp = controller.qp
        warm, cold = [], []
        for _ in range(50 if quick else 200):
            t = time.perf_counter()
            qp.solve(warm_start=True)
            warm.append(time.perf_counter() - t)
            t = time.perf_counter()
            qp._new_solver(warm_start=False).solve()  # a fresh solver: setup, preconditioner, cold start
            cold.append(time.perf_counter() - t)
        w, c = float(np.median(warm) * 1e6), float(np.median(cold) * 1e6)
        entry["qp_solve_us"] = {"warm_median": w, "cold_median": c, "warm_over_cold": round(w / c, 3)}
        entry["qp_dimensions"] = {
            "variables": int(qp.problem[0].shape[0]),
            "equalities": int(qp.problem[2].shape[0]),
            "inequalities": int(qp.problem[4].shape[0]),
            "actuators_eliminated": qp.elimination is not None,
        }
    out["solo12_free_stance_sway_step"] = stance_sway_step(steps=300 if quick else 1000)
    return out
