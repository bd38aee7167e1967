"""``cursorial sim {bound,gallop}``: the 1 kHz whole-body controller in MuJoCo."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from wbc.run import CONTROLLERS, GAITS

    p = sub.add_parser("sim", help="closed-loop MuJoCo simulation with the whole-body controller")
    p.add_argument("gait", choices=GAITS)
    p.add_argument("--robot", default="pantograph")
    p.add_argument("--root", default="planar", choices=("planar", "free"))
    p.add_argument(
        "--profile", default="paper", help="paper | const:V (in place, ramp to V m/s) | flying:V (start at V m/s)"
    )
    p.add_argument("--reference", default="template", help="template | a gait file (.npz)")
    p.add_argument("--controller", default="qp", choices=CONTROLLERS)
    p.add_argument("--preset", default="tuned", choices=("paper", "tuned"), help="template gains")
    p.add_argument("--duration", type=float, default=None, help="seconds (default: 70 for paper, 20 otherwise)")
    p.add_argument("--video", default=None, help="write an MP4 or GIF rendered offscreen")
    p.add_argument(
        "--velocity-noise", type=float, default=0.0, help="std of white noise on the measured velocities (m/s, rad/s)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from cursorial.progress import progress_bar
    from cursorial.stages import prepare_out
    from wbc.run import SimRequest, run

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
    )
    req.validate()
    out = prepare_out(Path(args.out))
    with progress_bar("sim", unit="s") as bar:
        summary = run(req, out, progress=bar.sim_callback)
    keys = (
        "status",
        "fell",
        "speed_rms_error_m_s",
        "max_abs_pitch_rad",
        "max_actuator_force_ratio",
        "qp_failures",
        "controller_step_us",
        "real_time_factor",
    )
    print(json.dumps({k: summary.get(k) for k in keys}, indent=2))
    print(f"wrote {out / 'summary.json'}, {out / 'log.npz'}, {out / 'plots.png'}", file=sys.stderr)
    return 0
