"""``cursorial bench [all|template|ocp|wbc]``: every performance figure as JSON on stdout.

Each layer owns its benchmark as a function ``run(quick: bool) -> dict`` (medians and same-run
ratios, never assertions); this table is the only place that names them.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time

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
    p.set_defaults(func=_run)


def _load(name: str):
    """The benchmark's function; every module in :data:`BENCHES` exists (a missing one is a bug)."""
    module_name, func = BENCHES[name].split(":")
    return getattr(importlib.import_module(module_name), func)


def _run(args: argparse.Namespace) -> int:
    if args.which != "all" and args.which not in BENCHES:
        raise CursorialError(choices_message("benchmark", args.which, ["all", *BENCHES]))
    names = list(BENCHES) if args.which == "all" else [args.which]
    out: dict[str, object] = {}
    t0 = time.perf_counter()
    for name in names:
        try:
            out[name] = _load(name)(quick=args.quick)
        except CursorialError as exc:
            if args.which != "all":
                raise
            out[name] = {"error": str(exc)}
    out["wall_s"] = round(time.perf_counter() - t0, 3)
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0
