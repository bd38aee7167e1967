"""``cursorial gait GAIT --speed V --out FILE.npz``: one periodic full-body stride (IPOPT); GAIT is
one of :func:`ocp.gaits.names` (bound, gallop, pronk, trot).

Every argument is checked before the solve: the speed (0 to 20 m/s, :data:`ocp.gait.SPEED_RANGE_M_S`;
0 is a gait in place), the node count (an integer, at least :class:`ocp.problem.ProblemOptions`'s
minimum), the robot and root, and the output (a ``.npz`` name, not a folder, in a folder that exists
or can be created and is writable: :func:`ocp.gaitfile.check_output_path`). A missing folder is
created only when the gait is written.

``--objective energy`` minimises the actuators' positive work per distance, ``supply-cp`` and
``supply-ls`` the energy a constant-pressure or a load-sensing supply delivers per distance (joint
motors: positive work plus Joule losses), each starting from the smooth objective's optimum;
``--period free`` lets the OCP pick the stride period within ``--period-bounds``
(an empty range is an input error); ``--limit-margin F`` lets the OCP use F of each actuator's force
bound and force-velocity envelope, ``--share-pairs`` gives synchronous feet equal forces and
``--force-rise T`` bounds each command's step between nodes (docs/gaits.md, "Limit margin");
``--warm-start FILE`` starts from a solved gait file of the same gait, robot and root, resampled onto
this problem's nodes (a mesh refinement: the least-energy 80-node bound from the 40-node one, docs/gaits.md,
"Grid"; a file of another gait, robot or root is one error line). A live
progress line (IPOPT iteration, objective, constraint violation) on a terminal, nothing on a pipe;
then a summary with the cost per term, the positive actuator work per stride and the cost of
transport. A failed solve (e.g. a speed the robot cannot
reach) is one error line with IPOPT's status, exit code 2, and no file. ``--compile-derivatives``
compiles the NLP's derivatives to C before the solve and caches them (:mod:`ocp.problem.compiled_nlp`:
tens of seconds once per problem structure); this and every later solve of that structure (any speed
of the same gait, robot, nodes and options, in any process) then uses them by default. The summary
says which derivatives the solve used.
"""

from __future__ import annotations

import argparse
import sys

from cursorial.commands.robots import ROBOT_HELP, robot_argument


def register(sub: argparse._SubParsersAction) -> None:
    from ocp import gaits
    from ocp.gait import SPEED_RANGE_M_S
    from ocp.problem import REFERENCE_SOURCES

    lo, hi = SPEED_RANGE_M_S
    p = sub.add_parser("gait", help="periodic full-body gait by multiple-shooting OCP -> gait file (.npz)")
    p.add_argument("gait", choices=gaits.names())
    p.add_argument("--speed", type=float, required=True, help=f"mean forward speed, m/s ({lo:g} to {hi:g})")
    p.add_argument("--robot", default="pantograph", type=robot_argument, help=ROBOT_HELP)
    p.add_argument("--root", default="planar", help="planar | free")
    p.add_argument("--out", required=True, help="gait file to write (.npz)")
    p.add_argument("--reference", default="auto", choices=REFERENCE_SOURCES, help="template stride source")
    p.add_argument("--start", default="template", choices=("template", "naive"), help="initial guess")
    p.add_argument("--nodes", type=int, default=None, help="shooting intervals per stride (default: the gait's)")
    p.add_argument(
        "--warm-start",
        default=None,
        metavar="FILE",
        help="start from this gait file (same gait, robot and root; any node count or speed), resampled onto "
        "this one's nodes: e.g. a 40-node least-energy gait refined to --nodes 80",
    )
    add_objective_arguments(p)
    p.add_argument(
        "--schedule-nodes",
        default=None,
        metavar="M",
        help="the contact schedule's touch-downs and lift-offs on a grid of M intervals (M dividing --nodes): the "
        "same stance times at every node count M divides, for a grid-convergence check (default: the nodes')",
    )
    p.add_argument(
        "--ipopt",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an IPOPT option for this solve (repeatable; e.g. --ipopt mu_strategy=monotone --ipopt mu_init=1e-4): "
        "the solve then takes IPOPT's settings as given, without the warm starts' own options or their fallback",
    )
    p.add_argument(
        "--max-iter",
        type=int,
        default=None,
        metavar="N",
        help="IPOPT's iteration limit (default 300, 1500 for the energy objectives; with --ipopt the same)",
    )
    p.add_argument(
        "--compile-derivatives",
        action="store_true",
        help="compile the NLP's derivatives to C first (tens of seconds, once per problem structure and cached: "
        "every later solve of the same gait, robot, nodes and options uses them by default)",
    )
    p.set_defaults(func=_run)


def add_objective_arguments(p: argparse.ArgumentParser) -> None:
    """``--objective``, ``--period``, ``--period-bounds``, ``--limit-margin``, ``--share-pairs`` and
    ``--force-rise`` (shared with ``library``)."""
    from ocp.problem import PERIODS
    from ocp.problem.objectives import OBJECTIVES

    p.add_argument(
        "--objective",
        default="smooth",
        choices=tuple(OBJECTIVES),
        help="; ".join(f"{o.name}: {o.summary}" for o in OBJECTIVES.values()),
    )
    p.add_argument("--period", default="fixed", choices=PERIODS, help="stride period: the template's, or free")
    p.add_argument(
        "--period-bounds", default="0.5:2", help="a free period's bounds, LOWER:UPPER template periods (0.5:2)"
    )

    def per_objective(value) -> str:  # "smooth 1, energy 1, ...": an option's default for each objective
        return ", ".join(f"{o.name} {value(o):g}" for o in OBJECTIVES.values())

    p.add_argument(
        "--limit-margin",
        default=None,
        metavar="F",
        help=f"fraction 0 < F <= 1 of each actuator's force bound and force-velocity envelope the OCP may use "
        f"(default: the objective's: {per_objective(lambda o: o.limit_margin)})",
    )
    p.add_argument(
        "--share-pairs",
        action="store_true",
        help="feet in stance on the same intervals (a bound's pair) carry equal forces",
    )
    p.add_argument(
        "--force-rise",
        default=None,
        metavar="T",
        help="shortest time (s) in which an actuator's command may sweep its force bound (default: no limit)",
    )
    p.add_argument(
        "--ground-force-rise",
        default=None,
        metavar="T",
        help="shortest time (s) in which a foot's ground force may change by the body's weight, from and to a "
        "swing's zero (default: no limit)",
    )
    p.add_argument(
        "--skim-time",
        default=None,
        metavar="T",
        help="a swing foot at height h moves at most h / T + 0.1 sqrt(g l0) in each direction (s; default: no bound)",
    )
    p.add_argument(
        "--stroke-margin",
        default=None,
        metavar="F",
        help=f"fraction 0 <= F < 0.5 of each cylinder's stroke range the OCP keeps free at each end "
        f"(default: the objective's: {per_objective(lambda o: o.stroke_margin)})",
    )
    p.add_argument(
        "--joint-acceleration-weight",
        default=None,
        metavar="W",
        help="the cost's joint-acceleration weight, per (g/l0)^2 (default: the objective's: "
        f"{per_objective(lambda o: o.weights.joint_acceleration)})",
    )
    p.add_argument(
        "--impact-weight",
        default=None,
        metavar="W",
        help="an energy objective also costs the energy the ground dissipates at the touch-downs, W times per "
        "distance like the work (default: 0, not costed)",
    )
    p.add_argument(
        "--supply-cp-weight",
        default=None,
        metavar="W",
        help="an objective costing another power (energy, supply-ls) also costs the constant-pressure supply "
        "on the actuators' travel, W times per distance (default: 0, not costed)",
    )
    p.add_argument(
        "--joint-acceleration-bound",
        default=None,
        metavar="A",
        help="every joint's acceleration is at most A rad/s^2 at every node (a bound, not a cost; default: none)",
    )
    p.add_argument(
        "--touchdown-descent",
        default=None,
        metavar="LO:HI",
        help="a foot lands moving straight down at LO to HI m/s and stays above LO m/s times its time to "
        "touch-down over the second half of its swing (default: the soft touch-down, at rest)",
    )
    p.add_argument(
        "--foot-force-bound",
        default=None,
        metavar="B",
        help="each foot's normal ground force is at most B times the body's weight (default: no bound)",
    )
    p.add_argument(
        "--trunk-height-band",
        default=None,
        metavar="D",
        help="the trunk's height stays within D m of the reference stride's at every node (default: no bound)",
    )


def _checked(value, check):
    """``check(value)`` for an option given on the command line, None for one left out."""
    return None if value is None else check(value)


def objective_options(args: argparse.Namespace) -> dict:
    """The OCP options of the parsed ``--objective``, ``--period``, ``--period-bounds``,
    ``--limit-margin``, ``--share-pairs``, ``--force-rise``, ``--stroke-margin``, ``--ground-force-rise``,
    ``--skim-time``, ``--trunk-height-band``, ``--joint-acceleration-weight``, ``--impact-weight``,
    ``--supply-cp-weight`` and ``--joint-acceleration-bound``
    (checked)."""
    from ocp.gait import parse_period_bounds
    from ocp.problem.objectives import (
        check_acceleration_weight,
        check_foot_force_bound,
        check_force_rise,
        check_impact_weight,
        check_joint_acceleration_bound,
        check_limit_margin,
        check_skim_time,
        check_stroke_margin,
        check_supply_cp_weight,
        check_touchdown_descent,
        check_trunk_height_band,
    )

    return {
        "objective": args.objective,
        "period": args.period,
        "period_bounds": parse_period_bounds(args.period_bounds),
        "limit_margin": _checked(args.limit_margin, check_limit_margin),
        "share_pairs": bool(args.share_pairs),
        "force_rise_s": _checked(args.force_rise, check_force_rise),
        "stroke_margin": _checked(args.stroke_margin, check_stroke_margin),
        "ground_force_rise_s": _checked(args.ground_force_rise, check_force_rise),
        "skim_time_s": _checked(args.skim_time, check_skim_time),
        "trunk_height_band_m": _checked(args.trunk_height_band, check_trunk_height_band),
        "joint_acceleration_weight": _checked(args.joint_acceleration_weight, check_acceleration_weight),
        "impact_weight": _checked(args.impact_weight, check_impact_weight),
        "supply_cp_weight": _checked(args.supply_cp_weight, check_supply_cp_weight),
        "joint_acceleration_bound_rad_s2": _checked(args.joint_acceleration_bound, check_joint_acceleration_bound),
        "touchdown_descent_m_s": _checked(args.touchdown_descent, check_touchdown_descent),
        "foot_force_bound_mg": _checked(args.foot_force_bound, check_foot_force_bound),
    }


def ipopt_value(text: str):
    """An IPOPT option's value from the command line: an integer, a number, or the text."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _ipopt_refuses(key: str, value) -> str | None:
    """Why IPOPT refuses the option ``key`` = ``value`` (None: it takes it), from a probe solver built
    with it (what IPOPT prints about it is captured, not shown)."""
    import os
    import tempfile

    import casadi as ca

    x = ca.SX.sym("x")
    opts = {"ipopt": {"print_level": 0, "sb": "yes", key: value}, "print_time": False}
    with tempfile.TemporaryFile(mode="w+") as sink:
        sys.stdout.flush()
        saved = os.dup(1)
        os.dup2(sink.fileno(), 1)
        try:
            ca.nlpsol("probe", "ipopt", {"x": x, "f": x * x}, opts)
            return None
        except RuntimeError as exc:
            said = str(exc).strip().splitlines()[-1].split(": ", 1)[-1] if str(exc).strip() else "refused"
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        sink.seek(0)
        printed = next((line.strip() for line in sink if line.strip().startswith("Setting:")), None)
    return printed.rstrip(".").split(" Check")[0].rstrip(".") if printed else said


def solver_settings(pairs: list[str], max_iter: int | None, options: dict):
    """The solve's :class:`~ocp.problem.SolverSettings` from ``--ipopt KEY=VALUE`` and ``--max-iter`` (None:
    neither given, the start's own settings)."""
    from ocp import OcpError
    from ocp.gait import ENERGY_MAX_ITER
    from ocp.problem import SolverSettings
    from ocp.problem.objectives import objective

    if not pairs and max_iter is None:
        return None
    if max_iter is not None and not 1 <= max_iter <= 100_000:
        raise OcpError(f"max iter {max_iter} is invalid; valid: 1 to 100000 iterations")
    extra = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip() or not value.strip() or key.strip() == "max_iter":
            raise OcpError(
                f"IPOPT option {pair!r} is invalid; valid: KEY=VALUE with an IPOPT option name (max_iter: --max-iter)"
            )
        extra[key.strip()] = ipopt_value(value.strip())
    for key, value in extra.items():
        why = _ipopt_refuses(key, value)
        if why:
            raise OcpError(f"IPOPT option {key}={value!r} is invalid: {why}; valid: IPOPT's options and their settings")
    if max_iter is None:
        energy = objective(options.get("objective", "smooth")).power is not None  # as generate decides it
        max_iter = ENERGY_MAX_ITER if energy else SolverSettings.max_iter
    return SolverSettings(max_iter=max_iter, extra=extra)


def _run(args: argparse.Namespace) -> int:
    import robots
    from cursorial.progress import ipopt_callback, progress_bar
    from ocp import OcpError, gaitfile
    from ocp.gait import check_speed, generate, problem_options

    speed = check_speed(args.speed)
    options = {**objective_options(args), "schedule_nodes": args.schedule_nodes}
    problem_options(args.gait, args.nodes, **options)
    out = gaitfile.check_output_path(args.out)
    robot = robots.load(args.robot, args.root)
    warm = None if args.warm_start is None else gaitfile.load(args.warm_start, robot, args.gait)
    if warm is not None and warm.kind != "periodic":
        raise OcpError(f"warm start {args.warm_start} is a {warm.kind}, not a periodic stride; valid: a gait file")
    if args.compile_derivatives:
        import time

        from ocp.gait import build_problem
        from ocp.problem import compile_derivatives

        t0 = time.perf_counter()
        problem = build_problem(robot, args.gait, speed, args.reference, args.nodes, **options)
        done = compile_derivatives(problem, "neighbour" if warm is not None else args.start)
        print(
            f"  derivatives compiled and cached ({time.perf_counter() - t0:.1f} s)"
            if done
            else "  derivatives not compiled (no C compiler or no writable cache): CasADi's virtual machine"
        )
    settings = solver_settings(args.ipopt, args.max_iter, options)
    with progress_bar(f"{args.gait} {speed:g} m/s (IPOPT)") as bar:
        result = generate(
            robot,
            args.gait,
            speed,
            reference=args.reference,
            start=args.start,
            nodes=args.nodes,
            neighbour=warm,
            progress=ipopt_callback(bar),
            settings=settings,
            **options,
        )
    if settings is not None:  # what reproduces the solve (the start's own settings are the default)
        result.gait.meta["solver"]["ipopt_options"] = {"max_iter": settings.max_iter, **settings.extra}
    residuals = gaitfile.check(result.gait, robot)
    bad = gaitfile.failures(residuals)
    if bad:
        raise OcpError(f"the solved {args.gait} fails the independent check ({bad}); no gait written")
    path = gaitfile.save(result.gait, out)
    s = result.solution
    meta = result.gait.meta
    print(
        f"{meta['gait']} of {robot.name} ({robot.root} root) at {meta['speed_m_s']:g} m/s: "
        f"period {meta['period_s']:.4f} s, stride {meta['stride_length_m']:.4f} m, {result.problem.N} nodes"
    )
    print(
        f"  IPOPT {s.status}: {s.iterations} iterations, {s.wall_s:.2f} s solve (+{s.build_s:.2f} s build), "
        f"start {s.start}, reference {meta['reference']}, derivatives {s.derivatives}"
    )
    print(f"  reference: {meta['reference_note']}")
    period = meta["period"]
    if period["mode"] == "free":
        lo, hi = period["bounds_s"]
        ref = period["reference_period_s"]
        print(
            f"  period free in [{lo:.4f}, {hi:.4f}] s: {meta['period_s']:.4f} s "
            f"({meta['period_s'] / ref:.3f} of the template's {ref:.4f} s)"
        )
    cost = meta["cost"]
    shares = ", ".join(f"{k} {v:.4g}" for k, v in cost["terms"].items())
    print(f"  cost ({cost['objective']}): {cost['total']:.4g} = {shares}")
    e = meta["energy"]
    cot = "" if e["cost_of_transport"] is None else f", cost of transport {e['cost_of_transport']:.3f}"
    print(
        f"  actuators per stride: positive work {e['positive_work_j']:.1f} J (rates at v_k+1; "
        f"{e['positive_work_vk_j']:.1f} J at v_k; {e['positive_work_chord_j']:.1f} J on the actuators' travel)"
        f"{cot}, supply energy {e['supply_energy_j']:.0f} J"
    )
    if e.get("positive_work_chords_j") is not None:
        print(
            f"  node impulses per stride: positive work {e['positive_work_chords_j']:.1f} J (the mean of the chords "
            f"ahead, {e['positive_work_chord_j']:.1f} J, and behind, {e['positive_work_back_chord_j']:.1f} J), "
            f"net {e['net_work_chords_j']:.1f} J"
            + (f", the ground dissipates {e['ground_dissipation_j']:.1f} J" if "ground_dissipation_j" in e else "")
        )
    if e.get("supply_cp_j") is not None:
        print(
            f"  supply per stride on the actuators' travel: constant-pressure {e['supply_cp_j']:.0f} J, "
            f"load-sensing {e['supply_ls_j']:.0f} J"
        )
    print(
        f"  check: dynamics {residuals['dynamics_rel']:.1e} of max |tau| {residuals['max_generalised_force']:.0f}, "
        f"periodic {max(residuals['periodic_q'], residuals['periodic_v']):.1e}, "
        f"friction {residuals['friction']:.1e}, limits ok"
    )
    print(f"  wrote {path}")
    return 0
