"""``cursorial stress {bound,gallop}``: how large a disturbance of each family a gait survives.

See :mod:`wbc.sim.stress`. Writes ``DIR/stress.json`` (schema ``cursorial.stress/1``), ``DIR/table.md``
and ``DIR/survival.png``; one line per finished case on stderr. Exit code 0 when the campaign ran
(whatever it measured), 2 for bad input, 130 when interrupted (what finished is written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cursorial.commands.robots import ROBOT_HELP, robot_argument


def register(sub: argparse._SubParsersAction) -> None:
    from wbc.sim.run import CONTROLLERS, GAITS
    from wbc.sim.stress import FAMILIES, STARTS, SUITES

    p = sub.add_parser(
        "stress",
        help="robustness campaign: largest disturbance survived per family (stress.json, table.md, plot)",
        description="From a steady run at the speed, every disturbance family at increasing magnitudes "
        "(bisection to the largest survived), over seeds and, for pushes, stride phases. Survived: no fall "
        "within the watch (10 s) after the disturbance and the speed back within 10 %% of the set-point.",
    )
    p.add_argument("gait", choices=GAITS)
    p.add_argument("--robot", default="pantograph", type=robot_argument, help=ROBOT_HELP)
    p.add_argument("--root", default="planar", choices=("planar", "free"))
    p.add_argument("--reference", default="template", help="template | a gait file (.npz) | a gait library folder")
    p.add_argument("--speed", type=float, default=3.0, help="set-point speed, m/s (default 3)")
    p.add_argument("--controller", default="qp", choices=CONTROLLERS)
    p.add_argument("--suite", default="quick", choices=SUITES, help="quick: every family, few magnitudes, one seed")
    p.add_argument("--seeds", type=int, default=None, help="seeds per chain (default: 1 quick, 3 full)")
    p.add_argument("--families", default=None, help=f"comma-separated subset of: {', '.join(FAMILIES)} (default: all)")
    p.add_argument(
        "--start",
        default="flying",
        choices=STARTS,
        help="flying: start at the speed; ramp: in place, then the paper's ramp",
    )
    p.add_argument("--velocity-noise", type=float, default=0.0, help="background noise on measured velocities (std)")
    p.add_argument(
        "--watch",
        type=float,
        default=None,
        metavar="S",
        help="seconds each case runs after its disturbance (default 10; shorter: a quicker, less strict campaign)",
    )
    p.add_argument("--workers", type=int, default=2, help="local processes, or parallel cases on a cluster")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:8786)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import robots
    from cursorial.progress import progress_bar
    from ocp.library import make_executor
    from robots.files import check_output_folder
    from wbc.sim.stress import POST_ONSET_S, StressRequest, reference_payload, run_campaign, write_outputs

    families = tuple(f.strip() for f in args.families.split(",") if f.strip()) if args.families else None
    request = StressRequest(
        gait=args.gait,
        robot=args.robot,
        root=args.root,
        reference=args.reference,
        speed_m_s=args.speed,
        controller=args.controller,
        suite=args.suite,
        seeds=args.seeds if args.seeds is not None else (1 if args.suite == "quick" else 3),
        families=families,
        start=args.start,
        velocity_noise=args.velocity_noise,
        watch_s=args.watch if args.watch is not None else POST_ONSET_S,
    )
    request.validate()
    robots.load(args.robot, args.root)  # an unknown robot is one line here, not in a worker
    reference_payload(args.reference)
    if args.reference != "template":  # the gait file's own checks (robot, root, gait kind), before any worker
        from wbc.sim.run import SimRequest, build

        build(
            SimRequest(
                gait=args.gait,
                robot=args.robot,
                root=args.root,
                profile=request.profile,
                reference=args.reference,
                duration_s=0.001,
            )
        )
    out = check_output_folder(Path(args.out))
    executor, close = make_executor(args.workers, args.scheduler)
    with progress_bar(f"stress {args.gait}", unit="case") as bar:

        def report(row: dict) -> None:
            bar.update(1)
            mark = (
                "survived"
                if row["survived"]
                else f"failed ({row['status']}, {row.get('final_mean_speed_m_s') or 0:.2f} m/s)"
            )
            print(f"{row['spec']:<48} seed {row['seed']}  {mark}  {row['wall_s']:.1f} s", file=sys.stderr, flush=True)

        try:
            record = run_campaign(request, executor, on_case=report)
        finally:
            close()
    paths = write_outputs(record, out)
    print(open(paths[1]).read())
    print(f"wrote {', '.join(str(p) for p in paths)}", file=sys.stderr)
    return 130 if record.get("interrupted") else 0
