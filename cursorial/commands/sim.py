"""``cursorial sim {bound,gallop}``: the 1 kHz whole-body controller in MuJoCo.

Exit code 0 when the run completed near its set-point, 1 when it fell, diverged or lost speed (its
outputs are still written), 2 for bad input (nothing written), 130 when interrupted (the log so far
is written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cursorial.commands.robots import ROBOT_HELP, robot_argument


def register(sub: argparse._SubParsersAction) -> None:
    from wbc.sim.disturbances import forms
    from wbc.sim.run import CONTROLLERS, GAITS, MAX_DURATION_S

    p = sub.add_parser(
        "sim",
        help="closed-loop MuJoCo simulation with the whole-body controller",
        epilog="disturbance forms (--disturb, repeatable; SI units, world frame):\n  " + forms().replace("\n", "\n  "),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("gait", choices=GAITS)
    p.add_argument("--robot", default="pantograph", type=robot_argument, help=ROBOT_HELP)
    p.add_argument("--root", default="planar", choices=("planar", "free"))
    p.add_argument(
        "--profile", default="paper", help="paper | const:V (in place, ramp to V m/s) | flying:V (start at V m/s)"
    )
    p.add_argument(
        "--reference",
        default="template",
        help="template | a gait file (.npz) | a gait library folder | a sequence A.npz,T.npz,B.npz "
        "(T from cursorial transition)",
    )
    p.add_argument("--controller", default="qp", choices=CONTROLLERS)
    p.add_argument("--preset", default="tuned", choices=("paper", "tuned"), help="template gains")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help=f"seconds, at most {MAX_DURATION_S:g} (default: 70 for paper, 20 otherwise)",
    )
    p.add_argument("--video", default=None, help="write an MP4 or GIF rendered offscreen")
    p.add_argument(
        "--velocity-noise", type=float, default=0.0, help="std of white noise on the measured velocities (m/s, rad/s)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (>= 0)")
    p.add_argument(
        "--yaw-rate",
        type=float,
        default=0.0,
        help="turn at W rad/s (positive left) from when the speed set-point is reached, rising over 2 s "
        "(free root, gait mode)",
    )
    p.add_argument(
        "--lateral-speed",
        type=float,
        default=0.0,
        help="move sideways at VY m/s in the heading frame (positive left), from the same time (free root, gait mode)",
    )
    p.add_argument(
        "--disturb",
        action="append",
        default=[],
        metavar="SPEC",
        help="a disturbance of the plant, e.g. push:t=10,impulse=400 (repeatable; forms below)",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from cursorial.progress import progress_bar
    from robots.files import check_output_folder
    from wbc.sim.run import SimRequest, run

    req = SimRequest(
        gait=args.gait,
        robot=args.robot,
        root=args.root,
        profile=args.profile,
        reference=args.reference,
        controller=args.controller,
        duration_s=args.duration,
        video=args.video,
        preset=args.preset,
        velocity_noise=args.velocity_noise,
        seed=args.seed,
        disturbances=tuple(args.disturb),
        yaw_rate_rad_s=args.yaw_rate,
        lateral_speed_m_s=args.lateral_speed,
    )
    req.validate()
    out = check_output_folder(Path(args.out))
    with progress_bar("sim", unit="s") as bar:
        summary = run(req, out, progress=bar.sim_callback)
    keys = (
        "status",
        "fell",
        "final_mean_speed_m_s",
        "speed_rms_error_m_s",
        "mean_yaw_rate_hold_rad_s",
        "mean_lateral_speed_hold_m_s",
        "max_abs_pitch_rad",
        "max_actuator_force_ratio",
        "qp_failures",
        "controller_step_us",
        "real_time_factor",
    )
    print(json.dumps({k: summary.get(k) for k in keys}, indent=2))
    for d in summary.get("disturbances", []):
        print(f"disturbance {d['spec']}: {_felt_line(d)}", file=sys.stderr)
    print(f"wrote {out / 'summary.json'}, {out / 'log.npz'}, {out / 'plots.png'}", file=sys.stderr)
    status = summary["status"]
    if status.startswith("interrupted"):
        return 130
    return 0 if status == "completed" else 1


def _felt_line(d: dict) -> str:
    """One line of what a disturbance did (the whole record is in summary.json)."""
    felt = d.get("felt") or {}
    if d["family"] == "push":
        if not felt.get("applied"):
            return f"not applied ({felt.get('why', '?')})"
        f = felt.get("felt_impulse_n_s")
        ratio = felt.get("felt_along_commanded_ratio")
        return f"from t={felt['start_s']:.3f} s, felt impulse {[round(x, 1) for x in f] if f else '?'} N s" + (
            f" ({ratio:.3f} of the commanded)" if ratio is not None else ""
        )
    if "touchdowns" in felt and isinstance(felt["touchdowns"], list):
        rng = felt.get("terrain_z_range_m")
        return f"{felt.get('count', 0)} touch-downs, terrain under them {rng} m"
    shown = {k: v for k, v in felt.items() if not isinstance(v, list | dict)}
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in shown.items()) or "applied"
