"""``cursorial compare --gait GAIT --speed V [--root planar|free] [--controller qp|mpc|...] --out DIR`` (GAIT:
:func:`ocp.gaits.names`).

One gait at one speed from three sources, side by side (:mod:`cursorial.compare`): the template's
periodic orbit, the full-body OCP gait and the MuJoCo closed loop (steady state, strides averaged).
Writes ``DIR/compare.json`` (metrics and normalised deviations with their definition),
``DIR/table.md``, ``DIR/report.md``, the overlay PNGs and each source's files. Arguments are
checked before any work; the output appears all at once or not at all.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cursorial.commands.robots import ROBOT_HELP, robot_argument
from robots.errors import CursorialError


def register(sub: argparse._SubParsersAction) -> None:
    from cursorial.compare import SIM_DURATION_S, SIM_REFERENCES, SPEED_RANGE_M_S
    from ocp import gaits
    from wbc.sim.run import CONTROLLERS

    lo, hi = SPEED_RANGE_M_S
    p = sub.add_parser("compare", help="template orbit vs full-body OCP gait vs closed loop, one gait and speed")
    p.add_argument("--gait", required=True, choices=gaits.names())
    p.add_argument("--speed", type=float, required=True, help=f"forward speed, m/s ({lo:g} to {hi:g})")
    p.add_argument("--robot", default="pantograph", type=robot_argument, help=ROBOT_HELP)
    p.add_argument("--root", default="planar", choices=("planar", "free"))
    p.add_argument(
        "--sim-reference",
        default="ocp",
        choices=SIM_REFERENCES,
        help="closed loop tracks the OCP gait (default) or runs the template's controllers",
    )
    p.add_argument(
        "--controller",
        default="qp",
        choices=CONTROLLERS,
        help="the closed loop's controller (mpc: the centroidal MPC above the QP)",
    )
    p.add_argument(
        "--duration", type=float, default=SIM_DURATION_S, help=f"closed-loop seconds (default {SIM_DURATION_S:g})"
    )
    p.add_argument("--out", required=True, help="output folder (new, or a previous compare output)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import robots
    from cursorial.compare import (
        GaitRun,
        check_speed,
        compare_step,
        headline,
        ocp_step,
        sim_step,
        template_step,
    )
    from cursorial.progress import ipopt_callback, progress_bar
    from cursorial.report import summary_screen, write_report
    from cursorial.stages import StagedOutput

    speed = check_speed(args.speed)
    if not (args.duration > 0 and args.duration <= 120):
        raise CursorialError(f"closed-loop duration {args.duration!r} s out of range; valid: 0 to 120 s")
    robots.load(args.robot, args.root)  # unknown robot: one line before any work
    staged = StagedOutput(Path(args.out)).check()
    try:
        out = staged.tmp
        t0 = time.perf_counter()
        run = GaitRun(args.gait, speed, args.robot, args.root, args.sim_reference, controller=args.controller)
        template_step(run, out)
        with progress_bar(f"OCP {args.gait} {speed:g} m/s (IPOPT)") as bar:
            ocp_step(run, out, progress=ipopt_callback(bar))
        if run.ocp_gait is None:
            raise CursorialError(f"{args.gait} at {speed:g} m/s: OCP {run.status['ocp']}")
        with progress_bar(f"closed loop {args.gait}", unit="s") as bar:
            sim_step(run, out, duration_s=args.duration, progress=bar.sim_callback)
        compare_step(run, out)
        wall = time.perf_counter() - t0
        write_report(out, [run], f"cursorial compare: {args.gait} at {speed:g} m/s", {**run.timings_s, "total_s": wall})
        final = staged.commit()
    except BaseException:
        staged.discard()
        raise
    print(summary_screen([run], final, wall, "cursorial compare"))
    if headline(run):
        print(f"wrote {final / 'compare.json'}")
    return 0
