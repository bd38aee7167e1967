"""``cursorial gait {bound,gallop} --speed V --out FILE``: one periodic full-body stride (IPOPT).

A live progress line (IPOPT iteration, objective, constraint violation) on a terminal, nothing on
a pipe; then a summary. A failed solve (e.g. a speed the robot cannot reach) is one error line with
IPOPT's status, exit code 2, and no file.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from ocp.problem import REFERENCE_SOURCES
    from ocp.schedule import GAIT_PATTERNS

    p = sub.add_parser("gait", help="periodic full-body gait by multiple-shooting OCP -> gait file (.npz)")
    p.add_argument("gait", choices=sorted(GAIT_PATTERNS))
    p.add_argument("--speed", type=float, required=True, help="mean forward speed, m/s")
    p.add_argument("--robot", default="pantograph")
    p.add_argument("--root", default="planar", help="planar | free")
    p.add_argument("--out", required=True, help="gait file to write (.npz)")
    p.add_argument("--reference", default="auto", choices=REFERENCE_SOURCES, help="template stride source")
    p.add_argument("--start", default="template", choices=("template", "naive"), help="initial guess")
    p.add_argument("--nodes", type=int, default=None, help="shooting intervals per stride")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import robots
    from cursorial.progress import ipopt_callback, progress_bar
    from ocp import OcpError, gaitfile
    from ocp.gait import generate

    robot = robots.load(args.robot, args.root)
    with progress_bar(f"{args.gait} {args.speed:g} m/s (IPOPT)") as bar:
        result = generate(
            robot,
            args.gait,
            args.speed,
            reference=args.reference,
            start=args.start,
            nodes=args.nodes,
            progress=ipopt_callback(bar),
        )
    residuals = gaitfile.check(result.gait, robot)
    bad = gaitfile.failures(residuals)
    if bad:
        raise OcpError(f"the solved {args.gait} fails the independent check ({bad}); no gait written")
    path = gaitfile.save(result.gait, args.out)
    s = result.solution
    meta = result.gait.meta
    print(
        f"{meta['gait']} of {robot.name} ({robot.root} root) at {meta['speed_m_s']:g} m/s: "
        f"period {meta['period_s']:.4f} s, stride {meta['stride_length_m']:.4f} m, {result.problem.N} nodes"
    )
    print(
        f"  IPOPT {s.status}: {s.iterations} iterations, {s.wall_s:.2f} s solve (+{s.build_s:.2f} s build), "
        f"start {s.start}, reference {meta['reference']}"
    )
    print(
        f"  check: dynamics {residuals['dynamics_rel']:.1e} of max |tau| {residuals['max_generalised_force']:.0f}, "
        f"periodic {max(residuals['periodic_q'], residuals['periodic_v']):.1e}, "
        f"friction {residuals['friction']:.1e}, limits ok"
    )
    print(f"  wrote {path}")
    return 0
