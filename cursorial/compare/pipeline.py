"""The pipeline: template orbit -> OCP gait -> closed loop -> comparison (used by compare and demo).

Each step fills a :class:`GaitRun` and writes its files; a source that fails is recorded with a
one-line status and the later steps go on with what exists.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cursorial.compare.adapters import profile_from_gait, profile_from_log, profile_from_orbit
from cursorial.compare.metrics import comparison
from cursorial.compare.plots import plot
from cursorial.compare.table import table
from robots.errors import CursorialError
from robots.files import atomic_write_json, atomic_write_npz, atomic_write_text

#: forward speeds ``compare`` and ``demo`` accept (m/s): the templates and the OCP are built for this band
SPEED_RANGE_M_S = (0.5, 8.0)


def check_speed(speed_m_s: float) -> float:
    lo, hi = SPEED_RANGE_M_S
    if not (math.isfinite(speed_m_s) and lo <= speed_m_s <= hi):
        raise CursorialError(f"speed {speed_m_s!r} m/s out of range; valid: {lo:g} to {hi:g} m/s")
    return float(speed_m_s)


#: closed-loop run of the comparison: flying start at the gait's speed, this long (s)
SIM_DURATION_S = 8.0
SIM_REFERENCES = ("ocp", "template")


@dataclass
class GaitRun:
    """Everything one gait's comparison produced; a source that failed has ``None`` and a reason."""

    gait: str
    speed_m_s: float
    robot: str = "pantograph"
    root: str = "planar"
    sim_reference: str = "ocp"
    orbit: object = None
    #: the closed loop's controller (:data:`wbc.sim.run.CONTROLLERS`)
    controller: str = "qp"
    ocp_gait: object = None
    sim_summary: dict | None = None
    sim_log: dict | None = None
    status: dict = field(default_factory=dict)  # source -> one-line status
    notes: dict = field(default_factory=dict)  # source -> notes
    timings_s: dict = field(default_factory=dict)
    profiles: list = field(default_factory=list)
    result: dict | None = None
    files: dict = field(default_factory=dict)  # name -> path (absolute)


def template_step(run: GaitRun, out: Path) -> None:
    """The template's periodic orbit at the run's speed: the template fitted to the robot (mass,
    pitch inertia, hips, leg length); if that one has no orbit, the paper's template (75 kg body),
    with the reason noted. Writes ``orbit.json`` and ``orbit.npz``."""
    import robots
    from ocp import gaits
    from ocp.templates import models, periodic
    from ocp.templates.robot import template_for_robot

    t0 = time.perf_counter()
    if gaits.get(run.gait).template is None:
        run.status["template"] = f"no template for {run.gait}"
        run.notes["template"] = {"template": f"no template for {run.gait} (its OCP starts from the impulse reference)"}
        run.timings_s["template"] = time.perf_counter() - t0
        return
    robot = robots.load(run.robot, "planar")
    notes: dict = {}
    try:
        orbit = periodic.periodic_orbit(template_for_robot(run.gait, robot, "tuned"), run.speed_m_s)
        notes["template"] = f"{run.gait} template fitted to {run.robot} (tuned gains)"
    except CursorialError as exc:
        notes["fitted_template"] = f"no periodic orbit for the template fitted to {run.robot}: {exc}"
        try:
            orbit = periodic.periodic_orbit(models.build(run.gait, "tuned"), run.speed_m_s)
            notes["template"] = (
                f"{run.gait} template with the paper's body (fallback: the {run.robot}-fitted one has no orbit)"
            )
        except CursorialError as exc2:
            run.status["template"] = f"no periodic orbit: {exc2}"
            run.notes["template"] = notes
            run.timings_s["template"] = time.perf_counter() - t0
            return
    info, arrays = periodic.export(orbit)
    atomic_write_json(out / "orbit.json", info)
    atomic_write_npz(out / "orbit.npz", arrays)
    run.orbit = orbit
    run.notes["template"] = notes
    run.status["template"] = (
        f"orbit T {info['period_s']:.4f} s, L {info['stride_length_m']:.4f} m, stable {info['stable']}"
        + (" (paper's template body: the robot-fitted one has no orbit)" if "fitted_template" in notes else "")
    )
    run.timings_s["template"] = time.perf_counter() - t0


def ocp_step(run: GaitRun, out: Path, progress=None) -> None:
    """The full-body periodic gait by the OCP (IPOPT), checked by Pinocchio; writes ``gait.npz``."""
    import robots
    from ocp import gaitfile
    from ocp.gait import generate

    t0 = time.perf_counter()
    robot = robots.load(run.robot, run.root)
    try:
        res = generate(robot, run.gait, run.speed_m_s, progress=progress)
    except CursorialError as exc:
        run.status["ocp"] = f"failed: {exc}"
        run.timings_s["ocp"] = time.perf_counter() - t0
        return
    residuals = gaitfile.check(res.gait, robot)
    bad = gaitfile.failures(residuals)
    path = gaitfile.save(res.gait, out / "gait.npz")
    run.ocp_gait = res.gait
    run.files["gait"] = path
    s = res.solution
    run.notes["ocp"] = {
        "ipopt": s.status,
        "iterations": s.iterations,
        "solve_s": round(s.wall_s, 3),
        "build_s": round(s.build_s, 3),
        "reference": res.gait.meta.get("reference"),
        "dynamics_rel": residuals["dynamics_rel"],
        "check_failures": bad,
    }
    run.status["ocp"] = (
        f"IPOPT {s.status} in {s.iterations} it, T {res.gait.period_s:.4f} s, dynamics residual "
        f"{residuals['dynamics_rel']:.1e}" + (f", check failures {sorted(bad)}" if bad else "")
    )
    run.timings_s["ocp"] = time.perf_counter() - t0


def sim_step(run: GaitRun, out: Path, duration_s: float = SIM_DURATION_S, progress=None) -> None:
    """The closed loop: flying start at the gait's speed, ``duration_s`` of MuJoCo with the 1 kHz
    controller tracking the OCP gait (``sim_reference='ocp'``) or driven by the template's
    controllers (``'template'``); writes ``sim/`` (log.npz, summary.json, plots.png)."""
    from wbc.sim.run import SimRequest
    from wbc.sim.run import run as run_sim

    t0 = time.perf_counter()
    if run.sim_reference == "ocp":
        if "gait" not in run.files:
            run.status["closed loop"] = "not run: no OCP gait to track"
            return
        reference = str(run.files["gait"])
    else:
        reference = "template"
    req = SimRequest(
        gait=run.gait,
        robot=run.robot,
        root=run.root,
        profile=f"flying:{run.speed_m_s:g}",
        reference=reference,
        controller=run.controller,
        duration_s=duration_s,
    )
    sim_dir = out / "sim"
    sim_dir.mkdir(exist_ok=True)
    try:
        summary = run_sim(req, sim_dir, progress=progress)
    except CursorialError as exc:
        run.status["closed loop"] = f"failed: {exc}"
        run.timings_s["closed loop"] = time.perf_counter() - t0
        return
    if run.sim_reference == "ocp":  # the gait file lives beside sim/; do not record the temporary path
        summary["reference"] = "../gait.npz"
        atomic_write_json(sim_dir / "summary.json", summary)
    with np.load(sim_dir / "log.npz") as z:
        run.sim_log = {k: z[k] for k in ("t", "q", "v", "u", "contact", "foot_forces")}
    run.sim_summary = summary
    run.files["sim_plots"] = sim_dir / "plots.png"
    state = summary["status"]
    run.status["closed loop"] = (
        f"{state} ({'tracking the OCP gait' if run.sim_reference == 'ocp' else 'template controllers'}, "
        f"controller {run.controller}), real-time factor {summary.get('real_time_factor')}"
    )
    run.timings_s["closed loop"] = time.perf_counter() - t0


def compare_step(run: GaitRun, out: Path) -> None:
    """Profiles of the sources that exist, metrics, deviations, plots, ``compare.json``, ``table.md``."""
    import robots

    t0 = time.perf_counter()
    robot = robots.load(run.robot, run.root)
    profiles = []
    if run.orbit is not None:
        profiles.append(profile_from_orbit(run.orbit, robot.feet, notes=run.notes.get("template")))
    if run.ocp_gait is not None:
        profiles.append(profile_from_gait(run.ocp_gait, robot, notes=run.notes.get("ocp")))
    if run.sim_log is not None:
        s = run.sim_summary or {}
        try:
            profiles.append(
                profile_from_log(
                    run.sim_log,
                    robot,
                    notes={"status": s.get("status"), "fell": s.get("fell")},
                    nominal_period_s=profiles[-1].period_s if profiles else None,
                )
            )
        except CursorialError as exc:
            run.status["closed loop"] += f"; not compared: {exc}"
    run.profiles = profiles
    if not profiles:
        run.status["comparison"] = "nothing to compare"
        return
    result = comparison(profiles)
    result.update(
        {
            "gait": run.gait,
            "speed_m_s": run.speed_m_s,
            "robot": run.robot,
            "root": run.root,
            "closed_loop_reference": run.sim_reference,
            "closed_loop_controller": run.controller,
            "status": run.status,
            "closed_loop": {
                k: (run.sim_summary or {}).get(k)
                for k in (
                    "status",
                    "fell",
                    "sim_time_s",
                    "real_time_factor",
                    "controller_step_us",
                    "qp_failures",
                    "mpc_plans",
                    "mpc_failures",
                    "mpc_solve_us",
                )
            },
        }
    )
    run.files.update(plot(profiles, out, f"{run.robot} {run.root} {run.gait} at {run.speed_m_s:g} m/s"))
    run.result = result
    atomic_write_json(out / "compare.json", jsonable(result))
    atomic_write_text(out / "table.md", table(result))
    run.files["compare"] = out / "compare.json"
    run.files["table"] = out / "table.md"
    run.status["comparison"] = f"{len(profiles)} sources: " + ", ".join(p.source for p in profiles)
    run.timings_s["comparison"] = time.perf_counter() - t0


def headline(run: GaitRun) -> dict:
    """The numbers a reader quotes: impulse ratios and the main deviations. The CoM height is the
    deviation of its shape (means removed) and, apart, the offset of the means (m): the template's
    point mass and the full body's CoM ride at different heights, and the normalised deviation with
    that constant included mostly measures the constant."""
    if run.result is None:
        return {}
    ms, ds = run.result["metrics"], run.result["deviations"]
    out = {f"impulse_ratio_{k.replace(' ', '_')}": round(m["vertical_impulse_ratio"], 4) for k, m in ms.items()}
    for name, d in ds.items():
        key = name.replace(" ", "_")
        out[f"{key}_com_height_shape"] = _round(d["com_height_shape"])
        out[f"{key}_com_height_mean_offset_m"] = _round(d["com_height_mean_offset_m"], 4)
        out[f"{key}_pitch"] = _round(d["pitch"])
        out[f"{key}_forward_speed"] = _round(d["forward_speed"])
        out[f"{key}_vertical_force"] = _round(d["vertical_force_mean"])
    return out


def _round(x, n: int = 3):
    return None if x is None else round(float(x), n)


def jsonable(x):
    """``x`` with numpy values, paths and tuples as JSON types, and non-finite floats as ``None``."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Path):
        return str(x)
    return x
