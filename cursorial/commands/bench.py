"""``cursorial bench [all|template|ocp|wbc|mpc] [--peers DIR]``: every performance figure as JSON on stdout.

Each layer owns its benchmark as a function ``run(quick: bool) -> dict`` (medians and same-run
ratios, never assertions); this table is the only place that names them. ``--peers DIR`` adds
``"peers"``: this project against TSID, placo and Crocoddyl, interleaved in the same run
(:mod:`cursorial.peers`).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

from robots.errors import CursorialError, choices_message

#: bench name -> "module:function"
BENCHES = {
    "template": "ocp.templates.bench:run",
    "ocp": "ocp.bench:run",
    "wbc": "wbc.bench:run",
    "mpc": "wbc.mpc.bench:run",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="performance figures as JSON (medians, same-run ratios)")
    p.add_argument("which", nargs="?", default="all", help="all | " + " | ".join(BENCHES))
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument(
        "--peers",
        metavar="DIR",
        type=Path,
        help="the peers' venvs and scripts (built by the peers' run_all.sh DIR): add same-run ratios to them",
    )
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the peers' comparison (>= 3)")
    p.set_defaults(func=_run)


def _load(name: str):
    """The benchmark's function; every module in :data:`BENCHES` exists (a missing one is a bug)."""
    module_name, func = BENCHES[name].split(":")
    return getattr(importlib.import_module(module_name), func)


def _run(args: argparse.Namespace) -> int:
    if args.which != "all" and args.which not in BENCHES:
        raise CursorialError(choices_message("benchmark", args.which, ["all", *BENCHES]))
    names = list(BENCHES) if args.which == "all" else [args.which]
    peers_dir = getattr(args, "peers", None)
    if peers_dir is not None:  # a bad folder or round count fails before anything runs
        from cursorial import peers

        if args.rounds < peers.MIN_ROUNDS:
            raise CursorialError(f"rounds must be a whole number >= {peers.MIN_ROUNDS}, got {args.rounds!r}")
        peers.check_dir(peers_dir)
    out: dict[str, object] = {}
    t0 = time.perf_counter()
    for name in names:
        try:
            out[name] = _load(name)(quick=args.quick)
        except CursorialError as exc:
            if args.which != "all":
                raise
            out[name] = {"error": str(exc)}
    if peers_dir is not None:
        out["peers"] = peers.compare(peers_dir, rounds=args.rounds, quick=args.quick)
    out["wall_s"] = round(time.perf_counter() - t0, 3)
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0
