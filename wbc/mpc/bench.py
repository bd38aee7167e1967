"""``cursorial bench mpc``: what one MPC update costs, per back end, along a closed loop.

The loop: the single rigid body (the model's own nonlinear dynamics, integrated with RK4 at 1 ms)
bounding at a speed set-point from a flying start, the MPC re-planned every step (the first step's
forces held for ``dt``, the next plan warm-started from the last one moved by a step), the contact
plan the bound's schedule at the stride period of its gait timing law, the contact points those of
the standing pose relative to the CoM (the feet move with the body: the problem's structure and
numbers are a bound's, without a foothold planner). Per update: ``build_us`` (linearisation,
discretisation and the horizon's arrays: :func:`wbc.mpc.horizon.build_horizon`), ``setup_us`` (the
back end's form: condensing, assembly), ``solve_us`` (the QP), ``total_us``; medians and p99 over
the run, the QP's size and iterations, and how well the loop held the speed (a check that the
plans are sane, not a controller's result).
"""

from __future__ import annotations

import time

import numpy as np

#: (robot, root) cases, and the quick subset
CASES = (("pantograph", "free"), ("pantograph", "planar"), ("solo12", "free"))
QUICK_CASES = (("pantograph", "free"),)


def _stats(values) -> dict:
    a = np.asarray(values, dtype=float)
    return {"median": round(float(np.median(a)), 1), "p99": round(float(np.percentile(a, 99)), 1)}


def closed_loop(
    name: str,
    root: str,
    backend: str,
    duration_s: float = 2.0,
    dt_s: float = 0.02,
    speed_m_s: float = 2.0,
    gait: str = "bound",
) -> dict:
    """One closed loop of the single rigid body under the MPC (see the module docstring)."""
    import robots
    from ocp.gaits import get
    from wbc.mpc import ContactPlan, LegForceMap, RigidBodyModel, build_horizon, make_solver
    from wbc.mpc.horizon import constant_velocity_reference

    robot = robots.load(name, root)
    model = RigidBodyModel.from_robot(robot)
    spec = get(gait)
    l0 = robot.leg_rest_length_m
    period = spec.timing.stance_time_s(speed_m_s, l0) / max(spec.schedule.duty)
    steps = int(np.ceil(period / dt_s - 1e-9))  # at least one stride
    q, v = robot.q_standing, np.zeros(robot.nv)
    x = model.state_from_robot(robot, q, v)
    height = float(x[model.position][-1])
    points = model.contact_points(robot, q)
    legs = LegForceMap.at_state(robot, q, v)
    x[model.velocity][0] = speed_m_s
    solver = make_solver(backend)
    previous = None
    rows: dict[str, list] = {k: [] for k in ("build_us", "setup_us", "solve_us", "total_us", "iterations")}
    sizes, failures, speeds = set(), 0, []
    t, phase0 = 0.0, 0.925  # from the apex of a flight
    sub = 20
    while t < duration_s - 1e-9:
        phase = phase0 + t / period
        t0 = time.perf_counter()
        plan = ContactPlan.from_schedule(spec.schedule, phase, period, dt_s, steps, points)
        ref = constant_velocity_reference(model, x, steps, dt_s, np.array([speed_m_s, 0.0, 0.0]), height)
        problem = build_horizon(model, plan, x, ref, legs=legs)
        t1 = time.perf_counter()
        sol = solver.solve(problem, previous, shift=1)
        t2 = time.perf_counter()
        failures += not sol.ok
        rows["build_us"].append((t1 - t0) * 1e6)
        rows["setup_us"].append(sol.setup_us)
        rows["solve_us"].append(sol.solve_us)
        rows["total_us"].append((t2 - t0) * 1e6)
        rows["iterations"].append(sol.iterations)
        sizes.add((problem.n_forces, problem.n_inequalities))
        f = problem.full(sol.u).reshape(steps, -1)[0]
        r = plan.contact_points_m[0]
        h = dt_s / sub
        for _ in range(sub):  # RK4 of the nonlinear single rigid body under the first forces
            k1 = model.dynamics(x, f, r)
            k2 = model.dynamics(x + 0.5 * h * k1, f, r)
            k3 = model.dynamics(x + 0.5 * h * k2, f, r)
            k4 = model.dynamics(x + h * k3, f, r)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        speeds.append(float(x[model.velocity][0]))
        previous = sol
        t += dt_s
    n_vars = sorted({s[0] for s in sizes})
    return {
        "robot": name,
        "root": root,
        "backend": backend,
        "steps": steps,
        "dt_s": dt_s,
        "horizon_s": round(steps * dt_s, 3),
        "stride_s": round(period, 3),
        "updates": len(rows["total_us"]),
        "force_variables": [n_vars[0], n_vars[-1]],
        "inequality_rows": [min(s[1] for s in sizes), max(s[1] for s in sizes)],
        **{k: _stats(v) for k, v in rows.items()},
        "failures": failures,
        "speed_rms_error_m_s": round(float(np.sqrt(np.mean((np.array(speeds) - speed_m_s) ** 2))), 4),
        "final_height_error_m": round(float(x[model.position][-1] - height), 4),
    }


def run(quick: bool = False) -> dict:
    """Every back end on the pantograph's free-root bound at 20 ms steps; the chosen one
    (:data:`wbc.mpc.solver.DEFAULT_BACKEND`) also at 25 ms steps and on the other cases. ``--quick``:
    ProxSuite and HPIPM on the pantograph's free root, 1 s each."""
    from wbc.mpc.solver import BACKENDS, DEFAULT_BACKEND

    duration = 1.0 if quick else 3.0
    out: dict = {"budget_us": 1000.0, "default_backend": DEFAULT_BACKEND, "cases": []}
    for backend in ("proxsuite", "hpipm") if quick else tuple(BACKENDS):
        out["cases"].append(closed_loop("pantograph", "free", backend, duration_s=duration))
    if not quick:
        for name, root in CASES:
            for dt in (0.02, 0.025):
                if (name, root, dt) != ("pantograph", "free", 0.02):
                    out["cases"].append(closed_loop(name, root, DEFAULT_BACKEND, duration_s=duration, dt_s=dt))
    return out
