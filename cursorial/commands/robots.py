"""``cursorial robots``: the robots the stack knows, with mass, degrees of freedom and actuators."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robots", help="list the robots (mass, DoF, actuators)")
    p.add_argument("--robot", help="only this robot")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import robots
    from robots.roots import ROOTS

    names = [args.robot] if args.robot else robots.available()
    rows = []
    for name in names:
        for root in ROOTS:
            r = robots.load(name, root)
            row = r.summary()
            lim = r.limits
            row["force_limits"] = f"[{lim.force_min.min():.4g}, {lim.force_max.max():.4g}] {lim.unit}"
            rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'robot':<12}{'root':<8}{'mass kg':>9}{'nq':>5}{'nv':>5}{'nu':>5}  {'actuation':<20}{'limits'}")
    for row in rows:
        print(
            f"{row['name']:<12}{row['root']:<8}{row['mass_kg']:>9.3f}{row['nq']:>5}{row['nv']:>5}"
            f"{row['actuators']:>5}  {row['actuation']:<20}{row['force_limits']}"
        )
    seen = []
    for row in rows:
        if row["name"] not in seen:
            seen.append(row["name"])
            print(f"  {row['name']}: {row['description']}")
    return 0
