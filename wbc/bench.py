"""``cursorial bench wbc``: controller step (median, p99, breakdown) and closed-loop real-time factor.

What the same tick costs without code generation (the readable Pinocchio terms and numpy assembly
the tests check the generated ones against) is measured by ``python tests/reference_wbc.py``."""

from __future__ import annotations

import time

import numpy as np


def run(quick: bool = False) -> dict:
    from wbc.sim.run import SimRequest, build

    duration = 2.0 if quick else 5.0
    out: dict = {"budget_us": 1000.0}
    for root in ("planar",) if quick else ("planar", "free"):
        # the paper's start (bounding in place): the closed loop does not yet hold a flying 3 m/s start
        req = SimRequest(gait="bound", root=root, profile="paper", duration_s=duration)
        robot, controller, sim, *_ = build(req)
        t0 = time.perf_counter()
        slog = sim.run()
        wall = time.perf_counter() - t0
        times = controller.times.summary()
        sim_time = float(slog.t[-1]) if len(slog.t) else 0.0
        step = times.get("total_us", {})
        out[f"pantograph_{root}_bound_in_place"] = {
            "status": slog.status,
            "controller_step_us": step,
            "breakdown_us": {k: v for k, v in times.items() if k != "total_us"},
            "step_over_budget": round(step.get("median", np.nan) / 1000.0, 4),
            "real_time_factor": round(sim_time / wall, 3),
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
        entry = out[f"pantograph_{root}_bound_in_place"]
        entry["qp_solve_us"] = {"warm_median": w, "cold_median": c, "warm_over_cold": round(w / c, 3)}
        entry["qp_dimensions"] = {
            "variables": int(qp.problem[0].shape[0]),
            "equalities": int(qp.problem[2].shape[0]),
            "inequalities": int(qp.problem[4].shape[0]),
            "actuators_eliminated": qp.elimination is not None,
        }
    return out
