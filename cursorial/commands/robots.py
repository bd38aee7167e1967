"""``cursorial robots``: the robots the stack knows, with mass, degrees of freedom and actuators;
``cursorial robots describe --urdf FILE|ERD-NAME [--srdf FILE] --out ROBOT.toml``: a description
file for a quadruped's URDF, everything derivable filled in and commented (:mod:`robots.describe`,
:mod:`robots.description_file`), which ``--robot ROBOT.toml`` then reads in every command."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: what ``--robot`` accepts, for every command's help
ROBOT_HELP = "a robot: built-in name, one registered under the entry-point group cursorial.robots, or a .toml file"


def robot_argument(value: str) -> str:
    """``--robot``'s type: a name as given, a description file's path made absolute (workers and
    other folders see the same file)."""
    from robots.registry import is_description_file

    return str(Path(value).resolve()) if is_description_file(value) else value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robots", help="list the robots (mass, DoF, actuators); describe a URDF")
    p.add_argument("--robot", type=robot_argument, help="only this robot (" + ROBOT_HELP + ")")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_run)
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    d = actions.add_parser("describe", help="write a robot description file (TOML) from a quadruped's URDF")
    d.add_argument("--urdf", required=True, help="URDF file, or an example-robot-data robot (solo12, go1, anymal_c)")
    d.add_argument("--srdf", default=None, help="SRDF with the standing pose (default: example-robot-data's own)")
    d.add_argument("--pose", default=None, help="the SRDF's group state to stand in (default: the most upright)")
    d.add_argument("--name", default=None, help="robot name (default: the URDF's file name)")
    d.add_argument(
        "--torque-limit", type=float, default=None, help="N m for the URDF's placeholder efforts (missing, >= 1000)"
    )
    d.add_argument(
        "--velocity-limit", type=float, default=None, help="rad/s for the URDF's placeholder velocities (>= 1000)"
    )
    d.add_argument("--out", required=True, help="description file to write (.toml)")
    d.set_defaults(func=_describe)


def _describe(args: argparse.Namespace) -> int:
    from robots.describe import describe
    from robots.description_file import load_description, write_description
    from robots.erd import resolve_urdf, srdf_for
    from robots.errors import CursorialError
    from robots.files import check_output_file

    out = check_output_file(args.out, what="robot description file", suffix=".toml")
    urdf, name = Path(args.urdf), args.name
    if not urdf.is_file():
        name = name or (args.urdf if "/" not in args.urdf and urdf.suffix != ".urdf" else None)
        if urdf.suffix == ".urdf" and urdf.parent != Path("."):
            raise CursorialError(f"--urdf {args.urdf!r}: file not found")
        urdf = resolve_urdf(args.urdf)
    srdf = Path(args.srdf) if args.srdf else srdf_for(urdf)
    described = describe(
        urdf,
        srdf,
        name=name,
        pose=args.pose,
        placeholder_torque_n_m=args.torque_limit,
        placeholder_velocity_rad_s=args.velocity_limit,
    )
    path = write_description(described, out)
    load_description(path)  # what it wrote, the stack reads
    legs = ", ".join(f"{k} {leg.foot_link}/{leg.hip}" for k, leg in described.legs.items())
    print(f"{described.name}: {described.mass_kg:.2f} kg, legs (foot/hip) {legs}")
    print(f"  standing: {described.standing_note}; leg rest length {described.leg_rest_length_m:.4f} m")
    placeholders = [j for j, lim in described.limits.items() if lim.note]
    if placeholders:
        print(
            f"cursorial: warning: the URDF's limits of {', '.join(placeholders)} look like placeholders "
            f"(kept in {path.name}: set the real ones, or give --torque-limit / --velocity-limit)",
            file=sys.stderr,
        )
    print(f"  wrote {path}")
    return 0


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
